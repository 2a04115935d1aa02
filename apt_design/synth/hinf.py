"""H∞ synthesis: Riccati (SLICOT) and LMI (Clarabel) routes, every controller verified on the original plant.

Steps, each a small function:

1. **Checks**: the partition fits, D12/D21 have full rank (else a message naming the weight to
   add), the matrices are finite; a discrete-time plant is solved as its bilinear image
   (:mod:`apt_design.analysis.bilinear`, exact for the H∞ norm) and the controller mapped back.
2. **Conditionings** (a generator): the diagonally balanced plant, then the same with its time
   scale normalised to the mean pole magnitude. The solver sees the conditioned plant; the
   controller is mapped back.
3. **Solve**: ``riccati``, SLICOT sb10ad's γ iteration and its controller; ``lmi``, the
   Gahinet–Apkarian LMIs' γ and a controller reconstructed from their solution.
4. **Verify**: closed-loop stability on the original plant and its H∞ norm recomputed by
   :func:`apt_design.analysis.norms.hinf_norm` (accurate evaluation, tested against 40 digits).
   A controller counts as verified when that norm is within ``tol`` of the level it was built for.
5. **Back off only as far as needed**: when the controller at the optimum fails (near γ_opt the
   central controller is ill-conditioned and can be unstable, as python-control's ``hinfsyn``
   returns on half of its peer problems), the level is raised along a ladder (0.01 % … 30 %) and
   then bisected between the last failing and the first verified level.

Numerical failure raises :class:`~apt_design.errors.SynthesisError`; a problem the user posed
wrongly, :class:`~apt_design.errors.ConfigError`; a target γ below the optimum,
:class:`~apt_design.errors.GammaNotAchievable`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace
from typing import Callable

import control
import numpy as np

from ..analysis.bilinear import to_continuous, to_discrete
from ..analysis.norms import hinf_norm
from ..errors import ConfigError, GammaNotAchievable, SynthesisError
from .conditioning import conditionings, minimal_realization, slow_poles_shifted, unscale_controller
from .hinf_lmi import lmi_controller, lmi_gamma

__all__ = ["Attempt", "HinfResult", "hinf", "hinf_fsm", "hinf_norm", "lft_lower", "BACKOFF_LADDER"]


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


@dataclass(frozen=True)
class Attempt:
    """One controller tried: where it came from, the level it was built for and what verification found."""

    label: str
    gamma_level: float
    gamma_verified: float
    K: control.StateSpace | None = None
    note: str = ""

    @property
    def stable(self) -> bool:
        return math.isfinite(self.gamma_verified)

    def verified(self, tol: float) -> bool:
        return self.stable and self.gamma_verified <= self.gamma_level * (1 + tol)

    def __str__(self) -> str:
        if self.K is None:
            return f"{self.label}, γ = {self.gamma_level:.6g}: {self.note}"
        what = f"verified γ = {self.gamma_verified:.6g}" if self.stable else "the closed loop is unstable"
        return f"{self.label}, γ = {self.gamma_level:.6g}: {what}"


BACKOFF_LADDER = (1e-4, 2e-4, 4e-4, 8e-4, 1.5e-3, 3e-3, 5e-3, 0.01, 0.02, 0.05, 0.1, 0.3)
"""Relative γ increments tried in turn when the controller at the optimum does not verify."""

BISECTION_STEPS = 10
"""At most this many bisections between the last failing and the first verified level (to 0.02 %)."""


def lft_lower(P: control.StateSpace, K: control.StateSpace, nmeas: int, ncon: int) -> control.StateSpace:
    """Lower LFT F_l(P, K): the closed loop from P's first inputs to its first outputs (u = K y).

    Examples
    --------
    >>> P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    >>> float(lft_lower(P, control.ss([], [], [], [[-1.0]]), 1, 1).A[0, 0])
    -2.0
    """
    P, K = control.ss(P), control.ss(K)
    nw, nz = P.ninputs - ncon, P.noutputs - nmeas
    A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
    B1, B2 = B[:, :nw], B[:, nw:]
    C1, C2 = C[:nz], C[nz:]
    D11, D12, D21, D22 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:]
    Ak, Bk, Ck, Dk = (np.asarray(x, float) for x in (K.A, K.B, K.C, K.D))
    nk, nx = Ak.shape[0], A.shape[0]
    M = np.linalg.inv(np.eye(ncon) - Dk @ D22)
    N = np.linalg.inv(np.eye(nmeas) - D22 @ Dk)
    Acl = np.block([[A + B2 @ M @ Dk @ C2, B2 @ M @ Ck], [Bk @ N @ C2, Ak + Bk @ N @ D22 @ Ck]])
    Bcl = np.vstack([B1 + B2 @ M @ Dk @ D21, Bk @ N @ D21])
    Ccl = np.hstack([C1 + D12 @ M @ Dk @ C2, D12 @ M @ Ck])
    Dcl = D11 + D12 @ M @ Dk @ D21
    if nk == 0:
        Acl, Bcl, Ccl = Acl[:nx, :nx], Bcl[:nx], Ccl[:, :nx]
    return control.ss(Acl, Bcl, Ccl, Dcl)


def _check(P, nmeas, ncon):
    if not (0 < nmeas < P.noutputs and 0 < ncon < P.ninputs):
        raise ConfigError(f"nmeas={nmeas}, ncon={ncon} do not fit a {P.noutputs}x{P.ninputs} plant", field="nmeas")
    for name, X in zip("ABCD", (P.A, P.B, P.C, P.D)):
        if not np.all(np.isfinite(np.asarray(X, float))):
            raise ConfigError(f"the plant's {name} matrix holds NaN or inf", field="plant")
    D = np.asarray(P.D, float)
    nz, nw = P.noutputs - nmeas, P.ninputs - ncon
    if np.linalg.matrix_rank(D[:nz, nw:]) < ncon:
        raise ConfigError("D12 has not full column rank: the control input is not weighted at high frequency; "
                          "give the control weight w2 a non-zero high-frequency gain (or add a small constant "
                          "weight on u)", field="weights")
    if np.linalg.matrix_rank(D[nz:, :nw]) < nmeas:
        raise ConfigError("D21 has not full row rank: the measurement has no direct disturbance at high frequency; "
                          "add a sensor-noise input (a small constant weight) to the measurement", field="weights")


def _verify(P, K, nmeas, ncon, label, level) -> Attempt:
    CL = lft_lower(P, K, nmeas, ncon)
    if CL.nstates and not np.all(np.real(np.linalg.eigvals(CL.A)) < 0):
        return Attempt(label, level, math.inf, K)
    return Attempt(label, level, hinf_norm(CL), K)


SB10AD_JOB = 1
"""SLICOT sb10ad's γ iteration by bisection only: its default adds a scan towards 0 in absolute steps that
takes seconds at large γ (8 s for one 6-state plant at γ ≈ 4300) and changed no optimum on the peer suite."""


def _sb10ad(Ps, nmeas, ncon, gamma0):
    """Optimal γ and its controller from SLICOT sb10ad (γ bisection), started at ``gamma0`` when given."""
    import slycot

    A, B, C, D = (np.asarray(x, float) for x in (Ps.A, Ps.B, Ps.C, Ps.D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    err = None
    for g0 in ((gamma0, 1e100) if gamma0 else (1e100,)):
        try:
            out = slycot.sb10ad(n, m, p, ncon, nmeas, g0, A, B, C, D, job=SB10AD_JOB)
            return control.ss(out[1], out[2], out[3], out[4]), float(out[0])
        except Exception as exc:  # γ0 not admissible, or a genuine failure reported below
            err = exc
    raise SynthesisError(f"SLICOT sb10ad failed: {err}")


def _central(Ps, nmeas, ncon, gam):
    """The central suboptimal controller at level γ (SLICOT sb10fd, Glover–Doyle formulas)."""
    import slycot

    A, B, C, D = (np.asarray(x, float) for x in (Ps.A, Ps.B, Ps.C, Ps.D))
    Ak, Bk, Ck, Dk, _ = slycot.sb10fd(A.shape[0], B.shape[1], C.shape[0], ncon, nmeas, gam, A, B, C, D)
    return control.ss(Ak, Bk, Ck, Dk)


def _level_search(build: Callable[[float], Attempt], g_ref: float, tol: float, attempts: list) -> None:
    """Back-off ladder from ``g_ref`` to the first verified level, then bisection towards the failing one.

    Past the ladder the level keeps rising (×1.3) up to the best stabilising controller's norm: a
    solver that claims an optimum far below the truth (problems outside its assumptions) is caught
    here, and the level that verifies is found all the same.
    """
    lo, hi = 0.0, None
    ladder = list(BACKOFF_LADDER)
    k = 0
    while k < len(ladder):
        b = ladder[k]
        a = build(g_ref * (1 + b))
        attempts.append(a)
        if a.verified(tol):
            hi = b
            break
        lo = b
        if k == len(ladder) - 1:
            stable = [x.gamma_verified for x in attempts if x.stable]
            nxt = (1 + b) * 1.3 - 1
            ceiling = min(stable) * 1.3 if stable else 10 * g_ref  # a low estimate: climb until one stabilises
            if g_ref * (1 + nxt) <= ceiling and len(ladder) < 40:
                ladder.append(nxt)
        k += 1
    if hi is None:
        return
    if k == 0:  # verified at once: the claim may overstate the optimum, so probe below it
        for d in DOWNWARD_PROBES:
            a = build(g_ref * (1 - d))
            attempts.append(a)
            if not a.verified(tol):
                lo = -d
                break
            hi = -d
        else:
            _search_below_verified(build, g_ref * (1 + hi), tol, attempts)
            return
    for _ in range(BISECTION_STEPS):
        if hi - lo <= 2e-4 * (1 + hi):
            break
        mid = math.sqrt(max(lo, 1e-6) * hi) if 0 <= lo < 0.1 * hi else 0.5 * (lo + hi)
        a = build(g_ref * (1 + mid))
        attempts.append(a)
        if a.verified(tol):
            hi = mid
        else:
            lo = mid
    _search_below_verified(build, g_ref * (1 + hi), tol, attempts)


def _search_below_verified(build, level, tol, attempts, rounds: int = 3) -> None:
    """A verified norm far below the level it was built for bounds the optimum: search below that norm.

    (The LMI γ of a badly conditioned problem can overstate the optimum several times over.)"""
    for _ in range(rounds):
        best = min((a.gamma_verified for a in attempts if a.verified(tol)), default=math.inf)
        if not best < level * (1 - 1e-3):
            return
        level, lo = best, None
        for d in (1e-3, 3e-3, 0.01, 0.03, 0.1, 0.2, 0.3, 0.5):
            a = build(best * (1 - d))
            attempts.append(a)
            if not a.verified(tol):
                lo = best * (1 - d)
                break
            level = best * (1 - d)
        if lo is None:
            continue
        hi = level
        for _ in range(BISECTION_STEPS):
            if hi - lo <= 2e-4 * hi:
                break
            mid = 0.5 * (lo + hi)
            a = build(mid)
            attempts.append(a)
            if a.verified(tol):
                hi = mid
            else:
                lo = mid
        level = hi


DOWNWARD_PROBES = (1e-3, 3e-3, 0.01, 0.03, 0.1)
"""Relative steps below a claimed optimum tried when its first back-off verifies at once."""


POLE_SPREAD_EASY = 1e5
"""Pole magnitude spread below which a problem verified at the first conditioning's optimum is done."""


