"""A result's distribution over many trials: median, 95th percentile toward the bad side, worst, budget.

A sweep reports a figure the way a production test would quote it: not the best case but how it is
spread. ``worse="high"`` for an error (larger is worse), ``"low"`` for a margin; the 95th percentile
is then the value 95 % of trials do better than (the 5th percentile of a margin).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError

__all__ = ["Spread", "spread"]


@dataclass(frozen=True)
class Spread:
    """The distribution of one figure: ``n`` finite values (``missing`` trials gave none), the median, the
    95th percentile toward ``worse``, the worst and best values with their trials, and against the budget
    the trials that miss it."""

    n: int
    missing: int
    median: float
    p95: float
    worst: float
    best: float
    worst_trial: str | None
    worse: str
    budget: float | None
    over_budget: tuple

    def as_dict(self) -> dict:
        return {k: getattr(self, k) for k in ("n", "missing", "median", "p95", "worst", "best", "worst_trial",
                                             "worse", "budget")} | {"over_budget": list(self.over_budget)}


def spread(values, trials, *, worse: str = "high", budget: float | None = None) -> Spread:
    """The distribution of ``values`` (one per trial id of ``trials``; None or non-finite counts as missing).

    Examples
    --------
    >>> s = spread([1.0, 2.0, 3.0, None], ["a", "b", "c", "d"], budget=2.5)
    >>> s.n, s.missing, s.median, s.worst, s.worst_trial, s.over_budget
    (3, 1, 2.0, 3.0, 'c', ('c',))
    >>> spread([10.0, 4.0], ["a", "b"], worse="low", budget=6).over_budget
    ('b',)
    """
    if worse not in ("high", "low"):
        raise ConfigError(f"worse must be high or low, got {worse!r}", field="worse")
    pairs = [(float(v), t) for v, t in zip(values, trials)
             if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)]
    missing = len(list(trials)) - len(pairs)
    if not pairs:
        nan = float("nan")
        return Spread(0, missing, nan, nan, nan, nan, None, worse, budget, ())
    x = np.array([v for v, _ in pairs])
    sign = 1.0 if worse == "high" else -1.0
    k = int(np.argmax(sign * x))
    over = tuple(t for v, t in pairs if budget is not None and sign * (v - budget) > 0)
    return Spread(len(x), missing, float(np.median(x)), float(np.percentile(x, 95 if worse == "high" else 5)),
                  float(x[k]), float(x[int(np.argmin(sign * x))]), pairs[k][1], worse, budget, over)
