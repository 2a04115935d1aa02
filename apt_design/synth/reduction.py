"""Controller order reduction with μ re-checked: balanced truncation of the stable part, the lowest order whose μ
stays within a tolerance of the full controller's."""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from ..analysis.mu import mu_upper
from ..errors import ConfigError
from .dk import closed_loop_frf
from .lft import lft_lower

__all__ = ["ReductionResult", "reduce_controller", "reduce_with_mu"]


def reduce_controller(K, order: int):
    """Balanced truncation of the stable part of K to ``order`` states (unstable/integrator modes kept)."""
    K = control.ss(K)
    if order >= K.nstates:
        return K
    lam = np.linalg.eigvals(K.A)
    n_unstable = int(np.sum(np.real(lam) >= -1e-9))
    if order < n_unstable:
        raise ConfigError(f"K has {n_unstable} unstable or integrating modes; cannot reduce below that",
                          field="--order")
    return control.balred(K, order, method="truncate")


@dataclass(frozen=True)
class ReductionResult:
    """The reduced controller, its order, and μ re-checked with it on the same grid."""

    K: control.StateSpace
    order: int
    order_full: int
    mu_peak: float
    mu_peak_full: float
    tried: tuple = ()


def reduce_with_mu(P, K, nmeas: int, ncon: int, blocks, omega, *, mu_full: float | None = None,
                   tol: float = 0.02, min_order: int = 1) -> ReductionResult:
    """The lowest-order balanced truncation of K that keeps the closed loop stable and μ within ``tol``, and
    the controller itself no less stable than K (no more poles in the closed right half-plane).

    μ (upper bound) is recomputed with every candidate on ``omega``; orders are tried from the lowest
    up, and the full-order K is returned when no truncation qualifies.

    Examples
    --------
    >>> from apt_design.synth.examples import DISTILLATION_BLOCKS, distillation_rp_plant
    >>> from apt_design.synth.hinf import hinf
    >>> P = distillation_rp_plant()
    >>> K = hinf(P, 2, 2).K
    >>> r = reduce_with_mu(P, K, 2, 2, DISTILLATION_BLOCKS, np.logspace(-3, 3, 60), tol=0.1)
    >>> bool(r.order < r.order_full and r.mu_peak <= 1.1 * r.mu_peak_full)
    True
    """
    K = control.ss(K)
    omega = np.asarray(omega, float)

    def mu_of(Kc):
        if not np.all(np.real(np.linalg.eigvals(lft_lower(P, Kc, nmeas, ncon).A)) < 0):
            return np.inf
        return float(np.max(mu_upper(closed_loop_frf(P, Kc, nmeas, ncon, omega), blocks)))

    mu0 = mu_of(K) if mu_full is None else float(mu_full)
    n_unstable = int(np.sum(np.real(np.linalg.eigvals(K.A)) >= -1e-9)) if K.nstates else 0
    tried = []
    for order in range(max(min_order, n_unstable, 1), K.nstates):
        try:
            Kr = reduce_controller(K, order)
        except Exception:  # balred refuses some orders (e.g. splitting a complex pair)
            continue
        if int(np.sum(np.real(np.linalg.eigvals(Kr.A)) >= -1e-9)) > n_unstable:
            tried.append((order, None))  # a truncation that makes the controller itself unstable is not taken
            continue
        m = mu_of(Kr)
        tried.append((order, m))
        if m <= mu0 * (1 + tol):
            return ReductionResult(Kr, order, K.nstates, m, mu0, tuple(tried))
    return ReductionResult(K, K.nstates, K.nstates, mu0, mu0, tuple(tried))