def _easy(P) -> bool:
    lam = np.abs(np.linalg.eigvals(np.asarray(P.A, float))) if P.nstates else np.array([1.0])
    lam = lam[lam > 0]
    return bool(lam.size == 0 or lam.max() / lam.min() < POLE_SPREAD_EASY)


def _riccati_routes(P, conds, nmeas, ncon, gamma, tol, gamma0, attempts, errors, thorough=True) -> float | None:
    """The Riccati route over every conditioning; controllers into ``attempts``, returns the best claimed γ.

    First SLICOT's optimum and its controller in each conditioning (a badly conditioned solve
    overstates the optimum: on the paper's problem built from transfer functions one claims 2.78,
    another 2.5168); then, when none verifies at the lowest claim, the back-off search from that
    claim in each conditioning until one verifies within 0.05 % of it.
    """
    solved = []
    for k, cond in enumerate(conds):
        if k == 1 and gamma is None and (_easy(P) or not thorough) and any(a.verified(tol) for a in attempts):
            break  # well-conditioned and verified at the optimum: the other coordinates cannot improve on it
        g0 = gamma0 or (1.01 * min(g for _, g in solved) if solved else None)
        try:
            Ks, g_opt = _sb10ad(cond.Ps, nmeas, ncon, g0)
        except SynthesisError as exc:
            errors.append(f"riccati, {cond.label}: {exc.message}")
            continue
        solved.append((cond, g_opt))
        if gamma is None:
            attempts.append(_verify(P, unscale_controller(Ks, cond.w0), nmeas, ncon, f"riccati, {cond.label}", g_opt))
    if not solved:
        return None
    base = min(g for _, g in solved)
    if gamma is not None and gamma < base * (1 - 1e-9):
        raise GammaNotAchievable(f"γ = {gamma:g} is not achievable: the optimum is {base:.6g}",
                                 optimum=base, field="--gamma")

    def good(limit):
        return any(a.verified(tol) and a.gamma_level <= limit for a in attempts)

    for cond, _ in sorted(solved, key=lambda cg: cg[1]):
        def build(level, cond=cond):
            label = f"riccati, {cond.label}"
            try:
                Kc = _central(cond.Ps, nmeas, ncon, level)
            except Exception as exc:  # sb10fd refuses levels it finds infeasible in floating point
                return Attempt(label, level, math.inf, None, f"{exc.__class__.__name__}: {str(exc)[:80]}")
            return _verify(P, unscale_controller(Kc, cond.w0), nmeas, ncon, label, level)

        if gamma is not None:
            attempts.append(build(gamma))
            if good(gamma):
                break
            continue
        if good(base * (1 + 2e-4)):
            break
        _level_search(build, base, tol, attempts)
        if good(base * (1 + 5e-4)):
            break
    return base


