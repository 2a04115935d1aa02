"""Design of the composite FSM law (:class:`apt_design.sim.composite.CompositeLaw`) from a model and a feedback.

The feedback K (discrete, designed on d·GL) is kept as it is; around it this module builds

- the **feedforward filter** F: GL's poles below ``band_hz`` moved faster (``speedup`` for
  resonances, ``real_speedup`` for real poles) and damped to at least ``damping``, so that
  F·GL is GL with those poles replaced: a fast, well-damped response to the feedforward;
- the **reference model** M = z⁻¹·GL_zoh: what the feedforward does, sample for sample;
- the **limits**: voltage limits, the hysteresis output they allow, and by default the reference
  rate for which F's overdrive on a ramp uses ``headroom`` of that output;
- the **step hold**: the 2 % settling time of the nominal feedforward response F·M.

Then it verifies what it claims: the law closes the loop on the model itself (the identified
GL and hysteresis), the step must settle to its value and the voltage stay finite; the loop's
margins with the 1.5-sample delay are recomputed. A law that fails is refused with a remedy.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import control
import numpy as np

from ..signals import SHAPINGS
from ..analysis.margins import digital_loop, loop_margins, step_metrics
from ..errors import ConfigError, check_option, SynthesisError
from ..models.fsm import FSMModel
from ..sim.composite import INVERSES, STRUCTURES, CompositeLaw, simulate_composite
from ..sim.perturb import perturbed_fsm
from .feedforward_filter import feedforward_filter, matched_filter
from .step_profile import optimal_step_filter, reference_model

__all__ = ["CompositeDesign", "design_composite", "feedforward_filter", "reference_model", "DEFAULTS", "SPREAD_CHECK",
           "SHAPINGS"]


DEFAULTS = {"structure": "series", "inverse": "bouc-wen", "shaping": "auto", "speedup": 3.0, "real_speedup": 2.0,
            "damping": 0.8, "headroom": 0.5, "u_limit": "auto", "range_urad": 1000.0, "step_rate": 2.0e4, "blend_s": 3.0e-4}
"""Defaults of :func:`design_composite`. ``u_limit="auto"`` is ±3 times the voltage that holds the mirror at
``range_urad`` (the paper's S-330: 2 mrad closed-loop range, ±1000 µrad) through the model's DC gain and
hysteresis slope; ``step_rate`` (µrad/s) sits above the tracking references of the recipes (≤ 5 000 µrad/s)
and below a 2 µrad jump per sample at 10 kHz."""


SPREAD_CHECK = {"n": 8, "bw_err": 0.05, "lin_err": 0.01, "seed": 0}
"""The check's step is also run on ``n`` seeded plants around the model (Bouc-Wen parameters ±5 %, gain and
modes ±1 %: an identification's error): the worst overshoot there is in the figures, because the feedforward's
overdrive meets the model's error (``benchmarks/composite_class.py`` prints the distribution on 40)."""
SPREAD_TARGET_PCT = 5.0
"""``shaping="auto"``: the optimal profile is redesigned with half the headroom while its step overshoots more than
this on the spread check's plants (:data:`SPREAD_RETRIES` times at most)."""
SPREAD_RETRIES = 2


@dataclass(frozen=True)
class CompositeDesign:
    """A verified composite law and the figures of its check on the model."""

    law: CompositeLaw
    figures: dict = field(default_factory=dict)


def _as_siso(sys) -> tuple:
    return (np.asarray(sys.A, float), np.asarray(sys.B, float)[:, 0], np.asarray(sys.C, float)[0],
            float(np.asarray(sys.D, float)[0, 0]))


def _ramp_overdrive(Fd, n: int) -> float:
    """max |F·ramp − ramp| per unit rate (µrad per µrad/s) over n samples and after the ramp stops."""
    T = Fd.dt
    t = np.arange(2 * n) * T
    ramp = np.minimum(t, n * T)
    w = control.forced_response(Fd, T=t, U=ramp).outputs
    return float(np.max(np.abs(w - ramp)))


def _settling_samples(Fd, Md, k_dc: float, n: int) -> int:
    t = np.arange(n) * Fd.dt
    p = control.forced_response(control.series(Fd, Md), T=t, U=np.ones(n)).outputs / k_dc
    out = np.flatnonzero(np.abs(p - 1.0) > 0.02)
    if out.size and out[-1] >= n - 1:
        raise SynthesisError("the feedforward's nominal response does not settle within "
                             f"{n / (1 / Fd.dt) * 1e3:.0f} ms: lower speedup or check the model")
    return int(out[-1] + 1) if out.size else 1


def _check_bouc_wen(bw) -> None:
    """Refuse a hysteresis the exact inverse cannot invert: none, unbounded, or not increasing."""
    if bw is None:
        raise ConfigError("the Bouc-Wen inverse needs a model with Bouc-Wen hysteresis; "
                          "use inverse: lssvm with a feedforward", field="inverse")
    if abs(bw.gamma) > bw.beta:
        raise ConfigError(f"the model's hysteresis is not bounded (|γ| = {abs(bw.gamma):.4g} > β = {bw.beta:.4g}: "
                          "its loop grows without limit), so it has no usable inverse; re-identify it, or use "
                          "inverse: lssvm", field="inverse")
    if not (bw.d > 0 and bw.d + bw.alpha > 0):
        raise ConfigError(f"the model's hysteresis (d = {bw.d:.4g}, d + α = {bw.d + bw.alpha:.4g}) is not "
                          "increasing: it has no inverse", field="inverse")


_BOUNDS = {"speedup": dict(minimum=1, exclusive=False, maximum=100), "real_speedup": dict(minimum=1, exclusive=False,
                                                                                        maximum=100),
           "damping": dict(minimum=0, maximum=10), "headroom": dict(minimum=0, maximum=1),
           "rate": dict(minimum=0), "step_rate": dict(minimum=0), "blend_s": dict(minimum=0, exclusive=False),
           "hold_s": dict(minimum=0, exclusive=False)}
"""The ranges of design_composite's numeric options (the speedups are factors on the model's poles, the headroom a
fraction of the voltage range)."""


def _inverse_choice(inverse, structure: str, lssvm) -> str:
    """The inverse asked for, or the default: the LS-SVM outside the series structure when one is given."""
    inverse = inverse or ("lssvm" if (structure != "series" and lssvm is not None) else "bouc-wen")
    if inverse not in INVERSES:
        raise ConfigError(f"inverse '{inverse}' is not one of {', '.join(INVERSES)}", field="inverse")
    return inverse


def _check_numbers(structure: str, shaping: str, **values) -> None:
    if structure not in STRUCTURES:
        raise ConfigError(f"structure '{structure}' is not one of {', '.join(STRUCTURES)}", field="structure")
    if shaping not in SHAPINGS:
        raise ConfigError(f"shaping '{shaping}' is not one of {', '.join(SHAPINGS)}", field="shaping")
    for k, v in values.items():
        if v is not None and not isinstance(v, str):
            check_option(v, k, **_BOUNDS[k])


def design_composite(model: FSMModel, kd, *, lssvm=None, structure: str = DEFAULTS["structure"],
                     shaping: str = DEFAULTS["shaping"],
                     inverse: str | None = None, speedup: float = DEFAULTS["speedup"],
                     real_speedup: float = DEFAULTS["real_speedup"], damping: float = DEFAULTS["damping"],
                     u_limit=DEFAULTS["u_limit"], range_urad: float = DEFAULTS["range_urad"],
                     rate: float | None = None, headroom: float = DEFAULTS["headroom"],
                     step_rate: float = DEFAULTS["step_rate"], blend_s: float = DEFAULTS["blend_s"],
                     hold_s: float | None = None, check_step: float | None = None) -> CompositeDesign:
    """The composite law around the discrete feedback ``kd`` (``Ad, Bd, Cd, Dd, dt``; designed on d·GL).

    ``inverse`` defaults to the model's Bouc-Wen (``"bouc-wen"``) for ``series`` and to the LS-SVM
    ``lssvm`` for the other structures when one is given. ``u_limit`` is ``"auto"`` (:data:`DEFAULTS`), a
    voltage V (±V) or a pair (lo, hi). ``rate`` (µrad/s) defaults to the rate at which F's overdrive on a ramp uses
    ``headroom`` of the hysteresis output the limits allow; ``float('inf')`` turns shaping off.
    ``shaping`` chooses F: ``"auto"`` (default) designs both and keeps ``"optimal"`` where it is feasible and its
    check rises faster without overshooting more (:func:`_auto_shaping`; ``shaping_choice`` says why), else
    ``"filter"``; ``"optimal"`` the fastest step that is robust to the model's error
    (:func:`apt_design.synth.step_profile.optimal_step_filter`, a check-size step spending ``headroom`` of the
    hysteresis range on its overdrive), ``"filter"`` GL's slow poles moved (``speedup``, ``real_speedup``,
    ``damping``: :func:`feedforward_filter`).

    Examples
    --------
    >>> import control
    >>> from apt_design.models import paper_sim_fsm
    >>> from apt_design.sim.composite import simulate_composite
    >>> m = paper_sim_fsm()
    >>> K = control.ss(control.tf([0.0052, 23.0], [1, 0]))
    >>> kd = control.c2d(K, 1e-4, "tustin")
    >>> des = design_composite(m, type("DC", (), {"Ad": kd.A, "Bd": kd.B, "Cd": kd.C, "Dd": kd.D, "dt": 1e-4}))
    >>> des.law.structure, des.figures["check_overshoot_pct"] < 5
    ('series', True)
    """
    _check_numbers(structure, shaping, speedup=speedup, real_speedup=real_speedup, damping=damping,
                   headroom=headroom, rate=rate, step_rate=step_rate, blend_s=blend_s, hold_s=hold_s)
    if shaping == "auto" and structure != "additive":
        return _auto_shaping(model, kd, lssvm=lssvm, structure=structure, inverse=inverse, speedup=speedup,
                             real_speedup=real_speedup, damping=damping, u_limit=u_limit, range_urad=range_urad,
                             rate=rate, headroom=headroom, step_rate=step_rate, blend_s=blend_s, hold_s=hold_s,
                             check_step=check_step)
    inverse = _inverse_choice(inverse, structure, lssvm)
    fs = 1.0 / float(kd.dt)
    bw = model.hysteresis[0] if model.hysteresis else None
    k_dc = float(np.real(complex(model.linear(0))))
    g = float(model.nominal_slope[0])
    if inverse == "bouc-wen":
        _check_bouc_wen(bw)
    if u_limit == "auto":
        if not (range_urad > 0 and math.isfinite(range_urad)):
            raise ConfigError(f"range {range_urad!r} µrad is not a positive number", field="range_urad")
        u_limit = 3.0 * range_urad / abs(k_dc * g)
    try:
        lo, hi = (-float(u_limit), float(u_limit)) if np.isscalar(u_limit) else (float(u_limit[0]), float(u_limit[1]))
    except (TypeError, ValueError, IndexError):
        raise ConfigError(f"u_limit {u_limit!r} is not auto, a voltage or a pair (lo, hi)", field="u_limit") from None
    if not lo < hi:
        raise ConfigError(f"voltage limits [{lo:g}, {hi:g}] are not ordered", field="u_limit")
    K = (np.asarray(kd.Ad, float), np.asarray(kd.Bd, float)[:, 0], np.asarray(kd.Cd, float)[0],
         float(np.asarray(kd.Dd, float)[0, 0]))
    w_max = g * min(abs(lo), abs(hi))
    if structure == "additive":
        F, M = (np.zeros((0, 0)), np.zeros(0), np.zeros(0), 1.0), None  # F = 1, no reference model, no shaping
        r_lim, hold, blend, step_rate_, w_max = math.inf, 0, 1.0, math.inf, math.inf
        extra = {}
    else:
        F, M, r_lim, hold, blend, extra = _feedforward(model, fs, shaping, (speedup, real_speedup, damping), headroom,
                                                       w_max, _check_amplitude(k_dc, g, lo, hi, check_step), rate,
                                                       hold_s, blend_s)
        step_rate_ = float(step_rate)
    law = CompositeLaw(structure, inverse, fs, K, F, M, k_dc, g, r_lim, step_rate_, int(hold), blend, lo, hi, w_max,
                       bouc_wen=(bw.d, bw.alpha, bw.beta, bw.gamma, bw.n) if bw is not None else None, lssvm=lssvm,
                       info={"shaping": shaping, "speedup": speedup, "real_speedup": real_speedup, "damping": damping,
                             "headroom": headroom, "blend_s": blend_s, **extra})
    return CompositeDesign(law, {**extra, **_check(model, law, check_step)})


def _auto_shaping(model: FSMModel, kd, **options) -> CompositeDesign:
    """Both shapings designed and checked. The optimal profile is kept where it is feasible, overshoots
    ≤ 5 % on the model and either the filter's check overshoots more than 5 % or the profile rises faster,
    settles within 3 ms or no later than the filter, and overshoots ≤ 1 point more than the filter on the spread
    plants; where neither keeps 5 %, the one that overshoots less."""
    filt = design_composite(model, kd, shaping="filter", **options)
    try:
        opt = _robust_optimal(model, kd, options)
    except SynthesisError as exc:
        return _chosen(filt, f"filter: the optimal profile failed ({exc.message})")
    fo, ff = opt.figures, filt.figures
    so, sf = fo.get("check_spread_overshoot_pct"), ff.get("check_spread_overshoot_pct")
    o_ok, f_ok = fo["check_overshoot_pct"] <= 5.0, ff["check_overshoot_pct"] <= 5.0
    faster = (fo["check_rise_s"] < ff["check_rise_s"] and (so is None or sf is None or so <= sf + 1.0)
              and fo["check_settling_s"] <= max(3e-3, ff["check_settling_s"]))
    if o_ok and (faster or not f_ok):
        why = (f"rise {1e3 * fo['check_rise_s']:.3f} ms against the filter's {1e3 * ff['check_rise_s']:.3f} ms"
               if f_ok else f"the filter's check overshoots {ff['check_overshoot_pct']:.2f} %")
        return _chosen(opt, f"optimal: {why}")
    if not (o_ok or f_ok) and fo["check_overshoot_pct"] < ff["check_overshoot_pct"]:
        return _chosen(opt, f"optimal: it overshoots {fo['check_overshoot_pct']:.2f} %, the filter "
                            f"{ff['check_overshoot_pct']:.2f} %")
    return _chosen(filt, f"filter: the optimal profile's check (rise {1e3 * fo['check_rise_s']:.3f} ms, overshoot "
                         f"{fo['check_overshoot_pct']:.2f} %, spread "
                         f"{'n/a' if so is None else format(so, '.2f')} %) is not better")


def _robust_optimal(model: FSMModel, kd, options: dict) -> CompositeDesign:
    """The optimal profile, redesigned with half the ``headroom`` (up to :data:`SPREAD_RETRIES` times) while its
    step overshoots more than :data:`SPREAD_TARGET_PCT` on the plants around the model but at most 5 % on the
    model: a smaller budget is a step with less overdrive, which the identification's error moves less. A
    redesign is a candidate while its check settles within 3 ms or 1.1 times the first design's settling; of the
    candidates, the one with the least spread overshoot is kept (its ``headroom`` is in the law's info)."""
    first = best = design_composite(model, kd, shaping="optimal", **options)
    settle = max(3e-3, 1.1 * first.figures["check_settling_s"])
    headroom = float(options["headroom"])
    for _ in range(SPREAD_RETRIES):
        f = best.figures
        spread = f.get("check_spread_overshoot_pct")
        if spread is None or spread <= SPREAD_TARGET_PCT or f["check_overshoot_pct"] > 5.0:
            break  # robust enough, or a step that overshoots on the model itself, which less overdrive does not mend
        headroom *= 0.5
        des = design_composite(model, kd, shaping="optimal", **{**options, "headroom": headroom})
        g = des.figures
        if g["check_settling_s"] > settle or g["check_overshoot_pct"] > 5.0:
            break
        if g["check_spread_overshoot_pct"] < spread:
            best = des
    return best


def _chosen(des: CompositeDesign, why: str) -> CompositeDesign:
    spread = des.figures.get("check_spread_overshoot_pct")
    if des.law.info.get("shaping") == "optimal" and spread is not None:
        why += f" (headroom {des.law.info['headroom']:g}; spread overshoot {spread:.2f} %)"
    law = replace(des.law, info={**des.law.info, "shaping_choice": why})
    return CompositeDesign(law, {**des.figures, "shaping_choice": why})


def _check_amplitude(k_dc: float, g: float, lo: float, hi: float, check_step: float | None) -> float:
    """The check's step: ``check_step``, else 100 µrad or a fifth of the range the limits allow if smaller."""
    return float(check_step) if check_step else min(100.0, 0.2 * abs(k_dc) * g * min(-lo, hi))


def _feedforward(model: FSMModel, fs: float, shaping: str, filt: tuple, headroom: float, w_max: float,
                 A: float, rate, hold_s, blend_s) -> tuple:
    """F, M, the reference rate, the step hold, the blend and the design's figures (non-additive structures).

    ``shaping="optimal"``: F is :func:`optimal_step_filter`'s, a step of the check's size ``A`` spending at most
    ``headroom`` of the hysteresis range on its overdrive; ``"filter"``: :func:`feedforward_filter` (``filt`` =
    speedup, real_speedup, damping) discretised by the matched map.
    """
    k_dc = float(np.real(complex(model.linear(0))))
    if shaping == "optimal":
        budget = (headroom * w_max + A / abs(k_dc)) / A
        prof = optimal_step_filter(model.linear, fs, budget=budget, lin_err=SPREAD_CHECK["lin_err"])
        Fd = prof.F
        extra = {"profile_budget_per_urad": budget, "profile_reach_s": prof.reach_samples / fs,
                 "profile_samples": Fd.nstates}
    else:
        Fd = matched_filter(feedforward_filter(model, fs, speedup=filt[0], real_speedup=filt[1], damping=filt[2]), 1.0 / fs)
        extra = {}
    Md = reference_model(model.linear, fs)
    hold = _settling_samples(Fd, Md, k_dc, int(0.05 * fs)) if hold_s is None else max(1, int(math.ceil(hold_s * fs)))
    over = _ramp_overdrive(Fd, max(hold, 10))
    r_lim = float(rate) if rate is not None else (headroom * w_max * k_dc / over if over > 0 else math.inf)
    if not r_lim > 0:
        raise ConfigError(f"reference rate {r_lim} must be positive", field="rate")
    blend = 1.0 / (1.0 + blend_s * fs) if blend_s > 0 else 1.0
    return _as_siso(Fd), _as_siso(Md), r_lim, hold, blend, {**extra, "ramp_overdrive_s": over, "hold_s": hold / fs}


def _check(model: FSMModel, law: CompositeLaw, check_step: float | None) -> dict:
    """The law on its own model: a step must settle; the same step on plants around the model; the feedback's
    margins with the delay."""
    fs = law.fs
    A = _check_amplitude(law.k_dc, law.gain, law.u_min, law.u_max, check_step)
    t = np.arange(int(0.05 * fs)) / fs
    t0 = 0.005
    r = np.where(t >= t0, A, 0.0)
    try:
        run = simulate_composite(model, law, t, r)
    except ConfigError as exc:
        raise SynthesisError(f"the composite law diverges on its own model ({exc.message}): lower speedup, or "
                             "check the feedback's margins") from None
    m = t >= t0
    sm = step_metrics(t[m] - t0, run.y[m], final_value=A)
    if not abs(np.mean(run.y[-int(0.005 * fs):]) - A) <= 0.02 * abs(A):
        raise SynthesisError(f"a {A:g} µrad step on the model does not settle (ends at {run.y[-1]:.4g}): lower "
                             "speedup, raise the voltage limits, or check the feedback's margins")
    spread = _spread_overshoot(model, law, t, r, t0, A)
    K = control.ss(*[np.atleast_2d(x) for x in (law.K[0], law.K[1][:, None], law.K[2][None, :], law.K[3])], law.dt)
    mg = loop_margins(digital_loop(K, law.gain * control.ss(model.linear), 1), npts=40_000).figures()
    return {"check_step_urad": A, "check_rise_s": sm.rise_time_s, "check_overshoot_pct": sm.overshoot_pct,
            "check_settling_s": sm.settling_time_s, "check_peak_u_V": float(np.max(np.abs(run.u))),
            "check_spread_overshoot_pct": spread,
            "rate_urad_per_s": law.rate, **mg}


def _spread_overshoot(model: FSMModel, law: CompositeLaw, t, r, t0: float, A: float) -> float | None:
    """The worst overshoot (%) of the check's step on :data:`SPREAD_CHECK`'s plants around the model (None
    without a Bouc-Wen model to perturb; inf where a plant's loop does not settle)."""
    if not model.hysteresis:
        return None
    rng = np.random.default_rng(SPREAD_CHECK["seed"])
    m = t >= t0
    worst = 0.0
    for _ in range(SPREAD_CHECK["n"]):
        plant = perturbed_fsm(model, rng, SPREAD_CHECK["bw_err"], SPREAD_CHECK["lin_err"])
        try:
            y = simulate_composite(plant, law, t, r).y
        except ConfigError:
            return math.inf
        worst = max(worst, step_metrics(t[m] - t0, y[m], final_value=A).overshoot_pct)
    return float(worst)
