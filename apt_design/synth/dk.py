"""μ-synthesis by D-K iteration (SPEC 7.5), with verified μ of the returned controller.

Each iteration: the closed loop F_l(P, K) on a frequency grid → the μ upper bound with its
D-scales per block → each scale fitted by a stable, minimum-phase rational function of the
lowest order (0, 1, 2, … up to a cap) that matches it within a tolerance → the K step, an H∞
design on the scaled plant diag(D, I)·P·diag(D⁻¹, I). The iteration keeps the best controller
and stops when μ no longer falls by ``rel_tol`` or at ``max_iter``. The returned ``mu_peak`` is
recomputed with the returned K on the grid (upper bound), not taken from the iteration.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import control
import numpy as np
from scipy.optimize import least_squares

from ..analysis.mu import block_indices, mu_lower, mu_upper
from ..errors import ConfigError, SynthesisError
from .hinf import hinf, lft_lower

__all__ = ["DKResult", "ReductionResult", "dk_iteration", "fit_dscale", "closed_loop_frf", "reduce_controller",
           "reduce_with_mu", "residualise_fast"]


@dataclass(frozen=True)
class DKResult:
    """``K``, ``mu_peak`` (upper bound with K), ``history`` (μ peak per iteration) and the details."""

    K: control.StateSpace
    mu_peak: float
    history: tuple[float, ...]
    gammas: tuple[float, ...]
    d_orders: tuple[tuple[int, ...], ...]
    omega: np.ndarray
    mu_curve: np.ndarray
    mu_lower_curve: np.ndarray
    info: dict = field(default_factory=dict)


def closed_loop_frf(P, K, nmeas, ncon, omega, nw=None, nz=None) -> np.ndarray:
    """F_l(P, K)(jω) as (nω, nz, nw)."""
    CL = lft_lower(P, K, nmeas, ncon)
    fr = np.asarray(CL(1j * np.asarray(omega)))
    return np.moveaxis(fr.reshape(CL.noutputs, CL.ninputs, -1), -1, 0)


DFIT_EXPONENTS = (4.0, 0.0)
"""D-scale fit weights (μ/μ_peak)^e tried per K step: peak-weighted first, then uniform."""


def _mp_tf(x, order):
    """Minimum-phase, stable TF from log-parameters: gain, then `order` real zeros and poles (rad/s)."""
    k = np.exp(x[0])
    z = -np.exp(x[1:1 + order])
    p = -np.exp(x[1 + order:1 + 2 * order])
    num, den = np.poly(z) if order else np.array([1.0]), np.poly(p) if order else np.array([1.0])
    return control.tf(k * np.real(num), np.real(den))  # k·Π(s − z)/Π(s − p)


def fit_dscale(omega, d, max_order: int = 3, tol: float = 0.05, weight=None):
    """Fit |D(jω)| ≈ d(ω) by a stable minimum-phase rational of the lowest order within ``tol``
    (weighted RMS of the log-magnitude error, natural log). Returns (tf, order, rms).

    ``weight`` (e.g. (μ/μ_peak)⁴) concentrates the fit where μ is high: only there does the scale matter."""
    omega = np.asarray(omega, float)
    ld = np.log(np.maximum(np.asarray(d, float), 1e-300))
    wt = np.ones_like(ld) if weight is None else np.sqrt(np.asarray(weight, float) / np.max(weight))
    best = None
    for order in range(max_order + 1):
        wlo, whi = np.log(omega.min()), np.log(omega.max())
        x0 = np.r_[np.mean(ld), np.linspace(wlo, whi, order + 2)[1:-1], np.linspace(wlo, whi, order + 2)[1:-1]]

        w2 = omega ** 2

        # log|D(jω)| = log k + ½Σ log(ω² + z_i²) − ½Σ log(ω² + p_i²), z_i = e^{a_i}, p_i = e^{b_i}
        def resid(x, order=order):
            zz, pp = np.exp(2 * x[1:1 + order]), np.exp(2 * x[1 + order:])
            lg = x[0] + 0.5 * (np.log(w2[:, None] + zz).sum(axis=1) - np.log(w2[:, None] + pp).sum(axis=1))
            return (lg - ld) * wt

        def jac(x, order=order):
            zz, pp = np.exp(2 * x[1:1 + order]), np.exp(2 * x[1 + order:])
            J = np.empty((omega.size, 1 + 2 * order))
            J[:, 0] = 1.0
            J[:, 1:1 + order] = zz / (w2[:, None] + zz)
            J[:, 1 + order:] = -pp / (w2[:, None] + pp)
            return J * wt[:, None]

        lo = np.r_[-np.inf, np.full(2 * order, wlo)]
        hi = np.r_[np.inf, np.full(2 * order, whi)]
        sol = least_squares(resid, x0, jac=jac, bounds=(lo, hi))
        rms = float(np.sqrt(np.sum(sol.fun ** 2) / np.sum(wt ** 2)))
        if best is None or rms < best[2] - 1e-12:
            best = (_mp_tf(sol.x, order), order, rms)
        if rms <= tol:
            break
    return best


def _scaled_plant(P, dtfs, rows, cols, nmeas, ncon):
    """diag(D, I) P diag(D⁻¹, I) with D_i(s) on block i's output rows and 1/D_i(s) on its input columns."""
    left, right = [], []
    for k, (r, c) in enumerate(zip(rows, cols)):
        d = dtfs[k] if k < len(dtfs) else control.tf([1.0], [1.0])
        for _ in r:
            left.append(control.ss(d))
        for _ in c:
            right.append(control.ss(1 / d) if k < len(dtfs) else control.ss(d))
    left += [control.ss(control.tf([1.0], [1.0]))] * nmeas
    right += [control.ss(control.tf([1.0], [1.0]))] * ncon
    L = control.append(*left)
    R = control.append(*right)
    return control.series(R, P, L)


