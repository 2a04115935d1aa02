"""Progress on stderr: never silent for more than 5 s, readable on a terminal and in a log file.

The library reports progress through a ``progress(msg)`` callable; this is the commands' one.
Lines starting with two spaces are transient (the current step's state): on a terminal they
overwrite each other, in a pipe they are written with a timestamp at most every
:data:`THROTTLE_S` seconds. Other lines are always written. A heartbeat thread repeats the
current step, with its elapsed time, whenever nothing was written for :data:`HEARTBEAT_S`
seconds, so a long solve that reports nothing still shows that it runs. ``-q`` silences
progress (warnings and errors stay), ``-v`` writes every transient line.
"""

from __future__ import annotations

import re
import sys
import threading
import time

__all__ = ["HEARTBEAT_S", "THROTTLE_S", "Progress", "close_all", "current", "set_verbosity", "verbosity"]

HEARTBEAT_S = 2.0
"""Longest time without a line while a command works (the promise is 5 s; the margin is for a loaded
machine, where the heartbeat thread waits for the interpreter: SLICOT's calls hold it for their whole
run, and at 3.0 a D-K step on a busy machine left 5.06 s without a line)."""

THROTTLE_S = 2.0
"""Shortest time between two transient lines written to a pipe."""

_VERBOSITY = {"level": 0}
_LIVE: list = []


def set_verbosity(quiet: bool = False, verbose: bool = False) -> None:
    """-1 quiet, 0 normal, 1 verbose, for every :class:`Progress` made afterwards."""
    _VERBOSITY["level"] = -1 if quiet else (1 if verbose else 0)


def verbosity() -> int:
    return _VERBOSITY["level"]


class Progress:
    """A ``progress(msg)`` callable writing to ``stream`` (stderr); see the module's docstring.

    Examples
    --------
    >>> import io
    >>> s = io.StringIO()
    >>> p = Progress(stream=s, tty=False, level=0, heartbeat=None)
    >>> p("identify: 4 logs"); p("  fitting")
    >>> p.close()
    >>> [ln.split("] ", 1)[1] for ln in s.getvalue().splitlines()]
    ['identify: 4 logs', 'fitting']
    """

    def __init__(self, stream=None, tty: bool | None = None, level: int | None = None,
                 heartbeat: float | None = HEARTBEAT_S):
        self.stream = stream if stream is not None else sys.stderr
        self.tty = self.stream.isatty() if tty is None else tty
        self.level = verbosity() if level is None else level
        self._lock = threading.Lock()
        self._open = False
        self._bar = False
        self._last_write = time.monotonic()
        self._step, self._step_t0 = "", time.monotonic()
        self._pending: str | None = None
        self._current: str | None = None
        self._stop = threading.Event()
        self._thread = None
        if heartbeat and self.level >= 0:
            self._thread = threading.Thread(target=self._beat, args=(heartbeat,), daemon=True)
            self._thread.start()
            _LIVE.append(self)

    def _write(self, text: str, transient: bool) -> None:
        now = time.monotonic()
        if self.tty:
            if transient and self.level < 1:
                self.stream.write("\r" + text[:100].ljust(70))
                self._open = True
            else:  # a sweep's bar is wiped (the next line replaces it), any other transient line is kept
                end = ("\r" + " " * 72 + "\r" if self._bar else "\n") if self._open else ""
                self.stream.write(end + text + "\n")
                self._open = False
            self._bar = transient and text.startswith("[") and " trials" in text
        else:
            self.stream.write(time.strftime("[%H:%M:%S] ") + text + "\n")
        self.stream.flush()
        self._last_write = now

    def __call__(self, msg: str) -> None:
        if self.level < 0:
            return
        transient = msg.startswith("  ")
        text = msg.strip()
        with self._lock:
            now = time.monotonic()
            if not transient:
                self._step, self._step_t0 = text, now
            elif not self._step:
                self._step_t0 = now
            if transient and not self.tty and self.level < 1 and now - self._last_write < THROTTLE_S:
                self._pending = text
                return
            self._pending = None
            self._write(text, transient)
            self._current = text if transient else None
            bar = _trial_bar(text) if self.tty and not transient else None
            if bar:  # a sweep's finished trial: the line stays, a bar below it shows the whole sweep
                self._write(bar, transient=True)
                self._current = bar

    def _beat(self, period: float) -> None:
        while not self._stop.wait(0.2):
            with self._lock:
                now = time.monotonic()
                if self._pending and now - self._last_write >= THROTTLE_S:
                    self._current, self._pending = self._pending, None
                    self._write(self._current, transient=True)
                elif now - self._last_write >= period:
                    what = self._current or self._step or "working"
                    self._write(f"{what} ({now - self._step_t0:.0f} s)", transient=True)

    def close(self) -> None:
        """Stop the heartbeat and end an open transient line."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=1.0)
        with self._lock:
            if self._pending:
                self._write(self._pending, transient=True)
                self._pending = None
            if self._open:
                self.stream.write("\n")
                self.stream.flush()
                self._open = False
        if self in _LIVE:
            _LIVE.remove(self)


_TRIAL_RE = re.compile(r"trial (\d+)/(\d+) .*?(ETA [^;()]+?|phase done in [^;()]+?)?\s*$")


def _trial_bar(text: str) -> str | None:
    """The terminal's bar for a sweep's ``trial i/n ...`` line, or None for any other line.

    Examples
    --------
    >>> _trial_bar("trial 5/20 t0004 ok (2.0 s); ETA 30 s")
    '[#######.....................] 5/20 trials, ETA 30 s'
    """
    m = _TRIAL_RE.match(text)
    if not m:
        return None
    i, n = int(m.group(1)), max(1, int(m.group(2)))
    k = round(28 * min(i, n) / n)
    return (f"[{'#' * k}{'.' * (28 - k)}] {i}/{n} trials" + (f", {m.group(3)}" if m.group(3) else ""))[:70]


def current() -> "Progress":
    """The process's live :class:`Progress` (one heartbeat per command), made on first use."""
    return _LIVE[0] if _LIVE else Progress()


def close_all() -> None:
    """Close every live :class:`Progress` (the commands' entry point calls it when a command ends)."""
    for p in list(_LIVE):
        p.close()
