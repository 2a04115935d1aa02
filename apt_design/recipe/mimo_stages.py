"""Stage kinds of a multi-level MIMO mirror: the scheduled identification, the MIMO μ controller, its loops."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from ..io.atomic import json_safe
from .kinds import stage_kind, stage_options
from .stage_io import artefact_path

__all__ = ["SCHEDULED_OPTIONS", "MIMO_OPTIONS", "SIM_MIMO_OPTIONS"]

SCHEDULED_OPTIONS = {"form": "str", "poles": "", "states": "", "f_min_hz": "float | str", "refine": "int",
                     "level_slopes": "bool"}
MIMO_OPTIONS = {"bandwidth_hz": "float | str", "min_hz": "float | None", "max_hz": "float | None", "steps": "int",
                "peak_sensitivity": "float", "effort": "float", "rolloff": "float", "order": "int", "max_iter": "int"}
SIM_MIMO_OPTIONS = {"duration": "float", "allow_unstable": "bool"}


@stage_kind("identify-scheduled", inputs=("logs",), options=SCHEDULED_OPTIONS)
def _stage_identify_scheduled(recipe, st, done, out: Path, say, logs):
    """One model for every excitation level (apt-identify scheduled): ``form: compact`` (default; the structure
    chosen on the last log of each level) or ``per-input`` (the independent, larger form)."""
    o = stage_options(st)
    form = o.get("form", "compact")
    path = out / f"{st.name}.json"
    if form == "compact":
        from ..stages.scheduled import identify_compact_scheduled

        r = identify_compact_scheduled(logs, path, poles=o.get("poles"), states=o.get("states"),
                                       f_min=o.get("f_min_hz", "auto"), refine=int(o.get("refine", 40)),
                                       slopes=bool(o.get("level_slopes", True)), progress=say)
        m = r.model
        return [r.path.name], json_safe({"form": form, "states": m.n_states, "modes": m.info["modes"],
                                         "moving_modes": m.info["moving_modes"], "levels": list(m.levels),
                                         "structure_table": [list(x) for x in r.table], "per_log_nrmse": r.per_log,
                                         "f_min_hz": r.f_min,
                                         "f_min_reason": r.f_min_choice.reason if r.f_min_choice else "given",
                                         "pole_refinement": m.info.get("pole_refinement") or {}})
    if form == "per-input":
        from ..stages.scheduled import identify_per_input_scheduled

        poles = o.get("poles", 60)
        if not isinstance(poles, int) or isinstance(poles, bool) or poles < 2:
            raise ConfigError(f"poles must be an integer ≥ 2 for the per-input form, got {poles!r}",
                              field=f"stages.{st.name}.options.poles")
        r = identify_per_input_scheduled(logs, path, poles=poles, progress=say)
        m = r.model
        return [r.path.name], json_safe({"form": form, "states": m.at(m.levels[0]).nstates, "modes": m.n_modes,
                                         "levels": list(m.levels), "per_log_nrmse": r.per_log})
    raise ConfigError(f"form '{form}' is not compact or per-input", field=f"stages.{st.name}.options.form")


@stage_kind("synth-mimo", inputs=("model",), options=MIMO_OPTIONS)
def _stage_synth_mimo(recipe, st, done, out: Path, say, logs):
    """μ-synthesis of a p×p controller on a compact scheduled model, verified at every level."""
    from ..stages.mimo import design_mimo_controller

    o = stage_options(st)
    r = design_mimo_controller(artefact_path(done, st.spec["model"], out), out / f"{st.name}.json", progress=say, **o)
    return [r.path.name] + [Path(f).name for f in r.figure_paths], json_safe(r.figures)


@stage_kind("simulate-mimo", inputs=("controller", "models"), options=SIM_MIMO_OPTIONS)
def _stage_simulate_mimo(recipe, st, done, out: Path, say, logs):
    """The controller's digital loop on every level of each scheduled model: margins, coupling, steps."""
    from ..stages.mimo import plants_from_files, simulate_mimo

    o = stage_options(st)
    refs = st.spec["models"] if isinstance(st.spec["models"], list) else [st.spec["models"]]
    plants = plants_from_files([artefact_path(done, r, out) for r in refs])
    r = simulate_mimo(artefact_path(done, st.spec["controller"], out), plants, out, st.name, **o)
    if r.refusal:
        say(f"warning: {r.refusal} (reported because allow_unstable is set)")
    return [Path(f).name for f in r.figure_paths], json_safe({"loops": r.figures, "refusal": r.refusal})
