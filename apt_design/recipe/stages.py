"""What each recipe stage kind does: thin calls into the library, artefacts named after the stage."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import ConfigError, SynthesisError
from ..io.atomic import json_safe, write_json_atomic
from .kinds import REGISTRY, stage_kind, stage_options
from .stage_checks import (check_composite, check_export, check_inverse, check_pi, check_robust, check_simulate,
                           check_terminal)
from .stage_io import artefact_path, stage_law
from .terminal_stage import TERMINAL_OPTIONS, simulate_terminal_stage
from . import fleet_stages, mimo_stages, summary_stage  # noqa: F401  (their stage kinds register on import)

__all__ = ["run_stage", "REGISTRY"]

# each kind's options with the library function's annotation (tests/test_hostile_recipes.py checks they agree)
IDENTIFY_FSM_OPTIONS = {"n_poles": "int | None", "n_zeros": "int | None", "n_modes": "int | None", "hysteresis": "bool",
                        "structured": "bool | None", "max_order": "int", "refine": "bool", "weighting": "str",
                        "time_budget": "float", "compare_with": "str", "intersample": "str | None",
                        "trend": "int | None", "delay_samples": "float | str"}
INVERSE_OPTIONS = {"nh": "int | None", "delta": "float | None", "mode": "str", "lag": "int", "gamma": "float | None",
                   "sigma": "float | None", "n_train": "int", "keep": "int", "step": "float",
                   "max_error": "float | None", "seed": "int", "cutoff_hz": "float | None"}
PI_OPTIONS = {"method": "str", "phase_margin": "float", "crossover_hz": "float | None", "min_gm_db": "float", "delay_samples": "float",
              "relay": "float", "tau_c": "float | None", "kp": "float | None", "ki": "float | None"}
ROBUST_OPTIONS = {"method": "str", "eps": "float | None", "max_iter": "int", "design_scale": "float", "reduce": "bool",
                  "design_delay": "bool", "allow_unstable_digital": "bool", "target_gm": "float",
                  "target_pm": "float", "min_hz": "float | None", "max_hz": "float | None"}
CASCADE_OPTIONS = {"current_hz": "float", "separation": "float", "phase_margins": "", "delay_samples": "float",
                   "theta_el": "float", "limits": ""}
EXPORT_OPTIONS = {"format": "str | None", "name": "str | None", "method": "str", "prewarp_hz": "float | None", "precision": "str",
                  "realization": "str | None", "umin": "float", "umax": "float", "allow_unstable": "bool"}
COMPOSITE_TYPES = {"structure": "str", "inverse": "str | None", "shaping": "str", "speedup": "float", "real_speedup": "float",
                   "damping": "float", "u_limit": "", "range_urad": "float", "rate": "float | None",
                   "headroom": "float", "step_rate": "float", "blend_s": "float", "hold_s": "float | None"}
SIMULATE_OPTIONS = {"plant": "str", "label": "str", "duration": "float", "description": "str"}

TABLE2 = (("sine 5 Hz", "sine", dict(freq=5.0)), ("square 2 Hz", "square", dict(freq=2.0)),
          ("triangle 2 Hz", "triangle", dict(freq=2.0)), ("random 0-10 Hz", "random", dict(f1=10.0)))


def _compare_models(recipe, st, res, ref: str) -> dict:
    """The identified K·d·GL against a reference model's over the FRF's band, with the fit's own 1σ."""
    from ..models.modelfile import BUILTIN_FSMS, load_fsm_or_builtin
    from ..sim.fsm_class import kdgl

    if not isinstance(ref, str):
        raise ConfigError("compare_with must be paper-fsm, prototype-fsm or a model file",
                          field=f"stages.{st.name}.options.compare_with")
    m = load_fsm_or_builtin(ref if ref in BUILTIN_FSMS else recipe.resolve(ref))
    f = res.frf.f
    err = np.abs(kdgl(res.model, f) / kdgl(m, f) - 1)
    k = int(np.argmax(err))
    out = {"reference": ref, "f_lo_hz": float(f[0]), "f_hi_hz": float(f[-1]), "kdgl_max_err": float(err[k]),
           "kdgl_max_err_f_hz": float(f[k]), "kdgl_median_err": float(np.median(err)),
           "reference_states": int(m.linear.nstates)}
    if res.band is not None:
        rel = np.interp(np.log(f), np.log(res.band.f), res.band.rel)
        out["max_err_in_sigma"] = float(np.max(err / rel))
    return out


