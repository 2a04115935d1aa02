"""Exceptions raised by apt-design.

Library code raises these and never prints or exits; the command-line layer
turns any :class:`AptError` into one line on stderr and a non-zero exit code.

Every error renders as ``<file>: <field>: row <n>: <message>`` with the parts
that apply, so the user can go straight to the offending place.
"""

from __future__ import annotations

import math
from pathlib import Path

__all__ = [
    "printable",
    "AptError",
    "Interrupted",
    "LogError",
    "ModelError",
    "ConfigError",
    "GammaNotAchievable",
    "SynthesisError",
    "check_option",
]


def printable(text: str) -> str:
    """``text`` with every non-printable character (newline, tab, terminal escapes) written as its escape:
    a hostile file name stays on the error's one line and cannot drive the terminal.

    Examples
    --------
    >>> printable("run\\n2.npz")
    'run\\\\n2.npz'
    >>> printable("ü ok.npz")
    'ü ok.npz'
    """
    return text if text.isprintable() else "".join(c if c.isprintable() else repr(c)[1:-1] for c in text)


class AptError(Exception):
    """Base class: a failure the user can act on (``exit_code`` is the command's exit status).

    Parameters
    ----------
    message : str
        What is wrong and, where possible, what to do about it.
    path : str or Path, optional
        The file concerned.
    field : str, optional
        The column, key or option concerned.
    row : int, optional
        The 1-based data row (or line) concerned.
    """

    exit_code = 2

    def __init__(self, message: str, *, path: str | Path | None = None,
                 field: str | None = None, row: int | None = None):
        self.message = message
        self.path = None if path is None else str(path)
        self.field = field
        self.row = row
        super().__init__(self.__str__())

    def __str__(self) -> str:
        parts = []
        if self.path is not None:
            parts.append(printable(self.path))
        if self.field is not None:
            parts.append(printable(self._field_label(self.field)))
        if self.row is not None:
            parts.append(f"row {self.row}")
        parts.append(self.message)
        return ": ".join(parts)

    @staticmethod
    def _field_label(field: str) -> str:
        return field


class LogError(AptError):
    """A log file is missing, malformed, or unusable for the method asked.

    ``field`` is a column name, or one of the metadata keys ``units``, ``fs``, ``meta``.
    """

    _META_KEYS = ("units", "fs", "meta")

    @classmethod
    def _field_label(cls, field: str) -> str:
        return f"metadata '{field}'" if field in cls._META_KEYS else f"column '{field}'"


class ModelError(AptError):
    """A model or controller file is malformed or inconsistent."""


class ConfigError(AptError):
    """A recipe, weights file or option is invalid."""


def check_option(value, field: str, *, minimum: float | None = None, exclusive: bool = True,
                 integer: bool = False, maximum: float | None = None):
    """``value`` if it is a finite number (an integer with ``integer``) above ``minimum`` (at or above it when
    not ``exclusive``) and at most ``maximum``; else a :class:`ConfigError` naming ``field``.

    Examples
    --------
    >>> check_option(80.0, "--crossover-hz", minimum=0)
    80.0
    >>> check_option(float("nan"), "--fs", minimum=0)
    Traceback (most recent call last):
    ...
    apt_design.errors.ConfigError: --fs: must be a finite number above 0, got nan
    """
    kind = "an integer" if integer else "a finite number"
    bound = "" if minimum is None else f" {'above' if exclusive else 'at least'} {minimum:g}"
    bound += "" if maximum is None else f"{' and' if bound else ''} at most {maximum:g}"
    ok = isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)
    ok = ok and (not integer or float(value).is_integer())
    ok = ok and (minimum is None or (value > minimum if exclusive else value >= minimum))
    ok = ok and (maximum is None or value <= maximum)
    if not ok:
        raise ConfigError(f"must be {kind}{bound}, got {value!r}", field=field)
    return value


class GammaNotAchievable(ConfigError):
    """A requested performance level γ is below the optimum of the H∞ problem.

    ``optimum`` holds the optimal γ found.
    """

    def __init__(self, message: str, *, optimum: float, **kw):
        self.optimum = optimum
        super().__init__(message, **kw)


class SynthesisError(AptError):
    """A numerical failure of a synthesis: no controller could be computed or verified.

    Not the user's input at fault (the command exits 1, not 2); the message says what was tried
    and what may help.
    """

    exit_code = 1


class Interrupted(BaseException):
    """The run was stopped by a signal (SIGINT, SIGTERM); atomic writes left no partial artefact.

    Exits 130 (128 + SIGINT), as shells report an interrupted command. A ``BaseException``, as
    ``KeyboardInterrupt`` is: code that catches ``Exception`` to try another route (ours, around a
    solver that refuses a level) or to log and go on (matplotlib, reading a style file when the signal
    landed) must not swallow it, or the stage runs on to exit 0.

    Examples
    --------
    >>> try:
    ...     try:
    ...         raise Interrupted("interrupted by SIGTERM")
    ...     except Exception:
    ...         print("swallowed")
    ... except Interrupted as exc:
    ...     print(exc, exc.exit_code)
    interrupted by SIGTERM 130
    """

    exit_code = 130

    def __init__(self, message: str):
        self.message = message
        super().__init__(message)

    def __str__(self) -> str:
        return self.message
