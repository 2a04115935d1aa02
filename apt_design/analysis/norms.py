"""Accurate frequency responses and the H∞ norm of stable continuous-time systems.

G(jω) is evaluated on the diagonally balanced realization by LU solves with one step of iterative
refinement (componentwise backward stable). On ill-conditioned closed loops (a near-singular
controller beside a near-integrator weight) evaluations through an orthogonal reduction (Schur,
Hessenberg: python-control's path) lose the slow dynamics' digits; tested against 40-digit
evaluation.

The norm is the largest σ̄ found by (1) candidate frequencies: a log grid over the poles' range,
every pole's modulus and damped frequency, and SLICOT ab13dd's peak frequency; (2) bounded
refinement of the largest local maxima; (3) a Bruinsma–Steinbuch level-set iteration on the
Hamiltonian used as a *detector* of frequencies where σ̄ may exceed the current level. Every value
returned is σ̄ evaluated at a frequency, never a solver's claim, so it cannot overstate the norm; the
Hamiltonian and the grid keep it from missing a peak.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg
from scipy.optimize import minimize_scalar

from ..errors import ConfigError
from .peaks import maximise_brackets

__all__ = ["NormResult", "ResponseEvaluator", "freq_response", "hinf_norm", "hinf_norm_peak"]


@dataclass(frozen=True)
class NormResult:
    """The H∞ norm ``value`` and the frequency ``omega_peak`` (rad/s; ``inf`` when the peak is D)."""

    value: float
    omega_peak: float


def hessenberg_response(H, B, C, omega) -> np.ndarray:
    """C (jωI − H)⁻¹ B for upper Hessenberg H on ``omega``: (nω, p, m), Gaussian elimination with partial
    pivoting between neighbouring rows (O(n²) per frequency, all frequencies at once)."""
    n = H.shape[0]
    w = np.asarray(omega, float)
    M = np.broadcast_to(-H.astype(complex), (w.size, n, n)).copy()
    M[:, np.arange(n), np.arange(n)] += 1j * w[:, None]
    R = np.broadcast_to(B.astype(complex), (w.size,) + B.shape).copy()
    for k in range(n - 1):
        swap = np.abs(M[:, k + 1, k]) > np.abs(M[:, k, k])
        if np.any(swap):
            rows_k, rows_k1 = M[swap, k, k:].copy(), M[swap, k + 1, k:].copy()
            M[swap, k, k:], M[swap, k + 1, k:] = rows_k1, rows_k
            rk, rk1 = R[swap, k].copy(), R[swap, k + 1].copy()
            R[swap, k], R[swap, k + 1] = rk1, rk
        lk = M[:, k + 1, k] / M[:, k, k]
        M[:, k + 1, k:] -= lk[:, None] * M[:, k, k:]
        R[:, k + 1] -= lk[:, None] * R[:, k]
    X = np.empty_like(R)
    for k in range(n - 1, -1, -1):
        acc = R[:, k] - np.einsum("wj,wjm->wm", M[:, k, k + 1:], X[:, k + 1:]) if k < n - 1 else R[:, k]
        X[:, k] = acc / M[:, k, k][:, None]
    return np.einsum("pn,wnm->wpm", C, X)


class ResponseEvaluator:
    """G(jω) and σ̄ of a continuous system: LU solves on the balanced realization, refined once.

    The realization is first diagonally balanced (exact powers of two); each solve of
    (jωI − A) X = B by LU with partial pivoting is followed by one step of iterative refinement,
    which makes it componentwise backward stable (Skeel 1980): accurate on graded, ill-conditioned
    closed loops where a Schur or Hessenberg reduction (orthogonal, normwise stable only) loses the
    slow dynamics' digits.

    Examples
    --------
    >>> ev = ResponseEvaluator(control.ss(control.tf([1.0], [1.0, 0.2, 1.0])))
    >>> round(ev.sigma_max(1.0), 6)
    5.0
    """

    def __init__(self, sys, extended: int = 2):
        self.extended = int(extended)
        sys = control.ss(sys)
        if not sys.isctime():
            raise ConfigError("the system is discrete-time; this evaluation is for continuous-time systems "
                              "(convert it with control.d2c, or evaluate on the unit circle)", field="dt")
        A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
        if not all(np.all(np.isfinite(x)) for x in (A, B, C, D)):
            raise ConfigError("the system's matrices hold NaN or inf", field="system")
        self.n, self.D = A.shape[0], D
        if self.n:
            _, (s, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
            A, B, C = A * (1 / s)[:, None] * s[None, :], B / s[:, None], C * s[None, :]
            self.poles = scipy.linalg.eigvals(A)
        else:
            self.poles = np.array([], complex)
        self.A_bal, self.B_bal, self.C_bal = A, B, C

    def responses(self, omega) -> np.ndarray:
        """G(jω) on ``omega``: an (nω, p, m) complex array."""
        omega = np.atleast_1d(np.asarray(omega, float))
        if not self.n:
            return np.broadcast_to(self.D.astype(complex), (omega.size,) + self.D.shape).copy()
        M = 1j * omega[:, None, None] * np.eye(self.n)[None] - self.A_bal[None]
        Bc = np.broadcast_to(self.B_bal.astype(complex), (omega.size,) + self.B_bal.shape)
        X = np.linalg.solve(M, Bc)
        if not self.extended:
            X = X + np.linalg.solve(M, Bc - M @ X)  # one refinement step
            return self.C_bal[None] @ X + self.D[None]
        # refinement with residuals in extended precision: forward error ~ cond·ε_ext instead of cond·ε.
        # A, B, C are real: R = B − (jωI − A) X in real and imaginary parts, real long-double products only
        # (numpy's long-double matmul has no BLAS; a complex one costs four of these and a jωI−A per frequency)
        ldt = np.longdouble
        A, B, C = self.A_bal.astype(ldt), self.B_bal.astype(ldt)[None], self.C_bal.astype(ldt)
        w = omega.astype(ldt)[:, None, None]
        Xr, Xi = X.real.astype(ldt), X.imag.astype(ldt)
        for _ in range(self.extended):
            Rr = B + w * Xi + A @ Xr
            Ri = A @ Xi - w * Xr
            dX = np.linalg.solve(M, (Rr.astype(float) + 1j * Ri.astype(float)))
            Xr, Xi = Xr + dX.real.astype(ldt), Xi + dX.imag.astype(ldt)
        D = self.D.astype(ldt)[None]
        return ((C @ Xr + D).astype(float) + 1j * (C @ Xi).astype(float))

    FAST_MIN_STATES = 24

    def _hess(self):
        """(H, Qᵀ B, C Q) of the balanced realization's Hessenberg form, or None for a small system."""
        if getattr(self, "_hess_form", 0) == 0:
            self._hess_form = None
            if self.n >= self.FAST_MIN_STATES:
                H, Q = scipy.linalg.hessenberg(self.A_bal, calc_q=True)
                self._hess_form = (H, Q.T @ self.B_bal, self.C_bal @ Q)
        return self._hess_form

    FAST_MIN_WORK = 480
    """The Hessenberg path pays when frequencies × states reach this (its per-call setup is a Python loop over
    the states: one frequency of a 40-state loop costs 0.8 ms there against 0.15 ms by LU; 72 cost 4 against 9)."""

    def fast_sigmas(self, omega) -> np.ndarray:
        """σ̄(G(jω)) through the Hessenberg form, O(n²) per frequency, for locating peaks (:meth:`sigmas` for a
        small system or a few frequencies); values to report come from :meth:`sigmas`."""
        omega = np.atleast_1d(np.asarray(omega, float))
        if self._hess() is None or omega.size * self.n < self.FAST_MIN_WORK:
            return self.sigmas(omega)
        return self.hessenberg_sigmas(omega)

    def hessenberg_sigmas(self, omega) -> np.ndarray:
        """σ̄(G(jω)) through the Hessenberg form (a large system only; see :meth:`fast_sigmas`)."""
        hf = self._hess()
        omega = np.atleast_1d(np.asarray(omega, float))
        out = np.empty(omega.size)
        for k in range(0, omega.size, 48):
            G = hessenberg_response(*hf, omega[k:k + 48]) + self.D[None]
            out[k:k + 48] = np.linalg.svd(G, compute_uv=False)[:, 0] if G.shape[1] and G.shape[2] else 0.0
        return out

    def drop_fast(self) -> None:
        """Use the accurate evaluation everywhere from now on."""
        self._hess_form = None

    def response(self, w: float) -> np.ndarray:
        """G(jω), a (p, m) complex matrix."""
        return self.responses([w])[0]

    def sigmas(self, omega) -> np.ndarray:
        """σ̄(G(jω)) on ``omega``."""
        G = self.responses(omega)
        if G.shape[1] == 0 or G.shape[2] == 0:
            return np.zeros(G.shape[0])
        return np.linalg.svd(G, compute_uv=False)[:, 0]

    def sigma_max(self, w: float) -> float:
        """σ̄(G(jω))."""
        return float(self.sigmas([w])[0])


