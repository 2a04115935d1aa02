"""Where the library's progress messages go: the caller's ``progress`` callable, else Python logging.

Long-running functions take ``progress: Callable[[str], None] | None``. The commands pass one that
writes to stderr; a script or notebook that passes none gets the same messages as INFO records of
the ``apt_design`` logger (``logging.basicConfig(level=logging.INFO)`` shows them). The library
itself never prints.
"""

from __future__ import annotations

import logging
from typing import Callable

__all__ = ["LOGGER", "reporter"]

LOGGER = logging.getLogger("apt_design")


def _log(msg: str) -> None:
    LOGGER.info(msg.strip())


def reporter(progress: Callable[[str], None] | None) -> Callable[[str], None]:
    """``progress`` itself, or a function logging each message at INFO on :data:`LOGGER`.

    Examples
    --------
    >>> seen = []
    >>> reporter(seen.append)("fitting")
    >>> seen
    ['fitting']
    >>> reporter(None)("fitting")   # an INFO record of the apt_design logger
    """
    return progress if progress is not None else _log
