"""Weights from targets: the H∞/μ problem of one FSM axis posed from the model and the loop it will run in.

The paper's weights (:data:`~apt_design.synth.weights.PAPER_WEIGHTS_SIM`) are numbers in the paper's
units for the paper's plant. Here the problem is posed on the plant normalised to unit low-frequency
gain, G/g₀, so the design does not depend on the output unit (µrad, mrad, arcsec): the controller
for G is K/g₀. The weights of one bandwidth ω_b are

* ``w1`` = makeweight(1/``low_error``, ω_b, 1/``peak_sensitivity``): |S| below ``low_error`` at
  low frequency, crossing 1 at ω_b, peak at most ``peak_sensitivity``;
* ``w2`` = makeweight(``low_effort``, ``effort_corner``·ω_b, ``high_effort``·peak, order 2): the
  controller's gain (in units of 1/g₀) free below the crossover and rolled off above, second order, to
  below the resonances' peak (``peak`` = max |G|/g₀, :func:`resonance_peak`);
* ``wu`` = makeweight(``uncertainty_dc``, ω_u, 2): input-multiplicative uncertainty, ``uncertainty_dc``
  at low frequency and 100 % at ω_u = 2π·``uncertainty_hz`` (default fs/4: sampling and hold);
* ``wr`` = 1.

The design includes the digital loop's delay (1.5 samples, second-order Padé). The bandwidth is not
given: :func:`search_bandwidth` scans ω_b from low to high and keeps the largest whose verified
controller meets the margin targets on the digital loop (Tustin K, ZOH G, one sample of computation) — the fastest loop
the plant, the sampling rate and the delay allow.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import control
import numpy as np

from ..analysis.margins import LOOP_DELAY_SAMPLES, digital_loop_margins, loop_delay
from ..errors import ConfigError, SynthesisError
from .hinf import HinfResult, hinf_fsm
from .weights import FSMWeights, makeweight

__all__ = ["DesignTargets", "BandwidthTrial", "BandwidthChoice", "plant_gain", "resonance_peak", "target_weights",
           "search_bandwidth", "design_plant"]


@dataclass(frozen=True)
class DesignTargets:
    """What the automatic weights ask for, and the margins a design must keep on the digital loop."""

    gain_margin_db: float = 6.0
    phase_margin_deg: float = 45.0
    low_error: float = 1e-3
    peak_sensitivity: float = 2.0
    low_effort: float = 0.05
    effort_corner: float = 10.0
    high_effort: float = 10.0
    uncertainty_dc: float = 0.1
    uncertainty_hz: float | None = None
    min_hz: float | None = None
    max_hz: float | None = None

    def __post_init__(self):
        for k, v in asdict(self).items():
            if v is not None and not (np.isfinite(v) and v > 0):
                raise ConfigError(f"the design target {k} must be a positive number, got {v!r}", field=k)
        if not (self.low_error < 1 < self.peak_sensitivity):
            raise ConfigError("low_error must be below 1 and peak_sensitivity above 1", field="low_error")
        if not (self.low_effort < 1 < self.high_effort and self.uncertainty_dc < 1):
            raise ConfigError("low_effort and uncertainty_dc must be below 1, high_effort above 1",
                              field="low_effort")

    def band(self, fs: float) -> tuple[float, float]:
        """The bandwidths searched (Hz): ``min_hz``…``max_hz``, by default fs/500 … fs/8."""
        lo, hi = self.min_hz or fs / 500, self.max_hz or fs / 8
        if not lo < hi:
            raise ConfigError(f"the bandwidth search needs min_hz < max_hz, got {lo:g} and {hi:g}", field="min_hz")
        return lo, hi


@dataclass(frozen=True)
class BandwidthTrial:
    """One design of the search: its bandwidth (Hz), γ, margins on the digital loop, and whether it passed."""

    bandwidth_hz: float
    gamma: float
    gain_margin_db: float
    phase_margin_deg: float
    crossover_hz: float
    passed: bool
    reason: str = ""


@dataclass(frozen=True)
class BandwidthChoice:
    """The chosen bandwidth, its weights (for the normalised plant), the scale g₀, the design, every trial."""

    bandwidth_hz: float
    weights: FSMWeights
    scale: float
    result: HinfResult
    trials: tuple
    targets: DesignTargets = field(default_factory=DesignTargets)
    peak: float = 1.0

    def figures(self) -> dict:
        """The targets and the search, as the controller file records them."""
        return {"weights": "auto", "design_bandwidth_hz": self.bandwidth_hz, "plant_gain": self.scale,
                "resonance_peak": self.peak,
                "targets": {k: v for k, v in asdict(self.targets).items() if v is not None},
                "bandwidth_trials": [asdict(t) for t in self.trials]}


def plant_gain(G) -> float:
    """g₀: |G| at DC, or at a decade below its slowest pole when G has a pole at the origin.

    Examples
    --------
    >>> plant_gain(control.tf([20.0], [1e-3, 1.0]))
    20.0
    """
    G = control.ss(G)
    p = np.abs(control.poles(G))
    w = 0.0 if (p.size == 0 or p.min() > 1e-9) else 0.1 * max(p[p > 1e-9].min() if (p > 1e-9).any() else 1.0, 1e-6)
    g = float(np.abs(np.asarray(G(1j * w))).max())
    if not (np.isfinite(g) and g > 0):
        raise ConfigError(f"the plant's low-frequency gain is {g!r}: no weights can be scaled to it", field="model")
    return g


def resonance_peak(G) -> float:
    """max |G(jω)| / g₀ (at least 1): how far the plant's resonances rise above its low-frequency gain.

    Examples
    --------
    >>> w = 2 * np.pi * 300.0
    >>> round(resonance_peak(control.tf([w * w], [1.0, 2 * 0.05 * w, w * w])), 1)
    10.0
    """
    G = control.ss(G)
    p = np.abs(control.poles(G))
    p = p[p > 1e-9]
    lo, hi = (p.min() / 100, p.max() * 10) if p.size else (1e-2, 1e6)
    w = np.geomspace(lo, hi, 4000)
    mag = np.abs(np.asarray(G.frequency_response(w).complex)).reshape(-1)
    return max(1.0, float(mag.max()) / plant_gain(G))


def target_weights(bandwidth_hz: float, fs: float, targets: DesignTargets = DesignTargets(),
                   peak: float = 1.0) -> FSMWeights:
    """The weights of the module's docstring for one bandwidth, on the plant of unit low-frequency gain.

    ``peak`` (:func:`resonance_peak`) raises w2's high-frequency gain, so that the controller rolls off
    (second order) below the resonances' loop gain.

    Examples
    --------
    >>> W = target_weights(100.0, 10_000.0)
    >>> round(abs(complex(W.w1(2j * np.pi * 100.0))), 3)
    1.0
    """
    wb = 2 * np.pi * bandwidth_hz
    wu_hz = targets.uncertainty_hz or fs / 4
    t = targets
    return FSMWeights(makeweight(1 / t.low_error, wb, 1 / t.peak_sensitivity),
                      makeweight(t.low_effort, t.effort_corner * wb, t.high_effort * max(peak, 1.0), order=2),
                      control.tf([1.0], [1.0]), makeweight(t.uncertainty_dc, 2 * np.pi * wu_hz, 2.0))


def design_plant(G, fs: float, delay_samples: float = LOOP_DELAY_SAMPLES) -> control.StateSpace:
    """The plant the weights see: G/g₀ with the loop's delay (second-order Padé) at its input."""
    return control.series(loop_delay(fs, delay_samples, order=2), control.ss(G) / plant_gain(G))


