"""The compact level-scheduled identification as a stage: logs in, structure chosen on held-out logs, model file out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..errors import ConfigError, SynthesisError
from ..identify.scatter import FMinChoice, choose_f_min
from ..identify.scheduled import (LevelScheduledModel, fit_level_scheduled, group_by_level, save_scheduled_model,
                                  select_level_scheduled)
from ..identify.scheduled_compact import (CompactScheduledModel, fit_compact_scheduled, nrmse_periodic,
                                          save_compact_scheduled, select_compact_scheduled)
from ..io.logs import Log, load_log

__all__ = ["CompactIdentification", "PerInputIdentification", "held_out_split", "identify_compact_scheduled",
           "identify_per_input_scheduled", "check_finite_scores"]


@dataclass(frozen=True)
class CompactIdentification:
    """The model, its file, the structure table ``(poles, states, validation NRMSE, error)``, per-log NRMSE, and
    the low-frequency cut (``f_min``, Hz) with, where it was chosen from the logs, the choice."""

    model: CompactScheduledModel
    path: Path
    table: tuple
    per_log: dict
    f_min: float = 0.0
    f_min_choice: FMinChoice | None = None


@dataclass(frozen=True)
class PerInputIdentification:
    """The per-input scheduled model, its file, its poles, the order table ``(poles, validation NRMSE, error)``
    (empty when the order was given) and per-log NRMSE."""

    model: LevelScheduledModel
    path: Path
    poles: int
    table: tuple
    per_log: dict


def held_out_split(logs: Sequence) -> tuple[list, list]:
    """(fit, validation): the last log of each level held out (levels with one log stay in the fit)."""
    groups = group_by_level(logs)
    val = [g[-1] for g in groups.values() if len(g) > 1]
    fit = [lg for g in groups.values() for lg in (g[:-1] if len(g) > 1 else g)]
    return fit, val


def _choice_split(loaded: list, validation) -> tuple[list, list]:
    """(fit, held-out) logs of a structure or order choice: every log and the ``validation`` files when given,
    else :func:`held_out_split`."""
    fit_set, val = ((loaded, [load_log(p, min_samples=256) for p in validation]) if validation
                    else held_out_split(loaded))
    if not val:
        raise ConfigError("choosing the structure needs held-out logs: give two or more logs per level or "
                          "--validation", field="logs")
    return fit_set, val


def identify_compact_scheduled(log_paths, out_path, *, validation=None, poles=None, states=None,
                               f_min: float | str = "auto", refine: int = 40, slopes: bool = True,
                               progress: Callable[[str], None] | None = None) -> CompactIdentification:
    """Fit the compact scheduled model of :mod:`apt_design.identify.scheduled_compact` and write it.

    The structure (``poles`` × ``states``, either fixed by a single value or chosen from a list) is chosen
    by the simulation error on ``validation`` logs (default: the last log of each level) with a fit on the
    others; the chosen structure is then refitted on every log. FRF lines below ``f_min`` (Hz) are left out;
    ``"auto"`` (default) chooses it from the scatter between the realizations
    (:func:`~apt_design.identify.scatter.choose_f_min`). ``refine`` (evaluations, default 40; 0 for the vector
    fits' poles) and ``slopes`` (default on) are
    :func:`~apt_design.identify.scheduled_compact.fit_compact_scheduled`'s; where the held-out logs choose a
    refined schedule, its poles are kept and the factors refitted on every log.

    Examples
    --------
    ``identify_compact_scheduled(sorted(Path("logs").glob("train_*.npz")), "cubespec.json")``
    """
    loaded = [p if isinstance(p, Log) else load_log(p, min_samples=256) for p in log_paths]
    if not loaded:
        raise ConfigError("no logs given", field="logs")
    poles = (32, 40) if poles is None else tuple(poles) if isinstance(poles, (list, tuple)) else (int(poles),)
    states = (40, 60) if states is None else tuple(states) if isinstance(states, (list, tuple)) else (int(states),)
    choice = None
    if isinstance(f_min, str):
        if f_min.strip().lower() != "auto":
            raise ConfigError(f"must be a frequency in Hz or auto, got {f_min!r}", field="f_min")
        choice = choose_f_min(loaded)
        f_min = choice.f_min
        if progress:
            progress(choice.summary())
    if not (np.isfinite(f_min) and f_min >= 0):
        raise ConfigError(f"must be a frequency ≥ 0 Hz or auto, got {f_min!r}", field="f_min")
    cut = {"f_min": float(f_min), "f_min_choice": choice}
    table: tuple = ()
    if len(poles) * len(states) > 1:
        fit_set, val = _choice_split(loaded, validation)
        (n_p, n_s, _, chosen), rows = select_compact_scheduled(fit_set, val, poles, states, progress=progress, f_min=f_min,
                                                       refine=refine, slopes=slopes)
        table = tuple(rows)
        if chosen.info.get("pole_refinement"):  # the poles the held-out logs validated, factors fitted on every log
            schedule = (chosen.s0, chosen.c, chosen.c == 0, chosen.info["reference_level"],
                        chosen.info["pole_refinement"])
            model = fit_compact_scheduled(loaded, n_p, n_s, progress=progress, f_min=f_min, schedule=schedule,
                                          slopes=slopes)
            return _written(model, loaded, log_paths, out_path, table, cut)
        refine = 0  # the held-out logs preferred the plain schedule
    else:
        n_p, n_s = poles[0], states[0]
    model = fit_compact_scheduled(loaded, n_p, n_s, progress=progress, f_min=f_min, refine=refine, slopes=slopes)
    return _written(model, loaded, log_paths, out_path, table, cut)


def _written(model, loaded, log_paths, out_path, table, cut: dict) -> CompactIdentification:
    """Write the model with its provenance; the result with the NRMSE of every log."""
    lg0 = loaded[0]
    with np.errstate(all="ignore"):
        per_log = {lg.name: nrmse_periodic(lg, model.simulate(lg)) for lg in loaded}
    check_finite_scores(per_log)
    path = save_compact_scheduled(out_path, model, lg0.input_names, lg0.output_names,
                                  {"t": "s", "u": "V", "y": lg0.units.get("y", "urad")},
                                  {"logs": [str(getattr(p, "path", p)) for p in log_paths],
                                   "structure_table": [list(r) for r in table], "f_min_hz": cut["f_min"],
                                   "f_min_reason": cut["f_min_choice"].reason if cut["f_min_choice"] else "given"})
    return CompactIdentification(model, Path(path), table, per_log, **cut)


def check_finite_scores(per_log: dict) -> None:
    """Refuse a model whose simulation error on a log is not a number (nothing is written)."""
    bad = [name for name, e in per_log.items() if not np.isfinite(e)]
    if bad:
        raise SynthesisError(f"the fitted model's simulation error is not a number on {len(bad)} log(s) (first: "
                             f"{bad[0]}): the logs are not periodic multisines at two or more levels, or the fit "
                             "diverged; nothing written")


def identify_per_input_scheduled(log_paths, out_path, *, poles: int | None = None, candidates=(40, 50, 60, 80),
                                 validation=None, progress: Callable[[str], None] | None = None
                                 ) -> PerInputIdentification:
    """Fit the per-input level-scheduled form (:func:`~apt_design.identify.scheduled.fit_level_scheduled`:
    m states per pole, the larger, independent model) and write it.

    The order, unless given, is chosen from ``candidates`` by the simulation error on ``validation`` logs
    (default: the last log of each level) with a fit on the others, then refitted on every log.

    Examples
    --------
    ``identify_per_input_scheduled(sorted(Path("logs").glob("train_*.npz")), "independent.json", poles=60)``
    """
    loaded = [p if isinstance(p, Log) else load_log(p, min_samples=256) for p in log_paths]
    if not loaded:
        raise ConfigError("no logs given", field="logs")
    table: tuple = ()
    if poles is None:
        fit_set, val = _choice_split(loaded, validation)
        with np.errstate(all="ignore"):
            (poles, e, _), rows = select_level_scheduled(fit_set, val, tuple(candidates), progress=progress)
        check_finite_scores({f"the held-out logs at order {poles}": e})
        table = tuple(rows)
    if isinstance(poles, bool) or not isinstance(poles, (int, np.integer)) or poles < 2:
        raise ConfigError(f"poles must be an integer ≥ 2 for the per-input form, got {poles!r}", field="poles")
    with np.errstate(all="ignore"):
        model = fit_level_scheduled(loaded, int(poles), progress=progress)
        per_log = {lg.name: nrmse_periodic(lg, model.simulate(lg)) for lg in loaded}
    check_finite_scores(per_log)
    lg0 = loaded[0]
    path = save_scheduled_model(out_path, model, lg0.input_names, lg0.output_names,
                                {"t": "s", "u": "V", "y": lg0.units.get("y", "urad")},
                                {"logs": [str(getattr(p, "path", p)) for p in log_paths]})
    return PerInputIdentification(model, Path(path), int(poles), table, per_log)
