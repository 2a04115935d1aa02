"""μ-synthesis by D-K iteration (docs/api.md), with verified μ of the returned controller.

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

from ..progress import reporter
from ..threads import blas_limited
from ..analysis.mu import block_indices, mu_lower, mu_upper
from ..analysis.norms import freq_response
from ..errors import ConfigError, SynthesisError
from ..models.fsm import unstable_poles
from .canonical import canonical_realization
from .dscale import fit_dscale
from .dk_grid import dense_mu_peak, mu_band_grid, refine_peaks
from .hinf import hinf, lft_lower

__all__ = ["DKResult", "dk_iteration", "fit_dscale", "closed_loop_frf", "residualise_fast"]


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


def closed_loop_frf(P, K, nmeas, ncon, omega, nw=None, nz=None, extended: int = 1) -> np.ndarray:
    """F_l(P, K)(jω) as (nω, nz, nw), evaluated accurately (:func:`apt_design.analysis.norms.freq_response`;
    ``extended=0`` refines in double precision only, enough to rank candidate controllers)."""
    return freq_response(lft_lower(P, K, nmeas, ncon), np.asarray(omega, float), extended=extended)


DFIT_EXPONENTS = (4.0, 0.0)
"""D-scale fit weights (μ/μ_peak)^e tried per K step: peak-weighted first, then uniform."""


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


def _with_peaks(P, K, nmeas, ncon, blocks, omega, mu, d):
    """(ω, μ, D-scales) with points added around μ's peaks (:func:`refine_peaks`), evaluated there only:
    the bound is computed frequency by frequency, so the merged curve is the one a full evaluation gives."""
    omega2 = refine_peaks(omega, mu)
    new = np.setdiff1d(omega2, omega)
    if not new.size:
        return omega, mu, d
    mu_n, d_n = mu_upper(closed_loop_frf(P, K, nmeas, ncon, new), blocks, return_scales=True)
    order = np.argsort(np.r_[omega, new], kind="stable")
    return np.r_[omega, new][order], np.r_[mu, mu_n][order], np.vstack([d, d_n])[order]


CLAIM_TOL = 1e-3
"""An unverified K step is kept when μ with it is at most its claimed γ(1 + this) (hinf's verification
tolerance): μ on the grid is the infimum over D-scales, the fitted ones among them, so it never exceeds the
scaled loop's true norm; μ above the claim proves the claim false (on the paper problem at design scale 2e-4
SLICOT's optimum claimed 0.6682 where μ with its controller was 0.6855)."""


def _judged(P, nmeas, ncon, blocks, omega, found, extra) -> list:
    """Every stabilising controller in ``found`` ((label, K, γ) triples) with its modes beyond 10³·ω_max
    residualised, with its μ curve on the original plant: (μ peak, K, γ, *extra, (μ, D-scales)).

    Modes three decades above the grid are no part of the design: H∞ controllers of D-scaled plants carry modes at
    10⁸–10¹¹ rad/s, and a controller whose μ needs one (the paper's problem: μ 0.763 with a 10¹¹ rad/s mode, 12.6
    without it) has no realization a 10 kHz loop can run: every truncation of it lost the loop's stability, and
    its discretisation put a pole at |z| = 1 + 2·10⁻⁸."""
    out = []
    for _, K0, g_c in found:
        Kc = residualise_fast(K0, 1e3 * omega.max())
        if not np.all(np.real(np.linalg.eigvals(lft_lower(P, Kc, nmeas, ncon).A)) < 0):
            continue
        curve = mu_upper(closed_loop_frf(P, Kc, nmeas, ncon, omega), blocks, return_scales=True)
        out.append((float(np.max(curve[0])), Kc, g_c, *extra, curve))
    return out


K_BACKOFF = 1e-3
"""Relative γ step above the K step's optimum for the central controller tried when no controller at the optimum
stabilises the unscaled plant."""


