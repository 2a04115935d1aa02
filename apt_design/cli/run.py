"""``apt-run``: run a YAML recipe from logs to headers (SPEC 7.3)."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import entry_point, not_built

app = typer.Typer(help="Run a YAML recipe: every stage from logs to firmware headers, cached.",
                  add_completion=False, pretty_exceptions_enable=False)


@app.command()
def run(recipe: Path = typer.Argument(..., help="Recipe file (YAML)."),
        out: Path = typer.Option(..., "--out", help="Output directory for every artefact.")) -> None:
    """Run RECIPE, writing artefacts, manifest.json, report.md and results.json into --out."""
    not_built("apt-run", 8)


main = entry_point(app)
