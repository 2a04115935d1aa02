"""``apt-synth``: controllers from model files (SPEC 7.4)."""

from __future__ import annotations

from pathlib import Path

import typer

from .common import entry_point, make_app, not_built

app = make_app("Synthesise controllers: PI baselines, gimbal cascade, H-infinity, mu (D-K).")


@app.command()
def pi(model: Path = typer.Argument(..., help="FSM model file."),
       output: Path = typer.Option(..., "-o", "--output")) -> None:
    """PI baseline to a phase margin and crossover, or by relay/SIMC rules."""
    not_built("apt-synth pi", 6)


@app.command()
def cascade(model: Path = typer.Argument(..., help="Gimbal model file."),
            output: Path = typer.Option(..., "-o", "--output")) -> None:
    """Gimbal current/velocity/position cascade with friction feedforward."""
    not_built("apt-synth cascade", 6)


@app.command()
def hinf(model: Path = typer.Argument(..., help="FSM model file."),
         output: Path = typer.Option(..., "-o", "--output")) -> None:
    """Weighted H-infinity synthesis."""
    not_built("apt-synth hinf", 5)


@app.command()
def mu(model: Path = typer.Argument(..., help="FSM model file."),
       output: Path = typer.Option(..., "-o", "--output")) -> None:
    """mu-synthesis by D-K iteration."""
    not_built("apt-synth mu", 5)


main = entry_point(app)
