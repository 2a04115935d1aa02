"""Mixed μ (real and complex blocks) and the ``mu`` entry point for systems, FRDs and arrays.

Blocks follow MATLAB's ``mussv`` convention: ``[-k, 0]`` a real repeated scalar δI_k (``[-1, 0]``
a real scalar), ``[k, 0]`` a complex repeated scalar, ``[r, c]`` an r×c full complex block.

Upper bound (Fan, Tits & Doyle 1991): μ(M) ≤ β when Hermitian D ≻ 0 (commuting with Δ) and G
(Hermitian, on the real blocks only) exist with Mᴴ D M + j(G M − Mᴴ G) − β² D ⪯ 0; β is bisected
between the lower bound and the complex-μ bound, one small semidefinite program (Clarabel) per
step. Lower bound: a structured Δ with real δ ∈ [−1, 1] (and unit complex blocks) for which M Δ
has a real eigenvalue λ > 0, so that det(I − M Δ/λ) = 0: μ ≥ λ. Δ is found by maximising
Re λ − κ|Im λ| over the structure from several starts, κ raised so that the optimum's eigenvalue
becomes real, and accepted only when it is (|Im λ| ≤ 10⁻⁷|λ|).
"""

from __future__ import annotations

import warnings

import control
import numpy as np
from scipy.optimize import minimize

from ..errors import ConfigError
from .mu import block_indices, mu_lower, mu_upper
from .norms import freq_response

__all__ = ["mu", "MuResult", "mu_upper_mixed", "mu_lower_mixed", "has_real_blocks"]


class MuResult(tuple):
    """(omega, upper, lower): μ bounds per frequency."""

    __slots__ = ()

    def __new__(cls, omega, upper, lower):
        return super().__new__(cls, (omega, upper, lower))

    @property
    def omega(self):
        return self[0]

    @property
    def upper(self):
        return self[1]

    @property
    def lower(self):
        return self[2]

    @property
    def peak(self) -> float:
        return float(np.max(self[1]))


def has_real_blocks(blocks) -> bool:
    return any(int(b[0]) < 0 for b in blocks)


def _structure(blocks, n_rows, n_cols):
    rows, cols = block_indices(blocks, n_rows, n_cols)
    kinds = []
    for b in blocks:
        r, c = int(b[0]), int(b[1])
        kinds.append("real" if r < 0 else ("repeated" if c == 0 else ("scalar" if r == c == 1 else "full")))
    return rows, cols, kinds


def _dg_problem(n_rows, n_cols, rows, cols, kinds):
    """The D-G feasibility SDP at parameters (M, β²), compiled once (cvxpy parameters)."""
    import cvxpy as cp

    Mp = cp.Parameter((n_rows, n_cols), complex=True)
    b2 = cp.Parameter(nonneg=True)
    cons = []
    DL = 0  # row-space scaling (Σc × Σc) and column-space scaling (Σr × Σr), built block by block
    DR = 0
    G = 0
    for k, kind in enumerate(kinds):
        er = np.zeros((n_rows, len(rows[k])))
        er[rows[k], np.arange(len(rows[k]))] = 1.0
        ec = np.zeros((n_cols, len(cols[k])))
        ec[cols[k], np.arange(len(cols[k]))] = 1.0
        if kind in ("real", "repeated"):
            Dk = cp.Variable((len(rows[k]), len(rows[k])), hermitian=True)
            DL = DL + er @ Dk @ er.T
            DR = DR + ec @ Dk @ ec.T
            cons.append(Dk >> np.eye(len(rows[k])))
            if kind == "real":
                Gk = cp.Variable((len(rows[k]), len(rows[k])), hermitian=True)
                G = G + ec @ Gk @ er.T
        else:
            dk = cp.Variable(nonneg=True)
            DL = DL + dk * (er @ er.T)
            DR = DR + dk * (ec @ ec.T)
            cons.append(dk >= 1.0)
    GM = G @ Mp if not isinstance(G, int) else 0
    L = Mp.H @ DL @ Mp - b2 * DR
    if not isinstance(GM, int):
        L = L + 1j * (GM - GM.H)
    cons.append(0.5 * (L + L.H) << 0)
    return cp.Problem(cp.Minimize(0), cons), Mp, b2


