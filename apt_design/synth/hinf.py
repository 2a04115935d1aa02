"""H∞ synthesis (SPEC 7.5): Riccati (SLICOT via python-control) and LMI (cvxpy + Clarabel), verified.

D12 must have full column rank and D21 full row rank (else the problem is singular: the
message says which weight to add). The solver is tried on the balanced plant, then with the
time scale normalised to the mean pole magnitude (and, given ε, with the poles above −ε moved
to −ε); at each, the central controller at the optimal γ and, when it fails, at γ backed off by
0.2–20 % (the optimum's controller is ill-conditioned). Every controller is mapped back, the
closed loop checked for stability on the original plant and its H∞ norm recomputed, and the best
verified one returned. On the paper's problem, whose near-integrator w1 = 1000/(s + 1e-4) makes
SLICOT claim γ = 2.517 for a controller whose closed loop has a norm in the thousands, the
back-off verifies at γ = 2.532; :func:`hinf_fsm` keeps an ε continuation on the weights as the
fallback for weights where no back-off verifies.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np

from ..errors import ConfigError
from ..models.fsm import balance_ss

__all__ = ["HinfResult", "hinf", "hinf_fsm", "hinf_norm", "lft_lower"]


@dataclass(frozen=True)
class HinfResult:
    """A verified H∞ controller: ``K`` (u = K y), the achieved ``gamma`` recomputed on the closed loop,
    the solver's γ, and what was done to condition the problem."""

    K: control.StateSpace
    gamma: float
    gamma_solver: float
    method: str
    closed_loop: control.StateSpace
    info: dict = field(default_factory=dict)


def lft_lower(P: control.StateSpace, K: control.StateSpace, nmeas: int, ncon: int) -> control.StateSpace:
    """Lower LFT F_l(P, K): the closed loop from P's first inputs to its first outputs."""
    P, K = control.ss(P), control.ss(K)
    nw, nz = P.ninputs - ncon, P.noutputs - nmeas
    A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
    B1, B2 = B[:, :nw], B[:, nw:]
    C1, C2 = C[:nz], C[nz:]
    D11, D12, D21, D22 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:]
    Ak, Bk, Ck, Dk = (np.asarray(x, float) for x in (K.A, K.B, K.C, K.D))
    nk = Ak.shape[0]
    M = np.linalg.inv(np.eye(ncon) - Dk @ D22)
    N = np.linalg.inv(np.eye(nmeas) - D22 @ Dk)
    Acl = np.block([[A + B2 @ M @ Dk @ C2, B2 @ M @ Ck], [Bk @ N @ C2, Ak + Bk @ N @ D22 @ Ck]])
    Bcl = np.vstack([B1 + B2 @ M @ Dk @ D21, Bk @ N @ D21])
    Ccl = np.hstack([C1 + D12 @ M @ Dk @ C2, D12 @ M @ Ck])
    Dcl = D11 + D12 @ M @ Dk @ D21
    if nk == 0:
        Acl, Bcl, Ccl = Acl[:A.shape[0], :A.shape[0]], Bcl[:A.shape[0]], Ccl[:, :A.shape[0]]
    return control.ss(Acl, Bcl, Ccl, Dcl)


def hinf_norm(sys: control.StateSpace, n_grid: int = 2000) -> float:
    """H∞ norm: SLICOT's ab13dd through python-control, cross-checked on a log grid (the larger is returned)."""
    sys = control.ss(sys)
    if sys.nstates and np.any(np.real(np.linalg.eigvals(sys.A)) >= 0):
        return math.inf
    try:
        n1 = float(control.norm(sys, p="inf"))
    except Exception:  # slycot failures on ill-conditioned systems: fall back to the grid
        n1 = 0.0
    poles = np.abs(np.linalg.eigvals(sys.A)) if sys.nstates else np.array([1.0])
    poles = poles[poles > 0] if np.any(poles > 0) else np.array([1.0])
    w = np.logspace(np.log10(poles.min()) - 2, np.log10(poles.max()) + 2, n_grid)
    fr = np.asarray(sys(1j * w)).reshape(sys.noutputs, sys.ninputs, -1)
    n2 = float(np.max(np.linalg.svd(np.moveaxis(fr, -1, 0), compute_uv=False)[:, 0]))
    return max(n1, n2, float(np.linalg.norm(np.asarray(sys.D, float), 2)))


