"""How many BLAS threads the package's numerics use: one, unless the user says otherwise.

The problems solved here are many small dense ones (Jacobians of a few dozen columns, 8-40 state
Riccati and LMI systems, per-frequency SVDs). A multi-threaded BLAS spends more on waking and
synchronising its threads than it gains on such sizes, and its threads spin while waiting: on the
2-core reference machine one FSM identification took 57 s of wall time and 113 s of CPU with
OpenBLAS's default two threads, 34 s of each with one (``benchmarks/blas_threads.py``, in
BENCHMARKS.md). Several identifications in parallel processes oversubscribe the cores further.

:func:`blas_limited` wraps the package's long-running public functions; the limit is applied
with threadpoolctl (the scientific-Python standard for this, used by scikit-learn) and restored
on return. Set ``APT_DESIGN_BLAS_THREADS`` to a number to
choose another count, or to ``0`` to leave the BLAS as it is.
"""

from __future__ import annotations

import functools
import os
from typing import Callable, TypeVar

from threadpoolctl import threadpool_limits

from .errors import ConfigError

__all__ = ["BLAS_THREADS_ENV", "blas_limited", "blas_thread_count", "limit_blas_threads"]

BLAS_THREADS_ENV = "APT_DESIGN_BLAS_THREADS"

F = TypeVar("F", bound=Callable)


def blas_thread_count() -> int:
    """The BLAS thread count the package's numerics run with (0: the BLAS's own setting).

    Examples
    --------
    >>> blas_thread_count() >= 0
    True
    """
    raw = os.environ.get(BLAS_THREADS_ENV, "1").strip()
    try:
        n = int(raw)
    except ValueError:
        raise ConfigError(f"{raw!r} is not a thread count (a whole number, 0 to leave the BLAS as it is)",
                          field=BLAS_THREADS_ENV) from None
    if n < 0:
        raise ConfigError(f"{n} is not a thread count (0 or more)", field=BLAS_THREADS_ENV)
    return n


def blas_limited(func: F) -> F:
    """Run ``func`` with the BLAS limited to :func:`blas_thread_count` threads (restored on return).

    Examples
    --------
    >>> import numpy as np
    >>> @blas_limited
    ... def trace(a):
    ...     return float(np.trace(a @ a))
    >>> trace(np.eye(3))
    3.0
    """

    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        n = blas_thread_count()
        if n == 0:
            return func(*args, **kwargs)
        with threadpool_limits(limits=n, user_api="blas"):
            return func(*args, **kwargs)

    wrapper.blas_limited = True  # what tests/test_architecture.py checks the long-running functions for

    return wrapper  # type: ignore[return-value]


def limit_blas_threads() -> None:
    """Limit the BLAS to :func:`blas_thread_count` threads for the rest of the process (the commands'
    entry points call it once; library code uses :func:`blas_limited`, which restores the setting)."""
    n = blas_thread_count()
    if n:
        threadpool_limits(limits=n, user_api="blas")
