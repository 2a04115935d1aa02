"""``apt-identify fsm``: logs to an FSM model file (SPEC 7.2, 7.3).

Pipeline:

1. logs are split into broadband ones (chirp, multisine, noise: more than a decade of
   excitation on every input), which give the linear part, and the others (large sines,
   triangles), which give the hysteresis;
2. nonparametric FRF of the broadband logs: periodic averaging where the log states its
   periods, H1 with Welch averaging and coherence weights otherwise;
3. vector fitting in the z-domain with stable poles, the order chosen by validation error
   on held-out frequencies when not given, converted to the continuous model whose
   first-order-hold discretisation it is; for SISO models a structured fit in the factor
   form of SPEC 2.1 refines it when it fits as well (physical parameters);
4. Bouc-Wen per input from the other logs: h from the angle through GL⁻¹, the linear
   initialiser, output error on h, then output error on the angle through GL.

Normalisation: the linear part is what small-amplitude logs see, so its DC gain K is the
small-signal gain around a reversal and the hysteresis parameters come out with d + α ≈ 1.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import control
import numpy as np
from scipy.optimize import least_squares

from ..errors import ConfigError, LogError
from ..io.logs import Log
from ..lssvm.inverse import default_cutoff_hz, edge_samples, hysteresis_output_from_angle
from ..models.fsm import FSMModel, balance_ss
from ..models.hysteresis import BoucWen
from ..sim.predict import nrmse, predict
from .frf import FRF, excitation_band, frf_h1, frf_periodic, is_broadband
from .hysteresis import fit_bouc_wen
from .structured import factors_from_poles_zeros, factors_to_ss, fit_factors
from .vectfit import foh_to_continuous, frf_of_ss, relative_fit_error, vector_fit

__all__ = ["FSMIdentification", "identify_fsm", "estimate_frf", "select_order", "NORMALISATION"]

NORMALISATION = ("small-signal: K is the DC gain seen by small-amplitude excitation (the slope right after a "
                 "reversal is d + alpha = 1); compare parameters to another model after scaling K by c and "
                 "(d, alpha) by 1/c")


@dataclass(frozen=True)
class FSMIdentification:
    """Everything ``identify_fsm`` found, for the model file, the summary and the figures."""

    model: FSMModel
    frf: FRF
    order_table: list
    n_poles: int
    linear_form: str
    factors: dict | None
    per_log: list
    hysteresis_records: list = field(default_factory=list)
    warnings: list = field(default_factory=list)


def _period_of(log: Log) -> int | None:
    m = log.meta
    if "period_samples" in m:
        return int(float(m["period_samples"]))
    if str(m.get("excitation", "")).startswith("multisine") and float(m.get("periods", 1)) > 1:
        return int(round(log.n / float(m["periods"])))
    return None


def estimate_frf(logs: Sequence[Log], weighting: str = "variance") -> FRF:
    """FRF of broadband logs: periodic averaging where periods are known, H1 otherwise; points pooled.

    A single multisine realization cannot separate nonlinear distortion from the linear
    response (it is periodic, so period averaging keeps it). Where an H1 estimate covers the
    same band, periodic points that disagree with it by more than 3σ (and at least 2 %) are
    dropped as distorted, and so are those below the H1 band (where they cannot be checked
    and where a hysteretic plant distorts most).
    """
    periodic = [lg for lg in logs if _period_of(lg)]
    rest = [lg for lg in logs if not _period_of(lg)]
    h1 = None
    if rest:
        if rest[0].u.shape[1] > 1:
            raise LogError("MIMO logs need periodic multisine realizations (meta period_samples)",
                           path=rest[0].path, field="meta")
        fr = frf_h1(rest)
        lo = min(excitation_band(lg.u[:, 0] - lg.u[:, 0].mean(), lg.fs)[0] for lg in rest)
        hi = max(excitation_band(lg.u[:, 0] - lg.u[:, 0].mean(), lg.fs)[1] for lg in rest)
        h1 = fr.select((fr.f >= lo) & (fr.f <= hi))
    parts = [] if h1 is None else [h1]
    if periodic:
        by_period = {}
        for lg in periodic:
            by_period.setdefault(_period_of(lg), []).append(lg)
        for per, group in by_period.items():
            fr = frf_periodic(group, per)
            rel = np.max(fr.noise_std / np.maximum(np.abs(fr.G), 1e-300), axis=(1, 2))
            keep = rel < 0.2  # harmonics drowned in noise or drift carry no information
            if h1 is not None and fr.distortion_std is None and h1.f.size > 2:
                inside = (fr.f >= h1.f.min()) & (fr.f <= h1.f.max())
                lf = np.log(fr.f)
                ref = (np.interp(lf, np.log(h1.f), h1.G[:, 0, 0].real) +
                       1j * np.interp(lf, np.log(h1.f), h1.G[:, 0, 0].imag))
                dis = np.abs(fr.G[:, 0, 0] - ref) / np.maximum(np.abs(ref), 1e-300)
                below = fr.f < h1.f.min()  # unverifiable, and where distortion is worst: drop
                keep &= ~below & (~inside | (dis <= np.maximum(3 * rel, 0.02)))
            parts.append(fr.select(keep))
    if weighting not in ("variance", "uniform"):
        raise ConfigError(f"weighting '{weighting}' is not variance or uniform", field="--weighting")
    if weighting == "uniform":  # absolute error on G: what a time-domain output error weighs
        parts = [FRF(p.f, p.G, np.ones_like(p.weight), p.fs, p.coherence, p.noise_std, p.distortion_std)
                 for p in parts]
    fs = logs[0].fs
    f = np.concatenate([p.f for p in parts])
    order = np.argsort(f)
    G = np.concatenate([p.G for p in parts])[order]
    W = np.concatenate([p.weight / np.median(p.weight) for p in parts])[order]
    keep = (f[order] > 0) & (f[order] < 0.45 * fs)
    coh = parts[0].coherence if len(parts) == 1 else None
    return FRF(f[order][keep], G[keep], W[keep], fs, coherence=None if coh is None else coh[order][keep])


def _rel_weight(frf: FRF) -> np.ndarray:
    # the FRF weights are 1/σ (maximum likelihood for Gaussian errors on G)
    return frf.weight


def select_order(frf: FRF, max_order: int = 12, orders=None) -> tuple[int, list]:
    """Vector-fit orders 1..max_order on 4/5 of the points; pick the smallest whose error on the held-out
    fifth is within 10 % of the best (plus a 1e-6 floor)."""
    idx = np.arange(frf.f.size)
    val = idx % 5 == 2
    tr = frf.select(~val)
    va = frf.select(val)
    W_tr, W_va = _rel_weight(tr), _rel_weight(va)
    table = []
    for n in orders or range(1, max_order + 1):
        try:
            r = vector_fit(tr.f, tr.G, frf.fs, n, W_tr)
        except ConfigError:
            break
        Gv = frf_of_ss(r.A, r.B, r.C, r.D, va.f, r.dt)
        table.append((n, r.rms_rel_error, relative_fit_error(Gv, va.G, W_va)))
    if not table:
        raise ConfigError("too few frequency points to fit any model", field="--poles")
    best = min(e for _, _, e in table)
    n = next(n for n, _, e in table if e <= 1.1 * best + 1e-6)
    return n, table


def _continuous_from_vf(frf: FRF, n: int):
    r = vector_fit(frf.f, frf.G, frf.fs, n, _rel_weight(frf))
    A, B, C, D = foh_to_continuous(r.A, r.B, r.C, r.D, r.dt)
    sys = balance_ss(control.ss(A, B, C, D))
    if np.any(np.real(np.linalg.eigvals(sys.A)) >= 0):
        raise ConfigError(f"the order-{n} fit has a continuous pole in the right half-plane; lower --poles",
                          field="--poles")
    return sys, r


def _say(progress, msg):
    if progress is not None:
        progress(msg)


def identify_fsm(logs: Sequence[Log], *, n_poles: int | None = None, n_zeros: int | None = None,
                 n_modes: int | None = None, hysteresis: bool = True, structured: bool | None = None,
                 max_order: int = 12, refine: bool = True, weighting: str = "variance",
                 progress: Callable[[str], None] | None = None) -> FSMIdentification:
    """Identify the FSM's linear part and per-input Bouc-Wen hysteresis from logs.

    Parameters
    ----------
    logs : sequence of Log
        Broadband logs (linear part) and large-amplitude logs (hysteresis), same inputs and outputs.
    n_poles : int, optional
        Model order; chosen by held-out validation error when not given.
    n_zeros, n_modes : int, optional
        Structured (SISO) fit: number of zeros kept (pairs on modes) and of pole pairs required.
    hysteresis : bool
        Identify Bouc-Wen from the non-broadband logs.
    structured : bool, optional
        Factor-form fit (SISO); default: when it fits within 20 % of the black-box error.
    refine : bool
        Final output-error refinement of the hysteresis through GL.
    weighting : {"variance", "uniform"}
        FRF weights: 1/σ from the measured scatter (default), or uniform (absolute error on G,
        closer to what a time-domain output error weighs when σ is dominated by distortion).

    Returns
    -------
    FSMIdentification
    """
    logs = list(logs)
    if not logs:
        raise ConfigError("no logs given", field="LOG")
    m, p, fs = logs[0].u.shape[1], logs[0].y.shape[1], logs[0].fs
    for lg in logs:
        if lg.u.shape[1] != m or lg.y.shape[1] != p:
            raise LogError(f"has {lg.u.shape[1]} inputs / {lg.y.shape[1]} outputs; the first log has {m} / {p}",
                           path=lg.path, field="u")
        if abs(lg.fs - fs) > 1e-6 * fs:
            raise LogError(f"sample rate {lg.fs:g} Hz differs from the first log's {fs:g} Hz", path=lg.path, field="t")
        if lg.n < 256:
            raise LogError(f"only {lg.n} samples; identification needs at least 256", path=lg.path)
        if p == 0:
            raise LogError("no output column y: not an FSM log", path=lg.path, field="y")
    is_bb = [is_broadband(lg) for lg in logs]
    broad = [lg for lg, b in zip(logs, is_bb) if b]
    other = [lg for lg, b in zip(logs, is_bb) if not b]
    if not broad:
        raise ConfigError("no broadband log (chirp, multisine or noise over more than a decade) for the linear "
                          "part: " + ", ".join(lg.name for lg in logs), field="LOG")
    warnings = []
    _say(progress, f"linear part from {len(broad)} broadband log(s): " + ", ".join(lg.name for lg in broad))
    frf = estimate_frf(broad, weighting)
    if n_poles is None:
        n, table = select_order(frf, max_order)
        _say(progress, f"order chosen by held-out error: {n} poles (" +
             ", ".join(f"{k}: {e:.2e}" for k, _, e in table[:max(n + 3, 4)]) + ")")
    else:
        n, table = int(n_poles), []
    sys, vf = _continuous_from_vf(frf, n)
    vf_err = vf.rms_rel_error
    form = "vector-fit"
    factors = None
    fa_obj = None
    if structured is None:
        structured = m == 1 and p == 1
    if structured and m == 1 and p == 1:
        best = _structured_candidates(frf, n, sys, vf_err, n_zeros, n_modes, progress)
        if best is not None:
            fa, s_err, bic_s, bic_vf = best
            if bic_s <= bic_vf:
                sys, form, factors, fa_obj = factors_to_ss(fa), "factor form (SPEC 2.1)", fa.to_dict(), fa
            else:
                warnings.append(f"factor form fits worse (error {s_err:.2e} vs {vf_err:.2e}, BIC {bic_s:.1f} vs "
                                f"{bic_vf:.1f}); kept the vector fit")
    inputs = tuple(logs[0].input_names)
    outputs = tuple(logs[0].output_names)
    units = {"t": "s", "u": "V", "y": logs[0].units.get("y", "urad")}
    linear = FSMModel(sys, (), inputs, outputs, units)
    hyst: tuple[BoucWen, ...] = ()
    records = []
    joint = None
    if hysteresis and other:
        if m != 1 or p != 1:
            warnings.append("hysteresis identification is SISO here; the MIMO model is linear")
        else:
            _say(progress, f"hysteresis from {len(other)} log(s): " + ", ".join(lg.name for lg in other))
            us, vs = [], []
            fc = default_cutoff_hz(linear, fs)
            for lg in other:
                e = edge_samples(lg.fs, fc)
                v = hysteresis_output_from_angle(linear, lg.t, lg.y, cutoff_hz=fc)
                us.append(lg.u[:-e, 0])
                vs.append(v[:-e])
            bw = fit_bouc_wen(us, vs).params
            records = list(zip(us, vs))
            if refine:
                bw = _refine_through_gl(linear, bw, other)
                if fa_obj is not None:
                    _say(progress, "joint output-error refinement of the factors and Bouc-Wen on all logs")
                    fa_new, bw_new, joint = _refine_joint(fa_obj, bw, logs, frf)
                    if fa_new is not None:
                        fa_obj, bw = fa_new, bw_new
                        sys, factors = factors_to_ss(fa_obj), fa_obj.to_dict()
                        linear = FSMModel(sys, (), inputs, outputs, units)
                    else:
                        warnings.append("joint refinement did not lower the output error; kept the separate fits")
            hyst = (bw,)
            _say(progress, f"Bouc-Wen: d={bw.d:.5g} alpha={bw.alpha:.5g} beta={bw.beta:.5g} gamma={bw.gamma:.5g} "
                           f"(d + alpha = {bw.d + bw.alpha:.4f})")
    elif hysteresis and m == 1:
        warnings.append("no large-amplitude log (sine, triangle) given: the model has no hysteresis")
    model = FSMModel(sys, hyst, inputs, outputs, units, NORMALISATION if hyst else "linear only")
    per_log = []
    for lg, b in zip(logs, is_bb):
        pred = predict(model, lg.t, lg.u).y
        per_log.append({"log": lg.name, "role": "linear" if b else "hysteresis",
                        "nrmse_pct": 100 * nrmse(lg.y, pred)})
    fit = {"method": form, "n_poles": int(sys.nstates), "vf_order": n, "frf_rel_error": vf_err,
           "joint_refinement": joint,
           "order_table": [{"n": k, "fit": a, "validation": b} for k, a, b in table],
           "factors": factors, "per_log": per_log, "warnings": warnings}
    model = FSMModel(sys, hyst, inputs, outputs, units, model.normalisation, fit,
                     {"logs": [lg.path or lg.name for lg in logs]})
    return FSMIdentification(model, frf, table, n, form, factors, per_log, records, warnings)


def _bic(ssr: float, n_points: int, n_params: int) -> float:
    N = 2 * n_points  # real and imaginary parts
    return N * np.log(max(ssr, 1e-300) / N) + n_params * np.log(N)


def _structured_candidates(frf: FRF, n: int, vf_sys, vf_err: float, n_zeros, n_modes, progress):
    """Factor-form fits started from the vector fits of order n and n + 1, with and without their zeros;
    the best by BIC, with the vector fit's BIC for comparison (both on the same weighted residuals)."""
    W = _rel_weight(frf)
    scale2 = float(np.sum(np.abs(frf.G * W) ** 2))
    fmin, fmax = float(frf.f.min()), float(frf.f.max())
    cands = []
    g0 = complex(frf.G[0, 0, 0])
    K0 = abs(g0) * (1.0 if g0.real >= 0 else -1.0)  # the lowest measured frequency stands in for DC
    lag_sets = {0: (), 1: (1 / (2 * np.pi * fmax / 2),), 2: (1 / (2 * np.pi * fmax / 4), 1 / (2 * np.pi * fmax))}
    for order in (n, n + 1):
        try:
            sys_o = vf_sys if order == n else _continuous_from_vf(frf, order)[0]
        except ConfigError:
            continue
        poles = np.linalg.eigvals(sys_o.A)
        in_band = (np.abs(poles) > 2 * np.pi * fmin / 2) & (np.abs(poles) < 2 * np.pi * fmax * 3)
        base = factors_from_poles_zeros(poles[in_band], control.zeros(sys_o), K0, fmax)
        pair_sets = [base.pairs, tuple((w, x, None, None) for w, x, _, _ in base.pairs)]
        for pairs in pair_sets:
            for nl, taus in lag_sets.items():
                init = type(base)(K0, taus, pairs)
                if n_zeros is not None and init.n_zeros != int(n_zeros):
                    continue
                if n_modes is not None and len(init.pairs) != int(n_modes):
                    continue
                try:
                    with np.errstate(over="ignore", invalid="ignore"):
                        fa, err = fit_factors(frf.f, frf.G, W, frf.fs, init)
                except (np.linalg.LinAlgError, ValueError):
                    continue
                if not np.isfinite(err):
                    continue
                k = 1 + len(fa.taus) + 2 * len(fa.pairs) + fa.n_zeros
                cands.append((fa, err, _bic(err ** 2 * scale2, frf.f.size, k)))
    if not cands:
        if n_zeros is not None or n_modes is not None:
            raise ConfigError("no factor form with the requested --zeros/--modes fits; change --poles", field="--modes")
        return None
    fa, err, bic = min(cands, key=lambda c: c[2])
    bic_vf = _bic(vf_err ** 2 * scale2, frf.f.size, 2 * n + 1)
    _say(progress, f"structured factor form: {len(fa.taus)} lag(s), {len(fa.pairs)} pole pair(s), {fa.n_zeros} "
                   f"zeros; FRF error {err:.2e} (vector fit {vf_err:.2e}); BIC {bic:.1f} (vector fit {bic_vf:.1f})")
    return fa, err, bic, bic_vf