def _shift_slow_poles(A: np.ndarray, eps: float) -> tuple[np.ndarray, int]:
    """Move every eigenvalue with real part above −ε to real part −ε, leaving the others unchanged.

    A rank-one update per eigenvalue, A + (λ' − λ) v wᴴ with right/left eigenvectors (wᴴv = 1):
    only the near-axis weight poles (a near-integrator such as 1000/(s + 1e-4)) move.
    """
    lam = np.linalg.eigvals(A)
    A2 = A.astype(complex).copy()
    n = 0
    I = np.eye(A.shape[0])
    for lk in lam:
        if lk.real > -eps:
            # right and left eigenvectors from the SVD null spaces (robust next to defective eigenvalues,
            # such as the double pole of a squared weight, where inv(V) is useless)
            v = np.linalg.svd(A - lk * I)[2][-1].conj()
            w = np.linalg.svd((A - lk * I).conj().T)[2][-1].conj()
            v = v / (w.conj() @ v)
            A2 += ((-eps + 1j * lk.imag) - lk) * np.outer(v, w.conj())
            n += 1
    return A2.real, n


def _check_rank(P, nmeas, ncon):
    D = np.asarray(P.D, float)
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    D12, D21 = D[:nz, nw:], D[nz:, :nw]
    if np.linalg.matrix_rank(D12) < ncon:
        raise ConfigError("D12 has not full column rank: the control input is not weighted at high frequency; "
                          "give the control weight w2 a non-zero high-frequency gain (or add a small constant "
                          "weight on u)", field="weights")
    if np.linalg.matrix_rank(D21) < nmeas:
        raise ConfigError("D21 has not full row rank: the measurement has no direct disturbance at high frequency; "
                          "add a sensor-noise input (a small constant weight) to the measurement", field="weights")


def _unscale_K(Ks: control.StateSpace, w0: float) -> control.StateSpace:
    A, B, C, D = (np.asarray(x, float) for x in (Ks.A, Ks.B, Ks.C, Ks.D))
    return balance_ss(control.ss(A * w0, B * w0, C, D)) if A.size else control.ss([], [], [], D)


BACKOFFS = (0.0, 0.002, 0.01, 0.05, 0.2)
"""Relative γ back-offs tried in turn: the central controller at the optimal γ is ill-conditioned
(a near-singular I − γ⁻²XY), one a few per cent above it is well-conditioned and verifies."""


def _riccati(Ps, nmeas, ncon, gamma_target, gamma0=None):
    """Optimal γ and its controller from SLICOT sb10ad (γ iteration: bisection, then scanning).

    The iteration starts from 10¹⁰⁰ as python-control's does, or first from ``gamma0`` when given
    (ten times faster; on ill-conditioned problems its scanning may stop a few per cent above the
    optimum, which the D-K iteration, judging by μ, does not mind).
    """
    import slycot

    A, B, C, D = (np.asarray(x, float) for x in (Ps.A, Ps.B, Ps.C, Ps.D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    err = None
    for g0 in ((gamma0, 1e100) if gamma0 else (1e100,)):
        try:
            out = slycot.sb10ad(n, m, p, ncon, nmeas, g0, A, B, C, D)
            break
        except Exception as exc:  # γ0 not admissible (or a genuine failure, re-raised below)
            err = exc
    else:
        raise err
    gam = float(out[0])
    if gamma_target is not None and gam > gamma_target:
        raise ConfigError(f"γ = {gamma_target:g} is not achievable: the optimum is {gam:.6g}", field="--gamma")
    return control.ss(out[1], out[2], out[3], out[4]), gam


def _central(Ps, nmeas, ncon, gam):
    """The central (sub)optimal controller at a given γ, SLICOT sb10fd (Glover–Doyle formulas)."""
    import slycot

    A, B, C, D = (np.asarray(x, float) for x in (Ps.A, Ps.B, Ps.C, Ps.D))
    Ak, Bk, Ck, Dk, _ = slycot.sb10fd(A.shape[0], B.shape[1], C.shape[0], ncon, nmeas, gam, A, B, C, D)
    return control.ss(Ak, Bk, Ck, Dk)


def _lmi_solve(Ps, nmeas, ncon):
    """One solve of the Gahinet–Apkarian LMIs (projection lemma) by Clarabel: (γ, R, S, status)."""
    import warnings

    import cvxpy as cp
    import scipy.linalg

    A, B, C, D = (np.asarray(x, float) for x in (Ps.A, Ps.B, Ps.C, Ps.D))
    n = A.shape[0]
    nw, nz = Ps.ninputs - ncon, Ps.noutputs - nmeas
    B1, B2, C1, C2 = B[:, :nw], B[:, nw:], C[:nz], C[nz:]
    D11, D12, D21 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw]
    NR = scipy.linalg.null_space(np.hstack([B2.T, D12.T]))  # (n + nz) x k
    NS = scipy.linalg.null_space(np.hstack([C2, D21]))  # (n + nw) x k
    R = cp.Variable((n, n), symmetric=True)
    S = cp.Variable((n, n), symmetric=True)
    g = cp.Variable()
    I_w, I_z = np.eye(nw), np.eye(nz)
    M1 = cp.bmat([[A @ R + R @ A.T, R @ C1.T, B1], [C1 @ R, -g * I_z, D11], [B1.T, D11.T, -g * I_w]])
    T1 = scipy.linalg.block_diag(NR, I_w)
    M2 = cp.bmat([[A.T @ S + S @ A, S @ B1, C1.T], [B1.T @ S, -g * I_w, D11.T], [C1, D11, -g * I_z]])
    T2 = scipy.linalg.block_diag(NS, I_z)
    cons = [T1.T @ M1 @ T1 << -1e-9 * np.eye(T1.shape[1]), T2.T @ M2 @ T2 << -1e-9 * np.eye(T2.shape[1]),
            cp.bmat([[R, np.eye(n)], [np.eye(n), S]]) >> 0]
    prob = cp.Problem(cp.Minimize(g), cons)
    with warnings.catch_warnings():  # "inaccurate" is reported through the status
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver=cp.CLARABEL)
    if prob.status not in ("optimal", "optimal_inaccurate"):
        raise ConfigError(f"the H-infinity LMIs are {prob.status}; check the weights", field="weights")
    return float(g.value), np.asarray(R.value), np.asarray(S.value), prob.status


