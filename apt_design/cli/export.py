"""``apt-export``: controller files to discrete JSON and C99 headers (SPEC 7.4)."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import entry_point, make_app, not_built

app = typer.Typer(help="Export a controller file as a discrete JSON system or a C99 header.",
                  add_completion=False, pretty_exceptions_enable=False)


@app.command()
def export(controller: Path = typer.Argument(..., help="Controller file (JSON)."),
           fs: float = typer.Option(..., "--fs", help="Sample rate (Hz)."),
           format: str = typer.Option("c", "--format", help="c or json."),
           name: str = typer.Option("ctrl", "--name", help="C identifier prefix."),
           output: Path = typer.Option(..., "-o", "--output")) -> None:
    """Discretise CONTROLLER at --fs and write it as C or JSON."""
    not_built("apt-export", 7)


main = entry_point(app)
