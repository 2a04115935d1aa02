"""Size limits checked before anything is allocated: a record's sample count, an array a file declares.

A duration times a rate, an oversampling factor or an NPY header can ask for terabytes; the request is
refused in one line naming the option (or the file and column) instead of failing in the allocator.
"""

from __future__ import annotations

import math

from ..errors import ConfigError, LogError, check_option

__all__ = ["MAX_SAMPLES", "MAX_RATE_HZ", "MAX_LAG", "MAX_NH", "MAX_SEED", "check_samples", "check_declared_rows",
           "check_rate"]

MAX_SAMPLES = 20_000_000
"""Samples in one record or simulation (2000 s at 10 kHz; about 0.5 GB for three float columns)."""


MAX_LAG = 1_000_000
"""Samples between an LS-SVM inverse's time-mode memory points (100 s at 10 kHz); the C counter is an int."""
MAX_NH = 64
"""An LS-SVM inverse's regressor depth (the trained inverses use 1 or 2)."""
MAX_SEED = 2 ** 63 - 1
"""The largest seed taken (numpy's generators take any non-negative integer; this one fits a C int64)."""

MAX_RATE_HZ = 1e7
"""The fastest sampling or control rate taken (10 MHz, far above a DAC/ADC loop's): beyond it a sample period
underflows the discretisations."""


def check_rate(fs, field: str = "--fs") -> float:
    """``fs`` if it is a rate in (0, :data:`MAX_RATE_HZ`] Hz, else a ConfigError naming ``field``.

    Examples
    --------
    >>> check_rate(1e4)
    10000.0
    """
    return float(check_option(fs, field, minimum=0, maximum=MAX_RATE_HZ))


def check_samples(n: float, *, field: str, what: str = "the record", force: bool = False,
                  limit: int = MAX_SAMPLES, remedy: str = "shorten it, or pass --force") -> int:
    """``n`` as an int, or a :class:`~apt_design.errors.ConfigError` naming ``field`` when it is not a finite
    count or exceeds ``limit`` (unless ``force``).

    Examples
    --------
    >>> check_samples(2.0 * 10000, field="--duration")
    20000
    >>> check_samples(1e9 * 1e4, field="--duration")
    Traceback (most recent call last):
    ...
    apt_design.errors.ConfigError: --duration: the record would hold 1e+13 samples, over the limit of 2e+07 (2000 s at 10 kHz); shorten it, or pass --force
    """
    if not math.isfinite(n) or n < 0:
        raise ConfigError(f"{what} would hold {n!r} samples: give finite, positive sizes", field=field)
    if n > limit and not force:
        raise ConfigError(f"{what} would hold {n:.3g} samples, over the limit of {limit:.0e} "
                          f"({limit / 1e4:g} s at 10 kHz); {remedy}", field=field)
    return int(round(n))


def check_declared_rows(shape: tuple, *, path, field: str, limit: int = MAX_SAMPLES) -> None:
    """Refuse (:class:`~apt_design.errors.LogError`) a column whose declared shape is larger than a log can be,
    before its data are read."""
    n = math.prod(int(s) for s in shape)
    if n > limit:
        raise LogError(f"declares {n:.3g} values (shape {tuple(shape)}), over the limit of {limit:.0e} samples "
                       "per column: not a log this tool reads", path=path, field=field)
