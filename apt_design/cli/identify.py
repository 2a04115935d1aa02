"""``apt-identify``: logs to model files (SPEC 7.3)."""

from __future__ import annotations

from pathlib import Path
from typing import List

import typer

from .common import entry_point, make_app, not_built

app = make_app("Identify FSM and gimbal models from rig logs.")


@app.command()
def fsm(logs: List[Path] = typer.Argument(..., help="FSM log files (CSV, NPZ, MAT)."),
        output: Path = typer.Option(..., "-o", "--output", help="Model file to write (JSON).")) -> None:
    """Identify GL and the Bouc-Wen hysteresis from FSM logs."""
    not_built("apt-identify fsm", 3)


@app.command()
def gimbal(logs: List[Path] = typer.Argument(..., help="Gimbal log files."),
           output: Path = typer.Option(..., "-o", "--output", help="Gimbal model file to write.")) -> None:
    """Identify motor, inertia and LuGre friction from gimbal logs."""
    not_built("apt-identify gimbal", 3)


@app.command()
def inverse(model: Path = typer.Argument(..., help="FSM model file."),
            logs: List[Path] = typer.Argument(..., help="FSM logs for training."),
            output: Path = typer.Option(..., "-o", "--output", help="Inverse-hysteresis artefact.")) -> None:
    """Train and prune the LS-SVM inverse hysteresis."""
    not_built("apt-identify inverse", 4)


main = entry_point(app)