def _lmi_routes(P, conds, nmeas, ncon, gamma, tol, attempts, errors):
    """The LMI route: γ from the LMIs in every conditioning (the smallest re-checked one counts), then
    controllers reconstructed from the LMI solution at levels above it; returns (γ_lmi, its solves).

    Where no reconstruction verifies at a level (the LMIs' conditioning near the optimum), the
    central controller at the same level is tried, labelled as such.
    """
    opts = []
    for k, cond in enumerate(conds):
        if k and _easy(P) and opts and any(s.feasible for s in opts[0][1].solves):
            break  # well-conditioned: the first coordinates' LMI γ is accurate
        try:
            opts.append((cond, lmi_gamma(cond.Ps, nmeas, ncon)))
        except SynthesisError as exc:
            errors.append(f"lmi, {cond.label}: {exc.message}")
    settled = opts and all(_converged(o) for _, o in opts[:1])
    estimate = None if _easy(P) and settled else _shifted_estimate(P, nmeas, ncon, errors)
    if not opts and estimate is None:
        return None, ()
    opts.sort(key=lambda co: (not any(s.feasible for s in co[1].solves), co[1].gamma))
    base = min([o.gamma for _, o in opts] + ([estimate.gamma] if estimate else []))
    if not opts:
        opts = [(c, None) for c in conds]
    if gamma is not None and gamma < base * (1 - 1e-6):
        raise GammaNotAchievable(f"γ = {gamma:g} is not achievable: the LMI optimum is {base:.6g}",
                                 optimum=base, field="--gamma")
    for cond, opt in opts:
        def build(level, cond=cond, opt=opt):
            label = f"lmi, {cond.label}"
            try:
                Kc = lmi_controller(opt.P, nmeas, ncon, level, opt.scale) if opt is not None else None
            except SynthesisError as exc:
                Kc, note = None, exc.message[:80]
            else:
                note = "no strictly feasible LMI solution at this level"
            a = Attempt(label, level, math.inf, None, note) if Kc is None else \
                _verify(P, unscale_controller(Kc, cond.w0), nmeas, ncon, label, level)
            if a.verified(tol):
                return a
            try:
                Kc = _central(cond.Ps, nmeas, ncon, level)
            except Exception:  # sb10fd refuses levels it finds infeasible in floating point
                return a
            b = _verify(P, unscale_controller(Kc, cond.w0), nmeas, ncon,
                        f"lmi level, central controller, {cond.label}", level)
            return b if b.verified(tol) or not a.stable else a

        if gamma is not None:
            attempts.append(build(gamma))
        else:
            _level_search(build, base, tol, attempts)
        if any(a.verified(tol) and a.gamma_level <= (gamma or base) * (1 + 2e-3) for a in attempts):
            break
    return base, (estimate.solves if estimate is not None and base == estimate.gamma else opts[0][1].solves)


