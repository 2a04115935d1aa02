"""numba's ``njit`` when numba is importable, else a no-op decorator (same numbers, slowly)."""

from __future__ import annotations

try:  # pragma: no cover - exercised by whichever environment runs the tests
    from numba import njit

    COMPILED = True
except ImportError:  # pragma: no cover
    COMPILED = False

    def njit(*args, **kwargs):
        if args and callable(args[0]):
            return args[0]
        return lambda f: f

__all__ = ["COMPILED", "njit"]
