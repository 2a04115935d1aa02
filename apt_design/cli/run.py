"""``apt-run``: run a YAML recipe from logs to headers (docs/overview.md)."""

from __future__ import annotations

from pathlib import Path
from typing import Optional

import typer

from .common import (JSON, QUIET, VERBOSE, VERSION, echo, entry_point, progress_printer, result, set_json,
                     set_verbosity, single_command_app)

app = single_command_app("Run a YAML recipe: every stage from logs to firmware headers, cached.")


@app.command()
def run(recipe: Path = typer.Argument(..., help="Recipe file (YAML)."),
        out: Optional[str] = typer.Option(None, "--out", help="Output directory for every artefact (required "
                                                                "unless --check)."),
        force: bool = typer.Option(False, help="Ignore the cache and rerun every stage."),
        check: bool = typer.Option(False, help="Only validate the recipe (needs no --out)."),
        jobs: Optional[int] = typer.Option(None, "--jobs", "-j", min=1, help="A sweep's trials run in this many local "
                                           "processes (default: the core count; 1 runs them in this process)."),
        scheduler: Optional[str] = typer.Option(None, "--scheduler", help="tcp://HOST:PORT of a Dask distributed "
                                                "scheduler: a sweep's trials run on its workers (started with "
                                                "`dask scheduler` and `dask worker tcp://HOST:PORT`; they need the "
                                                "package and --out at the same path)."),
        version: bool = VERSION, quiet: bool = QUIET, verbose: bool = VERBOSE, json_out: bool = JSON) -> None:
    """Run RECIPE, writing artefacts, manifest.json, report.md, report.html and results.json into --out.

    Example: apt-run recipes/paper-simulation.yaml --out out/demo

    A recipe with a sweep section runs its per-trial stages once per trial (OUT/trials/<id>), in
    local processes (--jobs) or on a Dask cluster (--scheduler).
    """
    from ..errors import ConfigError
    from ..recipe import load_recipe, run_recipe
    from ..recipe.engine import check_out_dir

    set_verbosity(quiet, verbose)
    set_json(json_out)
    if check:
        r = load_recipe(recipe)
        trials = f", {len(r.trials)} trials" if r.sweep is not None else ""
        echo(f"{recipe}: valid, {len(r.stages)} stages{trials}")
        result({"recipe": str(recipe), "valid": True, "stages": [st.name for st in r.stages],
                "trials": len(r.trials)})
        return
    if jobs is not None and scheduler is not None:
        raise ConfigError("give --jobs (local processes) or --scheduler (a Dask cluster), not both", field="--jobs")
    if out is None:
        raise ConfigError("--out DIR is required to run a recipe (only --check runs without it)", field="--out")
    out = check_out_dir(out)  # before Path(""): an empty --out is not the current folder
    run_recipe(recipe, out, progress=progress_printer(), force=force, jobs=jobs, scheduler=scheduler)
    echo(f"manifest: {(out / 'manifest.json').resolve()}")
    if (out / "report.html").is_file():
        echo(f"report: {(out / 'report.html').resolve()} (self-contained; the same as Markdown in report.md)")
    elif (out / "report.md").is_file():
        echo(f"report: {(out / 'report.md').resolve()}")
    summary = {"manifest": str((out / "manifest.json").resolve())}
    if (out / "results.json").is_file():
        import json

        summary["report"] = str((out / "report.html").resolve())
        summary["results"] = json.loads((out / "results.json").read_text())
    result(summary)


main = entry_point(app)
