"""Atomic artefact writes: write to a temporary file beside the target, then rename.

A crash or an exception mid-write leaves either the old file or none, never a
half-written artefact.
"""

from __future__ import annotations

import json
import math
import os
import signal
import tempfile
from contextlib import contextmanager
from pathlib import Path
from typing import Any, Iterator

from ..errors import ConfigError
from .files import special_file_problem

__all__ = ["atomic_path", "write_text_atomic", "write_json_atomic", "json_safe"]


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()
_TMP_STEM_BYTES = 100  # of the target's name kept in the temporary's
_TMP_SUFFIX_BYTES = 16  # a longer "extension" is part of a hostile name, not a format


@contextmanager
def atomic_path(path: str | Path, suffix: str | None = None) -> Iterator[Path]:
    """Yield a temporary path beside ``path``; rename it onto ``path`` on success.

    Parameters
    ----------
    path : str or Path
        Final destination. Its parent directory is created if missing.
    suffix : str, optional
        Suffix of the temporary file (some writers, such as ``numpy.savez``,
        insist on their own extension). Defaults to the destination's suffix.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> d = pathlib.Path(tempfile.mkdtemp())
    >>> with atomic_path(d / "x.txt") as tmp:
    ...     _ = tmp.write_text("hello")
    >>> (d / "x.txt").read_text()
    'hello'
    """
    path = Path(path)
    problem = special_file_problem(path)  # a rename would replace a device node, FIFO or folder's name
    if problem:
        raise ConfigError(problem, path=path)
    path.parent.mkdir(parents=True, exist_ok=True)
    if suffix is None:
        suffix = path.suffix if len(path.suffix.encode()) <= _TMP_SUFFIX_BYTES else ".tmp"
    # the temporary name starts with (a part of) the target's, short enough that any name the file
    # system accepts for the target also fits its temporary (255 bytes on common file systems)
    stem = path.name.encode()[:_TMP_STEM_BYTES].decode(errors="ignore")
    try:
        fd, tmp = tempfile.mkstemp(prefix=f".{stem}.", suffix=suffix, dir=path.parent)
    except OSError as exc:
        raise OSError(exc.errno, exc.strerror, str(path)) from None
    os.close(fd)
    tmp_path = Path(tmp)
    try:
        yield tmp_path
        os.chmod(tmp_path, _FILE_MODE)  # mkstemp makes 0600; an artefact gets what the umask gives any file
        try:
            os.replace(tmp_path, path)
        except OSError as exc:  # name the file asked for, not the temporary one
            raise OSError(exc.errno, exc.strerror, str(path)) from None
    except BaseException:
        _remove_unsignalled(tmp_path)
        raise


_CLEANUP_SIGNALS = {signal.SIGTERM, signal.SIGINT, signal.SIGALRM}


def _remove_unsignalled(p: Path) -> None:
    """Remove ``p`` with the termination signals held, so a second signal cannot leave it behind (they are
    delivered right after)."""
    old = signal.pthread_sigmask(signal.SIG_BLOCK, _CLEANUP_SIGNALS)
    try:
        p.unlink(missing_ok=True)
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def write_text_atomic(path: str | Path, text: str) -> Path:
    """Write ``text`` to ``path`` atomically and return the path."""
    with atomic_path(path) as tmp:
        tmp.write_text(text)
    return Path(path)


def json_safe(obj: Any) -> Any:
    """A JSON-ready copy: numpy scalars and arrays to Python, non-finite floats to None (null)."""
    import numpy as np

    if isinstance(obj, dict):
        return {str(k): json_safe(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [json_safe(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return json_safe(obj.tolist())
    if isinstance(obj, (float, np.floating)):
        return float(obj) if math.isfinite(obj) else None
    if isinstance(obj, np.integer):
        return int(obj)
    if isinstance(obj, np.bool_):
        return bool(obj)
    return obj


def write_json_atomic(path: str | Path, obj: Any) -> Path:
    """Write ``obj`` as indented JSON to ``path`` atomically and return the path."""
    return write_text_atomic(path, json.dumps(obj, indent=2, allow_nan=False) + "\n")
