"""Frequency grids for μ-synthesis that follow the problem, not a fixed default.

The D-K iteration fits its D-scales on a grid; where μ is flat (the asymptotes of a closed loop
with near-integrator weights span many decades) a fixed log grid spends its points and the fit's
order on nothing, and where μ peaks sharply it misses the peak. :func:`mu_band_grid` finds the band
where μ varies and matters from a coarse wide sweep with the initial controller, and grids it
densely; :func:`refine_peaks` adds points around the local maxima of μ; :func:`dense_mu_peak`
verifies the final μ on a grid four times denser with each peak refined.
"""

from __future__ import annotations

import math

import numpy as np

from ..analysis.mu import mu_upper
from ..analysis.norms import freq_response
from ..analysis.peaks import maximise_brackets
from .hinf import lft_lower

__all__ = ["mu_band_grid", "refine_peaks", "dense_mu_peak", "POINTS_PER_DECADE"]

POINTS_PER_DECADE = 25
"""Grid density inside the band where μ varies."""

BAND_FLOOR = 0.2
"""Frequencies where μ is below this fraction of its peak do not shape the design."""

FLAT_TOL = 0.02
"""A tail where log μ changes by less than this over a decade is an asymptote (not gridded)."""


def _pole_range(P):
    lam = np.abs(np.linalg.eigvals(np.asarray(P.A, float))) if P.nstates else np.array([1.0])
    lam = lam[lam > 0] if np.any(lam > 0) else np.array([1.0])
    return float(lam.min()), float(lam.max())


def _mu_of(CL, w, blocks):
    return mu_upper(freq_response(CL, w), blocks)


def mu_band_grid(P, K, nmeas: int, ncon: int, blocks, *, per_decade: int = POINTS_PER_DECADE) -> np.ndarray:
    """A log grid over the band where μ of F_l(P, K) varies and exceeds 20 % of its peak.

    Examples
    --------
    >>> from apt_design.synth.examples import DISTILLATION_BLOCKS, distillation_rp_plant
    >>> from apt_design.synth.hinf import hinf
    >>> P = distillation_rp_plant()
    >>> w = mu_band_grid(P, hinf(P, 2, 2).K, 2, 2, DISTILLATION_BLOCKS)
    >>> bool(w.min() < 0.05 and w.max() > 10)
    True
    """
    lo, hi = _pole_range(P)
    CL = lft_lower(P, K, nmeas, ncon)
    klo, khi = _pole_range(CL)
    a = math.floor(math.log10(min(lo, klo))) - 2
    b = math.ceil(math.log10(max(hi, khi))) + 2
    w = np.logspace(a, b, 4 * (b - a) + 1)  # 4 points a decade
    mu = _mu_of(CL, w, blocks)
    peak = float(mu.max())
    keep = mu >= BAND_FLOOR * peak
    lm = np.log(np.maximum(mu, 1e-300))
    i0, i1 = int(np.argmax(keep)), len(w) - 1 - int(np.argmax(keep[::-1]))
    while i0 + 4 <= i1 and abs(lm[i0 + 4] - lm[i0]) < FLAT_TOL:
        i0 += 1  # trim a flat low-frequency asymptote (a decade is 4 points)
    while i1 - 4 >= i0 and abs(lm[i1] - lm[i1 - 4]) < FLAT_TOL:
        i1 -= 1
    wa, wb = math.log10(w[i0]) - 0.5, math.log10(w[i1]) + 0.5
    n = max(int(round((wb - wa) * per_decade)) + 1, 2 * per_decade)
    return np.logspace(wa, wb, n)


