"""``apt-identify``: logs to model files (SPEC 7.3)."""

from __future__ import annotations

from pathlib import Path
from typing import List, Optional

import typer

from .common import echo, entry_point, make_app, not_built, progress_printer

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
def inverse(model: Path = typer.Argument(..., help="Identified FSM model file (SPEC 7.2)."),
            logs: List[Path] = typer.Argument(..., help="Large-amplitude SISO FSM logs for training."),
            output: Path = typer.Option(..., "-o", "--output", help="Inverse-hysteresis artefact (JSON)."),
            nh: Optional[int] = typer.Option(None, help="Regressor depth (default: chosen by LOO among 1, 2)."),
            regressor: str = typer.Option("path", help="Lags along the path (path) or in time (time)."),
            delta: Optional[float] = typer.Option(None, help="Path step between memory points (V)."),
            lag: int = typer.Option(10, help="Time-regressor lag (samples), with --regressor time."),
            gamma: Optional[float] = typer.Option(None, help="LS-SVM regularisation (default: LOO)."),
            sigma: Optional[float] = typer.Option(None, help="RBF width on standardised inputs (default: LOO)."),
            n_train: int = typer.Option(3000, help="Training samples drawn from the logs."),
            keep: int = typer.Option(300, help="Support vectors kept by pruning."),
            step: float = typer.Option(0.05, help="Fraction pruned per round."),
            max_error: Optional[float] = typer.Option(None, help="Stop pruning before the RMS error (V) exceeds this."),
            cutoff_hz: Optional[float] = typer.Option(None, help="Low-pass of the GL inversion (Hz)."),
            seed: int = typer.Option(0, help="Seed of the training subsample.")) -> None:
    """Train and prune the LS-SVM inverse hysteresis; check it against the model's hysteresis."""
    from ..io.logs import load_log
    from ..lssvm.inverse import compensation_check, save_inverse, train_inverse
    from ..models.modelfile import load_fsm_model

    m = load_fsm_model(model)
    loaded = [load_log(p, min_samples=100) for p in logs]
    res = train_inverse(m, loaded, nh=nh, delta=delta, mode=regressor, lag=lag, gamma=gamma, sigma=sigma,
                        n_train=n_train, keep=keep, step=step, max_error=max_error, seed=seed,
                        cutoff_hz=cutoff_hz, progress=progress_printer())
    inv = res.inverse
    path = save_inverse(output, inv, {"model": str(model), "logs": [str(p) for p in logs]})
    echo(f"wrote {path}: {inv.model.n_support} support vectors, nh={res.nh}, "
         f"gamma={inv.model.gamma:g}, sigma={inv.model.sigma:g}, delta={inv.delta:.3g} V")
    echo(f"  LOO RMS {res.loo_rmse:.4g} V, training RMS {res.train_rmse:.4g} V on {res.n_train} samples")
    if m.hysteresis:
        echo("  residual hysteresis against the model's Bouc-Wen (% of range, 40 V drive): before -> after")
        for c in compensation_check(inv, m.hysteresis[0]):
            echo(f"    {c.name:<14} {c.before_pct:6.2f} -> {c.after_pct:5.2f}")


main = entry_point(app)
