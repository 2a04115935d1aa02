"""``apt-identify fsm``: logs to an FSM model file (docs/formats.md, model file).

Pipeline:

1. broadband logs (more than a decade of excitation on every input) give the linear part, the others
   (large sines, triangles) the hysteresis;
2. nonparametric FRF of the broadband logs: periodic averaging, or H1 with Welch averaging;
3. vector fitting in the z-domain with stable poles, the order chosen on held-out frequencies,
   converted to the continuous model whose first-order-hold discretisation it is; for SISO
   models a structured fit in the factor form refines it when it fits as well;
4. Bouc-Wen per input from the other logs: h from the angle through GL⁻¹, output error on h;
5. (SISO) the chain u → H → GL → y fitted by output error on every log at once, each weighted by its
   residual level (:mod:`apt_design.identify.output_error`); the order and the Bouc-Wen exponent by the
   BIC of that likelihood (the FRF of a small log is biased by the hysteresis); the factor form reported
   from the result's poles and zeros.

Normalisation: the linear part is what small-amplitude logs see, so its DC gain K is the
small-signal gain around a reversal and the hysteresis parameters come out with d + α ≈ 1.
"""

from __future__ import annotations

import time
from dataclasses import replace
from typing import Callable, Sequence

import control
import numpy as np

from ..errors import ConfigError
from ..io.logs import Log
from ..models.linear_inverse import default_cutoff_hz, edge_samples, hysteresis_output_from_angle
from ..models.fsm import FSMModel
from ..models.hysteresis import BoucWen
from ..progress import reporter
from ..threads import blas_limited
from .factor_fit import refine_joint, refine_through_gl, structured_candidates
from .frf import FRF, estimate_frf
from .fsm_result import NORMALISATION, FSMIdentification, finish_identification
from .hysteresis import fit_bouc_wen
from .order import continuous_from_vf, select_order
from .oe_uncertainty import response_band
from .oe_weights import log_likelihood_bic, residual_levels
from .output_error import OEFit, fit_output_error
from .delay_estimate import estimate_delay
from .prepare import MAX_DELAY_SAMPLES, check_options, prepare
from .structured import factors_from_poles_zeros, factors_to_ss

__all__ = ["FSMIdentification", "identify_fsm", "estimate_frf", "select_order", "NORMALISATION"]

def _say(progress, msg):
    reporter(progress)(msg)


BOUC_WEN_EXPONENTS = (1.0, 1.5, 2.0, 3.0)


def _initial_bouc_wen(linear: FSMModel, other: Sequence[Log]) -> tuple[BoucWen, list]:
    """Bouc-Wen from the large-amplitude logs: v recovered through GL⁻¹, then output error on v for each
    exponent of :data:`BOUC_WEN_EXPONENTS`; the best fit's."""
    us, vs = [], []
    fc = default_cutoff_hz(linear, other[0].fs)
    for lg in other:
        e = edge_samples(lg.fs, fc)
        v = hysteresis_output_from_angle(linear, lg.t, lg.y, cutoff_hz=fc)
        us.append(lg.u[:-e, 0])
        vs.append(v[:-e])
    fits = []
    for n in BOUC_WEN_EXPONENTS:
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                f = fit_bouc_wen(us, vs, n=n)
        except ValueError:  # this exponent's linear start diverges
            continue
        if np.isfinite(f.rms_error):
            fits.append(f)
    return min(fits, key=lambda f: f.rms_error).params, list(zip(us, vs))


def _oe_bic(fit: OEFit, n_params: int) -> float:
    return log_likelihood_bic(residual_levels(fit, 0.0), [lg.n for lg in fit.problem.logs], n_params)


def _oe_params(fit: OEFit, fit_n: bool) -> int:
    k = 2 * fit.modal.n_states
    return k + (0 if fit.hysteresis is None else 3 + int(fit_n))


BIC_WINDOW = 0.0    # BIC an order must beat every lower one by (0: the minimum; logs weigh by their own residual)
SCREEN_STEPS = 40   # Gauss-Newton steps of each candidate order's fit
POLISH_STEPS = 150   # and of the chosen one's, with the Bouc-Wen exponent free
N_SNAP = 0.01       # a free exponent this close (relative) to the screened one is the screened one