def _backed_off(P, PD, nmeas, ncon, blocks, omega, method, g_opt, extra, say) -> list:
    """Judged candidates of the central controller at γ_opt(1 + :data:`K_BACKOFF`) on the scaled plant ``PD``.

    SLICOT's controller at the optimum can carry a mode far above every other (1.4e8 rad/s on a seeded class
    problem, `random_rp_plant(105)`), and then double-precision eigenvalues of the unscaled closed loop call it
    unstable (Re +0.76) where 50-digit arithmetic finds it stable (Re −5.8e-6); 0.1 % above the optimum the
    central controller's fastest pole is at 1.9e4 rad/s and its loop is judged correctly.
    """
    try:
        rb = hinf(PD, nmeas, ncon, method, gamma=g_opt * (1 + K_BACKOFF), strict=False, thorough=False)
    except (ConfigError, SynthesisError) as exc:
        say(f"K step backed off by {K_BACKOFF:g} failed ({exc.message[:160]})")
        return []
    return _judged(P, nmeas, ncon, blocks, omega, rb.info["candidates"], extra)


def _k_step(P, nmeas, ncon, blocks, omega, mu, d, rows, cols, peak, opts, say, trust):
    """Candidate controllers from the D-scales ``d``: (μ on the original plant, K, γ, orders, (d, fits), (μ, D-scales)
    on ``omega``).

    Two fits per step, one weighted to the μ peak and one uniform: where μ is flat over decades the
    peak-weighted fit neglects the resonances. The scaled plant's γ is not the criterion (the fits
    are loose away from the peak): every stabilising controller the K step produced is judged by μ
    on the original plant (:func:`_judged`). The Riccati K step first takes SLICOT's optimum with its
    stability checked only (``hinf(verify=False)``: μ is the verification); when μ with that controller exceeds
    the claimed γ, the claim is false and the step is redone with each controller's norm recomputed (and the
    back-off search), as every later step of the iteration (``trust`` returned False). When no controller of a
    fit stabilises the unscaled plant, the central controller just above the optimum is tried (:func:`_backed_off`).
    """
    max_d_order, d_tol, method, rel_tol, coarse = opts
    cands = []
    for expo in DFIT_EXPONENTS:
        dtfs, ords = [], []
        for k in range(d.shape[1]):
            tf, order, _ = fit_dscale(omega, d[:, k], max_d_order, d_tol, weight=(mu / mu.max()) ** expo)
            dtfs.append(tf)
            ords.append(order)
        PD = canonical_realization(_scaled_plant(P, dtfs, rows, cols, nmeas, ncon))
        r, n_before = None, len(cands)
        for verify in ((False, True) if trust else (True,)):
            try:
                r = hinf(PD, nmeas, ncon, method, strict=False, gamma0=10 * peak, thorough=False, coarse=coarse,
                         verify=verify)
            except (ConfigError, SynthesisError) as exc:
                say(f"K step failed ({exc.message[:160]})")
                continue
            new = _judged(P, nmeas, ncon, blocks, omega, r.info["candidates"], (tuple(ords), (d, dtfs)))
            cands += new
            if verify or any(c[0] <= c[2] * (1 + CLAIM_TOL) for c in new):
                break  # μ within the claim: the claim holds where μ can tell (see CLAIM_TOL)
            trust = not new  # a false claim: this problem's K steps are verified from now on
        if r is not None and len(cands) == n_before:  # nothing stabilises the plant itself
            cands += _backed_off(P, PD, nmeas, ncon, blocks, omega, method, r.gamma_solver, (tuple(ords), (d, dtfs)),
                                 say)
        if cands and min(c[0] for c in cands) < peak * (1 - rel_tol):
            break  # the peak-weighted fit already improves μ: no second K step needed
    return cands, trust


