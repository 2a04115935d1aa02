"""Where multisine realizations agree: the low-frequency cut of a level-scheduled fit, from the logs.

Random-phase realizations of a multisine at one level give, per excited line, the least-squares FRF
G = Y U⁺ and its residual (:func:`.frf.frf_periodic`): noise, nonlinear distortion, and whatever makes
the realizations disagree (drift, the start-up transient, the hysteresis settling). Relative to |G|
this scatter is a few percent where the mirror's response dominates and grows towards DC. Lines where
it is large carry little about the dynamics but pull a fit's spare modes onto them.

:func:`choose_f_min` puts the cut at the lowest frequency above which, at every level, each octave's
median scatter is at most ``LIMIT`` (10 % of the response) or ``RATIO`` times the whole band's median,
whichever is larger (a noisy rig's band is not cut away); octaves are looked at up to 1/16 of the top
line, and logs that disagree up there are refused. The scatter is relative, so the output's
units, the logs' order and the realizations' numbering do not move the cut.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import ConfigError
from ..io.logs import Log
from .frf import frf_periodic, period_of
from .scheduled import group_by_level

__all__ = ["FMinChoice", "choose_f_min", "line_scatter", "LIMIT", "RATIO"]

LIMIT = 0.10
RATIO = 2.0
SEARCH_TOP = 16.0  # the cut is a low-frequency one: looked for in octaves starting below 1/16 of the top line
_STEPS_PER_OCTAVE = 4


@dataclass(frozen=True)
class FMinChoice:
    """The cut and what decided it.

    Attributes
    ----------
    f_min : float
        Lines below this frequency (Hz) are left out; 0 where no octave scatters beyond the rule or the
        scatter cannot be measured.
    band_scatter : float
        The whole band's median relative scatter (the largest over levels).
    octaves : tuple of (float, float)
        ``(lower edge in Hz, median relative scatter)`` of each octave tried (the largest over levels),
        octaves starting a quarter octave apart.
    reason : str
        Why the cut is where it is, in words.
    """

    f_min: float
    band_scatter: float
    octaves: tuple
    reason: str

    def summary(self) -> str:
        """One line for the command's output."""
        return f"f_min {self.f_min:.3g} Hz: {self.reason}"


def line_scatter(logs: Sequence[Log]) -> tuple[np.ndarray, np.ndarray]:
    """``(f, rel)``: per excited line of one level's realizations, the residual of G = Y U⁺ (noise and
    distortion) relative to |G| (Frobenius norms over the outputs and inputs).

    Examples
    --------
    >>> import numpy as np
    >>> from apt_design.io import make_log
    >>> periods = [np.random.default_rng(k).standard_normal(1024) for k in range(3)]  # white, two periods each
    >>> logs = [make_log(np.arange(2048) / 6400.0, np.tile(p, 2), 0.5 * np.tile(p, 2), meta={"period_samples": 1024})
    ...         for p in periods]
    >>> f, rel = line_scatter(logs)
    >>> bool(rel.max() < 1e-9)  # one static gain in every realization
    True
    """
    logs = list(logs)
    per = period_of(logs[0])
    m = logs[0].u.shape[1]
    if per is None or len(logs) <= m:
        raise ConfigError(f"the scatter between realizations needs periodic logs and more than {m} realizations "
                          f"per level (got {len(logs)})", field="f_min")
    fr = frf_periodic(logs, per)
    n = fr.f.size
    sig2 = fr.noise_std ** 2 + (0.0 if fr.distortion_std is None else np.nan_to_num(fr.distortion_std) ** 2)
    rel = np.sqrt(sig2.reshape(n, -1).sum(axis=1)) / np.maximum(np.linalg.norm(fr.G.reshape(n, -1), axis=1), 1e-300)
    return fr.f, rel


def choose_f_min(logs: Sequence[Log], limit: float = LIMIT, ratio: float = RATIO) -> FMinChoice:
    """The low-frequency cut of a scheduled fit from the scatter between each level's realizations.

    Parameters
    ----------
    logs : sequence of Log
        Periodic multisine realizations at two or more levels (more realizations per level than inputs
        for the scatter to be measured; otherwise the cut is 0, said in ``reason``).
    limit, ratio : float
        An octave is informative once its median scatter is at most ``max(limit, ratio × band)`` at every
        level, ``band`` the whole band's median scatter.

    Returns
    -------
    FMinChoice

    Examples
    --------
    >>> import numpy as np
    >>> from apt_design.io import make_log
    >>> from apt_design.sim import excitation
    >>> t = np.arange(4096) / 6400.0
    >>> rng = np.random.default_rng(0)
    >>> def log(seed, level):  # a drift that differs between realizations, below 20 Hz
    ...     u = excitation("multisine", t, 1.0, f0=5, f1=2500, periods=2, seed=seed)
    ...     u *= level / np.sqrt(np.mean(u ** 2))
    ...     drift = sum(0.05 * level * np.sin(2 * np.pi * f * t + rng.uniform(0, 6.3)) for f in (3.1, 7.7, 12.9))
    ...     y = np.convolve(u, [0.5, 0.3])[:t.size] + drift + 1e-3 * level * rng.standard_normal(t.size)
    ...     return make_log(t, u, y, meta={"period_samples": 2048})
    >>> choice = choose_f_min([log(k, lv) for lv in (0.1, 0.3) for k in range(4)])
    >>> bool(8.0 < choice.f_min < 20.0)
    True
    """
    if not (np.isfinite(ratio) and ratio > 1.0 and np.isfinite(limit) and limit > 0.0):
        raise ConfigError(f"the scatter limit must be positive and the ratio above 1, got {limit!r}, {ratio!r}",
                          field="f_min")
    groups = group_by_level(logs)
    per_level = []
    for g in groups.values():
        try:
            per_level.append(line_scatter(g))
        except ConfigError as exc:
            return FMinChoice(0.0, float("nan"), (), f"no cut ({exc})")
    band = float(max(np.median(rel) for _, rel in per_level))
    bound = max(limit, ratio * band)
    f_lo = min(float(f[0]) for f, _ in per_level)
    f_hi = min(float(f[-1]) for f, _ in per_level)
    edges = f_lo * 2.0 ** (np.arange(int(np.log2(f_hi / f_lo) * _STEPS_PER_OCTAVE)) / _STEPS_PER_OCTAVE)
    octaves = []
    for lo in edges[edges * 2 <= f_hi]:
        meds = [np.median(rel[(f >= lo) & (f < 2 * lo)]) for f, rel in per_level if np.any((f >= lo) & (f < 2 * lo))]
        if meds:
            octaves.append((float(lo), float(max(meds))))
    above = [s > bound for lo, s in octaves if lo <= f_hi / SEARCH_TOP]
    if not any(above):
        return FMinChoice(0.0, band, tuple(octaves), f"every octave's scatter within {100 * bound:.3g} %")
    last = max(i for i, a in enumerate(above) if a)
    if last + 1 >= len(above):
        raise ConfigError(f"the realizations disagree by more than {100 * bound:.3g} % up to "
                          f"{2 * octaves[last][0]:.3g} Hz (the cut is not looked for above 1/{SEARCH_TOP:g} of the band): "
                          "the logs are not repeated multisines of one mirror; give a fixed --f-min", field="f_min")
    return FMinChoice(octaves[last + 1][0], band, tuple(octaves),
                      f"the realizations disagree by {100 * octaves[last][1]:.3g} % in the octave from "
                      f"{octaves[last][0]:.3g} Hz (above {100 * bound:.3g} %)")
