"""What is wrong with a path that should name a readable file."""

from __future__ import annotations

from pathlib import Path

__all__ = ["not_a_file"]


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
    return f"{what} not found"
