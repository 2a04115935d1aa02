"""One trial of a sweep: its per-trial stages run in ``OUT/trials/<id>`` with that folder's own cache.

:func:`run_trial` is what an executor sends to a worker (a local process or a Dask worker): a
picklable task in, a plain dict out. A stage that fails is recorded with its error (the trial's
later stages are not run); nothing is dropped. Run twice (a resumed sweep, or a task rerun after
its worker died), a trial finds its finished stages in its cache and redoes only the rest.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from pathlib import Path

from ..errors import AptError
from ..io.atomic import write_json_atomic
from ..threads import blas_limited
from .loader import Recipe
from .stage_loop import CACHE_NAME, read_cache, run_cached
from .sweep import Trial

__all__ = ["TrialTask", "run_trial", "trial_dir", "TRIALS_DIR"]

TRIALS_DIR = "trials"


@dataclass(frozen=True)
class TrialTask:
    """What a worker needs: the recipe (absolute path), the run's folder (absolute), the trial, the names
    of the stages of this phase, the records they may read (``done``: the run's stages with absolute
    ``main`` paths and this trial's earlier stages), and whether to ignore the cache."""

    recipe: Recipe
    out: str
    trial: Trial
    stages: tuple
    done: dict
    force: bool = False


def trial_dir(out, trial: Trial) -> Path:
    """The folder of a trial's artefacts and cache."""
    return Path(out) / TRIALS_DIR / trial.id


@blas_limited  # one BLAS thread per trial on every executor: two trials on two cores, not four threads
def run_trial(task: TrialTask) -> dict:
    """Run the phase's stages for one trial; returns ``{"trial", "ok", "error", "failed_stage", "records",
    "seconds"}`` (records: stage name → cache record, artefacts relative to the trial's folder)."""
    t0 = time.perf_counter()
    out = trial_dir(task.out, task.trial)
    out.mkdir(parents=True, exist_ok=True)
    log = out / "progress.log"
    cache_p = out / CACHE_NAME

    def say(msg: str) -> None:
        with open(log, "a", encoding="utf-8") as fh:
            fh.write(msg.rstrip() + "\n")

    cache = read_cache(cache_p, say) if cache_p.is_file() and not task.force else {}
    done = dict(task.done)
    records, by_name = {}, {st.name: st for st in task.recipe.stages}
    for i, name in enumerate(task.stages, 1):
        st = by_name[name].for_trial(task.trial)
        try:
            rec = run_cached(task.recipe, st, done, out, cache, say, f"[{task.trial.id} {i}/{len(task.stages)}]")
        except AptError as exc:  # the recipe's own path is the run's: the message names the stage and line
            return _failed(task, records, name, exc.message if exc.path == str(task.recipe.path) else str(exc), t0)
        except Exception as exc:  # recorded with the trial, never silently dropped
            return _failed(task, records, name, f"internal error: {type(exc).__name__}: {exc}", t0)
        write_json_atomic(cache_p, cache)
        done[name] = records[name] = rec
    return {"trial": task.trial.id, "ok": True, "error": None, "failed_stage": None, "records": records,
            "seconds": time.perf_counter() - t0}


def _failed(task, records, name, msg, t0) -> dict:
    return {"trial": task.trial.id, "ok": False, "error": msg, "failed_stage": name, "records": records,
            "seconds": time.perf_counter() - t0}