@stage_kind("identify-fsm", optional=("logs", "logs_from"), options=IDENTIFY_FSM_OPTIONS)
def _stage_identify_fsm(recipe, st, done, out: Path, say, logs):
    """An FSM model identified from log files (``logs``) or from the logs an earlier stage wrote (``logs_from``)."""
    from ..report.figures import identification_figures
    from ..identify.fsm import identify_fsm
    from ..models.modelfile import save_fsm_model

    if not logs:
        raise ConfigError("an identify-fsm stage needs 'logs' (files) or 'logs_from' (a generate-logs stage)",
                          field=f"stages.{st.name}")
    o = stage_options(st)
    ref = o.pop("compare_with", None)
    res = identify_fsm(logs, progress=say, **o)
    p = save_fsm_model(out / f"{st.name}.json", res.model)
    figs = identification_figures(res, logs, out / st.name)
    summary = {"form": res.linear_form, "per_log": res.per_log, "n_states": res.model.linear.nstates}
    if ref is not None:
        summary["comparison"] = _compare_models(recipe, st, res, ref)
    return [p.name, *(f.name for f in figs)], summary


@stage_kind("fsm-model", inputs=("source",), options=())
def _stage_fsm_model(recipe, st, done, out: Path, say, logs):
    """A given model: a built-in plant of the paper or a model file."""
    from ..models.modelfile import BUILTIN_FSMS, load_fsm_or_builtin, save_fsm_model

    src = st.spec["source"]
    if not isinstance(src, str):
        raise ConfigError("source must be paper-fsm, prototype-fsm or a model file", field=f"stages.{st.name}.source")
    m = load_fsm_or_builtin(src if src in BUILTIN_FSMS else recipe.resolve(src))
    p = save_fsm_model(out / f"{st.name}.json", m)
    return [p.name], {"source": src}


@stage_kind("identify-gimbal", inputs=("logs",), options=())
def _stage_identify_gimbal(recipe, st, done, out: Path, say, logs):
    from ..identify.gimbal import identify_gimbal
    from ..models.modelfile import save_gimbal_model

    res = identify_gimbal(logs, progress=say)
    p = save_gimbal_model(out / f"{st.name}.json", res.params, fit={"warnings": res.warnings})
    return [p.name], {"axes": {a: {"J": f.J} for a, f in res.axes.items()}}


@stage_kind("inverse", inputs=("logs", "model"), options=INVERSE_OPTIONS, check=check_inverse)
def _stage_inverse(recipe, st, done, out: Path, say, logs):
    from ..lssvm.check import compensation_check, worsening_problem
    from ..lssvm.inverse_file import save_inverse
    from ..lssvm.training import train_inverse
    from ..models.modelfile import load_fsm_model

    o = stage_options(st)
    m = load_fsm_model(artefact_path(done, st.spec["model"], out))
    res = train_inverse(m, logs, progress=say, **o)
    checks = compensation_check(res.inverse, m.hysteresis[0]) if m.hysteresis else []
    problem = worsening_problem(checks)
    if problem:
        raise SynthesisError(problem)
    p = save_inverse(out / f"{st.name}.json", res.inverse)
    comp = [vars(c) for c in checks]
    return [p.name], {"loo_rmse_V": res.loo_rmse, "compensation": comp}


@stage_kind("synth-pi", inputs=("model",), options=PI_OPTIONS, check=check_pi)
def _stage_synth_pi(recipe, st, done, out: Path, say, logs):
    from ..stages.pi import design_fsm_pi

    o = stage_options(st)
    r = design_fsm_pi(artefact_path(done, st.spec["model"], out), out / f"{st.name}.json", fs=recipe.fs, **o)
    return [r.path.name] + [f.name for f in r.figure_paths], {"kp": r.design.kp, "ki": r.design.ki,
                                                                     "kind": "pi"}


