"""Stage kinds of a fleet study: a unit drawn around a model, its commissioning logs, the fleet's controller."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from ..io.atomic import json_safe
from .kinds import stage_kind, stage_options
from .stage_io import artefact_path, gathered

__all__ = ["UNIT_OPTIONS", "LOGS_OPTIONS", "FLEET_OPTIONS"]

UNIT_OPTIONS = {"seed": "int", "mode_freq": "float", "damping": "float", "hysteresis": "float", "gain": "float"}
LOGS_OPTIONS = {"seed": "int", "noise": "float", "oversample": "int", "f1": "float", "intersample": "str"}
FLEET_OPTIONS = {"cover": "float", "eps": "float | None", "max_iter": "int", "design_scale": "float",
                 "reduce": "bool", "design_delay": "bool", "allow_unstable_digital": "bool", "method": "str"}


@stage_kind("fsm-unit", inputs=("source",), options=UNIT_OPTIONS)
def _stage_fsm_unit(recipe, st, done, out: Path, say, logs):
    """One unit of a fleet, drawn (seeded) around a built-in plant or a model file: the true plant."""
    from ..models.modelfile import BUILTIN_FSMS, load_fsm_or_builtin, save_fsm_model
    from ..sim.fleet import UnitSpread, draw_unit

    o = stage_options(st)
    src = st.spec["source"]
    if not isinstance(src, str):
        raise ConfigError("source must be paper-fsm, prototype-fsm or a model file", field=f"stages.{st.name}.source")
    base = load_fsm_or_builtin(src if src in BUILTIN_FSMS else recipe.resolve(src))
    seed = o.pop("seed", 0)
    spread = UnitSpread(**o)
    m = draw_unit(base, seed, spread)
    p = save_fsm_model(out / f"{st.name}.json", m)
    bw = m.hysteresis[0] if m.hysteresis else None
    return [p.name], json_safe({"seed": seed, "dc_gain": float(abs(complex(m.linear(0)))),
                                "bouc_wen": None if bw is None else {"alpha": bw.alpha, "beta": bw.beta,
                                                                     "gamma": bw.gamma}})


@stage_kind("generate-logs", inputs=("model",), options=LOGS_OPTIONS)
def _stage_generate_logs(recipe, st, done, out: Path, say, logs):
    """The commissioning campaign simulated on a (true) model: chirp, multisine and two large sines."""
    from ..io.logs import save_log
    from ..models.modelfile import load_fsm_model
    from ..sim.fsm_class import campaign_logs

    o = stage_options(st)
    m = load_fsm_model(artefact_path(done, st.spec["model"], out))
    noise = float(o.get("noise", 0.05))
    if not noise >= 0:
        raise ConfigError(f"noise must be >= 0 (µrad RMS), got {noise!r}", field=f"stages.{st.name}.options.noise")
    c = campaign_logs(m, seed=int(o.get("seed", 0)), noise=noise, fs=recipe.fs, oversample=int(o.get("oversample", 10)),
                      f1=float(o.get("f1", min(2000.0, 0.2 * recipe.fs))), intersample=str(o.get("intersample", "foh")))
    names = []
    for lg, tag in zip(c.train, ("chirp", "multisine", "sine_1hz", "sine_10hz")):
        names.append(save_log(out / f"{st.name}_{tag}.npz", lg).name)
    return names, {"logs": names, "noise_urad": noise}


@stage_kind("synth-fleet", inputs=("models",), optional=("weights",), options=FLEET_OPTIONS, gather=("models",))
def _stage_synth_fleet(recipe, st, done, out: Path, say, logs):
    """One μ controller for every unit of a sweep: the identified spread as the input uncertainty."""
    from ..stages.fleet import design_fleet_robust

    o = stage_options(st)
    entries = gathered(done[st.spec["models"]])
    ok = [e for e in entries if e["ok"] and e["main"]]
    if len(ok) < 2:
        raise ConfigError(f"{len(ok)} of {len(entries)} units were identified: a fleet needs two",
                          field=f"stages.{st.name}.models")
    w = st.spec.get("weights", "paper-sim")
    if isinstance(w, str) and w not in ("paper-sim", "paper-prototype"):
        w = recipe.resolve(w)
    r = design_fleet_robust([e["main"] for e in ok], out / f"{st.name}.json", weights=w, progress=say, fs=recipe.fs,
                            **o)
    keep = ("mu_peak", "gain_margin_db", "phase_margin_deg", "gain_margin_db_with_delay", "phase_margin_deg_with_delay",
            "order_full", "order_reduced", "fleet_units", "fleet_spread_peak", "fleet_cover", "fleet_wu")
    summary = {k: r.figures[k] for k in keep if k in r.figures} | {
        "kind": "mu", "nominal_trial": next(e["trial"] for e in ok if Path(e["main"]) == Path(r.figures["fleet_nominal"]))}
    return [r.path.name] + [Path(f).name for f in r.figure_paths], json_safe(summary)
