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

__all__ = ["Margins", "StepMetrics", "DiskMargin", "loop_margins", "discrete_margins", "pade_delay", "loop_delay",
           "digital_loop", "LOOP_DELAY_SAMPLES", "disk_margin", "closed_loop_bandwidth",
           "step_metrics", "closed_loop_step", "pi_controller"]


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


@dataclass(frozen=True)
class StepMetrics:
    """Rise time (10–90 %, s), overshoot (% of final value), settling time (2 %, s), final value."""

    rise_time_s: float
    overshoot_pct: float
    settling_time_s: float
    final_value: float


def pi_controller(kp: float, ki: float) -> control.TransferFunction:
    """u = kp·e + ki·∫e as a transfer function kp + ki/s."""
    return control.tf([kp, ki], [1.0, 0.0])


def _freq(L, w):
    return np.asarray(L(1j * np.asarray(w)), complex).reshape(np.shape(w))


def loop_margins(L, wmin: float = 1e-2, wmax: float = 1e6, npts: int = 20000) -> Margins:
    """Gain and phase margins of the SISO loop ``L`` (any python-control LTI).

    Examples
    --------
    >>> L = control.tf([1.0], [1.0, 2.0, 1.0, 0.0])  # 1/(s (s+1)^2): GM = 2 (6.02 dB)
    >>> m = loop_margins(L)
    >>> round(m.gain_margin_db, 2), round(m.w_phase_crossover, 4)
    (6.02, 1.0)
    """
    w = np.logspace(np.log10(wmin), np.log10(wmax), npts)
    g = _freq(L, w)
    mag = np.abs(g)
    ph = np.unwrap(np.angle(g))
    # phase crossover: Im(L) changes sign while Re(L) < 0 (phase through -180° mod 360°)
    gm = np.inf
    wpc = np.nan
    shifted = (ph + np.pi) / (2 * np.pi)
    cross = np.nonzero(np.floor(shifted[:-1]) != np.floor(shifted[1:]))[0]
    for k in cross:
        target = np.floor(max(shifted[k], shifted[k + 1])) * 2 * np.pi - np.pi

        def f(lw, target=target):
            gg = complex(_freq(L, 10 ** lw))
            # continuous phase near the bracket
            return np.angle(gg * np.exp(-1j * target))

        a, b = np.log10(w[k]), np.log10(w[k + 1])
        try:
            lw = brentq(f, a, b, xtol=1e-12)
        except ValueError:
            lw = 0.5 * (a + b)
        mk = abs(complex(_freq(L, 10 ** lw)))
        g_db = -20 * np.log10(mk)
        if abs(g_db) < abs(gm):
            gm, wpc = g_db, 10 ** lw
    pm = np.inf
    wgc = np.nan
    idx = np.nonzero(np.sign(mag[:-1] - 1) != np.sign(mag[1:] - 1))[0]
    for k in idx:
        lw = brentq(lambda x: abs(complex(_freq(L, 10 ** x))) - 1, np.log10(w[k]), np.log10(w[k + 1]),
                    xtol=1e-12)
        gg = complex(_freq(L, 10 ** lw))
        p = np.degrees(np.angle(gg)) % 360 - 180  # distance above -180°
        if abs(p) < abs(pm):
            pm, wgc = p, 10 ** lw
    return Margins(float(gm), float(pm), float(wpc), float(wgc))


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
    """Balanced disk margin of the SISO loop ``L`` on a dense log grid.

    Examples
    --------
    >>> L = control.tf([1.0], [1.0, 0.0])   # integrator: S − 1/2 = (s − 1)/(2(s + 1)), |·| = 1/2
    >>> round(disk_margin(L).alpha, 6), round(disk_margin(L).phase_margin_deg, 2)
    (2.0, 90.0)
    """
    w = np.logspace(np.log10(wmin), np.log10(wmax), npts)
    g = _freq(L, w)
    dev = np.abs(1.0 / (1.0 + g) - 0.5)
    k = int(np.argmax(dev))
    alpha = 1.0 / dev[k]
    if alpha >= 2.0:
        gm = np.inf
    else:
        gm = 20 * np.log10((1 + alpha / 2) / (1 - alpha / 2))
    return DiskMargin(float(alpha), float(gm), float(np.degrees(2 * np.arctan(alpha / 2))), float(w[k]))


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


def discrete_margins(Ld, npts: int = 100_000) -> dict:
    """Gain and phase margins and crossover of a discrete SISO loop, on a dense grid of the unit circle.

    ``{"gain_margin_db", "phase_margin_deg", "crossover_hz"}``: the first crossings from low
    frequency (infinite margins when there is none).

    Examples
    --------
    >>> import control
    >>> L = control.c2d(control.tf([100.0], [1, 0]), 1e-3, "zoh")
    >>> round(discrete_margins(L)["crossover_hz"], 1)
    15.9
    """
    fs = 1.0 / Ld.dt
    f = np.logspace(-2, np.log10(0.4999 * fs), npts)
    L = np.asarray(Ld(np.exp(2j * np.pi * f / fs))).ravel()
    mag, ph = np.abs(L), np.degrees(np.unwrap(np.angle(L)))
    out = {"gain_margin_db": math.inf, "phase_margin_deg": math.inf, "crossover_hz": math.nan}
    k = np.flatnonzero((mag[:-1] >= 1) & (mag[1:] < 1))
    if k.size:
        k = k[0]
        fc = float(np.interp(0.0, -np.log(mag[k:k + 2]), f[k:k + 2]))
        out["crossover_hz"] = fc
        out["phase_margin_deg"] = float(180 + np.interp(fc, f[k:k + 2], ph[k:k + 2]))
    j = np.flatnonzero(np.floor((ph[:-1] + 180) / 360) != np.floor((ph[1:] + 180) / 360))
    if j.size:
        out["gain_margin_db"] = float(-20 * np.log10(mag[j[0]]))
    return out
