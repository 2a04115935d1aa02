"""Running a console script's entry point in-process, as the installed command runs it."""

from __future__ import annotations

import signal
import sys


def run_in_process(main, argv, capsys) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of ``main()`` with ``sys.argv = argv``; signal handlers restored after."""
    handlers = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM)}
    old, sys.argv = sys.argv, list(argv)
    code = 0
    try:
        main()
    except SystemExit as exc:
        code = exc.code if isinstance(exc.code, int) else 1
    finally:
        sys.argv = old
        for s, h in handlers.items():
            signal.signal(s, h)
    out = capsys.readouterr()
    return code, out.out, out.err
