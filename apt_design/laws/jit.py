"""numba's ``njit`` when numba is importable, else a no-op decorator (same numbers, slowly).

numba checks a cached kernel against its own source file only, so a kernel that calls one in another module
would run stale after that module changed (an upgrade in place, a checkout). The compiled kernels are cached
in a directory named by the content of every module that compiles any (:func:`kernel_cache_dir`), unless
``NUMBA_CACHE_DIR`` says where.
"""

from __future__ import annotations

import hashlib
import os
from pathlib import Path

__all__ = ["COMPILED", "njit", "kernel_cache_dir"]


def kernel_cache_dir() -> str:
    """The cache directory for this version of the kernels' sources (under ``$XDG_CACHE_HOME`` or ``~/.cache``).

    Examples
    --------
    >>> kernel_cache_dir() == kernel_cache_dir()
    True
    """
    pkg = Path(__file__).resolve().parents[1]
    h = hashlib.sha1()
    for p in sorted(pkg.rglob("*.py")):
        b = p.read_bytes()
        if b"njit" in b:
            h.update(p.relative_to(pkg).as_posix().encode() + b"\0" + b)
    base = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache")
    return str(base / "apt-design" / "numba" / h.hexdigest()[:16])


try:  # pragma: no cover - exercised by whichever environment runs the tests
    import numba
    from numba import njit

    if not os.environ.get("NUMBA_CACHE_DIR"):  # read when each kernel is decorated: set before any is
        numba.config.CACHE_DIR = kernel_cache_dir()
    COMPILED = True
except ImportError:  # pragma: no cover
    COMPILED = False

    def njit(*args, **kwargs):
        if args and callable(args[0]):
            return args[0]
        return lambda f: f