def _lmi_gamma(Ps, nmeas, ncon, passes: int = 3, log=None):
    """Optimal γ from the LMIs, with the states rescaled between solves.

    On badly scaled problems (the paper's FSM: R's and S's diagonals span 10¹–10⁶) the interior-point
    solve ends "inaccurate" 15 % above the optimum. The coordinates x̃ = T x with T = diag((S_ii/R_ii)^¼)
    of the previous solution balance the two matrices (γ is invariant), and the next solve is accurate;
    the smallest γ of a solve that ended "optimal" is returned (else the smallest of all).
    """
    best_ok, best_any = None, None
    Pc = Ps
    for _ in range(passes):
        g, R, S, status = _lmi_solve(Pc, nmeas, ncon)
        if log is not None:
            log.append((g, status))
        best_any = g if best_any is None else min(best_any, g)
        if status == "optimal":
            if best_ok is not None and g >= best_ok * (1 - 1e-6):
                break
            best_ok = g if best_ok is None else min(best_ok, g)
        r, s_ = np.abs(np.diag(R)), np.abs(np.diag(S))
        if not (np.all(r > 0) and np.all(s_ > 0)):
            break
        t = (s_ / r) ** 0.25
        Pc = control.ss(t[:, None] * np.asarray(Pc.A) / t[None, :], t[:, None] * np.asarray(Pc.B),
                        np.asarray(Pc.C) / t[None, :], Pc.D)
    return best_ok if best_ok is not None else best_any