def _trial(G, fs, f, targets, delay_samples, quick, g0: float, peak: float) -> tuple[BandwidthTrial, HinfResult | None]:
    try:
        res = hinf_fsm(design_plant(G, fs, delay_samples), target_weights(f, fs, targets, peak), quick=quick)
    except SynthesisError as exc:
        return BandwidthTrial(f, np.inf, -np.inf, -np.inf, 0.0, False, exc.message[:120]), None
    stable, m = digital_loop_margins(control.ss(res.K) / g0, G, fs)
    ok = (stable and m.gain_margin_db >= targets.gain_margin_db  # a PM signed as MATLAB's: its distance counts
          and abs(m.phase_margin_deg) >= targets.phase_margin_deg)
    why = "" if ok else ("unstable with the delay" if not stable else
                         f"GM {m.gain_margin_db:.2f} dB, PM {m.phase_margin_deg:.1f} deg")
    return BandwidthTrial(f, res.gamma, m.gain_margin_db, m.phase_margin_deg, m.crossover_hz, ok, why), res


def search_bandwidth(G, fs: float, targets: DesignTargets = DesignTargets(), *,
                     delay_samples: float = LOOP_DELAY_SAMPLES, steps: int = 6, progress=None) -> BandwidthChoice:
    """The largest bandwidth whose H∞ controller meets the margin targets on the loop with the delay.

    The lowest bandwidth of ``targets.band(fs)`` must pass; when the band is the default one, its bottom moves
    down by factors of 4 to fs/20000 until one does (else :class:`~apt_design.errors.SynthesisError` with a
    remedy). The search then bisects in log between the last that passed and the first that
    failed (the top of the band at the start), ``steps`` times. The chosen design is recomputed with
    the full verification; if that one misses the targets, the search steps back.

    Examples
    --------
    >>> G = control.tf([20.0], [1 / (2 * np.pi * 500) ** 2, 2 * 0.5 / (2 * np.pi * 500), 1.0])
    >>> c = search_bandwidth(G, 10_000.0, steps=2)
    >>> bool(c.bandwidth_hz > 20.0), c.trials[0].passed
    (True, True)
    """
    lo, hi = targets.band(fs)
    trials: list[BandwidthTrial] = []
    g0, peak = plant_gain(G), resonance_peak(G)  # once: every trial scales and shapes by them

    def attempt(f, quick=True):
        t, res = _trial(G, fs, f, targets, delay_samples, quick, g0, peak)
        trials.append(t)
        if progress:
            progress(f"bandwidth {f:.4g} Hz: " + (f"gamma {t.gamma:.4g}, GM {t.gain_margin_db:.2f} dB, PM "
                                                 f"{t.phase_margin_deg:.1f} deg" if t.passed else f"refused ({t.reason})"))
        return t.passed, res

    fail = hi
    floor = lo if targets.min_hz is not None else fs / 20000  # a default band's bottom moves down if need be
    while not attempt(lo)[0]:
        if lo / 4 < floor * (1 - 1e-9):
            raise SynthesisError(f"no bandwidth from {lo:.4g} Hz up meets GM {targets.gain_margin_db:g} dB / PM "
                                 f"{targets.phase_margin_deg:g} deg on the loop with {delay_samples:g} samples of "
                                 f"delay at {fs:g} Hz ({trials[-1].reason}): lower min_hz or the margin targets, "
                                 "or give weights (--weights)")
        fail, lo = lo, lo / 4
    best = lo
    for _ in range(steps):
        mid = float(np.sqrt(best * fail))
        best, fail = (mid, fail) if attempt(mid)[0] else (best, mid)
    while True:
        ok, res = attempt(best, quick=False)
        if ok:
            break
        passed = [t.bandwidth_hz for t in trials if t.passed and t.bandwidth_hz < best]
        if not passed:  # the full verification moved every controller past the targets
            raise SynthesisError(f"the verified design at {best:.4g} Hz misses the margin targets "
                                 f"({trials[-1].reason}): lower max_hz or the margin targets, or give weights (--weights)")
        best = max(passed)
    return BandwidthChoice(best, target_weights(best, fs, targets, peak), g0, res,
                           tuple(sorted(trials, key=lambda t: t.bandwidth_hz)), targets, peak)