def _choose_exponent(logs, frf: FRF, n0: int, bw0: BoucWen, f_lo: float, budget: float, progress, oe: dict):
    """The exponent from GL⁻¹·y is noisy: choose between it and n = 1 by the simulation error at order n0.

    A first fit (every log's relative error weighing the same) gives each log's residual level; both
    exponents are then fitted with those levels as noise (the likelihood's weights) and compared by BIC.
    Returns (Bouc-Wen, residual levels)."""
    kw = dict(fit_n=False, f_lo=f_lo, max_nfev=SCREEN_STEPS, **oe)
    first = fit_output_error(logs, _vf_poles(frf, n0), bw0, time_budget=budget, **kw)
    sigma = residual_levels(first)
    starts = []
    for n_exp in sorted({1.0, bw0.n}):
        if n_exp == bw0.n:
            p0, bw_try = _modal_poles(first), first.hysteresis
        else:
            p0, bw_try = _vf_poles(frf, n0), BoucWen(bw0.d, bw0.alpha, bw0.beta * abs(bw0.alpha) ** (bw0.n - 1),
                                                     bw0.gamma * abs(bw0.alpha) ** (bw0.n - 1), 1.0)
        fit = fit_output_error(logs, p0, bw_try, time_budget=budget, sigma=sigma, **kw)
        starts.append((fit.hysteresis, _oe_bic(fit, _oe_params(fit, False)), fit))
    best, _, fit = min(starts, key=lambda s: s[1])
    _say(progress, f"Bouc-Wen exponent {best.n:g} (BIC " + ", ".join(f"n = {b.n:g}: {v:.1f}" for b, v, _ in starts)
         + "; residual levels " + ", ".join(f"{s:.3g}" for s in residual_levels(fit)) + ")")
    return best, residual_levels(fit)


def _choose_by_simulation(logs, frf: FRF, n0: int, orders_fixed: bool, max_order: int, bw0: BoucWen | None,
                          time_budget: float, progress, fixed_n: float | None, oe: dict):
    """Output-error fits for the vector-fit orders around ``n0`` (Bouc-Wen exponent held at bw0's), the best
    by BIC on the simulation error of every log; then that one polished with the exponent free, kept when
    BIC says so."""
    f_lo = float(frf.f.min())
    t_end = time.monotonic() + time_budget
    fits: dict = {}

    def left():
        return max(t_end - time.monotonic(), 1.0)

    w_top = 2 * np.pi * float(frf.f.max())

    def start_points(order):
        # the vector fit of this order; and the fits one and two orders below with a real pole or a lightly damped
        # pair added near the top of the band, where the FRF cannot place them but the logs still see them
        # (nested: the cost can only fall)
        out = []
        try:
            out.append(_vf_poles(frf, order))
        except ConfigError:
            pass
        for k, added in ((1, [-w_top]), (2, np.roots([1.0, 2 * 0.05 * 0.7 * w_top, (0.7 * w_top) ** 2]))):
            below = fits.get(order - k)
            if below is not None:
                out.append(np.r_[_modal_poles(below[0]), added])
        return out

    def run(order):
        if order in fits or order < 1 or time.monotonic() > t_end:
            return fits.get(order)
        cands = [fit_output_error(logs, p0, bw0, fit_n=False, f_lo=f_lo, max_nfev=SCREEN_STEPS, time_budget=left(),
                                  progress=progress, sigma=sigma, **oe) for p0 in start_points(order)]
        if not cands:
            fits[order] = None
            return None
        fit = min(cands, key=lambda c: c.cost)
        fits[order] = (fit, _oe_bic(fit, _oe_params(fit, False)))
        _say(progress, f"output error, {fit.modal.n_states} poles: residual " +
             ", ".join(f"{100 * r:.3f}" for r in fit.rms_rel) + f" % of each log; BIC {fits[order][1]:.1f}")
        return fits[order]

    def bic(order):
        r = fits.get(order)
        return np.inf if r is None else r[1]

    sigma = None
    if bw0 is not None and fixed_n is None:
        bw0, sigma = _choose_exponent(logs, frf, n0, bw0, f_lo, left(), progress, oe)
    else:  # a first fit for each log's residual level
        if bw0 is not None:  # the exponent the user fixed, the loop's saturation kept where bw0 puts it
            scale = abs(bw0.alpha) ** (bw0.n - fixed_n)
            bw0 = BoucWen(bw0.d, bw0.alpha, bw0.beta * scale, bw0.gamma * scale, float(fixed_n))
        sigma = residual_levels(fit_output_error(logs, _vf_poles(frf, n0), bw0, fit_n=False, f_lo=f_lo,
                                                 max_nfev=SCREEN_STEPS, time_budget=left(), **oe))
    run(n0)
    if not orders_fixed:
        for step in (1, -1):
            k, misses = n0, 0
            while misses < (2 if step > 0 else 1) and 1 <= k + step <= max_order + 3:
                k += step
                run(k)
                misses = 0 if bic(k) < min(bic(j) for j in fits if j != k) else misses + 1
    best = min(fits, key=bic)
    if fits[best] is None:
        return None, [], None
    best = min(k for k in fits if bic(k) <= bic(best) + BIC_WINDOW)  # the most parsimonious of the near-best
    fit, b = fits[best]
    table = [{"n": k, "bic": v[1], "rms_rel": list(v[0].rms_rel)} for k, v in sorted(fits.items()) if v]
    others = [k for k in fits if k != best and fits[k] is not None]
    runner_up = fits[min(others, key=bic)][0] if others else None
    if time.monotonic() < t_end:
        fit = _polished(logs, fit, b, f_lo, fixed_n is None, left(), progress, oe)
    return fit, table, runner_up


