"""The ``summary`` stage: any result field of a sweep's per-trial stages as a distribution over trials.

``fields`` maps a label to ``stage.path.in.its.summary`` (``sim.gain_margin_db``,
``terminal.rms_urad.0``) or to ``{from, field, worse, budget}``. The stage writes ``NAME.json``
(every value with its trial and parameters, and each field's :class:`~apt_design.analysis.spread.Spread`),
``NAME.md`` (the table) and ``NAME.png`` (histograms and CDFs). Failed trials are counted and listed
with their errors; a trial that misses a budget is named.
"""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError
from ..io.atomic import json_safe, write_json_atomic, write_text_atomic
from .kinds import stage_kind, stage_options
from .stage_io import gathered

__all__ = ["summary_table", "parse_fields"]


def parse_fields(st) -> dict:
    """label → (stage, path, worse, budget), refused with the field named when malformed."""
    fields = st.spec["fields"]
    if not isinstance(fields, dict) or not fields:
        raise ConfigError("fields maps labels to stage.field (or {from, field, worse, budget})",
                          field=f"stages.{st.name}.fields")
    out = {}
    for label, f in fields.items():
        where = f"stages.{st.name}.fields.{label}"
        if isinstance(f, str) and "." in f:
            f = {"from": f.split(".", 1)[0], "field": f.split(".", 1)[1]}
        if not isinstance(f, dict) or not isinstance(f.get("field"), str) or set(f) - {"from", "field", "worse",
                                                                                       "budget"}:
            raise ConfigError("a field is stage.path or {from, field, worse, budget}", field=where)
        budget = f.get("budget")
        if budget is not None and (isinstance(budget, bool) or not isinstance(budget, (int, float))):
            raise ConfigError(f"budget must be a number, got {budget!r}", field=where)
        if f.get("worse", "high") not in ("high", "low"):
            raise ConfigError(f"worse must be high (an error) or low (a margin), got {f.get('worse')!r}", field=where)
        out[str(label)] = (f["from"], f["field"], f.get("worse", "high"), budget)
    return out


def _dig(obj, path: str):
    for part in path.split("."):
        if isinstance(obj, dict):
            obj = obj.get(part)
        elif isinstance(obj, list) and part.lstrip("-").isdigit() and -len(obj) <= int(part) < len(obj):
            obj = obj[int(part)]
        else:
            return None
    return obj


def summary_table(spreads: dict, n_trials: int, n_failed: int) -> list[str]:
    """The Markdown table of a summary (one row per field)."""
    L = [f"{n_trials} trials, {n_failed} failed.", "",
         "| figure | trials | median | 95th (bad side) | worst (trial) | budget | over budget |",
         "|---|---|---|---|---|---|---|"]
    for name, s in spreads.items():
        over = "" if s.budget is None else f"{len(s.over_budget)}" + (
            f": {', '.join(s.over_budget[:8])}{' …' if len(s.over_budget) > 8 else ''}" if s.over_budget else "")
        miss = f" (+{s.missing} none)" if s.missing else ""
        L.append(f"| {name.replace('|', '/')} | {s.n}{miss} | {s.median:.4g} | {s.p95:.4g} | {s.worst:.4g} ({s.worst_trial}) | "
                 f"{'' if s.budget is None else ('≤ ' if s.worse == 'high' else '≥ ') + format(s.budget, 'g')} | "
                 f"{over} |")
    return L


@stage_kind("summary", inputs=("fields",), options={"title": "str"}, gather=("fields",))
def _stage_summary(recipe, st, done, out: Path, say, logs):
    """Percentiles of result fields over a sweep's trials, a table and a figure."""
    from ..analysis.spread import spread
    from ..report.sweep_figures import distribution_figure  # matplotlib: loaded when a summary runs

    o = stage_options(st)
    fields = parse_fields(st)
    trials = [t.id for t in recipe.trials]
    columns, spreads, failed = {}, {}, {}
    for label, (src, path, worse, budget) in fields.items():
        entries = {e["trial"]: e for e in gathered(done[src])}
        failed |= {t: e["error"] for t, e in entries.items() if not e["ok"]}
        columns[label] = [_dig(entries[t]["summary"], path) if entries[t]["ok"] else None for t in trials]
        ok = [t for t in trials if entries[t]["ok"]]
        spreads[label] = spread([c for c, t in zip(columns[label], trials) if t in ok], ok, worse=worse,
                                budget=budget)
    say(f"  {len(fields)} figures over {len(trials)} trials ({len(failed)} failed)")
    title = o.get("title", st.name)
    table = summary_table(spreads, len(trials), len(failed))
    if failed:
        table += ["", "Failed trials:", ""] + [f"- {t}: {e}" for t, e in sorted(failed.items())]
    res = json_safe({"title": title, "trials": len(trials), "failed": len(failed),
                     "errors": [{"trial": t, "error": e} for t, e in sorted(failed.items())],
                     "fields": {k: spreads[k].as_dict() for k in fields},
                     "values": [{"trial": t.id, "params": t.params} | {k: columns[k][i] for k in fields}
                                for i, t in enumerate(recipe.trials)]})
    p = write_json_atomic(out / f"{st.name}.json", res)
    write_text_atomic(out / f"{st.name}.md", "\n".join([f"# {title}", ""] + table) + "\n")
    fig = distribution_figure(columns, spreads, out / f"{st.name}.png", title=title)
    return [p.name, f"{st.name}.md", fig.name], {k: res[k] for k in ("title", "trials", "failed", "errors",
                                                                        "fields")}