def _robust_stage(recipe, st, out: Path, say, done, mu: bool):
    from ..stages.robust import design_fsm_robust, targets_from_options

    o = stage_options(st)
    mu = bool(o.pop("mu", mu))
    tg = {k: o.pop(k) for k in ("target_gm", "target_pm", "min_hz", "max_hz") if k in o}
    if tg:
        o["targets"] = targets_from_options(tg.get("target_gm", 6.0), tg.get("target_pm", 45.0),
                                            tg.get("min_hz"), tg.get("max_hz"))
    w = st.spec.get("weights", "auto")
    if isinstance(w, str) and w not in ("auto", "paper-sim", "paper-prototype"):
        w = recipe.resolve(w)  # a weights file, relative to the recipe
    r = design_fsm_robust(artefact_path(done, st.spec["model"], out), out / f"{st.name}.json",
                          weights=w, progress=say, fs=recipe.fs, mu=mu, **o)
    arts = [r.path.name] + [f.name for f in r.figure_paths]
    keep = ("gamma", "mu_peak", "mu_history", "order_full", "order_reduced", "mu_peak_reduced", "gain_margin_db",
            "phase_margin_deg", "gain_margin_db_with_delay", "phase_margin_deg_with_delay", "design_scale",
            "design_delay", "design_bandwidth_hz", "weights")
    return arts, json_safe({k: r.figures[k] for k in keep if k in r.figures} | {"kind": "mu" if mu else "hinf"})


@stage_kind("synth-hinf", inputs=("model",), optional=("weights",), options={**ROBUST_OPTIONS, "mu": "bool"},
            check=check_robust)
def _stage_synth_hinf(recipe, st, done, out: Path, say, logs):
    """An H∞ controller on the FSM model (``mu: true`` is the same as a synth-mu stage)."""
    return _robust_stage(recipe, st, out, say, done, mu=False)


@stage_kind("synth-mu", inputs=("model",), optional=("weights",), options=ROBUST_OPTIONS, check=check_robust)
def _stage_synth_mu(recipe, st, done, out: Path, say, logs):
    """A μ-synthesis (D-K) controller on the FSM model."""
    return _robust_stage(recipe, st, out, say, done, mu=True)


@stage_kind("synth-cascade", inputs=("model",), options=CASCADE_OPTIONS)
def _stage_synth_cascade(recipe, st, done, out: Path, say, logs):
    from ..stages.cascade import design_gimbal_cascade

    o = stage_options(st)
    r = design_gimbal_cascade(artefact_path(done, st.spec["model"], out), out / f"{st.name}.json", fs=recipe.fs, **o)
    return [r.path.name] + [f.name for f in r.figure_paths], {
        "crossovers_hz": [ld.crossover_hz for ld in r.design.axes["el"].loops]}


@stage_kind("export", inputs=("artefact",), optional=("model",), options=EXPORT_OPTIONS, check=check_export)
def _stage_export(recipe, st, done, out: Path, say, logs):
    from ..stages.export import export_artefact

    o = stage_options(st)
    fmt = o.pop("format", None) or "c"
    out_p = out / f"{st.name}.{ {'c': 'h', 'mat': 'mat'}.get(fmt, 'json') }"
    model = artefact_path(done, st.spec["model"], out) if "model" in st.spec else None
    r = export_artefact(artefact_path(done, st.spec["artefact"], out), fs=recipe.fs, fmt=fmt,
                        name=o.pop("name", None), out=out_p, model=model, **o)
    return [r.path.name], {"warnings": list(r.warnings), "ops_per_sample": r.info.get("ops_per_sample")}


@stage_kind("composite", inputs=("controller", "model"), optional=("feedforward",), options=COMPOSITE_TYPES,
            check=check_composite)