def _polished(logs, fit: OEFit, b: float, f_lo: float, free_n: bool, budget: float, progress, oe: dict) -> OEFit:
    """The fit polished (exponent free unless fixed), kept when BIC prefers it; a free exponent within
    :data:`N_SNAP` of the screened one is the screened one (the logs cannot tell them apart)."""
    free = fit.hysteresis is not None and free_n
    pol = fit_output_error(logs, _modal_poles(fit), fit.hysteresis, fit_n=free, f_lo=f_lo, max_nfev=POLISH_STEPS,
                           time_budget=budget, progress=progress, sigma=residual_levels(fit), **oe)
    b_p = _oe_bic(pol, _oe_params(pol, free))
    if free:
        _say(progress, f"Bouc-Wen exponent free: n = {pol.hysteresis.n:.3f}, BIC {b_p:.1f} "
                       f"(n = {fit.hysteresis.n:g}: {b:.1f})")
        if abs(pol.hysteresis.n - fit.hysteresis.n) < N_SNAP * fit.hysteresis.n:
            pol = replace(pol, hysteresis=replace(pol.hysteresis, n=fit.hysteresis.n))
            _say(progress, f"  n = {fit.hysteresis.n:g} kept: within {100 * N_SNAP:g} % of the free fit's")
    return pol if b_p < b else fit


def _vf_poles(frf: FRF, order: int) -> np.ndarray:
    return np.linalg.eigvals(continuous_from_vf(frf, order)[0].A)


def _modal_poles(fit: OEFit) -> np.ndarray:
    p = [-a for a in fit.modal.reals]
    for w, z in fit.modal.pairs:
        p += list(np.roots([1.0, 2 * z * w, w * w]))
    return np.array(p, complex)


def _output_error_route(logs, frf: FRF, n: int, orders_fixed: bool, max_order: int, bw: BoucWen | None,
                        time_budget: float, progress, warnings: list, fixed_n: float | None, oe_kw: dict):
    """The modal output-error fit with its order choice and band; the factor form from its poles replaces it
    when BIC prefers it. Returns (GL, Bouc-Wen, form, factors, report, band) or None."""
    oe, oe_table, runner_up = _choose_by_simulation(logs, frf, n, orders_fixed, max_order, bw, time_budget, progress,
                                                    fixed_n, oe_kw)
    if oe is None:
        return None
    sys, bw, form, band = oe.linear, oe.hysteresis, "modal output error", None
    joint = {"cost_before": oe.cost_start, "cost_after": oe.cost, "evaluations": oe.evaluations,
             "stopped_by_budget": oe.stopped_by_budget, "orders": oe_table}
    trend = oe_kw["trend"]
    if trend is not None:
        joint["trend"] = {"order": trend, "coefficients_per_log": oe.trends}
    if oe.stopped_by_budget:
        warnings.append(f"the output-error fit stopped at the time budget ({time_budget:g} s); the model is "
                        "the best found so far")
    try:
        band = response_band(oe, frf.f, runner_up)
        joint["band_rel_max_pct"] = float(100 * band.rel.max())
    except (ValueError, np.linalg.LinAlgError) as exc:
        warnings.append(f"no uncertainty band: {exc}")
    fa = factors_from_poles_zeros(np.linalg.eigvals(sys.A), control.zeros(sys), float(np.real(sys(0))),
                                  float(frf.f.max()))
    factors = fa.to_dict()
    if bw is not None:
        fa_new, bw_new, rep = refine_joint(fa, bw, logs, frf, ftol=1e-6, max_steps=SCREEN_STEPS,
                                           sigma=residual_levels(oe), trend=trend,
                                           delay=oe_kw["delay"] / logs[0].fs)
        k_fa = 1 + len(fa.taus) + 2 * len(fa.pairs) + fa.n_zeros + 3
        b_fa = log_likelihood_bic(rep["rms"], [lg.n for lg in logs], k_fa)
        b_oe = _oe_bic(oe, 2 * sys.nstates + 3)
        _say(progress, f"factor form from these poles: BIC {b_fa:.1f} (modal {b_oe:.1f})")
        if fa_new is not None and b_fa < b_oe:
            sys, bw, form = factors_to_ss(fa_new), bw_new, "factor form, output error"
            factors = fa_new.to_dict()
    return sys, bw, form, factors, joint, band


