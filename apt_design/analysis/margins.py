"""Classical loop figures: gain/phase margins from a dense frequency grid, step metrics.

Crossings are bracketed on a log grid and refined with Brent's method, so the
figures do not depend on a state-space margin routine (python-control's
``stability_margins`` is used only as a cross-check in the tests).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import brentq

from .siso_eval import siso_values

__all__ = ["Margins", "StepMetrics", "DiskMargin", "loop_margins", "pade_delay", "loop_delay",
           "digital_loop", "LOOP_DELAY_SAMPLES", "disk_margin", "closed_loop_bandwidth",
           "step_metrics", "closed_loop_step", "tustin", "digital_loop_margins"]


@dataclass(frozen=True)
class Margins:
    """Smallest gain margin (dB) and phase margin (deg) with their frequencies (rad/s)."""

    gain_margin_db: float
    phase_margin_deg: float
    w_phase_crossover: float
    w_gain_crossover: float

    @property
    def crossover_hz(self) -> float:
        return self.w_gain_crossover / (2 * np.pi)

    def figures(self) -> dict:
        """``{"gain_margin_db", "phase_margin_deg", "crossover_hz"}``, as artefacts record them."""
        return {"gain_margin_db": self.gain_margin_db, "phase_margin_deg": self.phase_margin_deg,
                "crossover_hz": self.crossover_hz}


@dataclass(frozen=True)
class StepMetrics:
    """Rise time (10–90 %, s), overshoot (% of final value), settling time (2 %, s), final value."""

    rise_time_s: float
    overshoot_pct: float
    settling_time_s: float
    final_value: float


def _is_discrete(L) -> bool:
    return bool(getattr(L, "dt", None)) and L.dt is not True


def _freq(L, w):
    """L at s = jω, or at z = e^{jωT} for a discrete loop (ω in rad/s either way)."""
    w = np.asarray(w, float)
    x = np.exp(1j * w * L.dt) if _is_discrete(L) else 1j * w
    if isinstance(L, control.StateSpace) and L.ninputs == L.noutputs == 1:
        return siso_values(L, np.ravel(x)).reshape(np.shape(w))
    return np.asarray(L(x), complex).reshape(np.shape(w))


def loop_margins(L, wmin: float | None = None, wmax: float | None = None, npts: int = 20000) -> Margins:
    """Gain and phase margins of the SISO loop ``L`` (any python-control LTI, continuous or discrete).

    One rule for both: every crossing of the grid is refined by Brent's method, and the margin
    closest to instability counts (the smallest |GM| over the phase crossings, the smallest |PM|
    over the gain crossings), as MATLAB's ``margin``. A continuous loop is evaluated from
    ``wmin`` = 10⁻² to ``wmax`` = 10⁶ rad/s, a discrete one on the unit circle from 2π·10⁻² rad/s
    to just below Nyquist.

    Examples
    --------
    >>> L = control.tf([1.0], [1.0, 2.0, 1.0, 0.0])  # 1/(s (s+1)^2): GM = 2 (6.02 dB)
    >>> m = loop_margins(L)
    >>> round(m.gain_margin_db, 2), round(m.w_phase_crossover, 4)
    (6.02, 1.0)
    >>> Ld = control.c2d(control.tf([100.0], [1, 0]), 1e-3, "zoh")   # discrete: crossover 15.9 Hz
    >>> round(loop_margins(Ld).crossover_hz, 1)
    15.9
    """
    if _is_discrete(L):
        wmin = 2 * np.pi * 1e-2 if wmin is None else wmin
        wmax = 0.4999 * 2 * np.pi / L.dt if wmax is None else wmax
    else:
        wmin, wmax = (1e-2 if wmin is None else wmin), (1e6 if wmax is None else wmax)
    w = np.logspace(np.log10(wmin), np.log10(wmax), npts)
    g = _freq(L, w)
    gm, wpc = _gain_margin(L, w, np.unwrap(np.angle(g)))
    pm, wgc = _phase_margin(L, w, np.abs(g))
    return Margins(float(gm), float(pm), float(wpc), float(wgc))


def _gain_margin(L, w, ph):
    """Smallest |GM| (dB) over the phase crossings (phase through −180° mod 360°), and its frequency."""
    gm, wpc = np.inf, np.nan
    shifted = (ph + np.pi) / (2 * np.pi)
    for k in np.nonzero(np.floor(shifted[:-1]) != np.floor(shifted[1:]))[0]:
        target = np.floor(max(shifted[k], shifted[k + 1])) * 2 * np.pi - np.pi

        def f(lw, target=target):
            return np.angle(complex(_freq(L, 10 ** lw)) * np.exp(-1j * target))

        a, b = np.log10(w[k]), np.log10(w[k + 1])
        try:
            lw = brentq(f, a, b, xtol=1e-12)
        except ValueError:
            lw = 0.5 * (a + b)
        g_db = -20 * np.log10(abs(complex(_freq(L, 10 ** lw))))
        if abs(g_db) < abs(gm):
            gm, wpc = g_db, 10 ** lw
    return gm, wpc


def _phase_margin(L, w, mag):
    """Smallest |PM| (deg, above −180°) over the gain crossings, and its frequency."""
    pm, wgc = np.inf, np.nan
    for k in np.nonzero(np.sign(mag[:-1] - 1) != np.sign(mag[1:] - 1))[0]:
        lw = brentq(lambda x: abs(complex(_freq(L, 10 ** x))) - 1, np.log10(w[k]), np.log10(w[k + 1]),
                    xtol=1e-12)
        p = np.degrees(np.angle(complex(_freq(L, 10 ** lw)))) % 360 - 180
        if abs(p) < abs(pm):
            pm, wgc = p, 10 ** lw
    return pm, wgc


def step_metrics(t, y, final_value: float | None = None) -> StepMetrics:
    """Rise time (10–90 %, linearly interpolated), overshoot and 2 % settling of a step response.

    Examples
    --------
    >>> t = np.linspace(0, 10, 10001)
    >>> round(step_metrics(t, 1 - np.exp(-t)).rise_time_s, 3)   # ln 9 = 2.197
    2.197
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float).ravel()
    yf = float(np.mean(y[-max(1, len(y) // 50):])) if final_value is None else float(final_value)
    y0 = y[0]
    span = yf - y0
    if span == 0:
        return StepMetrics(np.nan, np.nan, np.nan, yf)
    z = (y - y0) / span

    def first_cross(level):
        k = int(np.argmax(z >= level))
        if z[k] < level:
            return np.nan
        if k == 0:
            return t[0]
        return t[k - 1] + (level - z[k - 1]) / (z[k] - z[k - 1]) * (t[k] - t[k - 1])

    rise = first_cross(0.9) - first_cross(0.1)
    over = max(0.0, (np.max(z) - 1.0) * 100.0)
    outside = np.nonzero(np.abs(z - 1.0) > 0.02)[0]
    settle = t[outside[-1] + 1] - t[0] if outside.size and outside[-1] + 1 < t.size else (
        0.0 if not outside.size else np.nan)
    return StepMetrics(float(rise), float(over), float(settle), yf)


def closed_loop_step(L, t) -> tuple[np.ndarray, np.ndarray]:
    """Unit-feedback step response y of L/(1+L) on the time grid ``t``."""
    T = control.feedback(L, 1)
    resp = control.step_response(T, T=np.asarray(t, float))
    return resp.time, np.asarray(resp.outputs).ravel()


@dataclass(frozen=True)
class DiskMargin:
    """Balanced (σ = 0) disk margin α and the gain/phase variations it guarantees together.

    α = 1 / max_ω |S(jω) − 1/2| (Seiler, Packard & Gahinet, IEEE CSM 2020); the loop
    tolerates simultaneous gain in [(1 − α/2)/(1 + α/2), (1 + α/2)/(1 − α/2)] and phase
    within ±2·atan(α/2).
    """

    alpha: float
    gain_margin_db: float
    phase_margin_deg: float
    w_critical: float


def disk_margin(L, wmin: float = 1e-2, wmax: float = 1e6, npts: int = 20000) -> DiskMargin:
    """Balanced disk margin of the SISO loop ``L`` on a dense log grid (python-control's ``disk_margins``).

    Examples
    --------
    >>> L = control.tf([1.0], [1.0, 0.0])   # integrator: S − 1/2 = (s − 1)/(2(s + 1)), |·| = 1/2
    >>> round(disk_margin(L).alpha, 6), round(disk_margin(L).phase_margin_deg, 2)
    (2.0, 90.0)
    """
    # a coarse pass over the band, then a fine one around its minimum: the grid of npts points' resolution
    # at a tenth of the cost of evaluating all of them
    n1 = max(50, int(math.sqrt(npts) * 10))
    w = np.logspace(np.log10(wmin), np.log10(wmax), n1)
    dm = np.asarray(control.disk_margins(L, w, skew=0.0, returnall=True)[0], float).ravel()
    k = int(np.argmin(dm))
    w2 = np.logspace(np.log10(w[max(k - 1, 0)]), np.log10(w[min(k + 1, n1 - 1)]), n1)
    dm2 = np.asarray(control.disk_margins(L, w2, skew=0.0, returnall=True)[0], float).ravel()
    j = int(np.argmin(dm2))
    alpha, wc = (float(dm2[j]), float(w2[j])) if dm2[j] <= dm[k] else (float(dm[k]), float(w[k]))
    gm = np.inf if alpha >= 2.0 - 1e-9 else 20 * np.log10((1 + alpha / 2) / (1 - alpha / 2))
    return DiskMargin(alpha, float(gm), float(np.degrees(2 * np.arctan(alpha / 2))), wc)


def closed_loop_bandwidth(T, wmin: float = 1e-3, wmax: float = 1e7) -> float:
    """First frequency (rad/s) where |T(jω)| falls 3 dB below |T(0)|; nan if it never does."""
    w = np.logspace(np.log10(wmin), np.log10(wmax), 8000)
    mag = np.abs(_freq(T, w))
    ref = mag[0] / np.sqrt(2)
    k = np.flatnonzero((mag[:-1] >= ref) & (mag[1:] < ref))
    if k.size == 0:
        return float("nan")
    return float(10 ** brentq(lambda lw: abs(complex(_freq(T, 10 ** lw))) - ref, np.log10(w[k[0]]),
                              np.log10(w[k[0] + 1])))


LOOP_DELAY_SAMPLES = 1.5
"""A digital loop's delay in samples: the DAC's zero-order hold (half a sample) and one of computation."""


def pade_delay(delay: float, order: int = 6) -> control.StateSpace:
    """A delay of ``delay`` seconds as a Padé approximant of ``order`` (the identity for no delay).

    Examples
    --------
    >>> D = pade_delay(1.5e-4)
    >>> round(float(np.angle(complex(D(1j * 1000.0)))), 4)   # −ωτ at ω = 1000 rad/s
    -0.15
    """
    if delay <= 0:
        return control.ss(control.tf([1.0], [1.0]))
    num, den = control.pade(delay, order)
    return control.ss(control.tf(num, den))


def loop_delay(fs: float, samples: float = LOOP_DELAY_SAMPLES, order: int = 6) -> control.StateSpace:
    """The digital loop's delay at ``fs`` (default 1.5 samples) as a Padé state space, for continuous loops."""
    return pade_delay(samples / fs, order)


def digital_loop(Kd, G, delay_samples: int = 1) -> control.StateSpace:
    """The loop as the firmware runs it: the discrete controller ``Kd``, the plant ``G`` by ZOH at Kd's sample
    time, and ``delay_samples`` of computation delay."""
    Gd = control.c2d(control.ss(G), Kd.dt, "zoh")
    if not delay_samples:
        return control.series(control.ss(Kd), Gd)
    z = control.ss(control.tf([1], [1] + [0] * delay_samples, Kd.dt))
    return control.series(control.ss(Kd), Gd, z)


def tustin(K, dt: float, prewarp_hz: float | None = None) -> control.StateSpace:
    """K by Tustin's map at sample time ``dt``, prewarped at ``prewarp_hz`` (the firmware's discretisation)."""
    import scipy.signal

    dt_eff = dt
    if prewarp_hz:
        w0 = 2 * math.pi * prewarp_hz
        if not (0 < w0 * dt / 2 < math.pi / 2):
            raise ValueError(f"prewarp frequency {prewarp_hz:g} Hz must lie below Nyquist")
        dt_eff = 2 * math.tan(w0 * dt / 2) / w0  # s = (ω0 / tan(ω0 T/2))·(z − 1)/(z + 1)
    K = control.ss(K)
    A, B, C, D, _ = scipy.signal.cont2discrete((K.A, K.B, K.C, K.D), dt_eff, method="bilinear")
    return control.ss(A, B, C, D, dt)


def digital_loop_margins(K, G, fs: float, delay_samples: int = 1, npts: int = 20000) -> tuple[bool, Margins]:
    """(closed loop stable, margins) of the loop as the firmware runs it: K by Tustin prewarped at the
    continuous loop's crossover, G by ZOH, ``delay_samples`` of computation (the commands prewarp as
    ``apt-export`` does, at the crossover unless that breaks its error bound).

    Examples
    --------
    >>> G = control.tf([2e4], [1.0, 1e3])
    >>> stable, m = digital_loop_margins(control.tf([0.05, 100.0], [1.0, 0.0]), G, 10_000.0)
    >>> stable, bool(m.phase_margin_deg > 30)
    (True, True)
    """
    K = control.ss(K)
    wc = loop_margins(control.series(K, control.ss(G))).crossover_hz
    Kd = tustin(K, 1.0 / fs, wc if math.isfinite(wc) and 0 < wc < 0.45 * fs else None)
    L = digital_loop(Kd, G, delay_samples)
    T = control.feedback(L, 1)
    return bool(np.all(np.abs(control.poles(T)) < 1.0)), loop_margins(L, npts=npts)
