"""``apt-identify``: logs to model files (docs/overview.md)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Literal, Optional

import numpy as np
import typer

from ..errors import ConfigError
from .common import JSON, echo, entry_point, make_app, progress_printer, refuse_overwrite, result, set_json, warn

app = make_app("Identify FSM and gimbal models from rig logs.")


@app.command()
def fsm(logs: List[Path] = typer.Argument(..., help="FSM log files (CSV, NPZ, MAT)."),
        output: Path = typer.Option(..., "-o", "--output", help="Model file to write (JSON)."),
        poles: Optional[int] = typer.Option(None, "--poles", help="Model order (default: chosen by validation)."),
        zeros: Optional[int] = typer.Option(None, "--zeros", help="Zeros of the factor form (SISO)."),
        modes: Optional[int] = typer.Option(None, "--modes", help="Pole pairs of the factor form (SISO)."),
        max_order: int = typer.Option(12, help="Largest order tried when choosing it."),
        hysteresis: bool = typer.Option(True, help="Identify Bouc-Wen from the large-amplitude logs."),
        structured: Optional[bool] = typer.Option(None, help="Force (or forbid) the factor-form fit."),
        refine: bool = typer.Option(True, help="Fit the whole chain by output error on every log (SISO)."),
        weighting: Literal["variance", "uniform"] = typer.Option("variance", help="FRF weights: 1/sigma or uniform."),
        bouc_wen_n: Optional[float] = typer.Option(None, "--bouc-wen-n", help="Hold the Bouc-Wen exponent at this "
                                                                             "value (default: chosen from the logs)."),
        time_budget: float = typer.Option(120.0, help="Seconds for the output-error fits; the best model so far "
                                                      "is kept after it (with a warning)."),
        intersample: Optional[Literal["zoh", "foh", "bl"]] = typer.Option(
            None, help="How the input moved between samples: zoh (a DAC), foh (straight lines), bl (smooth, "
                       "band-limited); default: each log's metadata, zoh where it says nothing."),
        trend: Optional[int] = typer.Option(None, "--trend", min=0, max=2,
                                            help="Fit each log's output offset (0) and drift (1, 2: Legendre degree) "
                                                 "with the dynamics (SISO); default none."),
        delay: str = typer.Option("0", "--delay", metavar="SAMPLES|auto",
                                  help="The logs' input-to-output delay in samples, whole and fractional (a DAC's "
                                       "and an ADC's conversion), or auto: estimated from the FRF (SISO); simulated "
                                       "in every fit, stated in the model apart from GL; default none."),
        figures: bool = typer.Option(True, help="Write Bode, hysteresis and residual figures beside the model."),
        json_out: bool = JSON) -> None:
    """Identify GL and the Bouc-Wen hysteresis from FSM logs (SISO or MIMO); print a summary.

    For multisine logs at several excitation levels of a plant whose response changes with the level
    (a real piezo FSM), use `apt-identify scheduled`: this command warns when one linear model
    explains such logs poorly.

    Example: apt-identify fsm data/fsm_chirp_small.npz data/fsm_multisine_small.npz data/fsm_sine_1hz_50V.npz data/fsm_sine_10hz_50V.npz -o fsm.json
    """
    from ..identify.fsm import identify_fsm
    from ..io.logs import load_log
    from ..models.modelfile import save_fsm_model

    set_json(json_out)
    stem = Path(output).with_suffix("")
    refuse_overwrite(output, *logs, extra=[(stem.with_name(f"{stem.name}_{k}.png"), f"the {k} figure")
                                           for k in ("bode", "hysteresis", "residuals")] if figures else [])
    stated_delay, say = _delay_option(delay), progress_printer()
    loaded = [load_log(p, min_samples=256) for p in logs]
    res = identify_fsm(loaded, n_poles=poles, n_zeros=zeros, n_modes=modes, hysteresis=hysteresis,
                       structured=structured, max_order=max_order, refine=refine, weighting=weighting,
                       time_budget=time_budget, progress=say, bouc_wen_n=bouc_wen_n, intersample=intersample,
                       trend=trend, delay_samples=stated_delay)
    path = save_fsm_model(output, res.model)
    m = res.model
    echo(f"wrote {path}: {m.ninputs} input(s), {m.noutputs} output(s), {m.linear.nstates} states, {res.linear_form}; "
         f"input between samples: {m.intersample}" +
         (f"; input delay {m.delay * 1e6:.4g} µs ({m.delay * loaded[0].fs:.4g} samples)" if m.delay else "") +
         ("; no input delay found" if stated_delay == "auto" and not m.delay else ""))
    if res.factors:
        fa = res.factors
        echo(f"  K = {fa['K']:.6g}; lags tau = " + ", ".join(f"{t:.4g} s" for t in fa["lags_tau_s"]))
        for pr in fa["pairs"]:
            z = f", zeros {pr['wz'] / (2 * 3.141592653589793):.2f} Hz xi {pr['xiz']:.4f}" if pr["wz"] else ""
            echo(f"  pole pair {pr['w'] / (2 * 3.141592653589793):.2f} Hz, xi {pr['xi']:.4f}{z}")
    for h in m.hysteresis:
        echo(f"  Bouc-Wen: d = {h.d:.5g}, alpha = {h.alpha:.5g}, beta = {h.beta:.5g}, gamma = {h.gamma:.5g}")
    for row in res.per_log:
        echo(f"  {row['log']:<40} {row['role']:<10} NRMSE {row['nrmse_pct']:.3f} %")
    if res.band is not None:
        rel, k = 100 * res.band.rel, int(res.band.rel.argmax())
        echo(f"  1-sigma uncertainty of K*d*GL over the FRF's {res.band.f[0]:.3g}-{res.band.f[-1]:.4g} Hz: median "
             f"{np.median(rel):.3f} %, largest {rel[k]:.3f} % at {res.band.f[k]:.4g} Hz")
    for w in res.warnings:
        warn(w)
    figs = []
    if figures:
        from ..report.figures import identification_figures

        figs = [str(f) for f in identification_figures(res, loaded, Path(output).with_suffix(""))]
        for f in figs:
            echo(f"  figure: {f}")
    result({"model": str(path), "states": m.linear.nstates, "form": res.linear_form, "factors": res.factors,
            "hysteresis": [vars(h) for h in m.hysteresis], "per_log": res.per_log, "warnings": list(res.warnings),
            "figure_paths": figs, "band_median_pct": None if res.band is None else float(np.median(100 * res.band.rel))})


@app.command()
def scheduled(logs: List[Path] = typer.Argument(..., help="Periodic multisine logs at two or more excitation levels "
                                                         "(MIMO allowed), e.g. CubeSpec's train_*mV_r*.npz."),
              output: Path = typer.Option(..., "-o", "--output", help="Model file to write (JSON)."),
              form: str = typer.Option("compact", "--form", help="compact: one state per pole and rank of its "
                                                                 "residue, the form a controller is designed on; "
                                                                 "per-input: m states per pole (larger, independent)."),
              poles: Optional[int] = typer.Option(None, "--poles", help="Poles (default: chosen by the simulation "
                                                                      "error on held-out logs)."),
              candidates: Optional[str] = typer.Option(None, help="Poles tried when choosing (default 32,40 compact; "
                                                                  "40,50,60,80 per-input)."),
              validation: Optional[List[Path]] = typer.Option(None, "--validation",
                                                              help="Held-out logs for the choice (default: the last "
                                                                   "realization at each level)."),
              states: str = typer.Option("40,60", "--states", help="Compact: state budget(s), chosen on the "
                                                                   "held-out logs with the poles."),
              f_min: str = typer.Option("auto", "--f-min", help="Compact: leave out FRF lines below this frequency "
                                                                "(Hz); auto: below where the realizations disagree "
                                                                "by more than 10 % (drift, start-up transient)."),
              refine: int = typer.Option(40, "--refine", help="Compact: at most this many evaluations of the "
                                                              "output-error refinement of the pole schedule on every "
                                                              "level's FRF, kept where the held-out logs prefer it "
                                                              "(0: the vector fits' poles)."),
              slopes: bool = typer.Option(True, "--slopes/--no-slopes", help="Compact: input factors and D affine "
                                                                             "in the level (the actuators' gain "
                                                                             "grows with it).")) -> None:
    """One model for all excitation levels: shared mode shapes, poles moving with the input RMS.

    By default the model is compact, its pole schedule refined, its low-frequency cut chosen from the logs.

    Example: apt-identify scheduled LOGS... -o scheduled.json
    """
    refuse_overwrite(output, *logs, *(validation or []))
    if form not in ("compact", "per-input"):
        raise ConfigError(f"'{form}' is not compact or per-input", field="--form")
    cands = _int_list(candidates or ("32,40" if form == "compact" else "40,50,60,80"), "--candidates")
    budgets = _int_list(states, "--states")
    cut = "auto" if f_min.strip().lower() == "auto" else _number(f_min, "--f-min")
    say = progress_printer()
    if form == "per-input":
        from ..stages.scheduled import identify_per_input_scheduled

        res = identify_per_input_scheduled(logs, output, poles=poles, candidates=cands, validation=validation,
                                           progress=say)
        m = res.model
        if res.table:
            echo(f"order {res.poles} chosen: validation NRMSE "
                 + ", ".join(f"{n}: {100 * v:.2f} %" for n, v, _ in res.table))
        echo(f"wrote {res.path}: {m.n_modes} modes ({m.info['moving_modes']} moving with the level), levels "
             + ", ".join(f"{lv:.4g}" for lv in m.levels))
    else:
        res = _scheduled_compact(logs, output, (poles,) if poles is not None else cands, validation, budgets, cut,
                                 refine, slopes, say)
    for name, e in res.per_log.items():
        echo(f"  {name:<32} NRMSE {100 * e:.2f} %")


def _delay_option(text: str) -> float | str:
    """``--delay``: a number of samples, or ``auto``."""
    if text.strip().lower() == "auto":
        return "auto"
    try:
        return float(text)
    except ValueError:
        raise ConfigError(f"must be a number of samples or auto, got {text!r}", field="--delay") from None


def _int_list(text: str, option: str) -> tuple:
    try:
        return tuple(int(x) for x in text.split(","))
    except ValueError:
        raise ConfigError(f"'{text}' is not a comma-separated list of integers", field=option) from None


def _scheduled_compact(logs, output, cands: tuple, validation, budgets: tuple, cut, refine: int, slopes: bool, say):
    from ..stages.scheduled import identify_compact_scheduled

    res = identify_compact_scheduled(logs, output, validation=validation, poles=cands, states=budgets, f_min=cut,
                                     refine=refine, slopes=slopes, progress=say)
    m = res.model
    if res.table:
        echo("structure chosen on held-out logs: " + ", ".join(f"{n} poles/{s} states{' (' + t + ')' if t else ''}: "
                                                              f"{100 * e:.2f} %" for n, s, e, t in res.table))
    echo(f"wrote {res.path}: {m.n_states} states, {m.info['modes']} modes ({m.info['moving_modes']} moving with the "
         "level), levels " + ", ".join(f"{lv:.4g}" for lv in m.levels) + f"; lines from {res.f_min:.3g} Hz"
         + (f" ({res.f_min_choice.reason})" if res.f_min_choice else ""))
    return res


def _number(text: str, option: str) -> float:
    try:
        x = float(text)
    except ValueError:
        x = float("nan")
    if not np.isfinite(x) or x < 0:
        raise ConfigError(f"must be a frequency ≥ 0 Hz or auto, got {text!r}", field=option)
    return x


@app.command()
def gimbal(logs: List[Path] = typer.Argument(..., help="Gimbal logs: voltage steps, constant-velocity runs "
                                                       "(omega_ref), pre-sliding drives; per axis."),
           output: Path = typer.Option(..., "-o", "--output", help="Gimbal model file to write.")) -> None:
    """Identify motor R, L, ke (= kt), inertia and LuGre friction per axis from gimbal logs.

    Example: apt-identify gimbal data/gimbal_*.npz -o gimbal.json
    """
    from ..identify.gimbal import identify_gimbal
    from ..io.logs import load_log
    from ..models.modelfile import save_gimbal_model

    refuse_overwrite(output, *logs)
    loaded = [load_log(p, min_samples=256) for p in logs]
    res = identify_gimbal(loaded, progress=progress_printer())
    fit = {ax: {"J": f.J, "motor": vars(f.motor), "friction": vars(f.friction), **f.report}
           for ax, f in res.axes.items()}
    fit["assumptions"] = ["kt = ke (SI units)", "IEy = IEz = IEx (azimuth gives J_az at the logged elevation only)"]
    fit["warnings"] = res.warnings
    path = save_gimbal_model(output, res.params, fit=fit, provenance={"logs": [str(p) for p in logs]})
    echo(f"wrote {path}")
    for ax, f in res.axes.items():
        echo(f"  {ax}: J {f.J:.5g} kg m^2, Lm {f.motor.Lm:.4g} H, Rm {f.motor.Rm:.4g} ohm, kt = ke {f.motor.ke:.4g}")
        fr = f.friction
        echo(f"      LuGre: sigma0 {fr.sigma0:.4g}, sigma1 {fr.sigma1:.4g}, sigma2 {fr.sigma2:.4g}, "
             f"Tc {fr.Tc:.4g}, Ts {fr.Ts:.4g}, ws {fr.ws:.4g}")
    for w in res.warnings:
        warn(w)


@app.command()
def inverse(model: Path = typer.Argument(..., help="Identified FSM model file (JSON, as apt-identify fsm writes)."),
            logs: List[Path] = typer.Argument(..., help="Large-amplitude SISO FSM logs for training."),
            output: Path = typer.Option(..., "-o", "--output", help="Inverse-hysteresis artefact (JSON)."),
            nh: Optional[int] = typer.Option(None, help="Regressor depth (default: chosen by LOO among 1, 2)."),
            regressor: Literal["path", "time"] = typer.Option("path", help="Lags along the input path or in time."),
            delta: Optional[float] = typer.Option(None, help="Path step between memory points (V)."),
            lag: int = typer.Option(10, help="Time-regressor lag (samples), with --regressor time."),
            gamma: Optional[float] = typer.Option(None, help="LS-SVM regularisation (default: LOO)."),
            sigma: Optional[float] = typer.Option(None, help="RBF width on standardised inputs (default: LOO)."),
            n_train: int = typer.Option(3000, help="Training samples drawn from the logs."),
            keep: int = typer.Option(300, help="Support vectors kept by pruning."),
            step: float = typer.Option(0.05, help="Fraction pruned per round."),
            max_error: Optional[float] = typer.Option(None, help="Stop pruning before the RMS error (V) exceeds this."),
            cutoff_hz: Optional[float] = typer.Option(None, help="Low-pass of the GL inversion (Hz)."),
            seed: int = typer.Option(0, help="Seed of the training subsample.")) -> None:
    """Train and prune the LS-SVM inverse hysteresis; check it against the model's hysteresis.

    Example: apt-identify inverse fsm.json data/fsm_sine_1hz_50V.npz data/fsm_sine_10hz_50V.npz -o inverse.json
    """
    from ..io.logs import load_log
    from ..errors import SynthesisError
    from ..lssvm.check import compensation_check, worsening_problem
    from ..lssvm.inverse_file import save_inverse
    from ..lssvm.training import train_inverse
    from ..models.modelfile import load_fsm_model

    refuse_overwrite(output, model, *logs)
    m = load_fsm_model(model)
    loaded = [load_log(p, min_samples=100) for p in logs]
    res = train_inverse(m, loaded, nh=nh, delta=delta, mode=regressor, lag=lag, gamma=gamma, sigma=sigma,
                        n_train=n_train, keep=keep, step=step, max_error=max_error, seed=seed,
                        cutoff_hz=cutoff_hz, progress=progress_printer())
    inv = res.inverse
    checks = compensation_check(inv, m.hysteresis[0]) if m.hysteresis else []
    problem = worsening_problem(checks)
    if problem:
        raise SynthesisError(problem)
    path = save_inverse(output, inv, {"model": str(model), "logs": [str(p) for p in logs]})
    echo(f"wrote {path}: {inv.model.n_support} support vectors, nh={res.nh}, "
         f"gamma={inv.model.gamma:g}, sigma={inv.model.sigma:g}, delta={inv.delta:.3g} V")
    echo(f"  LOO RMS {res.loo_rmse:.4g} V, training RMS {res.train_rmse:.4g} V on {res.n_train} samples")
    if checks:
        echo("  residual hysteresis against the model's Bouc-Wen (% of range, 40 V drive): before -> after")
        for c in checks:
            echo(f"    {c.name:<14} {c.before_pct:6.2f} -> {c.after_pct:5.2f}")


main = entry_point(app)


@app.command()
def frd(frf: Path = typer.Argument(..., help="Measured frequency response: CSV or NPZ/MAT with f (Hz) and re/im, "
                                             "mag/phase_deg, or G (nf,), (nf, p, m) or (p, m, nf)."),
        output: Path = typer.Option(..., "-o", "--output", help="FSM model file to write (linear part only)."),
        poles: Optional[int] = typer.Option(None, "--poles", help="Model order (default: chosen on held-out "
                                                                 "frequencies)."),
        max_order: int = typer.Option(12, "--max-order", help="Largest order tried."),
        json_out: bool = JSON) -> None:
    """A continuous linear model from a measured FRF (a network analyser's, or another tool's FRD).

    Example: apt-identify frd analyser_export.csv -o fsm_linear.json
    """
    from ..identify.frd import fit_frd
    from ..io.frf_file import load_frf
    from ..models.fsm import FSMModel
    from ..models.modelfile import save_fsm_model

    set_json(json_out)
    refuse_overwrite(output, frf)
    f, G = load_frf(frf)
    fit = fit_frd((f, G), n_poles=poles, max_order=max_order)
    p, m = G.shape[1:]
    model = FSMModel(fit.model, (), inputs=tuple(f"u{j + 1}" for j in range(m)) if m > 1 else ("u",),
                     outputs=tuple(f"y{i + 1}" for i in range(p)) if p > 1 else ("y",),
                     fit={"source": "frd", "n_poles": fit.n_poles, "rms_rel_error": fit.rms_rel_error},
                     provenance={"frf": str(frf)})
    path = save_fsm_model(output, model)
    echo(f"wrote {path}: {fit.model.nstates} states ({fit.n_poles} poles per input), relative fit error "
         f"{fit.rms_rel_error:.3g} on {f.size} frequencies ({f[0]:.4g}-{f[-1]:.4g} Hz)")
    if fit.order_table:
        echo("  order: " + ", ".join(f"{n}: {e:.2e}" for n, _, e in fit.order_table) + " (held-out error)")
    result({"model": str(path), "states": fit.model.nstates, "n_poles": fit.n_poles,
            "rms_rel_error": fit.rms_rel_error, "order_table": [list(t) for t in fit.order_table]})