def _factor_route(linear: FSMModel, fa, bw: BoucWen, logs, other, frf: FRF, trend, progress, warnings: list):
    """The factor form fitted to the FRF refined with Bouc-Wen by output error on every log (the model's delay
    held). Returns (GL, Bouc-Wen, factors, report)."""
    bw = refine_through_gl(linear, bw, other)
    _say(progress, "joint output-error refinement of the factors and Bouc-Wen on all logs")
    fa_new, bw_new, joint = refine_joint(fa, bw, logs, frf, trend=trend, delay=linear.delay)
    if fa_new is not None:
        return factors_to_ss(fa_new), bw_new, fa_new.to_dict(), joint
    warnings.append("joint refinement did not lower the output error; kept the separate fits")
    return linear.linear, bw, fa.to_dict(), joint


def _frf_and_order(logs, is_bb, n_poles, max_order: int, weighting: str, progress, delay: float | None):
    """The broadband logs' FRF with the input delay taken out (``None``: estimated, SISO), its vector-fit order
    and table, and the delay (s)."""
    broad = [lg for lg, b in zip(logs, is_bb) if b]
    if not broad:
        raise ConfigError("no broadband log (chirp, multisine or noise over more than a decade) for the linear "
                          "part: " + ", ".join(lg.name for lg in logs), field="LOG")
    _say(progress, f"linear part from {len(broad)} broadband log(s): " + ", ".join(lg.name for lg in broad))
    measured = estimate_frf(broad, weighting)
    if delay is None:
        est = estimate_delay(measured, MAX_DELAY_SAMPLES, max_order)
        _say(progress, est.summary())
        delay = est.delay
    frf = measured.without_delay(delay)
    if n_poles is not None:
        return frf, int(n_poles), [], delay
    n, table = select_order(frf, max_order)
    _say(progress, f"vector-fit order by held-out FRF points: {n} poles (" +
         ", ".join(f"{k}: {e:.2e}" for k, _, e in table[:max(n + 3, 4)]) + ")")
    return frf, n, table, delay


def _hysteresis_start(linear: FSMModel, other, hysteresis: bool, siso: bool, m: int, progress, warnings: list):
    if hysteresis and other and not siso:
        warnings.append("hysteresis identification is SISO here; the MIMO model is linear")
    elif hysteresis and other:
        _say(progress, f"hysteresis from {len(other)} log(s): " + ", ".join(lg.name for lg in other))
        return _initial_bouc_wen(linear, other)
    elif hysteresis and m == 1:
        warnings.append("no large-amplitude log (sine, triangle) given: the model has no hysteresis")
    return None, []


