"""A continuous model from a measured frequency response (FRD), skipping the estimator.

The vector fit (:func:`apt_design.identify.vectfit.vector_fit`) is a discrete-time fit. A
continuous G(jω) is fitted exactly through the bilinear map: with T chosen so the band sits
well inside the unit circle, Gd(z) = G(s = (2/T)(z − 1)/(z + 1)) takes G's values at the warped
frequencies Ω = (2/T)·arctan(ωT/2), so fitting Gd there and mapping it back
(:func:`apt_design.models.bilinear.to_continuous`) fits G itself, with no sampling approximation.
The order is chosen as for logs: vector fits of increasing order judged on held-out frequencies.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from ..errors import ConfigError
from ..models.bilinear import to_continuous
from ..models.fsm import balance_ss
from .frf import FRF
from .order import select_order
from .vectfit import vector_fit

__all__ = ["FRDFit", "fit_frd"]

WARP_EDGE = 0.4
"""The highest frequency maps to this fraction of π on the unit circle (the rest of it is margin)."""


@dataclass(frozen=True)
class FRDFit:
    """``model`` (continuous, balanced), its ``n_poles``, the weighted relative fit error on every
    point (``rms_rel_error``) and the order search (``order_table``: order, train, held-out error)."""

    model: control.StateSpace
    n_poles: int
    rms_rel_error: float
    order_table: tuple


def _as_arrays(data):
    if isinstance(data, control.FrequencyResponseData):
        omega = np.asarray(data.omega, float)
        G = np.asarray(getattr(data, "frdata", None) if hasattr(data, "frdata") else data.fresp)
        G = G.reshape(data.noutputs, data.ninputs, omega.size)
        return omega, np.moveaxis(G, 2, 0)
    f, G = data
    G = np.asarray(G, complex)
    G = G[:, None, None] if G.ndim == 1 else G
    return 2 * np.pi * np.asarray(f, float), G


def fit_frd(data, *, n_poles: int | None = None, max_order: int = 12, weight=None) -> FRDFit:
    """Fit a continuous state space to ``data``: a ``control.FrequencyResponseData`` or (f in Hz, G).

    Examples
    --------
    >>> G = control.tf([2e6], [1.0, 400.0, 4e6])
    >>> w = np.logspace(1, 4.5, 80)
    >>> fit = fit_frd(control.frd(G, w))
    >>> fit.n_poles, bool(fit.rms_rel_error < 1e-8)
    (2, True)
    """
    omega, G = _as_arrays(data)
    if omega.size < 4 or np.any(omega <= 0) or np.any(np.diff(omega) <= 0):
        raise ConfigError("an FRD needs at least 4 positive, increasing frequencies", field="omega")
    if not np.all(np.isfinite(G)):
        raise ConfigError("the FRD has NaN or inf values", field="fresp")
    T = 2 * np.tan(WARP_EDGE * np.pi / 2) / omega.max()
    f_warp = np.arctan(omega * T / 2) / (np.pi * T)  # Hz on the discrete side, below 0.2/T
    W = 1.0 / np.maximum(np.abs(G), 1e-12 * np.abs(G).max()) if weight is None else np.broadcast_to(weight, G.shape)
    frf = FRF(f_warp, G, np.asarray(W, float), 1.0 / T)
    table: tuple = ()
    if n_poles is None:
        n_poles, tab = select_order(frf, max_order)
        table = tuple(tab)
    r = vector_fit(frf.f, frf.G, frf.fs, n_poles, frf.weight)
    sys = balance_ss(to_continuous(control.ss(r.A, r.B, r.C, r.D, T)))
    if np.any(np.real(np.linalg.eigvals(sys.A)) >= 0):
        raise ConfigError(f"the order-{n_poles} fit is unstable; give fewer --poles", field="--poles")
    return FRDFit(sys, int(n_poles), float(r.rms_rel_error), table)
