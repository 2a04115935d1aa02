"""The H∞ LMI route, and the Riccati route's cross-check against the LMI optimum.

The LMI route takes γ from the Gahinet–Apkarian LMIs (:mod:`apt_design.synth.hinf_lmi`) in every
LMI conditioning and builds its controllers from their solution, the central controller at the same
level standing in where that does not verify. The cross-check takes the LMI optimum of a plant whose
pole spread makes SLICOT depend on the realization and, when the Riccati route's verified controller
is above it, searches the central controller's level from it. Controllers are verified and levels
searched by :mod:`apt_design.synth.hinf_routes`.
"""

from __future__ import annotations

import math

from ..errors import GammaNotAchievable, SynthesisError
from .conditioning import lmi_conditionings, rotated, slow_poles_shifted
from .hinf_lmi import lmi_controller, lmi_gamma
from .hinf_routes import (REROLLS, Attempt, best_verified, central_controller, level_search, verify_controller,
                          well_conditioned)

__all__ = ["lmi_routes", "lmi_cross_check", "CROSS_CHECK_GAP"]


def lmi_routes(P, conds, nmeas, ncon, gamma, tol, attempts, errors):
    """The LMI route: γ from the LMIs in every conditioning (the smallest re-checked one counts), then
    controllers reconstructed from the LMI solution at levels above it; returns (γ_lmi, its solves).

    Where no reconstruction verifies at a level (the LMIs' conditioning near the optimum), the
    central controller at the same level is tried, labelled as such.
    """
    opts = []
    for k, cond in enumerate(conds):
        if k and well_conditioned(P) and opts and any(s.feasible for s in opts[0][1].solves):
            break  # well-conditioned: the first coordinates' LMI γ is accurate
        try:
            opts.append((cond, lmi_gamma(cond.Ps, nmeas, ncon)))
        except SynthesisError as exc:
            errors.append(f"lmi, {cond.label}: {exc.message}")
    feasible = any(s.feasible for _, o in opts for s in o.solves)
    estimate = None if feasible else _shifted_estimate(P, nmeas, ncon, errors)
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
            return _lmi_attempt(P, cond, opt, nmeas, ncon, level, tol)

        if gamma is not None:
            attempts.append(build(gamma))
        else:
            level_search(build, base, tol, attempts)
        if any(a.verified(tol) and a.gamma_level <= (gamma or base) * (1 + 2e-3) for a in attempts):
            break
    return base, (estimate.solves if estimate is not None and base == estimate.gamma else opts[0][1].solves)


def _lmi_attempt(P, cond, opt, nmeas, ncon, level, tol) -> Attempt:
    """A controller at ``level``: reconstructed from the LMI solution, else the central controller at the
    same level in the conditioning's coordinates and then in those of the LMI's best solve (labelled)."""
    label = f"lmi, {cond.label}"
    try:
        Kc = lmi_controller(opt.P, nmeas, ncon, level, opt.scale, opt.reg) if opt is not None else None
    except SynthesisError as exc:
        Kc, note = None, exc.message[:80]
    else:
        note = "no strictly feasible LMI solution at this level"
    a = Attempt(label, level, math.inf, None, note) if Kc is None else \
        verify_controller(P, cond.controller(Kc), nmeas, ncon, label, level)
    for where, Ps in (("", cond.Ps), ("LMI coordinates, ", None if opt is None else opt.P)):
        if a.verified(tol) or Ps is None:
            break
        b = _central_attempt(P, cond, Ps, nmeas, ncon, level, f"lmi level, central controller, {where}{cond.label}")
        if b.K is not None:  # sb10fd refuses levels it finds infeasible in floating point
            a = b if b.verified(tol) or not a.stable else a
    return a


CROSS_CHECK_GAP = 5e-4
"""A Riccati result this far above the LMI optimum is searched again in the LMI's coordinates."""


def lmi_cross_check(P, conds, nmeas, ncon, tol, attempts, errors) -> float | None:
    """The Riccati route's result checked against the LMI optimum, on a plant whose pole spread makes
    SLICOT depend on the realization (the paper's problem in a dense orthogonal realization: +2 %).

    The LMI conditionings are solved in turn (:func:`lmi_gamma`), those that settled counting, until
    one confirms the best verified Riccati controller (within :data:`CROSS_CHECK_GAP` of its optimum,
    or below it). One that does not
    gets the central controller's level searched from its optimum in the coordinates of its solution
    (balanced on R and S, where the Riccati equations are well conditioned). Where no LMI solves, the
    estimate with the slowest poles moved is the level, searched in the Riccati route's ``conds``;
    so is the best LMI optimum when its own coordinates did not reach it. Returns the LMI optimum,
    or None when no LMI solved.
    """
    def confirmed(g):
        return best_verified(attempts, tol) <= g * (1 + CROSS_CHECK_GAP)

    def search(g, cond, Ps):
        label = f"riccati at the LMI's level, {'its coordinates, ' if Ps is not cond.Ps else ''}{cond.label}"
        level_search(lambda level: _central_attempt(P, cond, Ps, nmeas, ncon, level, label), g, tol, attempts)

    g_lmi = None
    for cond in lmi_conditionings(P, nmeas, ncon):
        try:
            opt = lmi_gamma(cond.Ps, nmeas, ncon, passes=CROSS_CHECK_PASSES)
        except SynthesisError as exc:
            errors.append(f"lmi cross-check, {cond.label}: {exc.message}")
            continue
        if not _settled(opt):  # one solve far above the others, or none feasible: it can overstate
            continue
        g_lmi = opt.gamma if g_lmi is None else min(g_lmi, opt.gamma)
        if confirmed(g_lmi):
            return g_lmi
        search(g_lmi, cond, opt.P)
        if confirmed(g_lmi):
            return g_lmi
    if g_lmi is None:
        estimate = _shifted_estimate(P, nmeas, ncon, errors)
        if estimate is None:
            return None
        g_lmi = estimate.gamma
    for cond in conds + [rotated(c, seed) for seed in range(REROLLS) for c in conds]:  # rotations: other rounding
        if confirmed(g_lmi):
            break
        search(g_lmi, cond, cond.Ps)
    return g_lmi


CROSS_CHECK_PASSES = 4
"""Rebalanced LMI solves per conditioning in the cross-check (the optimum settles within two or three)."""


def _central_attempt(P, cond, Ps, nmeas, ncon, level, label) -> Attempt:
    """The central controller at ``level`` built on ``Ps`` (``cond``'s plant in other states), verified on P."""
    try:
        Kc = central_controller(Ps, nmeas, ncon, level)
    except Exception as exc:  # sb10fd refuses levels it finds infeasible in floating point
        return Attempt(label, level, math.inf, None, f"{exc.__class__.__name__}: {str(exc)[:80]}")
    return verify_controller(P, cond.controller(Kc), nmeas, ncon, label, level)


def _settled(opt) -> bool:
    """Two re-checked feasible solves within 10⁻³ of the best: an LMI optimum to rely on."""
    ok = [x.gamma for x in opt.solves if x.feasible]
    return len(ok) >= 2 and sum(g <= min(ok) * (1 + 1e-3) for g in ok) >= 2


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
        for cond in lmi_conditionings(Ps, nmeas, ncon):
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