def dk_iteration(P, nmeas: int, ncon: int, blocks, *, omega=None, max_iter: int = 6, rel_tol: float = 0.002,
                 max_d_order: int = 4, d_tol: float = 0.02, progress: Callable[[str], None] | None = None,
                 method: str = "riccati") -> DKResult:
    """μ-synthesis for the generalized plant P with uncertainty/performance ``blocks`` (mussv convention).

    Parameters
    ----------
    P : control.StateSpace
        First inputs/outputs are the blocks' channels in order (performance block last), then the
        ``ncon`` controls and ``nmeas`` measurements.
    blocks : list of [rows, cols]
    omega : array, optional
        Frequency grid (rad/s); default 200 points over the plant's pole range ± 2 decades.
    max_iter, rel_tol : stop rules.
    max_d_order, d_tol : D-scale fit order cap and log-magnitude tolerance.

    Returns
    -------
    DKResult
    """
    P = control.ss(P)
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    rows, cols = block_indices(blocks, nz, nw)
    if omega is None:
        lam = np.abs(np.linalg.eigvals(P.A)) if P.nstates else np.array([1.0])
        lam = lam[lam > 0] if np.any(lam > 0) else np.array([1.0])
        omega = np.logspace(np.log10(lam.min()) - 2, np.log10(lam.max()) + 2, 200)
    omega = np.asarray(omega, float)
    say = progress or (lambda m: None)
    res0 = hinf(P, nmeas, ncon, method)
    K = res0.K
    history, gammas, orders, curves, dscales = [], [res0.gamma], [()], [], []
    best = None
    dtfs: list = []
    for it in range(max_iter + 1):
        M = closed_loop_frf(P, K, nmeas, ncon, omega)
        mu, d = mu_upper(M, blocks, return_scales=True)
        peak = float(mu.max())
        history.append(peak)
        curves.append(mu)
        say(f"iteration {it}: mu peak {peak:.4f} (gamma {gammas[-1]:.4f}, D orders {orders[-1]})")
        if best is None or peak < best[0]:
            best = (peak, K, mu)
        if it == max_iter or (len(history) > 1 and history[-2] - peak < rel_tol * history[-2]):
            break
        # fit each block's scale (the last block's is 1); D-scales are relative, so multiply by the
        # previous ones: the new plant is scaled from the original P each time. Two fits per step, one
        # weighted to the μ peak and one uniform: where μ is flat over decades (a near-integrator
        # performance weight) the peak-weighted fit neglects the resonances; the K giving the lower
        # μ on the original plant is kept.
        cands = []
        for expo in DFIT_EXPONENTS:
            dtfs, ords = [], []
            for k in range(d.shape[1]):
                tf, order, _ = fit_dscale(omega, d[:, k], max_d_order, d_tol, weight=(mu / mu.max()) ** expo)
                dtfs.append(tf)
                ords.append(order)
            PD = _scaled_plant(P, dtfs, rows, cols, nmeas, ncon)
            try:
                r = hinf(control.ss(PD), nmeas, ncon, method, strict=False, gamma0=10 * peak)
            except (ConfigError, SynthesisError) as exc:
                say(f"K step failed ({exc.message[:160]})")
                continue
            # the scaled plant's γ is not the criterion (the D fits are loose outside the μ peak): every
            # stabilising controller the K step produced is judged by μ on the original plant
            # (as returned, and with modes beyond 10³·ω_max residualised: those at 10⁸–10¹² rad/s wreck
            # every later frequency evaluation, those at 10⁶–10⁷ sometimes carry the performance)
            for _, K0, g_c in r.info.get("candidates", [(None, r.K, r.gamma)]):
                Kr = residualise_fast(K0, 1e3 * omega.max())
                for Kc in ((K0, Kr) if Kr.nstates < K0.nstates else (K0,)):
                    if not np.all(np.real(np.linalg.eigvals(lft_lower(P, Kc, nmeas, ncon).A)) < 0):
                        continue
                    m_c = float(np.max(mu_upper(closed_loop_frf(P, Kc, nmeas, ncon, omega), blocks)))
                    cands.append((m_c, Kc, g_c, tuple(ords), (d, dtfs)))
            if cands and min(c[0] for c in cands) < peak * (1 - rel_tol):
                break  # the peak-weighted fit already improves μ: no second K step needed
        if not cands:
            say("no K step improved on the current controller; keeping the best")
            break
        _, K, g_k, ords, dfit = min(cands, key=lambda c: c[0])
        orders.append(ords)
        gammas.append(g_k)
        dscales.append(dfit)
    peak, K, mu = best
    # verify: μ with the returned K, recomputed
    M = closed_loop_frf(P, K, nmeas, ncon, omega)
    mu_chk, dsc = mu_upper(M, blocks, return_scales=True)
    lo = mu_lower(M, blocks, scales=dsc)
    CL = lft_lower(P, K, nmeas, ncon)
    stable = bool(np.all(np.real(np.linalg.eigvals(CL.A)) < 0))
    if not stable:
        raise ConfigError("the D-K controller does not stabilise the plant", field="weights")
    info = {"stable": stable, "mu_lower_peak": float(lo.max()), "controller_states": K.nstates, "mu_curves": curves,
            "d_scales": dscales}
    return DKResult(K, float(mu_chk.max()), tuple(history), tuple(gammas), tuple(orders), omega, mu_chk, lo, info)