def _converged(opt) -> bool:
    """The state-rescaled LMI solves settled: the last two re-checked feasible and within 10⁻⁴."""
    ok = [x.gamma for x in opt.solves if x.feasible]
    return len(ok) >= 2 and abs(ok[-1] - ok[-2]) <= 1e-4 * ok[-2]


SHIFT_LEVELS = (1e-5, 1e-4, 1e-3)
"""Slow-pole thresholds (fractions of the fastest pole) tried in turn for the LMI estimate."""


def _shifted_estimate(P, nmeas, ncon, errors):
    """The LMI optimum of P with its slowest poles moved up: an estimate (moving a weight pole off the axis
    lowers the weight's gain, so it is typically below the optimum; the level search climbs from it)."""
    best = None
    for rel in SHIFT_LEVELS:
        Ps, moved = slow_poles_shifted(P, rel)
        if not moved:
            continue
        for cond in conditionings(Ps):
            try:
                o = lmi_gamma(cond.Ps, nmeas, ncon)
            except SynthesisError as exc:
                errors.append(f"lmi, slow poles shifted ({rel:g}), {cond.label}: {exc.message}")
                continue
            if any(x.feasible for x in o.solves) and (best is None or o.gamma < best.gamma):
                best = o
        if best is not None and _converged(best):
            break
    return best