def _feasible(prob, Mp, b2, M, beta) -> bool:
    import cvxpy as cp

    Mp.value, b2.value = M, beta ** 2
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        try:
            prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError:
            return False
    return prob.status in ("optimal", "optimal_inaccurate")


def mu_upper_mixed(M, blocks, lower=None, rtol: float = 1e-4) -> np.ndarray:
    """D-G upper bound of mixed μ for M of shape (n, m) or (nω, n, m)."""
    M = np.asarray(M, complex)
    single = M.ndim == 2
    M = M[None] if single else M
    rows, cols, kinds = _structure(blocks, M.shape[1], M.shape[2])
    cblocks = [[abs(int(b[0])), int(b[1])] for b in blocks]
    hi = mu_upper(M, cblocks) * (1 + 1e-9)
    lo = np.zeros(len(M)) if lower is None else np.minimum(np.asarray(lower, float), hi)
    prob, Mp, b2 = _dg_problem(M.shape[1], M.shape[2], rows, cols, kinds)
    out = np.empty(len(M))
    for k in range(len(M)):
        a, b = lo[k], hi[k]
        if b <= 0:
            out[k] = 0.0
            continue
        # scale M so that the SDP is well posed (μ is homogeneous)
        s = 1.0 / b
        a, b = a * s, 1.0
        while b - a > rtol * b:
            mid = 0.5 * (a + b)
            if _feasible(prob, Mp, b2, M[k] * s, mid):
                b = mid
            else:
                a = mid
        out[k] = b / s
    return out[0] if single else out


def _delta(x, kinds, rows, cols, n_cols, n_rows, dirs):
    """Structured Δ (Σr × Σc) from parameters: real δ (in [−1, 1]), complex scalars e^{jθ}, full blocks e^{jθ} u vᴴ."""
    D = np.zeros((n_cols, n_rows), complex)
    for k, kind in enumerate(kinds):
        r_idx, c_idx = cols[k], rows[k]  # Δ_k maps M's rows (c_idx) to M's columns (r_idx)
        if kind == "real":
            D[np.ix_(r_idx, c_idx)] = x[k] * np.eye(len(r_idx))
        elif kind in ("scalar", "repeated"):
            D[np.ix_(r_idx, c_idx)] = np.exp(1j * x[k]) * np.eye(len(r_idx))
        else:
            u, v = dirs[k]
            D[np.ix_(r_idx, c_idx)] = np.exp(1j * x[k]) * np.outer(u, v.conj())
    return D


def _lower_one(Mk, rows, cols, kinds, rng, starts):
    """Largest real positive eigenvalue of M Δ over structured Δ (SLSQP with Im λ = 0 as a constraint)."""
    n_rows, n_cols = Mk.shape
    U, _, Vh = np.linalg.svd(Mk)
    dirs = {}
    for b, kind in enumerate(kinds):  # full blocks: the top singular directions restricted to the block
        if kind == "full":
            u, v = Vh[0].conj()[cols[b]], U[:, 0][rows[b]]
            dirs[b] = (u / max(np.linalg.norm(u), 1e-300), v / max(np.linalg.norm(v), 1e-300))
    real = np.array([k == "real" for k in kinds])
    bounds = [(-1.0, 1.0) if r else (-4 * np.pi, 4 * np.pi) for r in real]

    def lam_of(x):
        lam = np.linalg.eigvals(Mk @ _delta(x, kinds, rows, cols, n_cols, n_rows, dirs))
        lam = lam[np.abs(lam) >= 1e-9 * max(float(np.max(np.abs(lam))), 1e-300)]  # not the structural zeros
        return lam[int(np.argmax(lam.real - np.abs(lam.imag)))] if lam.size else 0j

    best = 0.0
    x0s = [np.where(real, rng.uniform(-1, 1, len(kinds)), rng.uniform(-np.pi, np.pi, len(kinds)))
           for _ in range(starts)]
    x0s += [np.where(real, np.sign(rng.standard_normal(len(kinds))), rng.uniform(-np.pi, np.pi, len(kinds)))
            for _ in range(starts)]
    for x0 in x0s:
        r = minimize(lambda x: -lam_of(x).real, x0, method="SLSQP", bounds=bounds,
                     constraints=[{"type": "eq", "fun": lambda x: lam_of(x).imag}],
                     options={"ftol": 1e-12, "maxiter": 200})
        lam = lam_of(r.x)
        if lam.real > 0 and abs(lam.imag) <= 1e-7 * abs(lam):
            best = max(best, float(lam.real))
    return best


