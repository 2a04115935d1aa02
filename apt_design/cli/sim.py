"""``apt-sim``: predict a model on a log, generate synthetic logs, check the paper's figures."""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

import typer

from ..paper import RIG_FS_HZ
from ..errors import ConfigError
from ..io.atomic import write_text_atomic
from ..io.logs import load_log, make_log, save_log
from ..signals import EXCITATIONS, GIMBAL_EXCITATIONS, VELOCITY_LEVELS
from .common import echo, entry_point, make_app, progress_printer, refuse_overwrite, warn

# The models and simulators load inside each command: they bring numpy, scipy and python-control (seconds on
# a busy machine), and paper-check must say its first line before that. This module itself loads light.

app = make_app("Simulate models: predict logs, generate synthetic rig logs, check the paper's figures.")

BUILTIN_PLANTS = {"paper-fsm": "the paper's simulation FSM (Sec. V-A)",
                  "prototype-fsm": "the prototype FSM as printed (Sec. VI-B)",
                  "paper-gimbal": "the paper's simulation gimbal (Sec. V-A)"}


@app.command()
def predict(model: Path = typer.Argument(..., help="FSM model file (JSON, as apt-identify fsm or scheduled writes), "
                                                   "or paper-fsm | prototype-fsm."),
            log: Path = typer.Argument(..., help="Log whose inputs drive the model."),
            output: Path = typer.Option(..., "-o", "--output", help="Output NPZ with t and y (or y1..yp)."),
            oversample: int = typer.Option(1, help="Internal rate multiple for the hysteresis path."),
            intersample: Optional[Literal["zoh", "foh", "bl"]] = typer.Option(
                None, help="How LOG's input moved between samples; default: LOG's metadata, else the model's."),
            force: bool = typer.Option(False, "--force", help="Go past the 2000-state limit on the model.")) -> None:
    """Simulate MODEL from rest on LOG's inputs; write t and the predicted outputs.

    Example: apt-sim predict fsm.json data/fsm_triangle_2hz_30V_holdout.npz -o predicted.npz
    """
    from ..identify.scheduled import SCHEDULED_SCHEMA, load_scheduled_model
    from ..identify.scheduled_compact import COMPACT_SCHEMA, load_compact_scheduled
    from ..models.modelfile import BUILTIN_FSMS, MAX_STATES, load_fsm_model, load_fsm_or_builtin, read_json
    from ..sim.predict import predict_log, prediction_warnings

    builtin = str(model) in BUILTIN_FSMS
    refuse_overwrite(output, *([log] if builtin else [model, log]))
    schema = None if builtin else read_json(model).get("schema")
    if schema in (SCHEDULED_SCHEMA, COMPACT_SCHEMA):  # a level-scheduled model (apt-identify scheduled)
        sm, d = (load_scheduled_model if schema == SCHEDULED_SCHEMA else load_compact_scheduled)(model)
        n_in = sm.D.shape[1] if schema == SCHEDULED_SCHEMA else sm.factors.D.shape[1]
        lg = load_log(log)
        if lg.u.shape[1] != n_in:
            raise ConfigError(f"log has {lg.u.shape[1]} inputs but the model has {n_in}", path=log, field="u")
        y = sm.simulate(lg)
        out = make_log(lg.t, y=y if y.shape[1] > 1 else y[:, 0],
                       meta={"device": "fsm", "predicted_by": str(model), "inputs_from": str(log)},
                       units={"t": "s", "y": d.get("units", {}).get("y", "urad")})
        save_log(output, out)
        echo(f"wrote {output} ({lg.n} samples, {y.shape[1]} output(s))")
        return
    m = load_fsm_or_builtin(model) if builtin else load_fsm_model(model, max_states=None if force else MAX_STATES)
    lg = load_log(log)
    for w in prediction_warnings(m):
        warn(w)
    pred = predict_log(m, lg, oversample=oversample, intersample=intersample)
    y = pred.y if m.noutputs > 1 else pred.y[:, 0]
    out = make_log(pred.t, y=y, meta={"device": "fsm", "predicted_by": str(model), "inputs_from": str(log)},
                   units={"t": "s", "y": m.units.get("y", "urad")})
    save_log(output, out)
    echo(f"wrote {output} ({lg.n} samples, {m.noutputs} output(s))")


def _plant(plant: str):
    from ..models.fsm import paper_prototype_fsm, paper_sim_fsm
    from ..models.gimbal import PAPER_GIMBAL
    from ..models.modelfile import FSM_SCHEMA, GIMBAL_SCHEMA, load_fsm_model, load_gimbal_model, read_json

    if plant == "paper-fsm":
        return "fsm", paper_sim_fsm()
    if plant == "prototype-fsm":
        return "fsm", paper_prototype_fsm()
    if plant == "paper-gimbal":
        return "gimbal", PAPER_GIMBAL
    p = Path(plant)
    if p.suffix.lower() == ".json":
        schema = read_json(p).get("schema")
        if schema == FSM_SCHEMA:
            return "fsm", load_fsm_model(p)
        if schema == GIMBAL_SCHEMA:
            return "gimbal", load_gimbal_model(p)
        raise ConfigError(f"schema '{schema}' is neither an FSM nor a gimbal model", path=p, field="schema")
    raise ConfigError(f"unknown plant '{plant}': give a model file or one of {', '.join(BUILTIN_PLANTS)}",
                      field="PLANT")