def hinf(P: control.StateSpace, nmeas: int, ncon: int, method: str = "riccati", *, gamma: float | None = None,
         tol: float = 1e-3, strict: bool = True, gamma0: float | None = None, thorough: bool = True) -> HinfResult:
    """H∞ controller for the generalized plant P (last ``nmeas`` outputs measured, last ``ncon`` inputs driven).

    Parameters
    ----------
    P : control.StateSpace
        Continuous-time, or discrete-time (solved through the bilinear map, exact for the norm).
    nmeas, ncon : int
    method : {"riccati", "lmi"}
        ``riccati``: SLICOT sb10ad (γ iteration), the central controller; ``lmi``: the
        Gahinet–Apkarian LMIs (Clarabel) and a controller reconstructed from their solution.
    gamma : float, optional
        Target γ for a suboptimal controller; refused with the optimum when not achievable.
    tol : float
        Relative tolerance of the verification: a controller built for level γ̄ counts when its
        recomputed closed-loop norm is at most γ̄(1 + tol).
    strict : bool
        Refuse when no controller verifies (default). With ``strict=False`` the best stabilising
        controller is returned (the D-K iteration judges by μ, recomputed anyway).
    gamma0 : float, optional
        Start of SLICOT's γ iteration (default 10¹⁰⁰); a start near the optimum is faster.
    thorough : bool
        Claim the optimum in every conditioning even when the first verifies at its own (default on
        problems with a pole spread over 10⁵, where a first claim can overstate the optimum by
        percents). ``False`` stops at the first verified optimum (the D-K iteration's K steps).

    Returns
    -------
    HinfResult
        ``info`` holds ``stable``, ``conditioning``, ``gamma_level`` (the level of the returned
        controller), ``gamma_backoff`` (its excess over the solver's optimum), ``attempts`` (text)
        and ``candidates`` (every stabilising controller as (label, K, γ)).

    Examples
    --------
    >>> from apt_design.synth.weights import fsm_generalized_plant, FSMWeights, makeweight
    >>> G = control.tf([1.0], [1.0, 1.0])
    >>> W = FSMWeights(makeweight(100, 1.0, 0.5), control.tf([0.1], [1.0]), control.tf([1.0], [1.0]),
    ...                control.tf([0.05], [1.0]))
    >>> res = hinf(fsm_generalized_plant(G, W), 1, 1)
    >>> bool(res.gamma < 1.5), res.info["stable"]
    (True, True)
    """
    if method not in ("riccati", "lmi"):
        raise ConfigError(f"method '{method}' is not riccati or lmi", field="--method")
    if not (tol > 0 and math.isfinite(tol)):
        raise ConfigError(f"tol must be a positive number, got {tol!r}", field="tol")
    P = control.ss(P)
    if P.isdtime(strict=True):
        return _hinf_discrete(P, nmeas, ncon, method, gamma=gamma, tol=tol, strict=strict, gamma0=gamma0,
                              thorough=thorough)
    _check(P, nmeas, ncon)
    attempts: list[Attempt] = []
    g_solver, lmi_info = None, {}
    errors = []
    mr = minimal_realization(P)
    Pu = mr.P  # the plant used: the given one, or its minimal realization when that one is non-minimal
    conds = list(conditionings(Pu))
    if method == "riccati":
        g_solver = _riccati_routes(Pu, conds, nmeas, ncon, gamma, tol, gamma0, attempts, errors, thorough)
    else:
        g_solver, solves = _lmi_routes(Pu, conds, nmeas, ncon, gamma, tol, attempts, errors)
        lmi_info = {"gamma_lmi": g_solver, "lmi_passes": [(x.gamma, x.status) for x in solves]}
    lmi_info["realization"] = {"states_given": mr.n_given, "states_used": mr.n_kept, "mismatch": mr.mismatch}
    return _result(Pu, nmeas, ncon, method, attempts, g_solver, gamma, tol, strict, errors, lmi_info)


