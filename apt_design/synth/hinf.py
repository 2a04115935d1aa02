"""H∞ synthesis: Riccati (SLICOT) and LMI (Clarabel) routes, every controller verified on the original plant.

Steps, each a small function:

1. **Checks**: the partition fits, D12/D21 have full rank (else a message naming the weight to
   add), the matrices are finite; a discrete-time plant is solved as its bilinear image
   (:mod:`apt_design.models.bilinear`, exact for the H∞ norm) and the controller mapped back.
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

import control
import numpy as np

from ..threads import blas_limited
from ..models.bilinear import to_continuous, to_discrete
from ..analysis.norms import hinf_norm
from ..errors import ConfigError, SynthesisError
from .conditioning import conditionings, lmi_conditionings, minimal_realization
from .hinf_lmi_routes import CROSS_CHECK_GAP, lmi_cross_check, lmi_routes
from .hinf_routes import (BACKOFF_LADDER, NOT_RECOMPUTED, QUICK_GAP, Attempt, best_verified, rerolled,
                          riccati_routes, well_conditioned)
from .lft import lft_lower
from .weights import fsm_generalized_plant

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


@blas_limited
def hinf(P: control.StateSpace, nmeas: int, ncon: int, method: str = "riccati", *, gamma: float | None = None,
         tol: float = 1e-3, strict: bool = True, gamma0: float | None = None, thorough: bool = True,
         coarse: bool = False, cross_check: bool = True, verify: bool = True) -> HinfResult:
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
    coarse : bool
        Riccati route: keep the first verified level of the back-off ladder (within a factor two of the
        smallest verified back-off) instead of bisecting to 0.02 %: for K steps whose result is judged by μ.
    cross_check : bool
        Riccati route on a plant with poles over five decades: check the result against the LMI optimum
        and search again from it when it is 0.05 % above (default; ``thorough`` and not ``coarse`` only).
        LMI route: check the result against the Riccati route's, which stands in when its verified γ is 0.05 %
        lower (``info["gamma_riccati_check"]``; the attempts say so).
    verify : bool
        Recompute each controller's closed-loop norm (default). ``False`` (Riccati route, with ``strict=False``
        only): closed-loop stability alone, γ as SLICOT claims it, ``info["verified"]`` False; for callers that
        judge the controller by another measure (the D-K iteration's K steps, judged by μ).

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
    if not verify and (strict or method != "riccati"):
        raise ConfigError("verify=False is for the riccati method with strict=False (a claim judged elsewhere)",
                          field="verify")
    if not (tol > 0 and math.isfinite(tol)):
        raise ConfigError(f"tol must be a positive number, got {tol!r}", field="tol")
    P = control.ss(P)
    if P.isdtime(strict=True):
        return _hinf_discrete(P, nmeas, ncon, method, gamma=gamma, tol=tol, strict=strict, gamma0=gamma0,
                              thorough=thorough, cross_check=cross_check, verify=verify)
    if np.any(np.asarray(P.D, float)[P.noutputs - nmeas:, P.ninputs - ncon:]):
        return _loop_shifted(P, nmeas, ncon, method, gamma=gamma, tol=tol, strict=strict, gamma0=gamma0,
                             thorough=thorough, coarse=coarse, cross_check=cross_check, verify=verify)
    _check(P, nmeas, ncon)
    attempts: list[Attempt] = []
    errors = []
    mr = minimal_realization(P)
    Pu = mr.P  # the plant used: the given one, or its minimal realization when that one is non-minimal
    g_solver, lmi_info = _routes(Pu, nmeas, ncon, method, gamma, tol, gamma0, attempts, errors, thorough, coarse,
                                 cross_check and verify, verify)
    lmi_info["realization"] = {"states_given": mr.n_given, "states_used": mr.n_kept, "mismatch": mr.mismatch}
    return _result(Pu, nmeas, ncon, method, attempts, g_solver, gamma, tol, strict, errors, lmi_info)


def _routes(Pu, nmeas, ncon, method, gamma, tol, gamma0, attempts, errors, thorough, coarse, cross_check, verify):
    """The route asked for over its conditionings (attempts and errors appended): (γ claimed, info)."""
    lmi_info = {}
    conds = list(conditionings(Pu) if method == "riccati" else lmi_conditionings(Pu, nmeas, ncon))
    if method == "riccati":
        g_solver = _riccati(Pu, conds, nmeas, ncon, gamma, tol, gamma0, attempts, errors, thorough, coarse, verify)
        if verify and thorough and not coarse and not any(a.stable for a in attempts):
            return _lmi_stands_in(Pu, nmeas, ncon, gamma, tol, attempts, errors)
        if gamma is None and cross_check and thorough and not coarse and g_solver is not None and \
                not well_conditioned(Pu):
            g_lmi = lmi_cross_check(Pu, conds, nmeas, ncon, tol, attempts, errors)
            lmi_info = {"gamma_lmi_check": g_lmi}
    else:
        g_solver, solves = lmi_routes(Pu, conds, nmeas, ncon, gamma, tol, attempts, errors)
        lmi_info = {"gamma_lmi": g_solver, "lmi_passes": [(x.gamma, x.status) for x in solves]}
        if not any(a.stable for a in attempts):  # no LMI solved in any coordinates: say so, and stand in
            errors.append("lmi: no LMI solved in any coordinates, the Riccati route stood in")
            g_solver = _riccati(Pu, list(conditionings(Pu)), nmeas, ncon, gamma, tol, gamma0, attempts, errors)
        elif gamma is None and cross_check:
            lmi_info["gamma_riccati_check"] = _riccati_check(Pu, nmeas, ncon, tol, gamma0, attempts, errors, g_solver)
    return g_solver, lmi_info


def _lmi_stands_in(Pu, nmeas, ncon, gamma, tol, attempts, errors):
    """The LMI route where the Riccati route found no stabilising controller in any conditioning (plant poles on the
    imaginary axis, a failed rank test: Doyle's spinning satellite with mixed sensitivity, where SLICOT finds none and
    the LMIs give γ 0.50242), said in the attempts and ``info["stood_in"]``. Searches that judge many designs
    (``thorough=False`` or ``coarse``) keep their quick refusal."""
    errors.append("riccati: no stabilising controller in any conditioning, the LMI route stood in")
    g_solver, solves = lmi_routes(Pu, list(lmi_conditionings(Pu, nmeas, ncon)), nmeas, ncon, gamma, tol, attempts,
                                  errors)
    return g_solver, {"gamma_lmi": g_solver, "lmi_passes": [(x.gamma, x.status) for x in solves], "stood_in": "lmi"}


def _riccati(P, conds, nmeas, ncon, gamma, tol, gamma0, attempts, errors, thorough=True, coarse=False,
             verify=True) -> float | None:
    """The Riccati route, re-tried in rotated coordinates (:func:`~apt_design.synth.hinf_routes.rerolled`) when
    it searches the optimum (no ``gamma``) and none came near it; returns the lowest claimed optimum."""
    claims: list = []
    g = riccati_routes(P, conds, nmeas, ncon, gamma, tol, gamma0, attempts, errors, thorough, coarse, verify, claims)
    if gamma is None and g is not None:
        if thorough and not coarse and verify:
            rerolled(P, conds, nmeas, ncon, claims, tol, attempts, errors, CROSS_CHECK_GAP)
        else:  # a K step: rotations only when no conditioning came within QUICK_GAP of the claim
            rerolled(P, conds, nmeas, ncon, claims, tol, attempts, errors, QUICK_GAP, False, coarse, verify)
        g = min(claims)
    return g


def _riccati_check(P, nmeas, ncon, tol, gamma0, attempts, errors, claim: float | None = None) -> float | None:
    """The LMI route's result checked against the Riccati route's (the independent bound; a badly conditioned
    LMI solve overstates the optimum: robust_siso design 2 in mixed coordinates claimed over twice its 2.208):
    when the best verified Riccati controller is more than :data:`CROSS_CHECK_GAP` below the best verified LMI
    one, it stands in (said in the attempts). Where neither route verifies within that gap of the LMI's ``claim``
    (on a plant with poles over five decades), the Riccati route is searched at the LMI conditionings' levels too
    (:func:`~apt_design.synth.hinf_lmi_routes.lmi_cross_check`). Returns the Riccati verified γ (None when that
    route failed)."""
    ric: list[Attempt] = []
    conds = list(conditionings(P))
    if _riccati(P, conds, nmeas, ncon, None, tol, gamma0, ric, errors) is None:
        return None
    g_ric = best_verified(ric, tol)
    g_lmi = best_verified(attempts, tol)
    if claim is not None and not claim * (1 - CROSS_CHECK_GAP) <= min(g_ric, g_lmi) <= claim * (1 + CROSS_CHECK_GAP) \
            and not well_conditioned(P):  # neither route confirms the LMI's claim: the Riccati route's own LMI check
        lmi_cross_check(P, conds, nmeas, ncon, tol, ric, errors)
        g_ric = best_verified(ric, tol)
    if g_ric < g_lmi * (1 - CROSS_CHECK_GAP):
        attempts += ric
        errors.append(f"lmi: the best verified LMI controller (γ = {g_lmi:.6g}) is above the Riccati route's "
                      f"(γ = {g_ric:.6g}), the independent check: the Riccati controller stood in")
    return g_ric if math.isfinite(g_ric) else None


def _loop_shifted(P, nmeas, ncon, method, **kw) -> HinfResult:
    """D22 ≠ 0: solve with ỹ = y − D22 u, then u = K̃ ỹ gives K = K̃ (I + D22 K̃)⁻¹ (every candidate mapped)."""
    D0 = np.array(P.D, float)
    D22 = D0[P.noutputs - nmeas:, P.ninputs - ncon:].copy()
    D0[P.noutputs - nmeas:, P.ninputs - ncon:] = 0.0
    res = hinf(control.ss(P.A, P.B, P.C, D0), nmeas, ncon, method, **kw)

    def shifted(Kt):
        return control.feedback(Kt, control.ss([], [], [], D22), sign=-1)

    K = shifted(res.K)
    cands = [(lab, shifted(Kc), g) for lab, Kc, g in res.info["candidates"]]
    return replace(res, K=K, info={**res.info, "loop_shift_d22": True, "controller_states": K.nstates,
                                   "candidates": cands})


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
    info = {"stable": True, "verified": best.verified(tol) and best.note != NOT_RECOMPUTED, "conditioning": best.label, "gamma_level": best.gamma_level,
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


def hinf_fsm(G, weights, method: str = "riccati", *, eps: float | None = None, tol: float = 1e-3,
             quick: bool = False) -> HinfResult:
    """H∞ design on the paper's weighted FSM problem, with ε continuation on the weights as a fallback.

    The weights as given (ε = 0) are tried first; if no controller verifies, the weights' poles
    above −ε are moved to −ε for ε = 1e-3, 1e-2, … rad/s until one does. ε and the closed-loop γ
    with the original weights are in ``info`` (``weight_eps``, ``gamma_original_weights``).
    ``quick`` keeps the first controller near the optimum that verifies (its closed-loop norm recomputed), without
    the search over conditionings and the LMI cross-check, for searches that judge many designs.

    Examples
    --------
    >>> from apt_design.synth.weights import PAPER_WEIGHTS_SIM
    >>> res = hinf_fsm(2e-4 * control.tf([2e3], [1.0, 1e3]), PAPER_WEIGHTS_SIM, quick=True)
    >>> res.info["stable"]
    True
    """
    P0 = fsm_generalized_plant(G, weights)
    errors = []
    for e in ([eps] if eps is not None else [0.0, 1e-3, 1e-2, 1e-1, 1.0]):
        W, moved = weights.shifted(e) if e else (weights, 0)
        if e and not moved:
            continue
        try:
            res = hinf(fsm_generalized_plant(G, W), 1, 1, method, tol=tol, thorough=not quick,
                       cross_check=not quick, coarse=quick, strict=not quick, verify=True)
        except SynthesisError as exc:
            errors.append(f"ε = {e:g}: {exc.message[:160]}")
            continue
        CL0 = lft_lower(P0, res.K, 1, 1)
        info = dict(res.info, weight_eps=e, weight_poles_moved=moved, gamma_original_weights=hinf_norm(CL0))
        return HinfResult(res.K, res.gamma, res.gamma_solver, method, res.closed_loop, info)
    raise SynthesisError("no verified H-infinity controller for these weights: " + "; ".join(errors))
