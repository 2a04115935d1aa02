"""What is wrong with a path that should name a readable file, and with a set of paths a command will write.

Every command treats its inputs as read-only: :func:`check_outputs` refuses, before anything is computed,
an output that resolves (after symlinks and hard links) to one of the command's inputs or to another of its
outputs, or that exists and is not a regular file (a folder, a device, a FIFO, a socket).
"""

from __future__ import annotations

import os
import stat
from pathlib import Path

from ..errors import ConfigError

__all__ = ["not_a_file", "check_outputs", "special_file_problem", "same_file"]


def not_a_file(path, what: str = "file") -> str:
    """The message for a ``path`` that is not a regular file: missing, a folder, or a device or pipe.

    Examples
    --------
    >>> not_a_file("/")
    'is a folder, not a file'
    """
    p = Path(path)
    if p.is_dir():
        return f"is a folder, not a {what}"
    if p.exists():
        return f"is not a regular {what} (a device, socket or pipe)"
    if p.is_symlink():
        return f"is a symlink that leads to no {what} (a loop, or a missing target)"
    return f"{what} not found"


def special_file_problem(path) -> str | None:
    """Why ``path`` cannot be replaced by an artefact (it exists and is not a regular file), or None.

    A symlink is judged by what it points to; a symlink loop is a problem too.

    Examples
    --------
    >>> special_file_problem("/dev/null")
    'is not a regular file (a device, FIFO or socket): refusing to replace it'
    >>> special_file_problem("/nonexistent/x.json") is None
    True
    """
    try:
        st = os.stat(path)
    except FileNotFoundError:
        return None
    except OSError as exc:
        return f"cannot be used as an output ({exc.strerror})"
    if stat.S_ISDIR(st.st_mode):
        return "is a folder: give a file name"
    if not stat.S_ISREG(st.st_mode):
        return "is not a regular file (a device, FIFO or socket): refusing to replace it"
    return None


def same_file(a, b) -> bool:
    """Whether ``a`` and ``b`` name one file: the same resolved path, or (both existing) the same inode.

    Examples
    --------
    >>> same_file("/tmp/../tmp/x", "/tmp/x")
    True
    """
    try:
        ra, rb = Path(a).expanduser().resolve(), Path(b).expanduser().resolve()
    except (OSError, RuntimeError):  # a symlink loop: compare the names as given
        ra, rb = Path(os.path.abspath(a)), Path(os.path.abspath(b))
    if ra == rb:
        return True
    try:
        return os.path.samefile(a, b)
    except OSError:
        return False


def check_outputs(outputs, inputs=(), *, field: str = "--output") -> None:
    """Refuse (:class:`~apt_design.errors.ConfigError`) a set of outputs that would destroy something.

    Parameters
    ----------
    outputs : iterable of path or (path, what)
        The files the command will write, the first being the one the user named; ``what`` describes it
        in the message (for example ``"the Bode figure"``).
    inputs : iterable of path or None
        The files the command reads (``None`` entries are skipped).
    field : str
        The option that named the outputs.

    Examples
    --------
    >>> check_outputs(["/tmp/k.json", ("/tmp/k.png", "the figure")], ["/tmp/m.json"])
    >>> check_outputs(["/tmp/m.json"], ["/tmp/m.json"])
    Traceback (most recent call last):
    ...
    apt_design.errors.ConfigError: /tmp/m.json: --output: the output would overwrite this input; write it elsewhere
    """
    outs = [(o, None) if not isinstance(o, tuple) else o for o in outputs]
    ins = [p for p in inputs if p is not None]
    for i, (out, what) in enumerate(outs):
        label = f"{what} {out}" if what else None
        problem = special_file_problem(out)
        if problem:
            raise ConfigError(problem if not label else f"{label} {problem}", path=outs[0][0], field=field)
        for p in ins:
            if same_file(out, p):
                msg = "the output would overwrite this input; write it elsewhere"
                raise ConfigError(msg if not label else f"{label} would overwrite the input {p}; give the output "
                                  "another name", path=outs[0][0] if label else out, field=field)
        for other, other_what in outs[:i]:
            if same_file(out, other):
                raise ConfigError(f"{what or 'an output'} and {other_what or 'the output'} are one file ({out}); "
                                  "give the output another name (or suffix)", path=outs[0][0], field=field)