def _result(P, nmeas, ncon, method, attempts, g_solver, gamma, tol, strict, errors, extra) -> HinfResult:
    text = [str(a) for a in attempts] + errors
    stable = [a for a in attempts if a.stable]
    if g_solver is None or not stable:
        raise SynthesisError("no stabilising H-infinity controller was found: " + "; ".join(text) +
                             ". Rescale the weights (poles near 0 or far above the plant's) or check the plant's "
                             "stabilisability from u and detectability from y")
    ok = [a for a in stable if a.verified(tol)]
    if strict and not ok:
        best = min(stable, key=lambda a: a.gamma_verified)
        raise SynthesisError(f"no controller verifies (best: verified {best.gamma_verified:.6g} against the level "
                             f"{best.gamma_level:.6g} it was built for): " + "; ".join(text) +
                             ". Weight poles near the jω axis are the usual cause: move them off (hinf_fsm "
                             "does it with a reported ε)")
    best = min(ok or stable, key=lambda a: a.gamma_verified)
    if gamma is not None and best.gamma_verified > gamma * (1 + tol):
        raise SynthesisError(f"verified γ {best.gamma_verified:.6g} misses the target {gamma:g}")
    CL = lft_lower(P, best.K, nmeas, ncon)
    ref = gamma if gamma is not None else g_solver
    info = {"stable": True, "verified": best.verified(tol), "conditioning": best.label, "gamma_level": best.gamma_level,
            "gamma_backoff": best.gamma_level / ref - 1, "controller_states": best.K.nstates,
            "attempts": text, "candidates": [(a.label, a.K, a.gamma_verified) for a in stable],
            "gamma_lmi": None, "lmi_passes": [], **extra}
    return HinfResult(best.K, best.gamma_verified, g_solver, method, CL, info)


def _hinf_discrete(P, nmeas, ncon, method, **kw) -> HinfResult:
    """A discrete-time problem solved as its bilinear image; K and the closed loop mapped back."""
    dt = float(P.dt) if P.dt is not True else 1.0
    res = hinf(to_continuous(P), nmeas, ncon, method, **kw)
    Kd = to_discrete(res.K, dt)
    CL = lft_lower(P, Kd, nmeas, ncon)
    CL = control.ss(CL.A, CL.B, CL.C, CL.D, dt)
    if CL.nstates and not np.all(np.abs(np.linalg.eigvals(CL.A)) < 1):
        raise SynthesisError("the controller mapped back to discrete time does not stabilise the plant")
    info = dict(res.info, discrete_dt=dt, bilinear_map=True,
                candidates=[(lab, to_discrete(K, dt), g) for lab, K, g in res.info["candidates"]])
    return replace(res, K=Kd, closed_loop=CL, info=info)


def hinf_fsm(G, weights, method: str = "riccati", *, eps: float | None = None, tol: float = 1e-3) -> HinfResult:
    """H∞ design on the paper's weighted FSM problem, with ε continuation on the weights as a fallback.

    The weights as given (ε = 0) are tried first; if no controller verifies, the weights' poles
    above −ε are moved to −ε for ε = 1e-3, 1e-2, … rad/s until one does. ε and the closed-loop γ
    with the original weights are in ``info`` (``weight_eps``, ``gamma_original_weights``).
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
        except SynthesisError as exc:
            errors.append(f"ε = {e:g}: {exc.message[:160]}")
            continue
        CL0 = lft_lower(P0, res.K, 1, 1)
        info = dict(res.info, weight_eps=e, weight_poles_moved=moved, gamma_original_weights=hinf_norm(CL0))
        return HinfResult(res.K, res.gamma, res.gamma_solver, method, res.closed_loop, info)
    raise SynthesisError("no verified H-infinity controller for these weights: " + "; ".join(errors))