def freq_response(sys, omega, extended: int = 2) -> np.ndarray:
    """G(jω) on ``omega`` as an (nω, p, m) array, accurate on ill-conditioned loops (see :class:`ResponseEvaluator`;
    ``extended`` refinement steps with extended-precision residuals, 1 is plenty for μ on a grid).

    Examples
    --------
    >>> G = freq_response(control.ss(control.tf([2.0], [1.0, 1.0])), [0.0, 1.0])
    >>> np.round(G[:, 0, 0], 6)
    array([2.+0.j, 1.-1.j])
    """
    return ResponseEvaluator(sys, extended).responses(np.asarray(omega, float).ravel())


def _ab13dd_peak(ev: ResponseEvaluator) -> float | None:
    """SLICOT's peak frequency on the balanced realization, or None when it fails (only a candidate)."""
    try:
        import slycot
        n, m, p = ev.n, ev.B_bal.shape[1], ev.C_bal.shape[0]
        _, fpeak = slycot.ab13dd("C", "I", "S", "D", n, m, p, ev.A_bal, np.eye(n), ev.B_bal, ev.C_bal, ev.D)
        return float(fpeak) if np.isfinite(fpeak) else None
    except Exception:  # slycot refuses some ill-conditioned systems; the other candidates remain
        return None