@blas_limited
def dk_iteration(P, nmeas: int, ncon: int, blocks, *, omega=None, max_iter: int = 8, rel_tol: float = 0.002,
                 patience: int = 2, max_d_order: int = 4, d_tol: float = 0.02,
                 progress: Callable[[str], None] | None = None, method: str = "riccati",
                 coarse_k: bool = True, verified_k: bool = False) -> DKResult:
    """μ-synthesis for the generalized plant P with uncertainty/performance ``blocks`` (mussv convention).

    Parameters
    ----------
    P : control.StateSpace
        First inputs/outputs are the blocks' channels in order (performance block last), then the
        ``ncon`` controls and ``nmeas`` measurements.
    blocks : list of [rows, cols]
    omega : array, optional
        Frequency grid (rad/s). Default: the band where μ with the initial H∞ controller varies
        and exceeds 20 % of its peak, 25 points a decade (:func:`~apt_design.synth.dk_grid.mu_band_grid`);
        either way points are added around μ's peaks at every iteration.
    max_iter, rel_tol, patience : stop after ``max_iter`` K steps, or when the best μ has not fallen
        by ``rel_tol`` (relative) for ``patience`` iterations in a row; the best controller is kept.
    max_d_order, d_tol : D-scale fit order cap and log-magnitude tolerance (lowest order within it).
    coarse_k : K steps keep the first verified level of the Riccati back-off ladder (``hinf(coarse=True)``,
        default) instead of bisecting to 0.02 %, and stop at the first conditioning that verifies: the D-scale
        fits are looser than that, and μ judges every K (``benchmarks/dk_class.py`` runs the default).
    verified_k : every K step's controllers with their scaled closed-loop norm recomputed. Default: SLICOT's
        optimum with its stability checked, μ judging it (and a step whose μ exceeds its claim redone verified,
        see :data:`CLAIM_TOL`); ``benchmarks/dk_class.py`` compares the two on a class of problems.

    Returns
    -------
    DKResult
        ``mu_peak`` is recomputed with the returned K on a grid four times denser than the last
        one, each peak refined (``info["mu_peak_grid"]`` is the value on the iteration's grid).
    """
    P = _canonical(control.ss(P))  # the same iteration whatever realization P was given in
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    rows, cols = block_indices(blocks, nz, nw)
    say = reporter(progress)
    g0, K, omega, curve = _start(P, nmeas, ncon, blocks, omega, method)
    history, gammas, orders, curves, dscales = [], [g0], [()], [], []
    best, stale, trust = None, 0, method == "riccati" and not verified_k
    opts = (max_d_order, d_tol, method, rel_tol, coarse_k)
    for it in range(max_iter + 1):
        try:
            omega, mu, d = _with_peaks(P, K, nmeas, ncon, blocks, omega, *curve)  # the D-fit sees the peaks
        except BREAKDOWN as exc:
            if best is None:
                raise _unevaluable(exc) from None
            say(f"iteration {it}: μ broke down numerically ({exc}); keeping the best controller")
            break
        peak = float(mu.max())
        history.append(peak)
        curves.append((omega.copy(), mu))
        say(f"iteration {it}: mu peak {peak:.4f} (gamma {gammas[-1]:.4f}, D orders {orders[-1]}, "
            f"{omega.size} frequencies)")
        if best is None or peak < best[0] * (1 - rel_tol):
            stale = 0
        else:
            stale += 1
        if best is None or _ranked((peak, K)) < _ranked(best):
            best = (peak, K)
        if it == max_iter or stale >= patience:
            break
        try:
            cands, trust = _k_step(P, nmeas, ncon, blocks, omega, mu, d, rows, cols, peak, opts, say, trust)
        except BREAKDOWN as exc:  # a D-scaled plant the solvers could not handle: the step is no progress
            say(f"K step {it + 1} broke down numerically ({exc}); keeping the best controller")
            break
        if not cands:
            say("no K step improved on the current controller; keeping the best")
            break
        _, K, g_k, ords, dfit, curve = min(cands, key=_ranked)
        orders.append(ords)
        gammas.append(g_k)
        dscales.append(dfit)
    return _dk_result(P, nmeas, ncon, blocks, omega, best, history, gammas, orders, curves, dscales)