def hinf(P: control.StateSpace, nmeas: int, ncon: int, method: str = "riccati", *, gamma: float | None = None,
         tol: float = 1e-3, eps: float | None = None, strict: bool = True, gamma0: float | None = None) -> HinfResult:
    """H∞ controller for the generalized plant P (last ``nmeas`` outputs measured, last ``ncon`` inputs driven).

    Parameters
    ----------
    P : control.StateSpace
    nmeas, ncon : int
    method : {"riccati", "lmi"}
        ``riccati``: SLICOT sb10ad (γ iteration) through python-control; ``lmi``: the optimal γ
        from the Gahinet–Apkarian LMIs (Clarabel), then the central controller at that γ (sb10fd).
        When the controller at the optimum does not verify (ill-conditioned near γ_opt), the central
        controller is recomputed at γ backed off by 0.2, 1, 5 and 20 % (``info["gamma_backoff"]``).
    gamma : float, optional
        Target γ for a suboptimal controller (the central controller at that γ); refused with the
        optimum when not achievable.
    tol : float
        Relative tolerance on the verification of γ.
    eps : float, optional
        Also try with the eigenvalues above −ε moved to −ε (rank-one modal shift, reported).
    strict : bool
        Refuse when the recomputed γ exceeds the solver's by more than the tolerance (default). With
        ``strict=False`` the best stabilising controller is returned with its recomputed γ (what the
        D-K iteration needs: its progress is judged by μ, recomputed anyway).
    gamma0 : float, optional
        Start of SLICOT's γ iteration (default 10¹⁰⁰); a start near the optimum is ten times faster.

    Returns
    -------
    HinfResult

    Examples
    --------
    >>> G = control.tf([1.0], [1.0, 1.0])
    >>> from apt_design.synth.weights import fsm_generalized_plant, FSMWeights, makeweight
    >>> W = FSMWeights(makeweight(100, 1.0, 0.5), control.tf([0.1], [1.0]), control.tf([1.0], [1.0]),
    ...                control.tf([0.05], [1.0]))
    >>> res = hinf(fsm_generalized_plant(G, W), 1, 1)
    >>> bool(res.gamma < 1.5), res.info["stable"]
    (True, True)
    """
    if method not in ("riccati", "lmi"):
        raise ConfigError(f"method '{method}' is not riccati or lmi", field="--method")
    P = control.ss(P)
    if not (0 < nmeas < P.noutputs and 0 < ncon < P.ninputs):
        raise ConfigError(f"nmeas={nmeas}, ncon={ncon} do not fit a {P.noutputs}x{P.ninputs} plant", field="nmeas")
    _check_rank(P, nmeas, ncon)
    gamma_lmi = None
    attempts = []
    best = None
    # Conditionings tried in turn; each result is verified on the original plant and the best verified one
    # kept: balanced as given, time-normalised and balanced, and with near-axis weight poles shifted.
    lam = np.linalg.eigvals(np.asarray(P.A, float)) if P.nstates else np.array([])
    mags = np.abs(lam[np.abs(lam) > 0])
    w_mean = float(np.exp(np.mean(np.log(mags)))) if mags.size else 1.0
    plan = [("balanced", False, 0.0), ("time-normalised", True, 0.0)]
    if eps is not None:
        plan.append((f"slow poles moved to -ε, ε = {eps:.3g}", False, float(eps)))
    lmi_passes = []  # (γ, solver status) of each LMI solve
    candidates = []  # every stabilising controller tried, with its recomputed γ (D-K judges them by μ)
    solved = {}  # conditioning label -> (Ps, Pv, Ks at the optimum, γ_opt, w0, shift, n_shift), solved once

    def solve(label, scale_time, shift):
        nonlocal gamma_lmi
        if label not in solved:
            A = np.asarray(P.A, float)
            n_shift = 0
            if shift:
                A, n_shift = _shift_slow_poles(A, shift)
                if not n_shift:
                    solved[label] = None
                    return None
            w0 = w_mean if scale_time else 1.0
            Ps = balance_ss(control.ss(A / w0, np.asarray(P.B, float) / w0, P.C, P.D))
            try:
                if method == "lmi" and gamma_lmi is None:
                    gamma_lmi = _lmi_gamma(Ps, nmeas, ncon, log=lmi_passes)
                Ks0, gam = _riccati(Ps, nmeas, ncon, gamma, gamma0)
            except ConfigError as exc:
                if "not achievable" in str(exc):
                    raise
                attempts.append(f"{label}: {exc.message}")
                solved[label] = None
                return None
            except Exception as exc:
                attempts.append(f"{label}: {exc.__class__.__name__}: {exc}")
                solved[label] = None
                return None
            # Pv: the problem the solver was given (shifted when ε > 0)
            solved[label] = (Ps, control.ss(A, P.B, P.C, P.D), Ks0, gam, w0, shift, n_shift)
        return solved[label]

    def verified(rec):
        return rec is not None and rec[0] <= rec[1] * (1 + max(tol, 1e-2))

    # First every conditioning at the optimum, then the back-offs: a back-off costs optimality.
    for b in BACKOFFS:
        for label, scale_time, shift in plan:
            sol = solve(label, scale_time, shift)
            if sol is None:
                continue
            Ps, Pv, Ks0, gam, w0, shift_used, n_shift = sol
            g_ref = gamma if gamma is not None else (gamma_lmi if method == "lmi" else gam)
            g_try = g_ref * (1 + b)
            tag = f"{label}, γ = {g_try:.6g}" + (f" (+{100 * b:g} %)" if b else "")
            if b == 0.0 and gamma is None and method == "riccati":
                Ks = control.ss(Ks0)
            else:
                try:
                    Ks = _central(Ps, nmeas, ncon, g_try)
                except Exception as exc:
                    attempts.append(f"{tag}: {exc.__class__.__name__}: {str(exc)[:80]}")
                    continue
            K = _unscale_K(Ks, w0)
            CL = lft_lower(P, K, nmeas, ncon)  # stability with the original plant and weights
            if not np.all(np.real(np.linalg.eigvals(CL.A)) < 0):
                attempts.append(f"{tag}: the solver's K does not stabilise the closed loop")
                continue
            g_ach = hinf_norm(lft_lower(Pv, K, nmeas, ncon)) if shift_used else hinf_norm(CL)
            attempts.append(f"{tag}: verified γ = {g_ach:.6g}")
            candidates.append((tag, K, g_ach))
            if best is None or g_ach < best[0]:
                best = (g_ach, g_try, K, CL, label, shift_used if n_shift else 0.0, n_shift, w0, gam)
            if verified(best):
                break
        if verified(best):
            break
    if strict and best is not None and best[0] > best[1] * (1 + max(tol, 1e-2)):
        raise ConfigError(f"no controller verifies at the solver's γ (best: verified {best[0]:.6g} against "
                          f"{best[1]:.6g} claimed): " + "; ".join(attempts) + ". Weight poles near the jω axis "
                          "are the usual cause: shift them (hinf_fsm does it with a reported ε)", field="weights")
    if best is None:
        raise ConfigError("no verified H-infinity controller: " + "; ".join(attempts) +
                          ". Rescale the weights (their poles near 0 or far above the plant's) or give eps",
                          field="weights")
    g_achieved, g_level, K, CL, label, eps_used, n_shift, w0, gam = best
    if gamma is not None and g_achieved > gamma * (1 + max(tol, 1e-2)):
        raise ConfigError(f"verified γ {g_achieved:.6g} misses the target {gamma:g}", field="--gamma")
    info = {"stable": True, "conditioning": label, "time_scale_rad_s": w0, "eps_shift": eps_used,
            "shifted_poles": n_shift, "gamma_lmi": gamma_lmi, "lmi_passes": lmi_passes, "gamma_level": g_level,
            "gamma_backoff": g_level / (gamma if gamma is not None else (gamma_lmi if method == "lmi" else gam)) - 1, "controller_states": K.nstates, "attempts": attempts,
            "candidates": candidates,
            "gamma_original_weights": hinf_norm(CL) if eps_used else g_achieved}
    return HinfResult(K, g_achieved, gam, method, CL, info)


