"""The two H∞ routes, each over the plant's conditionings, with the level search that verifies them.

Every controller is recorded as an :class:`Attempt` (where it came from, the level it was built
for, what verification found). The Riccati route takes SLICOT sb10ad's optimum in each
conditioning and, when none verifies there, searches the level of the central controller
(sb10fd): a ladder of back-offs, a bisection, probes below an optimum that verifies at once, and a
search below a verified norm far under its level. The LMI route and the Riccati route's
cross-check against the LMI optimum are in :mod:`apt_design.synth.hinf_lmi_routes`.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable

import control
import numpy as np

from ..analysis.norms import hinf_norm
from ..errors import GammaNotAchievable, SynthesisError
from .conditioning import rotated
from .lft import lft_lower

__all__ = ["Attempt", "best_verified", "BACKOFF_LADDER", "NOT_RECOMPUTED", "central_controller", "level_search", "riccati_routes",
           "rerolled", "stability_checked", "verify_controller", "well_conditioned", "REROLLS", "QUICK_GAP"]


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
        what = f"stable, {self.note}" if self.stable and self.note else what
        return f"{self.label}, γ = {self.gamma_level:.6g}: {what}"


def best_verified(attempts, tol: float) -> float:
    """The lowest verified γ among ``attempts`` (inf when none verified within ``tol`` of its level).

    Examples
    --------
    >>> best_verified([Attempt("a", 2.0, 2.0), Attempt("b", 1.5, 1.9), Attempt("c", 2.2, 2.1)], 1e-3)
    2.0
    """
    return min((a.gamma_verified for a in attempts if a.verified(tol)), default=math.inf)


BACKOFF_LADDER = (1e-4, 2e-4, 4e-4, 8e-4, 1.5e-3, 3e-3, 5e-3, 0.01, 0.02, 0.05, 0.1, 0.3)
"""Relative γ increments tried in turn when the controller at the optimum does not verify."""

BISECTION_STEPS = 10
"""At most this many bisections between the last failing and the first verified level (to 0.02 %)."""


COARSE_NORM = {"tol": 1e-6, "n_grid": 150, "n_peaks": 4}
"""The norm search of a ``coarse`` call (D-K's K steps, the bandwidth search's trials): a smaller start grid and
fewer refined maxima, the Hamiltonian level test at 10⁻⁶; every value is still σ̄ evaluated at a frequency, and
the verification tolerance is 10⁻³."""


def verify_controller(P, K, nmeas, ncon, label, level, coarse: bool = False) -> Attempt:
    CL = lft_lower(P, K, nmeas, ncon)
    if CL.nstates and not np.all(np.real(np.linalg.eigvals(CL.A)) < 0):
        return Attempt(label, level, math.inf, K)
    return Attempt(label, level, hinf_norm(CL, **(COARSE_NORM if coarse else {})), K)


NOT_RECOMPUTED = "norm not recomputed"


def stability_checked(P, K, nmeas, ncon, label, level) -> Attempt:
    """The controller with its closed loop's stability checked and its level taken as claimed (``hinf(verify=False)``:
    for callers that judge the controller by another measure, as the D-K iteration by μ on the unscaled plant)."""
    CL = lft_lower(P, K, nmeas, ncon)
    if CL.nstates and not np.all(np.real(np.linalg.eigvals(CL.A)) < 0):
        return Attempt(label, level, math.inf, K)
    return Attempt(label, level, level, K, NOT_RECOMPUTED)


SB10AD_JOB = 1
"""SLICOT sb10ad's γ iteration by bisection only: its default adds a scan towards 0 in absolute steps that
takes seconds at large γ (8 s for one 6-state plant at γ ≈ 4300) and changed no optimum on the peer suite."""


_SB10AD_MEMO: dict = {}
SB10AD_MEMO_SIZE = 12
"""The last sb10ad results by plant matrices and start (more than one plant's conditionings): a D-K step redone
with verification asks SLICOT the same questions again (on a 16-state plant with weight poles at 1e-4 rad/s,
0.4 s each: the start is refused and the bisection runs from 10¹⁰⁰)."""


def _sb10ad(Ps, nmeas, ncon, gamma0):
    """Optimal γ and its controller from SLICOT sb10ad (γ bisection), started at ``gamma0`` when given."""
    import slycot

    A, B, C, D = (np.ascontiguousarray(x, float) for x in (Ps.A, Ps.B, Ps.C, Ps.D))
    key = (A.shape, B.shape, C.shape, A.tobytes(), B.tobytes(), C.tobytes(), D.tobytes(), nmeas, ncon, gamma0)
    if key in _SB10AD_MEMO:
        Ks, g = _SB10AD_MEMO[key]
        return control.ss(Ks.A, Ks.B, Ks.C, Ks.D), g  # a new system: the caller may change it
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    err = None
    for g0 in ((gamma0, 1e100) if gamma0 else (1e100,)):
        try:
            out = slycot.sb10ad(n, m, p, ncon, nmeas, g0, A, B, C, D, job=SB10AD_JOB)
        except Exception as exc:  # γ0 not admissible, or a genuine failure reported below
            err = exc
            continue
        while len(_SB10AD_MEMO) >= SB10AD_MEMO_SIZE:
            _SB10AD_MEMO.pop(next(iter(_SB10AD_MEMO)))
        _SB10AD_MEMO[key] = (control.ss(out[1], out[2], out[3], out[4]), float(out[0]))
        return control.ss(out[1], out[2], out[3], out[4]), float(out[0])
    raise SynthesisError(f"SLICOT sb10ad failed: {err}")


def central_controller(Ps, nmeas, ncon, gam):
    """The central suboptimal controller at level γ (SLICOT sb10fd, Glover–Doyle formulas)."""
    import slycot

    A, B, C, D = (np.asarray(x, float) for x in (Ps.A, Ps.B, Ps.C, Ps.D))
    Ak, Bk, Ck, Dk, _ = slycot.sb10fd(A.shape[0], B.shape[1], C.shape[0], ncon, nmeas, gam, A, B, C, D)
    return control.ss(Ak, Bk, Ck, Dk)


def level_search(build: Callable[[float], Attempt], g_ref: float, tol: float, attempts: list,
                  coarse: bool = False) -> None:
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
    if hi is None or coarse:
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
        best = best_verified(attempts, tol)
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


QUICK_GAP = 0.01
"""``thorough=False`` (a D-K K step): the conditionings are searched until one verifies within this of the claimed
optimum (the first that verifies at all was 150 % above it on the paper's problem under one BLAS kernel)."""


POLE_SPREAD_EASY = 1e5
"""Pole magnitude spread below which a problem verified at the first conditioning's optimum is done."""


def well_conditioned(P) -> bool:
    lam = np.abs(np.linalg.eigvals(np.asarray(P.A, float))) if P.nstates else np.array([1.0])
    lam = lam[lam > 0]
    return bool(lam.size == 0 or lam.max() / lam.min() < POLE_SPREAD_EASY)


def riccati_routes(P, conds, nmeas, ncon, gamma, tol, gamma0, attempts, errors, thorough=True,
                   coarse=False, verify=True, claims: list | None = None) -> float | None:
    """The Riccati route over every conditioning; controllers into ``attempts``, returns the best claimed γ.

    First SLICOT's optimum and its controller in each conditioning (a badly conditioned solve
    overstates the optimum: on the paper's problem built from transfer functions one claims 2.78,
    another 2.5168); then, when none verifies at the lowest claim, the back-off search from that
    claim in each conditioning until one verifies within 0.05 % of it. ``verify=False``: closed-loop
    stability only (:func:`stability_checked`). ``claims`` collects each conditioning's optimum.
    """
    def check(*args):
        return verify_controller(*args, coarse=coarse) if verify else stability_checked(*args)
    solved = []
    for k, cond in enumerate(conds):
        if k == 1 and gamma is None and (well_conditioned(P) or not thorough) and any(a.verified(tol) for a in attempts):
            break  # well-conditioned and verified at the optimum: the other coordinates cannot improve on it
        g0 = gamma0 or (1.01 * min(g for _, g in solved) if solved else None)
        try:
            Ks, g_opt = _sb10ad(cond.Ps, nmeas, ncon, g0)
        except SynthesisError as exc:
            errors.append(f"riccati, {cond.label}: {exc.message}")
            continue
        solved.append((cond, g_opt))
        if claims is not None:
            claims.append(g_opt)
        if gamma is None:
            attempts.append(check(P, cond.controller(Ks), nmeas, ncon, f"riccati, {cond.label}", g_opt))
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
                Kc = central_controller(cond.Ps, nmeas, ncon, level)
            except Exception as exc:  # sb10fd refuses levels it finds infeasible in floating point
                return Attempt(label, level, math.inf, None, f"{exc.__class__.__name__}: {str(exc)[:80]}")
            return check(P, cond.controller(Kc), nmeas, ncon, label, level)

        if gamma is not None:
            attempts.append(build(gamma))
            if good(gamma):
                break
            continue
        if good(base * (1 + 2e-4)):
            break
        level_search(build, base, tol, attempts, coarse)
        if good(base * (1 + 5e-4)) or (not thorough and good(base * (1 + QUICK_GAP))):
            break  # near the optimum; or, for a K step judged by μ (not thorough), within QUICK_GAP of it
    return base


REROLLS = 3
"""Rotations tried (each over every conditioning) when no controller verifies near the claimed optimum."""


def rerolled(P, conds, nmeas, ncon, claims: list, tol: float, attempts: list, errors: list,
             gap: float = 5e-4, thorough: bool = True, coarse: bool = False, verify: bool = True) -> None:
    """The Riccati route again in rotated coordinates (:func:`~apt_design.synth.conditioning.rotated`, seeds
    0, 1, …, :data:`REROLLS` − 1) while the best verified controller is more than ``gap`` above the lowest optimum
    SLICOT claimed (``claims``, extended by each round), or no second conditioning confirms that claim within
    ``gap``, or a verified norm more than ``gap`` below the claim proves it wrong (``thorough``; otherwise the
    claim alone decides, and the rounds are run as the first was). On an
    ill-conditioned problem whether a conditioning verifies near the optimum is decided by
    rounding (by the CPU's BLAS kernels): on the paper's problem in mixed states one machine verified within
    0.05 % in the given coordinates, another only 7.5 % above, with every claim there overstating the optimum.

    Examples
    --------
    >>> from apt_design.synth.conditioning import conditionings
    >>> from apt_design.synth.weights import fsm_generalized_plant, FSMWeights, makeweight
    >>> W = FSMWeights(makeweight(100, 1.0, 0.5), control.tf([0.1], [1.0]), control.tf([1.0], [1.0]),
    ...                control.tf([1.0], [1.0]))
    >>> P = fsm_generalized_plant(control.tf([1.0], [1.0, 1.0]), W)
    >>> conds, claims, attempts = list(conditionings(P)), [], []
    >>> g = riccati_routes(P, conds, 1, 1, None, 1e-3, None, attempts, [], claims=claims)
    >>> rerolled(P, conds, 1, 1, claims, 1e-3, attempts, [])
    >>> bool(best_verified(attempts, 1e-3) <= min(claims) * (1 + 5e-4))
    True
    """
    for seed in range(REROLLS):
        if not claims:
            return
        g = min(claims)
        best = best_verified(attempts, tol)
        near = best <= g * (1 + gap) if not thorough else g * (1 - gap) <= best <= g * (1 + gap)
        if near and (not thorough or sum(c <= g * (1 + gap) for c in claims) >= 2):
            return
        riccati_routes(P, [rotated(c, seed) for c in conds], nmeas, ncon, None, tol, None, attempts, errors,
                       thorough, coarse, verify, claims)
