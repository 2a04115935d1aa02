"""Control laws and nonlinear elements as compiled kernels: the bottom layer (numpy and numba; python-control for a law's linear form).

Each module holds one element's per-sample arithmetic, compiled by numba; the Python classes in
``models`` and ``sim`` call these kernels and the tests check them against plain-Python twins.
"""

from .jit import COMPILED, njit

__all__ = ["COMPILED", "njit"]