def hinf_fsm(G, weights, method: str = "riccati", *, eps: float | None = None, tol: float = 1e-3) -> HinfResult:
    """H∞ design on the paper's weighted FSM problem (SPEC 4.3), with ε continuation on the weights.

    Near-integrator weights (w1 = 1000/(s + 1e-4)) make the Riccati solution lose accuracy. The
    weights as given (ε = 0) are tried first (:func:`hinf` backs γ off until its controller
    verifies); if none verifies, the weights' poles are moved to −ε for ε = 1e-3, 1e-2, … rad/s
    until one does; ε and the γ recomputed with the original weights are in ``info``.
    """
    from .weights import fsm_generalized_plant

    P0 = fsm_generalized_plant(G, weights)
    errors = []
    for e in ([eps] if eps is not None else [0.0, 1e-3, 1e-2, 1e-1, 1.0]):
        W, moved = weights.shifted(e) if e else (weights, 0)
        if e and not moved:
            continue
        try:
            res = hinf(fsm_generalized_plant(G, W), 1, 1, method, tol=tol)
        except ConfigError as exc:
            errors.append(f"ε = {e:g}: {exc.message[:120]}")
            continue
        CL0 = lft_lower(P0, res.K, 1, 1)
        info = dict(res.info, weight_eps=e, weight_poles_moved=moved, gamma_original_weights=hinf_norm(CL0))
        return HinfResult(res.K, res.gamma, res.gamma_solver, method, res.closed_loop, info)
    raise ConfigError("no verified H-infinity controller for these weights: " + "; ".join(errors), field="weights")
