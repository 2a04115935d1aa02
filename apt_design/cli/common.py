"""Shared command-line plumbing: one-line errors, non-zero exits, no tracebacks for user errors."""

from __future__ import annotations

import signal
import sys
from typing import Callable

import typer

from .. import __version__
from ..errors import AptError, Interrupted, printable
from ..io.files import check_outputs
from ..threads import limit_blas_threads
from .progress import close_all, current, set_verbosity, verbosity

__all__ = ["make_app", "single_command_app", "entry_point", "echo", "progress_printer", "set_verbosity", "warn",
           "refuse_overwrite", "EXIT_USER_ERROR", "hoist_global_flags", "GLOBAL_FLAGS", "VERSION", "QUIET", "VERBOSE", "JSON", "set_json", "result"]

EXIT_USER_ERROR = 2
EXIT_INTERNAL = 1


def _innermost(exc: BaseException) -> str:
    """file:line of the innermost frame of the package that raised, for the one-line internal error."""
    tb, where = exc.__traceback__, "?"
    while tb is not None:
        f = tb.tb_frame.f_code.co_filename
        if "apt_design" in f:
            where = f"{f[f.rfind('apt_design'):]}:{tb.tb_lineno}"
        tb = tb.tb_next
    return where


def _show_version(value: bool) -> None:
    if value:
        typer.echo(f"apt-design {__version__}")
        raise typer.Exit()


VERSION = typer.Option(False, "--version", callback=_show_version, is_eager=True,
                       help="Print the apt-design version and exit.")
QUIET = typer.Option(False, "-q", "--quiet", help="No progress lines (warnings and errors are still printed).")
VERBOSE = typer.Option(False, "-v", "--verbose", help="Every progress line, none overwritten.")


def make_app(help_text: str) -> typer.Typer:
    """A Typer app with the project's defaults (plain errors, no rich tracebacks) and the common
    options ``--version``, ``-q`` and ``-v`` before the command's name."""
    app = typer.Typer(help=help_text, pretty_exceptions_enable=False, no_args_is_help=True)

    @app.callback()
    def common(version: bool = VERSION, quiet: bool = QUIET, verbose: bool = VERBOSE) -> None:
        set_verbosity(quiet, verbose)

    return app


def single_command_app(help_text: str) -> typer.Typer:
    """A Typer app for a one-command tool; its command takes ``version``/``quiet``/``verbose`` as
    :data:`VERSION`, :data:`QUIET`, :data:`VERBOSE` and calls :func:`set_verbosity`."""
    return typer.Typer(help=help_text, pretty_exceptions_enable=False)


_SIGNAL = {"name": ""}


_DEFER_IN = ("numba/core/", "llvmlite/", "<frozen importlib")
"""Code a signal must not unwind: numba's compiler (LLVM interrupted midway crashes the interpreter at exit)
and the import machinery (its module locks are set and released in steps)."""

REDELIVER_S = 0.02
"""How soon a deferred signal is delivered again (SIGALRM)."""


def _deferred(frame) -> bool:
    while frame is not None:
        if any(d in frame.f_code.co_filename for d in _DEFER_IN):
            return True
        frame = frame.f_back
    return False


def _interrupted() -> str:
    return f"interrupted by {_SIGNAL['name']}: no partial artefact was left; rerun to resume"


def _terminate(signum, frame):
    if signum != signal.SIGALRM:
        if _SIGNAL["name"]:  # already unwinding from the first: a second signal must not interrupt the clean-up
            return
        _SIGNAL["name"] = signal.Signals(signum).name
    elif not _SIGNAL["name"]:
        return  # an alarm nobody armed for an interruption
    if _deferred(frame):
        signal.setitimer(signal.ITIMER_REAL, REDELIVER_S)
        return
    raise Interrupted(_interrupted())


def _unraisable(hook):
    """A signal landing in a weakref callback or ``__del__`` raises where Python swallows the exception:
    say nothing, and deliver it again from ordinary code a moment later (SIGALRM)."""

    def catch(args) -> None:
        if isinstance(args.exc_value, Interrupted):
            signal.setitimer(signal.ITIMER_REAL, REDELIVER_S)
        else:
            hook(args)

    return catch


def _install_handlers() -> None:
    for sig in (signal.SIGTERM, signal.SIGINT, signal.SIGALRM):  # unwinds like an error: atomic writes remove
        signal.signal(sig, _terminate)                          # their temp files
    if getattr(sys.unraisablehook, "__name__", "") != "catch":
        sys.unraisablehook = _unraisable(sys.unraisablehook)


GLOBAL_FLAGS = ("-q", "--quiet", "-v", "--verbose", "--version")
"""The options every command takes, before or after the subcommand's name."""


def hoist_global_flags(args: list, commands) -> list:
    """``args`` with :data:`GLOBAL_FLAGS` given after the subcommand moved before it (up to a ``--``).

    Examples
    --------
    >>> hoist_global_flags(["fsm", "-q", "a.npz", "-o", "m.json"], {"fsm"})
    ['-q', 'fsm', 'a.npz', '-o', 'm.json']
    >>> hoist_global_flags(["mu", "--version"], {"mu"})
    ['--version', 'mu']
    """
    k = next((i for i, a in enumerate(args) if not a.startswith("-")), None)
    if k is None or args[k] not in commands:
        return list(args)
    end = args.index("--") if "--" in args[k:] else len(args)
    moved = [a for a in args[k + 1:end] if a in GLOBAL_FLAGS]
    rest = [a for a in args[k + 1:end] if a not in GLOBAL_FLAGS]
    return args[:k] + moved + [args[k]] + rest + args[end:]