def _stage_composite(recipe, st, done, out: Path, say, logs):
    from ..stages.composite import design_fsm_composite

    o = stage_options(st)
    ff = artefact_path(done, st.spec["feedforward"], out) if "feedforward" in st.spec else None
    r = design_fsm_composite(artefact_path(done, st.spec["model"], out), artefact_path(done, st.spec["controller"], out),
                             out / f"{st.name}.json", fs=recipe.fs, feedforward_path=ff, **o)
    law = r.design.law
    return [r.path.name], json_safe({"structure": law.structure, "inverse": law.inverse, **r.design.figures})


@stage_kind("simulate", inputs=("controller", "model"), optional=("feedforward", "truth"), options=SIMULATE_OPTIONS,
            check=check_simulate)
def _stage_simulate(recipe, st, done, out: Path, say, logs):
    return _simulate(recipe, st, done, out)


@stage_kind("simulate-terminal", inputs=("cascade", "controller", "model"),
            optional=("coupling_from", "feedforward", "truth"),
            options=TERMINAL_OPTIONS, check=check_terminal)
def _stage_simulate_terminal(recipe, st, done, out: Path, say, logs):
    return simulate_terminal_stage(recipe, st, done, out, say)


@stage_kind("report", optional=("controllers", "data", "simulations", "terminal", "summaries"), options={"paper": "str", "recommend": "str"})
def _stage_report(recipe, st, done, out: Path, say, logs):
    from .report import write_report

    o = stage_options(st)
    return write_report(recipe, st, done, out, paper=o.get("paper", "simulation"), recommend=o.get("recommend"))


def run_stage(recipe, st, done, out: Path, say):
    """Run one stage: its logs loaded, then the runner of its kind (:data:`REGISTRY`)."""
    from ..io.logs import load_log

    kind = REGISTRY.get(st.kind)
    if kind is None:
        raise ConfigError(f"unknown kind '{st.kind}'", field=f"stages.{st.name}.kind")
    logs = [load_log(recipe.resolve(p), min_samples=256) for p in st.spec.get("logs", [])]
    if "logs_from" in st.spec:  # the logs an earlier stage wrote (a generate-logs stage: a unit's campaign)
        src = done[st.spec["logs_from"]]
        folder = artefact_path(done, st.spec["logs_from"], out).parent
        logs += [load_log(folder / a, min_samples=256) for a in src.get("artefacts", {}) if a.endswith(".npz")]
    return kind.run(recipe, st, done, out, say, logs)


def _sim_runner(recipe, st, done, out, plant, k_dc: float, t):
    """The simulate stage's controller: (kind, continuous feedback, LS-SVM inverse or None, run(r))."""
    from ..export.discretize import discretize_as_exported
    from ..lssvm.inverse_file import load_inverse
    from ..sim.closed_loop import simulate_fsm_loop
    from ..sim.composite import simulate_composite
    from ..synth.controller_file import load_controller

    cpath = artefact_path(done, st.spec["controller"], out)
    got = stage_law(st, done, out)
    if got is not None:  # a whole composite law: feedforward, reference model, limits
        law, extra = got
        if "feedback_continuous" not in extra:
            raise ConfigError("the composite law file has no feedback_continuous (needed for the margins)", path=cpath)
        return (f"composite ({law.structure}, {law.inverse} inverse)", extra["feedback_continuous"], law.lssvm,
                lambda r: simulate_composite(plant, law, t, r))
    ctrl = load_controller(cpath)
    kd = discretize_as_exported(ctrl.K, recipe.fs, ctrl.is_pi, ctrl.figures.get("crossover_hz"))
    inv = load_inverse(artefact_path(done, st.spec["feedforward"], out)) if "feedforward" in st.spec else None

    def run(r):
        ff = inv.run(r / k_dc) if inv is not None else None  # desired hysteresis output for the reference
        return simulate_fsm_loop(plant, kd, t, r, u_ff=ff)

    return ctrl.kind, ctrl.K, inv, run