def mu_lower_mixed(M, blocks, starts: int = 6, seed: int = 0) -> np.ndarray:
    """Lower bound of mixed μ for M of shape (n, m) or (nω, n, m) (a destabilising structured Δ)."""
    M = np.asarray(M, complex)
    single = M.ndim == 2
    M = M[None] if single else M
    rows, cols, kinds = _structure(blocks, M.shape[1], M.shape[2])
    rng = np.random.default_rng(seed)
    out = np.array([_lower_one(Mk, rows, cols, kinds, rng, starts) for Mk in M])
    return out[0] if single else out


def _frf(sys, omega):
    if isinstance(sys, control.FrequencyResponseData):
        fr = np.asarray(sys.fresp)  # (p, m, nω)
        w = np.asarray(sys.omega, float)
        if omega is not None:
            raise ConfigError("an FRD carries its own frequencies; omit omega", field="omega")
        return w, np.moveaxis(fr.reshape(fr.shape[0], fr.shape[1], -1), -1, 0)
    if isinstance(sys, (control.StateSpace, control.TransferFunction)):
        if omega is None:
            raise ConfigError("give the frequencies (rad/s) to evaluate the system at", field="omega")
        w = np.asarray(omega, float)
        return w, freq_response(sys, w)
    M = np.asarray(sys, complex)
    if M.ndim == 2:
        return (None if omega is None else np.asarray(omega, float)), M[None]
    if M.ndim != 3:
        raise ConfigError(f"M must be a system, an FRD or an array of 2 or 3 dimensions, got shape {M.shape}",
                          field="M")
    w = None if omega is None else np.asarray(omega, float)
    if w is not None and M.shape[2] == w.size and M.shape[0] != w.size:
        M = np.moveaxis(M, -1, 0)  # python-control's (n, m, nω) layout
    return w, M


def mu(sys, omega=None, blocks=None) -> MuResult:
    """μ bounds of a system, FRD or matrix stack for the block structure ``blocks`` (mussv convention).

    ``sys`` may be a ``control.StateSpace``/``TransferFunction`` (evaluated at ``omega`` rad/s), a
    ``control.FrequencyResponseData``, or an array in our (nω, n, m) or python-control's (n, m, nω)
    layout. Real blocks (``[-k, 0]``) use the D-G bound and the real-perturbation lower bound;
    complex-only structures the batched D bound and the power iteration.

    Examples
    --------
    >>> M = np.array([[0.5, 0.2], [0.1, 0.4]])
    >>> r = mu(M, blocks=[[-1, 0], [-1, 0]])
    >>> bool(r.lower[0] <= r.upper[0] * (1 + 1e-6) and r.upper[0] <= np.linalg.norm(M, 2))
    True
    """
    if blocks is None:
        raise ConfigError("give the block structure (mussv convention, e.g. [[-1, 0], [1, 1], [2, 2]])",
                          field="blocks")
    w, M = _frf(sys, omega)
    if has_real_blocks(blocks):
        lo = mu_lower_mixed(M, blocks)
        up = mu_upper_mixed(M, blocks, lower=lo)
    else:
        up, dsc = mu_upper(M, blocks, return_scales=True)
        lo = mu_lower(M, blocks, scales=dsc)
    return MuResult(w, np.atleast_1d(up), np.atleast_1d(lo))
