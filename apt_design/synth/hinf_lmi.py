"""The H∞ LMI route (Gahinet & Apkarian 1994): optimal γ and a controller reconstructed from R, S.

Both steps are semidefinite programs solved by Clarabel: the γ LMIs and the strictly feasible (R, S)
assembled directly (:mod:`apt_design.synth.lmi_conic`), the controller's LMI through cvxpy, on a plant that the caller
has balanced and time-normalised (the LMIs are not invariant to the realization's scaling, the
problem is). The optimal γ comes from the projection-lemma LMIs in R, S; with the states rebalanced
between solves on the previous solution (x̃ = T x with T R Tᵀ = T⁻ᵀ S T⁻¹ diagonal) the interior-point
method stays accurate on badly scaled problems. A controller at a level γ̄ above the optimum is
then built from a strictly feasible (R, S) at γ̄: X_cl = [[S, S − R⁻¹], [S − R⁻¹, S − R⁻¹]] (whose
inverse has R as its (1,1) block), and the bounded-real LMI, affine in the controller matrices Θ
once X_cl is fixed, solved for Θ. D22 is removed by the loop shift ỹ = y − D22 u beforehand.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import control
import numpy as np
import scipy.linalg

from ..errors import SynthesisError
from ..models.fsm import balance_ss
from .lmi_conic import LMIProgram

__all__ = ["LMIOptimum", "LMISolve", "lmi_gamma", "lmi_controller", "gamma_problem_cvxpy"]


@dataclass(frozen=True)
class LMISolve:
    """One solve of the γ-minimising LMIs: ``gamma``, the solver's ``status``, and ``feasible``
    (the LMIs re-checked by eigenvalues at the returned R, S and γ, independently of the solver)."""

    gamma: float
    status: str
    feasible: bool


def _parts(P, nmeas, ncon):
    A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
    nw, nz = P.ninputs - ncon, P.noutputs - nmeas
    return (A, B[:, :nw], B[:, nw:], C[:nz], C[nz:], D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:], nw, nz)


def _rs_terms(P, nmeas, ncon):
    """The two projected LMIs as congruences: L1 = F1 + P1 R Q1ᵀ + Q1 R P1ᵀ + γ G1, L2 likewise in S;
    returns ((F1, P1, Q1, G1), (F2, P2, Q2, G2))."""
    A, B1, B2, C1, C2, D11, D12, D21, _, nw, nz = _parts(P, nmeas, ncon)
    n = A.shape[0]
    Z, I_n = np.zeros, np.eye(n)
    NR = scipy.linalg.null_space(np.hstack([B2.T, D12.T]))
    NS = scipy.linalg.null_space(np.hstack([C2, D21]))
    out = []
    for N, Ax, Bx, Cx, Dx, ni, no in ((NR, A, B1, C1, D11, nw, nz), (NS, A.T, C1.T, B1.T, D11.T, nz, nw)):
        # M = [[Ax X + X Axᵀ, X Cxᵀ, Bx], [Cx X, −γ I, Dx], [Bxᵀ, Dxᵀ, −γ I]] (M1: X = R; M2: X = S, transposed data)
        T = scipy.linalg.block_diag(N, np.eye(ni))
        U, V = np.vstack([Ax, Cx, Z((ni, n))]), np.vstack([I_n, Z((no + ni, n))])
        K = np.block([[Z((n, n)), Z((n, no)), Bx], [Z((no, n)), Z((no, no)), Dx], [Bx.T, Dx.T, Z((ni, ni))]])
        G = scipy.linalg.block_diag(Z((n, n)), -np.eye(no), -np.eye(ni))
        out.append((T.T @ K @ T, T.T @ U, T.T @ V, T.T @ G @ T))
    return tuple(out)


def _rs_blocks(P, nmeas, ncon, R, S, g):
    """The two projected LMIs and the coupling at (R, S, γ), as matrices."""
    (F1, P1, Q1, G1), (F2, P2, Q2, G2) = _rs_terms(P, nmeas, ncon)
    n = R.shape[0]
    return (F1 + P1 @ R @ Q1.T + Q1 @ R @ P1.T + g * G1, F2 + P2 @ S @ Q2.T + Q2 @ S @ P2.T + g * G2,
            np.block([[R, np.eye(n)], [np.eye(n), S]]))


def _rs_program(P, nmeas, ncon, gamma=None, margin: float = 1e-9):
    """The LMIs in R, S as a conic program: L1, L2 ⪯ −(margin or t)·I and [[R, I], [I, S]] ⪰ (0 or t)·I.

    With ``gamma`` None γ is a variable (``margin`` fixed); with a level, γ is fixed and the margin is the
    variable t. Returns (program, R, S, γ or t handles).
    """
    (F1, P1, Q1, G1), (F2, P2, Q2, G2) = _rs_terms(P, nmeas, ncon)
    n = P.nstates
    lp = LMIProgram()
    R, S, x = lp.sym(n), lp.sym(n), lp.scalar()
    E1, E2 = np.vstack([np.eye(n), np.zeros((n, n))]), np.vstack([np.zeros((n, n)), np.eye(n)])
    for F, Pm, Qm, G, X in ((F1, P1, Q1, G1, R), (F2, P2, Q2, G2, S)):
        I = np.eye(F.shape[0])
        if gamma is None:
            lp.psd(-F - margin * I, mats=[(X, -Pm, Qm)], scalars=[(x, -G)])
        else:
            lp.psd(-F - gamma * G, mats=[(X, -Pm, Qm)], scalars=[(x, -I)])
    J = np.block([[np.zeros((n, n)), np.eye(n)], [np.eye(n), np.zeros((n, n))]])
    lp.psd(J, mats=[(R, E1, E1 / 2), (S, E2, E2 / 2)], scalars=[] if gamma is None else [(x, -np.eye(2 * n))])
    return lp, R, S, x


def gamma_problem_cvxpy(P, nmeas: int, ncon: int):
    """The γ-minimising LMIs built the textbook way, as cvxpy block matrices (Gahinet & Apkarian 1994, (4.1)–(4.3)):
    the reference the direct assembly (:func:`_rs_program`) is tested and benchmarked against.
    Returns (problem, R, S, γ) as cvxpy objects.

    Examples
    --------
    >>> P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [0.0], [1.0]], [[0, 0], [0, 1.0], [1.0, 0]])
    >>> prob, R, S, g = gamma_problem_cvxpy(P, 1, 1)
    >>> _ = prob.solve(solver="CLARABEL")
    >>> abs(float(g.value) - lmi_gamma(P, 1, 1).gamma) < 1e-5
    True
    """
    import cvxpy as cp

    A, B1, B2, C1, C2, D11, D12, D21, _, nw, nz = _parts(P, nmeas, ncon)
    n = A.shape[0]
    R, S, g = cp.Variable((n, n), symmetric=True), cp.Variable((n, n), symmetric=True), cp.Variable()
    NR = scipy.linalg.null_space(np.hstack([B2.T, D12.T]))
    NS = scipy.linalg.null_space(np.hstack([C2, D21]))
    Iw, Iz = np.eye(nw), np.eye(nz)
    M1 = cp.bmat([[A @ R + R @ A.T, R @ C1.T, B1], [C1 @ R, -g * Iz, D11], [B1.T, D11.T, -g * Iw]])
    M2 = cp.bmat([[A.T @ S + S @ A, S @ B1, C1.T], [B1.T @ S, -g * Iw, D11.T], [C1, D11, -g * Iz]])
    T1, T2 = scipy.linalg.block_diag(NR, Iw), scipy.linalg.block_diag(NS, Iz)
    L1, L2 = T1.T @ M1 @ T1, T2.T @ M2 @ T2
    cons = [L1 << -1e-9 * np.eye(L1.shape[0]), L2 << -1e-9 * np.eye(L2.shape[0]),
            cp.bmat([[R, np.eye(n)], [np.eye(n), S]]) >> 0]
    return cp.Problem(cp.Minimize(g), cons), R, S, g


REGULARIZATION = (1e-8, 1e-10)
"""Clarabel's static KKT regularization, both tried on every γ solve: its default and a hundred times less
(on the paper's problem built from transfer functions only the smaller one reaches the optimum, on
others only the default converges); the better re-checked solve counts."""


def _solve(prob, cp, reg: float | None = None):
    opts = {} if reg is None else {"static_regularization_constant": reg}
    with warnings.catch_warnings():  # "inaccurate" is reported through the status
        warnings.simplefilter("ignore", UserWarning)
        try:
            prob.solve(solver=cp.CLARABEL, **opts)
        except cp.error.SolverError as exc:
            raise SynthesisError(f"the LMI solver failed: {exc}") from exc
    return prob.status


def _feasible(P, nmeas, ncon, R, S, g, rel: float = 1e-7) -> bool:
    """The γ LMIs at (R, S, γ) re-checked by eigenvalues (a margin relative to the blocks' size)."""
    L1, L2, Cpl = _rs_blocks(P, nmeas, ncon, R, S, g)
    ok = True
    for Mx, sign in ((L1, -1), (L2, -1), (Cpl, 1)):
        Mx = 0.5 * (Mx + Mx.T)
        ev = np.linalg.eigvalsh(Mx)
        tol = rel * max(1.0, float(np.max(np.abs(ev))))
        ok &= bool(np.all(sign * ev >= -tol))
    return ok


def _rescale(P, R, S):
    """The plant with its states rescaled so that the previous solution's R and S have equal diagonals.

    x̃ = T x with T = diag((S_ii/R_ii)^¼); γ is invariant. None when a diagonal is not positive.
    """
    r, s_ = np.abs(np.diag(R)), np.abs(np.diag(S))
    if not (np.all(r > 0) and np.all(s_ > 0) and np.all(np.isfinite(r)) and np.all(np.isfinite(s_))):
        return None
    t = (s_ / r) ** 0.25
    return control.ss(t[:, None] * np.asarray(P.A) / t[None, :], t[:, None] * np.asarray(P.B),
                      np.asarray(P.C) / t[None, :], P.D)


STALL_REL = 1e-4
"""A pass counts as a gain when it lowers the best re-checked γ by more than this fraction."""


def _rebalanced(P, R, S):
    """The plant in the coordinates where the previous solution's R and S are equal and diagonal.

    x̃ = T x with T R Tᵀ = T⁻ᵀ S T⁻¹ = Σ (the balancing of R against S, as a balanced realization
    balances its Gramians); γ is invariant. Where R or S is not positive definite, the diagonal
    rescaling of :func:`_rescale`.
    """
    try:
        Lr = np.linalg.cholesky(0.5 * (R + R.T))
        Ls = np.linalg.cholesky(0.5 * (S + S.T))
        U, sv, Vt = np.linalg.svd(Ls.T @ Lr)
    except np.linalg.LinAlgError:
        return _rescale(P, R, S)
    if not (np.all(np.isfinite(sv)) and sv[-1] > 1e-14 * sv[0]):
        return _rescale(P, R, S)
    T, Ti = (U / np.sqrt(sv)).T @ Ls.T, Lr @ Vt.T / np.sqrt(sv)
    return control.ss(T @ np.asarray(P.A) @ Ti, T @ np.asarray(P.B), np.asarray(P.C) @ Ti, P.D)


@dataclass(frozen=True)
class LMIOptimum:
    """The LMI optimum: ``gamma``, every solve, and the coordinates of the best one (``P``: the plant
    with its states rebalanced, ``scale``: the largest eigenvalue of its R and S, ``reg``: the solver's
    regularization) for the reconstruction."""

    gamma: float
    solves: tuple[LMISolve, ...]
    P: control.StateSpace
    scale: float
    reg: float | None = None


def _min_gamma(Pc, nmeas, ncon, reg):
    """One γ-minimising solve: (LMISolve, R, S), R and S None when the solver returned nothing."""
    lp, R, S, g = _rs_program(Pc, nmeas, ncon)
    sol = lp.solve(minimize=g, reg=reg)
    if not sol.solved:
        return LMISolve(np.inf, sol.status, False), None, None
    Rv, Sv, gv = sol.values[R], sol.values[S], sol.values[g]
    return LMISolve(gv, sol.status, _feasible(Pc, nmeas, ncon, Rv, Sv, gv * (1 + 1e-6))), Rv, Sv


def _rank(s: LMISolve):
    return (s.feasible, -s.gamma)


def lmi_gamma(P, nmeas: int, ncon: int, passes: int = 12) -> LMIOptimum:
    """The optimal γ from the LMIs, states rebalanced between solves; the smallest re-checked feasible γ.

    A solve counts when its R, S pass :func:`_feasible` at its γ (a solver's "optimal" at a far too
    large γ, or an "inaccurate" at the right one, are judged by the same check); when none passes,
    the smallest γ any solve returned. Each pass tries each of :data:`REGULARIZATION`; between
    passes the states are rebalanced on the solution (:func:`_rebalanced`) and then diagonally.
    """
    solves, Pc, best, stall = [], control.ss(P), None, 0
    for _ in range(passes):
        tries = [(r,) + _min_gamma(Pc, nmeas, ncon, r) for r in REGULARIZATION]
        reg, s, Rv, Sv = max(tries, key=lambda t: _rank(t[1]))
        solves.append(s)
        if Rv is None:
            break
        scale = float(max(np.max(np.linalg.eigvalsh(Rv)), np.max(np.linalg.eigvalsh(Sv))))
        gain = best is None or (s.feasible and not best[0].feasible) or \
            (s.feasible and s.gamma < best[0].gamma * (1 - STALL_REL))
        stall = 0 if gain else stall + 1
        if best is None or _rank(s) > _rank(best[0]):
            best = (s, Pc, scale, reg)
        nxt = _rebalanced(Pc, Rv, Sv)
        if nxt is None or stall >= 2:  # two passes without a gain: the solver's accuracy is reached
            break
        Pc = balance_ss(nxt)
    if best is None:
        raise SynthesisError(f"the H-infinity LMIs are {solves[-1].status if solves else 'unsolved'}; "
                             "check the weights and the rank conditions")
    return LMIOptimum(best[0].gamma, tuple(solves), *best[1:])


def _strict_rs(P, nmeas, ncon, gamma, scale: float = 1.0, reg: float | None = None):
    """A strictly feasible (R, S) at γ, as far from the coupling's singularity as a bound on R, S allows.

    The bound κ (R, S ⪯ κI) is tried from tight to loose: a loose one lets the interior-point
    method wander where it fails numerically, a tight one can exclude the solutions near γ_opt.
    """
    n = P.nstates
    for kappa in (scale * k for k in RS_BOUNDS):
        lp, R, S, t = _rs_program(P, nmeas, ncon, gamma)
        for X in (R, S):
            lp.psd(kappa * np.eye(n), mats=[(X, -np.eye(n), np.eye(n) / 2)])
        lp.psd(np.ones((1, 1)), scalars=[(t, -np.ones((1, 1)))])
        sol = lp.solve(maximize=t, reg=reg)
        if sol.solved and sol.values[t] > 0:
            return sol.values[R], sol.values[S]
    return None


RS_BOUNDS = (3.0, 30.0, 1e3)
"""Bounds κ on R and S, relative to the optimum's largest eigenvalue, tried in turn by :func:`_strict_rs`."""


def _theta(P, nmeas, ncon, X, gamma, cp, reg: float | None = None):
    """Controller matrices Θ = [[Ak, Bk], [Ck, Dk]] (n states) from the bounded-real LMI at fixed X.

    Solved in the closed-loop coordinates x̃ = X^½ x, where X becomes I: the LMI is then scaled
    like the problem, not like X (whose condition number grows without bound near the optimum).
    """
    A, B1, B2, C1, C2, D11, D12, D21, _, nw, nz = _parts(P, nmeas, ncon)
    n = A.shape[0]
    Z = np.zeros
    Ab = np.block([[A, Z((n, n))], [Z((n, n)), Z((n, n))]])
    Bb = np.block([[Z((n, n)), B2], [np.eye(n), Z((n, ncon))]])
    Cb = np.block([[Z((n, n)), np.eye(n)], [C2, Z((nmeas, n))]])
    B1b, D21b = np.vstack([B1, Z((n, nw))]), np.vstack([Z((n, nw)), D21])
    C1b, D12b = np.hstack([C1, Z((nz, n))]), np.hstack([Z((nz, n)), D12])
    e, V = np.linalg.eigh(X)
    H, Hi = (V * np.sqrt(e)) @ V.T, (V / np.sqrt(e)) @ V.T  # X^½, X^-½
    Ab, Bb, B1b, Cb, C1b = H @ Ab @ Hi, H @ Bb, H @ B1b, Cb @ Hi, C1b @ Hi
    Th = cp.Variable((n + ncon, n + nmeas))
    s = cp.Variable()
    Acl, Bcl = Ab + Bb @ Th @ Cb, B1b + Bb @ Th @ D21b
    Ccl, Dcl = C1b + D12b @ Th @ Cb, D11 + D12b @ Th @ D21b
    L = cp.bmat([[Acl + Acl.T, Bcl, Ccl.T], [Bcl.T, -gamma * np.eye(nw), Dcl.T], [Ccl, Dcl, -gamma * np.eye(nz)]])
    scale = max(1.0, float(np.linalg.norm(Ab, 2)), float(np.linalg.norm(Bb, 2)), float(np.linalg.norm(Cb, 2)))
    cons = [0.5 * (L + L.T) << s * np.eye(L.shape[0]), cp.norm(Th, "fro") <= 1e6 * scale, s >= -gamma]
    status = _solve(cp.Problem(cp.Minimize(s), cons), cp, reg)
    # s slightly above 0 is the solver's accuracy near the optimum: the caller verifies the norm anyway
    if status not in ("optimal", "optimal_inaccurate") or Th.value is None or s.value > 1e-3 * gamma:
        return None
    T = np.asarray(Th.value)
    return control.ss(T[:n, :n], T[:n, n:], T[n:, :n], T[n:, n:])


def lmi_controller(P, nmeas: int, ncon: int, gamma: float, scale: float = 1.0,
                   reg: float | None = None) -> control.StateSpace | None:
    """A full-order controller with closed-loop norm below ``gamma`` from the LMIs, or None.

    Examples
    --------
    >>> P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [0.0], [1.0]], [[0, 0], [0, 1.0], [1.0, 0]])
    >>> opt = lmi_gamma(P, 1, 1)
    >>> K = lmi_controller(opt.P, 1, 1, 1.01 * opt.gamma, opt.scale)
    >>> K is not None and K.nstates == 1
    True
    """
    import cvxpy as cp

    D22 = np.asarray(P.D, float)[P.noutputs - nmeas:, P.ninputs - ncon:]
    P0 = P
    if np.any(D22):
        D = np.asarray(P.D, float).copy()
        D[P.noutputs - nmeas:, P.ninputs - ncon:] = 0.0
        P0 = control.ss(P.A, P.B, P.C, D)
    rs = _strict_rs(P0, nmeas, ncon, gamma, scale, reg)
    if rs is None:
        return None
    R, S = rs
    try:
        N = S - np.linalg.inv(R)
        X = np.block([[S, N], [N, N]])
        X = 0.5 * (X + X.T)
        if np.min(np.linalg.eigvalsh(X)) <= 0:
            return None
    except np.linalg.LinAlgError:
        return None
    K = _theta(P0, nmeas, ncon, X, gamma, cp, reg)
    if K is None:
        return None
    if np.any(D22):  # u = K̃ (y − D22 u)
        K = control.feedback(K, control.ss([], [], [], D22), sign=-1)
    return K
