"""Thin command-line layer: each module parses options and calls one library function.

Imported by a console script (``apt-run`` and the others), it first makes SIGTERM and SIGINT end the process
with exit 130 and one line, so a signal during start-up (before a command installs its own handlers, which also
remove temporaries) is not a bare kill.
"""

import os as _os
import signal as _signal
import sys as _sys


def _early_exit(signum, frame):
    _sys.stderr.write(f"error: interrupted by {_signal.Signals(signum).name} while starting: nothing was written\n")
    raise SystemExit(130)


if _os.path.basename(_sys.argv[0] if _sys.argv else "").startswith("apt-"):
    for _sig in (_signal.SIGTERM, _signal.SIGINT):
        _signal.signal(_sig, _early_exit)