def _candidates(ev: ResponseEvaluator, n_grid: int) -> np.ndarray:
    mags = np.abs(ev.poles)
    mags = mags[mags > 0]
    lo, hi = (mags.min(), mags.max()) if mags.size else (1.0, 1.0)
    w = [np.logspace(math.log10(lo) - 3, math.log10(hi) + 3, n_grid), mags, np.abs(ev.poles.imag), [0.0]]
    # around each lightly damped pole: its resonance is |Re λ| wide
    for lam in ev.poles:
        if abs(lam.imag) > 0:
            w.append(abs(lam.imag) + abs(lam.real) * np.array([-2.0, -1.0, -0.5, 0.5, 1.0, 2.0]))
    fpk = _ab13dd_peak(ev)
    if fpk is not None:
        w.append([fpk])
    w = np.unique(np.concatenate([np.ravel(x) for x in w]))
    return w[np.isfinite(w) & (w >= 0)]


PEAK_FLAT = 1e-11
"""A refined peak is done when σ̄ at its bracket's ends is within this (relative) of its middle: ten times below
the norm's default tolerance and above the evaluation's rounding (σ̄ of a flat D-K closed loop scatters by ~2e-12)."""


def _refine(ev: ResponseEvaluator, w: np.ndarray, s: np.ndarray, n_peaks: int) -> list[tuple[float, float]]:
    """The ``n_peaks`` largest local maxima of σ̄ on the sorted grid ``w``, refined together
    (:func:`~apt_design.analysis.peaks.maximise_brackets`, to 1e-12 relative in ω; a maximum at the
    grid's end by bounded Brent): a list of (σ̄, ω), the grid's best point included."""
    found = [(float(s.max()), float(w[int(np.argmax(s))]))]
    interior = [i for i in range(len(w)) if (i == 0 or s[i] >= s[i - 1]) and (i == len(w) - 1 or s[i] >= s[i + 1])]
    top = sorted(interior, key=lambda i: -s[i])[:n_peaks]
    inner = np.array([i for i in top if 0 < i < len(w) - 1], int)
    if inner.size:
        r = maximise_brackets(ev.fast_sigmas, w[inner - 1], w[inner], w[inner + 1], s[inner - 1], s[inner],
                              s[inner + 1], xtol=1e-12 * w[inner + 1], ftol=PEAK_FLAT)
        found += [(float(v), float(x)) for v, x in zip(r.f, r.x)]
    for i in (i for i in top if i in (0, len(w) - 1) and len(w) > 1):
        a, b = w[max(i - 1, 0)], w[min(i + 1, len(w) - 1)]
        r = minimize_scalar(lambda x: -float(ev.fast_sigmas([x])[0]), bounds=(a, b), method="bounded",
                            options={"xatol": 1e-12 * max(b, 1e-300), "maxiter": 200})
        found.append((float(-r.fun), float(r.x)))
    return found


def _hamiltonian_crossings(ev: ResponseEvaluator, gamma: float) -> np.ndarray:
    """Frequencies ω ≥ 0 where γ may be a singular value of G(jω) (imaginary eigenvalues of the Hamiltonian)."""
    A, B, C, D = ev.A_bal, ev.B_bal, ev.C_bal, ev.D
    m, p = B.shape[1], C.shape[0]
    R = gamma ** 2 * np.eye(m) - D.T @ D
    S = gamma ** 2 * np.eye(p) - D @ D.T
    try:
        Ri = np.linalg.inv(R)
        Si = np.linalg.inv(S)
    except np.linalg.LinAlgError:
        return np.array([])
    Ah = A + B @ Ri @ D.T @ C
    H = np.block([[Ah, B @ Ri @ B.T], [-C.T @ Si @ C, -Ah.T]])
    lam = scipy.linalg.eigvals(H)
    scale = max(1.0, float(np.max(np.abs(lam)))) if lam.size else 1.0
    near = np.abs(lam.real) <= 1e-6 * scale + 1e-4 * np.abs(lam)
    return np.unique(np.abs(lam[near].imag))


