"""``apt-run``: run a YAML recipe from logs to headers (SPEC 7.3)."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import echo, entry_point, progress_printer

app = typer.Typer(help="Run a YAML recipe: every stage from logs to firmware headers, cached.",
                  add_completion=False, pretty_exceptions_enable=False)


@app.command()
def run(recipe: Path = typer.Argument(..., help="Recipe file (YAML)."),
        out: Path = typer.Option(..., "--out", help="Output directory for every artefact."),
        force: bool = typer.Option(False, help="Ignore the cache and rerun every stage."),
        check: bool = typer.Option(False, help="Only validate the recipe.")) -> None:
    """Run RECIPE, writing artefacts, manifest.json, report.md and results.json into --out."""
    from ..recipe import load_recipe, run_recipe

    if check:
        r = load_recipe(recipe)
        echo(f"{recipe}: valid, {len(r.stages)} stages")
        return
    run_recipe(recipe, out, progress=progress_printer(), force=force)
    echo(f"manifest: {(out / 'manifest.json').resolve()}")
    if (out / "report.md").is_file():
        echo(f"report: {(out / 'report.md').resolve()}")


main = entry_point(app)