def _refine_through_gl(linear: FSMModel, bw: BoucWen, logs: Sequence[Log]) -> BoucWen:
    """Output error on the measured angle: y − GL·H(u), over the hysteresis logs."""
    scale = max(float(np.std(np.concatenate([lg.y[:, 0] for lg in logs]))), 1e-12)

    def resid(x):
        mdl = FSMModel(linear.linear, (BoucWen(*x),), linear.inputs, linear.outputs, linear.units)
        return np.concatenate([(predict(mdl, lg.t, lg.u).y[:, 0] - lg.y[:, 0]) / scale for lg in logs])

    x0 = np.array([bw.d, bw.alpha, bw.beta, bw.gamma])
    sol = least_squares(resid, x0, x_scale=np.maximum(np.abs(x0), 1e-3), method="trf", max_nfev=60)
    return BoucWen(*map(float, sol.x))


def _refine_joint(fa, bw: BoucWen, logs: Sequence[Log], frf: FRF):
    """Output error of the whole model (factors + Bouc-Wen) on every log, each log weighted equally.

    The separate fits are biased by each other's leftovers (the chirp's small-signal FRF still carries
    a little hysteresis; the hysteresis fit sees GL's errors). The small-signal gain normalisation is
    kept: d + α stays at its value. Returns (factors, Bouc-Wen, report), or (None, None, report)
    when the output error does not fall.
    """
    from .structured import _bounds, _pack, _unpack, factors_to_ss

    s_slope = bw.d + bw.alpha
    nf = _pack(fa).size
    weights = [1.0 / (max(float(np.std(lg.y[:, 0])), 1e-12) * np.sqrt(lg.n)) for lg in logs]

    def model_of(x):
        a, b, g = x[nf:]
        return FSMModel(factors_to_ss(_unpack(x[:nf], fa)), (BoucWen(s_slope - a, a, b, g),), ("u",), ("y",),
                        {"t": "s", "u": "V", "y": "urad"})

    def resid(x):
        m = model_of(x)
        return np.concatenate([(predict(m, lg.t, lg.u).y[:, 0] - lg.y[:, 0]) * w for lg, w in zip(logs, weights)])

    x0 = np.r_[_pack(fa), bw.alpha, bw.beta, bw.gamma]
    lo, hi = _bounds(fa, float(frf.f.min()), float(frf.f.max()))
    lo = np.r_[lo, -np.inf, -np.inf, -np.inf]
    hi = np.r_[hi, np.inf, np.inf, np.inf]
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    c0 = float(np.sum(resid(x0) ** 2))
    sol = least_squares(resid, x0, bounds=(lo, hi), method="trf", x_scale="jac", max_nfev=40 * x0.size)
    c1 = float(np.sum(sol.fun ** 2))
    report = {"cost_before": c0, "cost_after": c1, "evaluations": int(sol.nfev)}
    if not c1 < c0:
        return None, None, report
    a, b, g = map(float, sol.x[nf:])
    return _unpack(sol.x[:nf], fa), BoucWen(s_slope - a, a, b, g), report