def refine_peaks(omega, mu, n_peaks: int = 3, span: float = 0.15) -> np.ndarray:
    """``omega`` with points added around its ``n_peaks`` largest peaks of ``mu``.

    A peak is a local maximum (a grid end included) whose prominence, its height above the higher of
    the lowest points on either side before a higher one, is at least :data:`PEAK_PROMINENCE` of the
    largest value. On a flat stretch (an asymptote, equal to rounding) which point is a local maximum
    is decided by the last digits: such points are no peaks, so the grid does not move when the plant
    is written down differently (refining a plateau gains nothing).

    Examples
    --------
    >>> w = np.logspace(0, 2, 21)
    >>> refine_peaks(w, 1 / (1 + (np.log10(w) - 1.02) ** 2)).size > 21
    True
    >>> flat = np.r_[np.ones(10), 2.0, np.ones(10)]
    >>> bool(np.array_equal(refine_peaks(w, flat), refine_peaks(w, flat * (1 + 1e-13 * np.arange(21)))))
    True
    """
    omega, mu = np.asarray(omega, float), np.asarray(mu, float)
    idx = _prominent(mu)[:n_peaks]
    step = float(np.median(np.diff(np.log10(omega)))) if len(omega) > 1 else span
    extra = [omega[i] * 10 ** (step * f) for i in idx for f in (-0.5, -0.25, 0.25, 0.5)]
    return np.unique(np.r_[omega, extra])


PEAK_PROMINENCE = 1e-3
"""Prominence, relative to the largest value, a local maximum of μ needs to count as a peak."""


PLATEAU_REL = 1e-9
"""Points within this fraction of the largest μ of each other are one flat stretch (equal to rounding)."""


def _prominent(mu: np.ndarray) -> list:
    """Indices of the peaks of ``mu`` (see :func:`refine_peaks`), largest first; a flat top is one peak,
    at its middle."""
    n = len(mu)
    top = float(np.max(mu)) if n else 0.0
    eq = PLATEAU_REL * top
    out = set()
    for i in range(n):
        if not ((i == 0 or mu[i] >= mu[i - 1]) and (i == n - 1 or mu[i] >= mu[i + 1])):
            continue
        a, b = i, i
        while a > 0 and abs(mu[a - 1] - mu[i]) <= eq:
            a -= 1
        while b < n - 1 and abs(mu[b + 1] - mu[i]) <= eq:
            b += 1
        bases = []
        for side in (mu[a - 1::-1] if a > 0 else mu[:0], mu[b + 1:]):
            higher = np.flatnonzero(side > mu[i] + eq)
            walk = side[:higher[0]] if higher.size else side
            if walk.size:
                bases.append(float(walk.min()))
        if mu[i] - max(bases, default=mu[i]) >= PEAK_PROMINENCE * top:
            out.add((a + b) // 2)
    return sorted(out, key=lambda i: (-round(float(mu[i]) / top, 8), i))  # equal heights: by frequency


def dense_mu_peak(P, K, nmeas: int, ncon: int, blocks, omega) -> tuple[float, float]:
    """μ peak (upper bound) of F_l(P, K) on a grid four times denser than ``omega``, its three largest local
    peaks refined together (:func:`~apt_design.analysis.peaks.maximise_brackets`); returns (μ, ω at the peak)."""
    CL = lft_lower(P, K, nmeas, ncon)
    omega = np.asarray(omega, float)
    w = np.logspace(math.log10(omega.min()), math.log10(omega.max()), 4 * len(omega))
    mu = _mu_of(CL, w, blocks)
    best, wbest = float(mu.max()), float(w[int(np.argmax(mu))])
    idx = np.array(sorted((i for i in range(1, len(mu) - 1) if mu[i] >= mu[i - 1] and mu[i] >= mu[i + 1]),
                          key=lambda i: -mu[i])[:3], int)
    if idx.size:  # the three largest local peaks refined together in log ω, to 1e-6 decades
        lw = np.log10(w)
        r = maximise_brackets(lambda lx: _mu_of(CL, 10.0 ** lx, blocks), lw[idx - 1], lw[idx], lw[idx + 1],
                              mu[idx - 1], mu[idx], mu[idx + 1], xtol=1e-6)
        k = int(np.argmax(r.f))
        if r.f[k] > best:
            best, wbest = float(r.f[k]), float(10.0 ** r.x[k])
    return best, wbest