def entry_point(app: typer.Typer) -> Callable[[], None]:
    """Wrap ``app`` so an :class:`AptError` (or an OS error on a file) becomes one line and a non-zero exit
    (2 for the user's input, 1 for a numerical failure, :class:`~apt_design.errors.SynthesisError`)."""

    def main() -> None:
        _SIGNAL["name"] = ""  # a command starts uninterrupted (in-process callers run several)
        _install_handlers()
        set_verbosity(False, False)  # a command starts from the defaults (in-process callers run several)
        set_json(False)
        try:
            limit_blas_threads()
            args = sys.argv[1:]
            if app.registered_callback is not None:  # a tool with subcommands: its common flags go anywhere
                names = {c.name or c.callback.__name__.replace("_", "-") for c in app.registered_commands}
                args = hoist_global_flags(args, names)
            code = app(args=args, standalone_mode=False)  # usage errors come back here, to be printed as one line
            if isinstance(code, int) and code:
                sys.exit(code)
        except typer.TyperException as exc:  # a bad option value, a missing argument
            fmt = getattr(exc, "format_message", None)
            msg = " ".join((fmt() if fmt else str(exc)).split())
            hint = f" (see {exc.ctx.command_path} --help)" if getattr(exc, "ctx", None) is not None else ""
            typer.echo(f"error: {msg}{hint}", err=True)
            sys.exit(getattr(exc, "exit_code", EXIT_USER_ERROR))
        except typer.Abort:
            typer.echo("error: aborted", err=True)
            sys.exit(1)
        except Interrupted as exc:  # not an Exception: no library's ``except Exception`` swallowed it on the way
            typer.echo(f"error: {exc}", err=True)
            sys.exit(exc.exit_code)
        except Exception as exc:
            _report(exc)
        finally:
            _finish(main)

    return main


_TERMINATION = {signal.SIGTERM, signal.SIGINT, signal.SIGALRM}


def _finish(main: Callable) -> None:
    """The command's clean-up with the termination signals held; then, in a console script, those signals
    ignored: the command has ended, and one landing while the interpreter exits (after it restores the default
    handlers) would kill the process with a signal's status instead of the command's."""
    held = signal.pthread_sigmask(signal.SIG_BLOCK, _TERMINATION)
    try:
        signal.setitimer(signal.ITIMER_REAL, 0)  # a re-delivery still armed must not fire at shutdown
        close_all()
        if getattr(sys.modules.get("__main__"), "main", None) is main:  # `sys.exit(main())`, pip's script
            for sig in _TERMINATION:
                signal.signal(sig, signal.SIG_IGN)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, held)


def _report(exc: Exception) -> None:
    """One line on stderr and the exit for an exception that ended a command (the traceback with ``-v``
    for one no check named)."""
    if _SIGNAL["name"]:  # the signal landed in a C callback (numba's compiler): what failed after it is its echo
        typer.echo(f"error: {_interrupted()}", err=True)
        sys.exit(Interrupted.exit_code)
    if isinstance(exc, AptError):
        for line in str(exc).splitlines() or [""]:  # several problems (a recipe's): one line each
            typer.echo(f"error: {line}", err=True)
        sys.exit(getattr(exc, "exit_code", EXIT_USER_ERROR))
    if isinstance(exc, OSError):
        where = f"{printable(str(exc.filename))}: " if getattr(exc, "filename", None) else ""
        typer.echo(f"error: {where}{exc.strerror or exc}", err=True)
        sys.exit(EXIT_USER_ERROR)
    # an input the checks missed, or a bug: still one line (the traceback with -v), never a half-written file
    if verbosity() > 0:
        raise exc
    typer.echo(f"error: internal error ({type(exc).__name__}: {' '.join(str(exc).split())}) at {_innermost(exc)}: an "
               "input the checks missed or a bug; check the options (apt-run --check), rerun with -v for "
               "the traceback", err=True)
    sys.exit(EXIT_INTERNAL)


_JSON = {"on": False}

JSON = typer.Option(False, "--json", help="Print a machine-readable JSON summary on stdout instead of the text.")


def set_json(on: bool) -> None:
    """--json: :func:`echo` is silent and :func:`result` prints the summary as JSON."""
    _JSON["on"] = bool(on)


def echo(msg: str = "") -> None:
    """A line of the command's text result on stdout (silent with --json)."""
    if not _JSON["on"]:
        typer.echo(msg)


def result(summary: dict) -> None:
    """The command's summary as one JSON document on stdout, with --json (numbers as numbers, NaN as null)."""
    if _JSON["on"]:
        import json

        from ..io.atomic import json_safe

        typer.echo(json.dumps(json_safe(summary), indent=1, allow_nan=False))


def refuse_overwrite(output, *inputs, extra=()) -> None:
    """Refuse (one line, exit 2) an output that would replace one of the command's inputs, another of its
    outputs (``extra``: ``(path, what)`` pairs such as a figure beside it) or a non-regular file."""
    check_outputs([output, *extra], inputs)


def warn(msg: str) -> None:
    """A warning line, on stderr (stdout stays the command's result)."""
    typer.echo(f"warning: {msg}", err=True)


def progress_printer() -> Callable[[str], None]:
    """The commands' progress callable (:class:`~apt_design.cli.progress.Progress` on stderr)."""
    return current()