STABLE_PREFERRED = 0.01
"""A controller with poles in the right half-plane counts as this much (relative) worse in μ: one that diverges when
the loop opens (a saturation, a sensor fault) is taken only when no stable one comes within 1 % of it."""


def _ranked(c) -> float:
    """μ of a candidate (μ, K, …), raised by :data:`STABLE_PREFERRED` when K itself is unstable."""
    return c[0] * (1 + STABLE_PREFERRED) if unstable_poles(c[1].A).size else c[0]


def _start(P, nmeas, ncon, blocks, omega, method):
    """(γ, K, ω, (μ, D-scales)) of the first H∞ controller, as returned or with its modes far above the grid
    residualised, whichever μ prefers; the grid is :func:`mu_band_grid`'s unless given."""
    res0 = hinf(P, nmeas, ncon, method, cross_check=False)  # the start: μ judges what follows
    omega = mu_band_grid(P, res0.K, nmeas, ncon, blocks) if omega is None else np.asarray(omega, float)
    try:
        start = _judged(P, nmeas, ncon, blocks, omega, [("start", res0.K, res0.gamma)], ())
    except BREAKDOWN as exc:
        raise _unevaluable(exc) from None
    if not start:
        raise _unevaluable(SynthesisError("the first H∞ controller's loop is unstable in the plant's coordinates"))
    _, K, _, curve = min(start, key=_ranked)
    return res0.gamma, K, omega, curve


def _canonical(P) -> control.StateSpace:
    """P's :func:`~apt_design.synth.canonical.canonical_realization`, refused when P has unstable modes that it drops
    (no controller reaches them). Every check is made on it: with a controller mode at 10⁸ rad/s, the eigenvalues of
    the loop closed on a dense realization of dkpy's example 6 came out at +0.18 ± 1.49j where both the canonical and
    the example's own realization give −0.01."""
    Pc = canonical_realization(P)
    hidden = unstable_poles(P.A).size - unstable_poles(Pc.A).size
    if hidden > 0:
        raise SynthesisError(f"the plant has {hidden} unstable mode(s) that neither the controls nor the measurements "
                             "reach: no controller stabilises it; check the interconnection (a weight or a plant "
                             "entered twice, a sign) or build it with control.interconnect")
    return Pc


BREAKDOWN = (np.linalg.LinAlgError, FloatingPointError)
"""Numerical failures inside a D-K step (an eigenvalue solver that did not converge on an overflowing loop)."""


def _unevaluable(exc: BaseException) -> SynthesisError:
    return SynthesisError(f"μ of the first H∞ controller's loop could not be evaluated ({exc}): rescale the plant's "
                          "channels (weights near 0 or far above the plant's poles) or pass omega")


def _dk_result(P, nmeas, ncon, blocks, omega, best, history, gammas, orders, curves, dscales) -> DKResult:
    """Verify the best controller on the canonical realization P: stability, μ on the grid and on a denser grid,
    the lower bound."""
    peak, K = best
    CL = lft_lower(P, K, nmeas, ncon)
    if not np.all(np.real(np.linalg.eigvals(CL.A)) < 0):
        raise SynthesisError("the D-K controller does not stabilise the plant")
    M = closed_loop_frf(P, K, nmeas, ncon, omega)
    mu_chk, dsc = mu_upper(M, blocks, return_scales=True)
    lo = mu_lower(M, blocks, scales=dsc)
    dense, w_dense = dense_mu_peak(P, K, nmeas, ncon, blocks, omega)
    info = {"stable": True, "mu_lower_peak": float(lo.max()), "controller_states": K.nstates,
            "mu_curves": [c[1] for c in curves], "mu_curve_grids": [c[0] for c in curves], "d_scales": dscales,
            "mu_peak_grid": float(mu_chk.max()), "mu_peak_dense": dense, "omega_peak": w_dense}
    return DKResult(K, max(float(mu_chk.max()), dense), tuple(history), tuple(gammas), tuple(orders), omega, mu_chk,
                    lo, info)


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
