"""A sweep run: the run's own stages here, the per-trial stages as one task per trial on an executor.

Stages run in recipe order. Consecutive per-trial stages form a phase: one task per trial runs them
in ``OUT/trials/<id>`` (:func:`apt_design.recipe.trials.run_trial`), on local processes or a Dask
cluster (:func:`apt_design.recipe.executors.map_tasks`). The stages that run once read, for a
per-trial stage, every trial's record (a gathering stage such as ``summary``). A trial that fails is
kept with its error: its later stages are skipped and every summary counts it.
"""

from __future__ import annotations

import hashlib
import json
import time
from dataclasses import replace
from pathlib import Path

from ..errors import ConfigError
from ..io.atomic import write_json_atomic
from .executors import check_scheduler, default_jobs, map_tasks
from .loader import Recipe
from .stage_loop import CACHE_NAME, read_cache, run_cached
from .trials import TRIALS_DIR, TrialTask, run_trial

__all__ = ["run_sweep"]


def _absolute(rec: dict, out: Path) -> dict:
    return rec | ({"main": str(out / rec["main"])} if rec.get("main") else {})


def _fmt_s(s: float) -> str:
    return f"{s:.0f} s" if s < 120 else f"{s / 60:.1f} min"


class _Phase:
    """Progress of one phase: a line per finished trial with the count and the time left."""

    def __init__(self, say, n: int):
        self.say, self.n, self.count, self.t0 = say, n, 0, time.perf_counter()

    def __call__(self, i: int, r: dict) -> None:
        self.count += 1
        el = time.perf_counter() - self.t0
        eta = el / self.count * (self.n - self.count)
        what = "ok" if r["ok"] else f"FAILED at {r['failed_stage']}: {r['error']}"
        self.say(f"trial {self.count}/{self.n} {r['trial']} {what} ({r['seconds']:.1f} s); "
                 f"{'ETA ' + _fmt_s(eta) if self.count < self.n else 'phase done in ' + _fmt_s(el)}")


def run_sweep(recipe: Recipe, out: Path, say, *, force: bool = False, jobs: int | None = None,
              scheduler: str | None = None) -> tuple[dict, dict]:
    """Run a recipe with a sweep into ``out`` (already locked); returns (the stages' records, the manifest's
    ``sweep`` entry)."""
    out_abs = Path(out).resolve()
    recipe = replace(recipe, path=recipe.path.resolve())  # workers may run elsewhere: every path absolute
    cache_p = Path(out) / CACHE_NAME
    cache = read_cache(cache_p, say) if cache_p.is_file() and not force else {}
    done: dict = {}
    per = {t.id: {} for t in recipe.trials}
    failed: dict = {}
    phase: list = []
    n_once = sum(not st.per_trial for st in recipe.stages)
    if scheduler:  # before anything runs: an unreachable cluster is one line, not a half-done sweep
        n_workers = check_scheduler(scheduler)
    where = f"the Dask cluster at {scheduler} ({n_workers} workers now)" if scheduler else (
        f"{min(jobs or default_jobs(), len(recipe.trials))} local process(es)")
    say(f"sweep: {len(recipe.trials)} trials, on {where}")
    k = 0
    for st in recipe.stages + (None,):
        if st is not None and st.per_trial:
            phase.append(st.name)
            continue
        if phase:
            _run_phase(recipe, out_abs, phase, done, per, failed, say, force=force, jobs=jobs, scheduler=scheduler)
            phase = []
        if st is None:
            break
        k += 1
        done[st.name] = run_cached(recipe, st, done, Path(out), cache, say, f"[{k}/{n_once}]")
        write_json_atomic(cache_p, cache)
    extra = {"sweep": {"trials": len(recipe.trials), "failed": len(failed), "jobs": None if scheduler else jobs,
                       "scheduler": scheduler,
                       "results": [{"trial": t.id, "params": t.params, "ok": t.id not in failed,
                                    "error": failed.get(t.id)} for t in recipe.trials]}}
    return done, extra


def _run_phase(recipe, out_abs: Path, names: list, done: dict, per: dict, failed: dict, say, *, force, jobs,
               scheduler) -> None:
    once = {n: _absolute(r, out_abs) for n, r in done.items() if "trials" not in r}
    todo = [t for t in recipe.trials if t.id not in failed]
    say(f"per trial: {', '.join(names)} ({len(todo)} trials" +
        (f"; {len(failed)} skipped, failed earlier)" if failed else ")"))
    slim = replace(recipe, trials=())  # each task carries its own trial, not the list of all of them
    tasks = [TrialTask(slim, str(out_abs), t, tuple(names), once | per[t.id], force) for t in todo]

    def lost(i, exc):  # the task itself failed (a worker died too often, the cluster went away)
        return {"trial": todo[i].id, "ok": False, "error": f"the task failed: {type(exc).__name__}: {exc}",
                "failed_stage": names[0], "records": {}, "seconds": 0.0}

    for r in map_tasks(run_trial, tasks, jobs=jobs, scheduler=scheduler, on_result=_Phase(say, len(tasks)),
                       on_error=lost):
        per[r["trial"]].update(r["records"])
        if not r["ok"]:
            failed[r["trial"]] = r["error"] if r["error"].startswith("stage '") else (
                f"stage '{r['failed_stage']}': {r['error']}")
    for name in names:
        done[name] = _gather(recipe, name, per, failed, out_abs)
    if scheduler:
        _check_shared(done, names, out_abs, scheduler)


def _check_shared(done: dict, names: list, out_abs: Path, scheduler: str) -> None:
    """The workers' artefacts must be where this process reads them: --out is a folder they share."""
    for name in names:
        for e in done[name]["trials"]:
            if e["ok"] and e["main"] and not Path(e["main"]).is_file():
                raise ConfigError(f"trial {e['trial']}'s {name} artefact {e['main']} was written by a worker of "
                                  f"{scheduler} but is not on this machine: --out must be a folder the workers share, "
                                  "at the same path", path=out_abs, field="--out")


def _gather(recipe, name: str, per: dict, failed: dict, out_abs: Path) -> dict:
    entries, arts, h = [], {}, hashlib.sha256()
    for t in recipe.trials:
        rec = per[t.id].get(name)
        h.update(json.dumps([t.id, rec["hash"] if rec else failed.get(t.id)], default=str).encode())
        tdir = out_abs / TRIALS_DIR / t.id
        if rec:
            arts |= {f"{TRIALS_DIR}/{t.id}/{a}": s for a, s in rec.get("artefacts", {}).items()}
        entries.append({"trial": t.id, "params": t.params, "ok": rec is not None,
                        "error": None if rec else failed.get(t.id, "not run"),
                        "main": str(tdir / rec["main"]) if rec and rec.get("main") else None,
                        "summary": rec.get("summary") if rec else None})
    kind = next(st.kind for st in recipe.stages if st.name == name)
    return {"hash": h.hexdigest(), "kind": kind, "artefacts": arts, "main": None, "trials": entries,
            "summary": {"trials": len(entries), "failed": sum(not e["ok"] for e in entries)}}
