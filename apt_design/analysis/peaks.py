"""Several scalar peaks refined at once: a bracketed maximiser whose every step is one batched evaluation.

Refining the local maxima of σ̄(G(jω)) or μ(ω) one at a time with a scalar optimiser costs one
frequency response per call; evaluated together, a step for every peak costs about one call.
Each bracket (a, m, b) with f(m) ≥ f(a), f(b) is shrunk by parabolic steps (superlinear on a
smooth peak), with a golden-section step wherever the parabola is unusable or the bracket did
not halve over the last two steps (linear on a kink, where two singular values cross).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

import numpy as np

__all__ = ["BracketMaxima", "maximise_brackets"]

GOLDEN = 0.3819660112501051
"""(3 − √5)/2: the golden-section step, as a fraction of the larger side of the bracket."""


@dataclass(frozen=True)
class BracketMaxima:
    """``x``, ``f``: the best point of each bracket and its value; ``evaluations``: batched calls made."""

    x: np.ndarray
    f: np.ndarray
    evaluations: int


def _trial_points(a, m, b, fa, fm, fb, force_golden):
    """The next point in each bracket: the parabola's vertex when it lies well inside, else golden section."""
    r, q = (m - a) * (fm - fb), (m - b) * (fm - fa)
    den = 2.0 * (r - q)
    with np.errstate(divide="ignore", invalid="ignore"):
        u = m - ((m - a) * r - (m - b) * q) / den
    big_right = (b - m) > (m - a)
    golden = np.where(big_right, m + GOLDEN * (b - m), m - GOLDEN * (m - a))
    eps = 1e-3 * (b - a)
    bad = ~np.isfinite(u) | (u <= a + eps) | (u >= b - eps) | force_golden
    u = np.where(bad, golden, u)
    close = np.abs(u - m) < eps  # a point on top of m teaches nothing: step off it towards the larger side
    return np.where(close, np.where(big_right, m + eps, m - eps), u)


def maximise_brackets(f: Callable[[np.ndarray], np.ndarray], a, m, b, fa, fm, fb, *, xtol, ftol: float = 0.0,
                      stall: int = 6, max_iter: int = 200) -> BracketMaxima:
    """Maximise f in every bracket a < m < b (f(m) ≥ f(a), f(b)) with one call of f per step for all.

    Parameters
    ----------
    f : callable
        Takes an array of points, returns f at each (the batched evaluation).
    a, m, b, fa, fm, fb : array_like
        The brackets and f at their points (e.g. a grid's local maxima and their neighbours).
    xtol : float or array_like
        Stop a bracket once b − a is at most this.
    ftol : float
        Also stop a bracket once f(a) and f(b) are within ``ftol``·|f(m)| of f(m) (the peak is flat to that
        precision), or once f(m) has not risen by more than that in ``stall`` steps (the steps only move through
        the rounding noise of f). 0: refine to ``xtol``.

    Examples
    --------
    >>> a, m, b = np.array([1.0, 7.0]), np.array([1.5, 7.5]), np.array([2.0, 8.0])
    >>> r = maximise_brackets(np.sin, a, m, b, np.sin(a), np.sin(m), np.sin(b), xtol=1e-10)
    >>> np.round(r.x / np.pi, 8)
    array([0.5, 2.5])
    """
    a, m, b, fa, fm, fb = (np.array(v, float, ndmin=1) for v in (a, m, b, fa, fm, fb))
    xtol = np.broadcast_to(np.asarray(xtol, float), a.shape)
    width = np.stack([b - a] * 3)  # the bracket's width now and one and two steps ago
    calls, ref, rose = 0, fm.copy(), np.zeros(a.shape, int)  # f(m) at its last real rise, and that step
    for it in range(max_iter):
        live = (b - a > xtol) & ((fm - np.minimum(fa, fb) > ftol * np.abs(fm)) & (it - rose < stall) | (ftol == 0))
        act = np.flatnonzero(live)
        if not act.size:
            break
        slow = width[2, act] * 0.5 < width[0, act]
        u = _trial_points(a[act], m[act], b[act], fa[act], fm[act], fb[act], slow)
        fu = np.asarray(f(u), float)
        calls += 1
        up, right = fu >= fm[act], u > m[act]
        # f(u) ≥ f(m): u is the new middle, the old middle a side; else u is the new side
        na = np.where(up, np.where(right, m[act], a[act]), np.where(right, a[act], u))
        nb = np.where(up, np.where(right, b[act], m[act]), np.where(right, u, b[act]))
        nfa = np.where(up, np.where(right, fm[act], fa[act]), np.where(right, fa[act], fu))
        nfb = np.where(up, np.where(right, fb[act], fm[act]), np.where(right, fu, fb[act]))
        m[act], fm[act] = np.where(up, u, m[act]), np.where(up, fu, fm[act])
        a[act], b[act], fa[act], fb[act] = na, nb, nfa, nfb
        width[2, act], width[1, act], width[0, act] = width[1, act], width[0, act], b[act] - a[act]
        up = act[fm[act] > ref[act] + ftol * np.abs(ref[act])]
        ref[up], rose[up] = fm[up], it + 1
    return BracketMaxima(m, fm, calls)