@app.command()
def generate(plant: str = typer.Argument(..., help="Model file, or paper-fsm | prototype-fsm | paper-gimbal."),
             excitation: str = typer.Option(..., "--excitation", "-e",
                                            help=f"FSM: {'|'.join(EXCITATIONS)}; gimbal also step|velocity."),
             output: Path = typer.Option(..., "-o", "--output", help="Log file to write (.csv, .npz, .mat)."),
             duration: float = typer.Option(2.0, help="Record length (s)."),
             fs: float = typer.Option(RIG_FS_HZ, help="Sample rate (Hz)."),
             amplitude: float = typer.Option(1.0, help="Input amplitude (V)."),
             freq: float = typer.Option(1.0, help="Frequency of sine/triangle/square (Hz)."),
             f0: float = typer.Option(1.0, help="Lower band edge of chirp/multisine (Hz)."),
             f1: float = typer.Option(500.0, help="Upper band edge of chirp/multisine/random (Hz)."),
             noise: float = typer.Option(0.0, help="FSM output noise standard deviation (µrad)."),
             periods: int = typer.Option(1, help="Periods of a multisine in the record."),
             seed: int = typer.Option(0, help="Seed of excitation phases and noise."),
             axis: Literal["az", "el"] = typer.Option("az", help="Gimbal axis."),
             levels: str = typer.Option(",".join(f"{v:g}" for v in VELOCITY_LEVELS),
                                        help="Gimbal velocity runs: rates (rad/s), comma separated."),
             intersample: Literal["foh", "zoh", "bl"] = typer.Option(
                 "foh", help="FSM: the input between samples: foh (straight lines), zoh (a DAC's staircase), bl "
                             "(smooth, the excitation evaluated finer); stated in the log."),
             delay: float = typer.Option(0.0, "--delay", min=0.0,
                                         help="FSM: an input-to-output delay in samples (a multiple of 1/64)."),
             offset_y: float = typer.Option(0.0, "--offset-y", help="FSM: a sensor offset on the output (µrad)."),
             drift_y: float = typer.Option(0.0, "--drift-y",
                                           help="FSM: a slow sensor drift's amplitude (µrad, 0.05 Hz, seeded phase)."),
             offset_u: float = typer.Option(0.0, "--offset-u", help="FSM: an input offset (V) the mirror sees and the "
                                                                    "log does not record."),
             force: bool = typer.Option(False, "--force", help="Go past the 20-million-sample limit on the record.")
             ) -> None:
    """Write a synthetic logged sweep of PLANT with sensor noise (reproducible from --seed).

    Example: apt-sim generate paper-fsm -e chirp -o chirp.npz --seed 1
    """
    from ..sim.generate import generate_fsm_log, generate_gimbal_log

    refuse_overwrite(output, plant if Path(plant).exists() else None)
    kind, obj = _plant(plant)
    exc_kw = {"freq": freq, "f0": f0, "f1": f1}
    if excitation == "multisine":
        exc_kw["periods"] = periods
    if kind == "fsm":
        if excitation not in EXCITATIONS:
            raise ConfigError(f"unknown FSM excitation '{excitation}' (choose from {', '.join(EXCITATIONS)})",
                              field="--excitation")
        log = generate_fsm_log(obj, excitation, duration=duration, fs=fs, amplitude=amplitude, noise=noise,
                               seed=seed, force=force, intersample=intersample, delay=delay / fs, offset_y=offset_y,
                               drift_y=drift_y, offset_u=offset_u, **exc_kw)
    else:
        if excitation not in GIMBAL_EXCITATIONS:
            raise ConfigError(f"unknown gimbal excitation '{excitation}' "
                              f"(choose from {', '.join(GIMBAL_EXCITATIONS)})", field="--excitation")
        try:
            rates = tuple(float(v) for v in levels.split(",") if v.strip())
        except ValueError:
            raise ConfigError(f"'{levels}' is not a comma-separated list of rates", field="--levels") from None
        log = generate_gimbal_log(obj, excitation, axis=axis, duration=duration, fs=fs, amplitude=amplitude,
                                  seed=seed, levels=rates, force=force, **exc_kw)
    log.meta["plant"] = plant
    save_log(output, log)
    echo(f"wrote {output}: {kind} {excitation}, {log.n} samples at {fs:g} Hz, seed {seed}")


@app.command("paper-check")
def paper_check_cmd(out: Path = typer.Option(Path("out/paper-check"), "--out", help="Report directory."),
                    data: Optional[Path] = typer.Option(None, help="Directory of shipped logs to predict.")) -> None:
    """Compute the foundation's figures on the paper's plants and write DIR/report.md.

    Example: apt-sim paper-check --out out/paper-check
    """
    from ..io.files import same_file

    if (Path(out).exists() and not Path(out).is_dir()) or (data is not None and same_file(out, data)):
        raise ConfigError("the report folder must be a folder of its own (not a file, not the data folder)",
                          path=out, field="--out")
    say = progress_printer()  # before matplotlib loads: the first line comes at once
    say("paper check: margins, steps and loops of the paper's plants" + (f", predictions of {data}" if data else ""))
    from ..report.figures import paper_check_figures
    from ..analysis.paper import paper_check, render_markdown

    pc = paper_check(data)
    say("figures")
    figs = paper_check_figures(pc, out, progress=say)
    report = write_text_atomic(out / "report.md", render_markdown(pc, figs))
    width = max(len(c.name) for c in pc.checks + pc.log_checks)
    echo(f"{'figure':<{width}}  {'apt-design':>11}  {'paper':>10}  unit")
    for c in pc.checks + pc.log_checks:
        ref = "–" if c.reference is None else f"{c.reference:.4g}"
        echo(f"{c.name:<{width}}  {c.value:>11.4g}  {ref:>10}  {c.unit}")
    echo(f"\nreport: {report.resolve()}")


main = entry_point(app)