FAST_PROBES = 12
"""Grid points at which the Hessenberg path is compared with the accurate one before a search relies on it."""


def _probe_fast(ev: ResponseEvaluator, w0: np.ndarray) -> None:
    """Drop the Hessenberg path at once when it disagrees with the accurate solve on a sample of the grid:
    on graded, D-scaled loops it does (11 of 16 verifications of a D-K run), and a search redone costs double."""
    if ev._hess() is None or not w0.size:
        return
    probe = w0[np.unique(np.linspace(0, w0.size - 1, FAST_PROBES).astype(int))]
    fast, acc = ev.hessenberg_sigmas(probe), ev.sigmas(probe)
    if np.any(np.abs(fast - acc) > 1e-6 * np.maximum(acc, 1e-300)):
        ev.drop_fast()


def _peak_search(ev: ResponseEvaluator, w0: np.ndarray, tol: float, n_peaks: int, d_norm: float):
    """The peak (σ̄, ω): located with :meth:`ResponseEvaluator.fast_sigmas`, valued accurately; redone with the
    accurate evaluation alone when the two disagree at the peaks (the modal form was not to be trusted)."""
    _probe_fast(ev, w0)
    for attempt in range(2):
        w = w0
        extended, ev.extended = ev.extended, min(ev.extended, 1)  # search with one extended refinement, values with all
        s = ev.fast_sigmas(w)
        peaks = _refine(ev, w, s, n_peaks)
        best_s, best_w = max(peaks)
        for _ in range(30):  # Bruinsma–Steinbuch: does σ̄ exceed the level anywhere else?
            level = best_s * (1 + 2 * tol) if best_s > 0 else 1e-300
            if level <= d_norm:
                break
            cross = _hamiltonian_crossings(ev, level)
            if cross.size == 0:
                break
            pts = np.unique(np.r_[cross, 0.5 * (cross[1:] + cross[:-1])] if cross.size > 1 else cross)
            sv = ev.fast_sigmas(pts)
            if sv.max() <= best_s * (1 + tol):
                break
            grid = np.unique(np.r_[w, pts])
            s2 = ev.fast_sigmas(grid)
            found = _refine(ev, grid, s2, n_peaks)
            peaks += found
            new_s, new_w = max(found)
            if new_s <= best_s * (1 + tol):
                break
            best_s, best_w, w = new_s, new_w, grid
        ev.extended = extended
        top = sorted(peaks, reverse=True)[:n_peaks]
        vals = ev.sigmas(np.array([x[1] for x in top]))
        k = int(np.argmax(vals))
        best_s, best_w = float(vals[k]), top[k][1]
        if attempt == 0 and ev._hess() is not None:
            fast = ev.hessenberg_sigmas(np.array([x[1] for x in top]))
            if np.any(np.abs(fast - vals) > 1e-6 * np.maximum(vals, 1e-300)):
                ev.drop_fast()
                continue
        return best_s, best_w
    return best_s, best_w


def hinf_norm_peak(sys, *, tol: float = 1e-10, n_grid: int = 400, n_peaks: int = 8) -> NormResult:
    """H∞ norm of a continuous-time system and the frequency of its peak.

    Returns ``inf`` for a system with a pole in the closed right half-plane.

    Parameters
    ----------
    sys : control.StateSpace or TransferFunction
    tol : float
        Relative level increment of the Hamiltonian iteration.
    n_grid, n_peaks : int
        Size of the starting log grid and number of local maxima refined.

    Examples
    --------
    >>> r = hinf_norm_peak(control.tf([1.0], [1.0, 0.2, 1.0]))
    >>> round(r.value, 6), round(r.omega_peak, 6)
    (5.025189, 0.989949)
    """
    ev = ResponseEvaluator(sys)
    d_norm = float(np.linalg.norm(ev.D, 2)) if ev.D.size else 0.0
    if ev.n and np.any(ev.poles.real >= 0):
        return NormResult(math.inf, float(np.abs(ev.poles[np.argmax(ev.poles.real)].imag)))
    if not ev.n:
        return NormResult(d_norm, math.inf)
    w = _candidates(ev, n_grid)
    best_s, best_w = _peak_search(ev, w, tol, n_peaks, d_norm)
    if d_norm > best_s:
        return NormResult(d_norm, math.inf)
    return NormResult(best_s, best_w)


def hinf_norm(sys, **kw) -> float:
    """H∞ norm of a continuous-time system (``inf`` when unstable); see :func:`hinf_norm_peak`.

    Examples
    --------
    >>> round(hinf_norm(control.tf([10.0], [1.0, 1.0])), 9)
    10.0
    """
    return hinf_norm_peak(sys, **kw).value