def residualise_fast(K, w_max: float) -> control.StateSpace:
    """K with its modes faster than ``w_max`` rad/s replaced by their static gain (singular perturbation).

    H∞ controllers of D-scaled plants often carry a mode at 10⁸–10¹² rad/s, far above any frequency
    of interest, which makes every later frequency evaluation lose all its digits.

    Examples
    --------
    >>> K = control.ss(control.tf([1.0], [1.0, 1.0]) * control.tf([1e9], [1.0, 1e9]))
    >>> Kr = residualise_fast(K, 1e6)
    >>> Kr.nstates, round(float(np.real(complex(Kr(1j)))), 6)
    (1, 0.5)
    """
    import scipy.linalg

    K = control.ss(K)
    if not K.nstates:
        return K
    A, B, C, D = (np.asarray(x, float) for x in (K.A, K.B, K.C, K.D))
    T, Z, k = scipy.linalg.schur(A, output="real", sort=lambda re, im: np.hypot(re, im) <= w_max)
    if k == A.shape[0]:
        return K
    Bt, Ct = Z.T @ B, C @ Z
    As, A12, Af = T[:k, :k], T[:k, k:], T[k:, k:]
    X = scipy.linalg.solve_sylvester(As, -Af, A12)  # decouple: z_s = x_s + X x_f (As X − X Af = A12)
    Bs, Bf = Bt[:k] + X @ Bt[k:], Bt[k:]
    Cs, Cf = Ct[:, :k], Ct[:, k:] - Ct[:, :k] @ X
    return control.ss(As, Bs, Cs, D - Cf @ np.linalg.solve(Af, Bf))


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
    """The lowest-order balanced truncation of K that keeps the closed loop stable and μ within ``tol``.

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
        m = mu_of(Kr)
        tried.append((order, m))
        if m <= mu0 * (1 + tol):
            return ReductionResult(Kr, order, K.nstates, m, mu0, tuple(tried))
    return ReductionResult(K, K.nstates, K.nstates, mu0, mu0, tuple(tried))