def _simulate(recipe, st, done, out):
    import control  # here, not at the top: reading a recipe stays fast (its first line within a second)

    from ..analysis.margins import LOOP_DELAY_SAMPLES, loop_delay, loop_margins, step_metrics
    from ..models.fsm import paper_prototype_fsm, paper_sim_fsm
    from ..models.modelfile import load_fsm_model
    from ..sim.excitation import excitation, pointing_reference, scanning_reference

    o = stage_options(st)
    model = load_fsm_model(artefact_path(done, st.spec["model"], out))
    which = o.get("plant", "model")  # the recipe's identified model unless the recipe names another plant
    plants = {"paper-fsm": paper_sim_fsm, "prototype-fsm": paper_prototype_fsm, "model": lambda: model}
    if "truth" in st.spec:  # a true plant from an earlier stage (a fleet's unit): simulated, and its margins
        if "plant" in o:
            raise ConfigError("give the plant as 'truth' (a stage) or options.plant, not both",
                              field=f"stages.{st.name}.truth")
        which, truth = st.spec["truth"], load_fsm_model(artefact_path(done, st.spec["truth"], out))
        plants = {which: lambda: truth}
    if which not in plants:
        raise ConfigError(f"plant '{which}' is not one of {', '.join(plants)}", field=f"stages.{st.name}.options.plant")
    plant = plants[which]()
    k_dc = float(np.real(complex(model.linear(0))))
    fs = recipe.fs
    t = np.arange(int(float(o.get("duration", 2.0)) * fs)) / fs
    kind, K, inv, run = _sim_runner(recipe, st, done, out, plant, k_dc, t)

    step = run(np.where(t >= 0.01, 100.0, 0.0))
    m = t >= 0.01
    sm = step_metrics(t[m] - 0.01, step.y[m], final_value=100.0)
    on = plant if "truth" in st.spec else model  # the margins of the loop on the true unit when there is one
    L = control.series(control.ss(K), on.plant(), loop_delay(fs))
    mg = loop_margins(L)
    scan = run(scanning_reference(t))
    point = run(pointing_reference(t))
    table2 = {name: run(excitation(kind, t, 100.0, seed=3, **kw)).rms_error(0.5) for name, kind, kw in TABLE2}
    res = {"label": o.get("label", st.name), "description": o.get("description", ""),
           "controller": kind, "feedforward": inv is not None or kind.startswith("composite ("),
           "plant": which, "gain_margin_db": mg.gain_margin_db,
           "phase_margin_deg": mg.phase_margin_deg, "rise_time_s": sm.rise_time_s, "overshoot_pct": sm.overshoot_pct,
           "settling_time_s": sm.settling_time_s, "peak_u_V": float(np.max(np.abs(step.u))),
           "scanning_rms_urad": scan.rms_error(0.5), "pointing_rms_urad": point.rms_error(0.5),
           "table2_rms_urad": table2}
    res = json_safe(res)  # non-finite figures (an infinite margin, a rise time never reached) become null
    p = write_json_atomic(out / f"{st.name}.json", res)
    from ..report.figures import loop_figure
    from ..io.atomic import atomic_path

    with atomic_path(out / f"{st.name}_runs.npz", suffix=".npz") as tmp:
        with open(tmp, "wb") as fh:
            np.savez_compressed(fh, t=t, step_y=step.y, step_u=step.u, scan_e=scan.r - scan.y,
                                point_e=point.r - point.y)
    arts = [p.name, f"{st.name}_runs.npz"]
    said = "the 1.5-sample delay" + (f" and the model's {model.delay * 1e6:.3g} µs input delay" if model.delay else "")
    loop_figure(model.plant(), control.ss(K), LOOP_DELAY_SAMPLES / fs,
                out / f"{st.name}_loop.png", title=f"{res['label']}: loop d·GL·K with {said}")
    arts.append(f"{st.name}_loop.png")
    if inv is not None and plant.hysteresis:
        from ..report.robust_figures import compensation_figure

        ratio = float(np.real(complex(plant.linear(0)))) / k_dc  # the true plant's normalisation vs the model's
        compensation_figure(inv, plant.hysteresis[0], out / f"{st.name}_compensation.png", gain_ratio=ratio)
        arts.append(f"{st.name}_compensation.png")
    return arts, res
