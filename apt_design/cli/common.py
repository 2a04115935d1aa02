"""Shared command-line plumbing: one-line errors, non-zero exits, no tracebacks for user errors."""

from __future__ import annotations

import signal
import sys
from pathlib import Path
from typing import Callable

import typer

from ..errors import AptError, ConfigError, Interrupted
from ..threads import limit_blas_threads

__all__ = ["make_app", "entry_point", "echo", "progress_printer", "EXIT_USER_ERROR"]

EXIT_USER_ERROR = 2


def make_app(help_text: str) -> typer.Typer:
    """A Typer app with the project's defaults (plain errors, no rich tracebacks)."""
    return typer.Typer(help=help_text, add_completion=False, pretty_exceptions_enable=False,
                       no_args_is_help=True)


def _terminate(signum, frame):
    raise Interrupted(f"interrupted by {signal.Signals(signum).name}: no partial artefact was left; rerun to resume")


def entry_point(app: typer.Typer) -> Callable[[], None]:
    """Wrap ``app`` so an :class:`AptError` (or an OS error on a file) becomes one line and a non-zero exit
    (2 for the user's input, 1 for a numerical failure, :class:`~apt_design.errors.SynthesisError`)."""

    def main() -> None:
        for sig in (signal.SIGTERM, signal.SIGINT):  # unwinds like an error: atomic writes remove their temp files
            signal.signal(sig, _terminate)
        try:
            limit_blas_threads()
            app()
        except AptError as exc:
            typer.echo(f"error: {exc}", err=True)
            sys.exit(getattr(exc, "exit_code", EXIT_USER_ERROR))
        except OSError as exc:
            where = f"{exc.filename}: " if getattr(exc, "filename", None) else ""
            typer.echo(f"error: {where}{exc.strerror or exc}", err=True)
            sys.exit(EXIT_USER_ERROR)

    return main


def echo(msg: str = "") -> None:
    typer.echo(msg)


def refuse_overwrite(output, *inputs) -> None:
    """An output that would replace one of the command's inputs is refused (one line, exit 2)."""
    out = Path(output).expanduser().resolve()
    for p in inputs:
        if p is not None and Path(p).expanduser().resolve() == out:
            raise ConfigError("the output would overwrite this input; write it elsewhere", path=p, field="--output")


def warn(msg: str) -> None:
    """A warning line, on stderr (stdout stays the command's result)."""
    typer.echo(f"warning: {msg}", err=True)


def progress_printer() -> Callable[[str], None]:
    """Progress to stderr: lines starting with two spaces overwrite each other on a terminal
    (and are dropped when stderr is not a terminal); other lines are printed as they come."""
    tty = sys.stderr.isatty()
    state = {"open": False}

    def say(msg: str) -> None:
        if msg.startswith("  "):
            if tty:
                typer.echo("\r" + msg.strip().ljust(60), err=True, nl=False)
                state["open"] = True
            return
        if state["open"]:
            typer.echo("", err=True)
            state["open"] = False
        typer.echo(msg, err=True)

    return say