@blas_limited
def identify_fsm(logs: Sequence[Log], *, n_poles: int | None = None, n_zeros: int | None = None,
                 n_modes: int | None = None, hysteresis: bool = True, structured: bool | None = None,
                 max_order: int = 12, refine: bool = True, weighting: str = "variance", time_budget: float = 120.0,
                 progress: Callable[[str], None] | None = None, bouc_wen_n: float | None = None,
                 intersample: str | None = None, trend: int | None = None,
                 delay_samples: float | str = 0.0) -> FSMIdentification:
    """Identify the FSM's linear part and per-input Bouc-Wen hysteresis from logs.

    Parameters
    ----------
    logs : sequence of Log
        Broadband logs (linear part) and large-amplitude logs (hysteresis), same inputs and outputs.
    n_poles : int, optional
        Model order; chosen by the simulation error of the output-error fits (SISO) or by held-out
        FRF points (MIMO) when not given.
    n_zeros, n_modes : int, optional
        Ask for the factor form (SISO) with this many zeros (pairs on modes) and pole pairs.
    hysteresis : bool
        Identify Bouc-Wen from the non-broadband logs.
    structured : bool, optional
        ``True`` fits the factor form (docs/physics.md) on the FRF and refines it jointly with Bouc-Wen;
        default: the modal output-error fit, reported in factor form.
    refine : bool
        The joint output-error fit on every log (SISO); ``False`` keeps the vector fit and Bouc-Wen fit.
    weighting : {"variance", "uniform"}
        FRF weights: 1/σ from the measured scatter (default), or uniform (absolute error on G).
    time_budget : float
        Seconds of wall time for the output-error fits; the best model so far is kept after it.
    bouc_wen_n : float, optional
        Hold the Bouc-Wen exponent (SISO output error); default: chosen from the logs.
    intersample : {"zoh", "foh", "bl"}, optional
        How the logs' input moved between samples (:mod:`apt_design.sim.hold`); default: their
        metadata, ``zoh`` (a DAC) where it says nothing. GL is the mirror's; the model records the hold.
    trend : int, optional
        Fit each log's output offset and drift (Legendre degree 0-2) with the dynamics (SISO).
    delay_samples : float or "auto"
        The logs' input-to-output delay in samples (a DAC's and an ADC's conversion, whole and fractional),
        simulated in every fit and stated by the model (``input_delay_s``) apart from GL; ``"auto"``: estimated
        (SISO, :func:`~apt_design.identify.delay_estimate.estimate_delay`); default none.

    Returns
    -------
    FSMIdentification

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> from apt_design.sim import generate_fsm_log
    >>> m = paper_sim_fsm()
    >>> logs = [generate_fsm_log(m, "chirp", duration=1, amplitude=0.5, f0=1, f1=1000, noise=0.02),
    ...         generate_fsm_log(m, "sine", duration=1, amplitude=50, freq=2, noise=0.02)]
    >>> res = identify_fsm(logs)
    >>> res.per_log[1]["nrmse_pct"] < 0.05
    True
    """
    check_options(time_budget, bouc_wen_n, n_poles=n_poles, n_zeros=n_zeros, n_modes=n_modes, max_order=max_order)
    prep = prepare(logs, intersample, delay_samples)
    logs, m, p, hold, is_bb = prep.logs, prep.m, prep.p, prep.hold, prep.is_broadband
    other, warnings = [lg for lg, b in zip(logs, is_bb) if not b], list(prep.warnings)
    frf, n, table, delay = _frf_and_order(logs, is_bb, n_poles, max_order, weighting, progress, prep.delay)
    (sys, vf), siso = continuous_from_vf(frf, n), m == 1 and p == 1
    vf_err, form, factors, fa_obj, joint, band = vf.rms_rel_error, "vector-fit", None, None, None, None
    io_names = (tuple(logs[0].input_names), tuple(logs[0].output_names))
    units = {"t": "s", "u": "V", "y": logs[0].units.get("y", "urad")}
    if siso and (structured or n_zeros is not None or n_modes is not None):
        fa_obj = (structured_candidates(frf, n, sys, vf_err, n_zeros, n_modes, progress) or (None,))[0]
        if fa_obj is not None:
            sys, form, factors = factors_to_ss(fa_obj), "factor form", fa_obj.to_dict()
    linear = FSMModel(sys, (), *io_names, units, intersample=hold, delay=delay)
    bw, records = _hysteresis_start(linear, other, hysteresis, siso, m, progress, warnings)
    if siso and refine and fa_obj is not None and bw is not None:
        sys, bw, factors, joint = _factor_route(linear, fa_obj, bw, logs, other, frf, trend, progress, warnings)
    elif siso and refine:
        _say(progress, "output error of the whole chain on every log")
        r = _output_error_route(logs, frf, n, n_poles is not None, max_order, bw, time_budget, progress, warnings,
                                bouc_wen_n, {"trend": trend, "delay": delay * prep.fs})
        if r is not None:
            sys, bw, form, factors, joint, band = r
    return finish_identification(logs, is_bb, sys, bw, io_names, units, frf, table, n, vf_err, form, factors, joint, records,
                   warnings, band, progress, trend, delay)
