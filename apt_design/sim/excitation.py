"""Excitation and reference signals: chirp, multisine, sine, triangle, square, random, step."""

from __future__ import annotations

import numpy as np
import scipy.signal

from ..errors import ConfigError
from ..signals import EXCITATIONS

__all__ = ["EXCITATIONS", "excitation", "SCANNING", "POINTING", "scanning_reference", "pointing_reference"]

SCANNING = {"kind": "triangle", "amplitude": 200.0, "freq": 1.0}
"""The paper's micro-scan (Fig. 10, Table I): a ±200 µrad triangle at 1 Hz."""
POINTING = {"kind": "sine", "amplitude": 300.0, "freq": 0.5}
"""The paper's moving target (Table I): 300 µrad at 0.5 Hz."""


def scanning_reference(t, phase_s: float = 0.0, freq: float | None = None) -> np.ndarray:
    """The scanning reference (:data:`SCANNING`) at ``t`` shifted by ``phase_s`` (µrad)."""
    return excitation("triangle", np.asarray(t) + phase_s, SCANNING["amplitude"], freq=freq or SCANNING["freq"])


def pointing_reference(t) -> np.ndarray:
    """The pointing reference (:data:`POINTING`) at ``t`` (µrad)."""
    return excitation("sine", t, POINTING["amplitude"], freq=POINTING["freq"])


def excitation(kind: str, t, amplitude: float = 1.0, *, freq: float = 1.0, f0: float = 1.0,
               f1: float = 500.0, offset: float = 0.0, t_step: float | None = None,
               periods: int = 1, seed: int = 0) -> np.ndarray:
    """One excitation signal sampled at ``t``.

    Parameters
    ----------
    kind : str
        One of :data:`EXCITATIONS`.
    t : array (n,)
        Sample times (s), uniform, starting at 0.
    amplitude : float
        Peak value (for ``multisine`` and ``random``: the largest absolute value).
    freq : float
        Frequency (Hz) of ``sine``, ``am-sine``, ``triangle`` and ``square``. ``am-sine``
        is a sine whose amplitude grows linearly from a tenth of ``amplitude`` to all of
        it over the record: reversals at many levels, what hysteresis identification needs.
    f0, f1 : float
        Band (Hz) of ``chirp`` (logarithmic sweep) and ``multisine``;
        ``random`` is low-pass noise up to ``f1``.
    offset : float
        Added constant.
    t_step : float, optional
        Time of the ``step`` (default: a tenth of the record).
    periods : int
        Number of identical periods of a ``multisine`` in the record.
    seed : int
        Seed of ``multisine`` phases and ``random`` noise.

    Examples
    --------
    >>> t = np.arange(10000) * 1e-4
    >>> x = excitation("triangle", t, 2.0, freq=2.0)
    >>> float(np.max(np.abs(x))) <= 2.0
    True
    """
    t = np.asarray(t, float)
    if t.size < 2:
        raise ConfigError("an excitation needs at least 2 samples", field="duration")
    dt = t[1] - t[0]
    fs = 1.0 / dt
    T = t[-1] - t[0] + dt
    if kind in ("chirp", "multisine", "random") and not (0 < f0 < f1 <= fs / 2 or kind == "random"):
        raise ConfigError(f"band {f0:g}–{f1:g} Hz does not fit below Nyquist {fs / 2:g} Hz", field="f1")
    if kind == "chirp":
        x = scipy.signal.chirp(t, f0=f0, t1=t[-1], f1=f1, method="logarithmic", phi=-90)
    elif kind == "multisine":
        rng = np.random.default_rng(seed)
        P = T / max(1, int(periods))
        k = np.arange(max(1, int(np.ceil(f0 * P))), int(np.floor(f1 * P)) + 1)
        if k.size == 0:
            raise ConfigError(f"period of {P:g} s has no harmonic in {f0:g}–{f1:g} Hz", field="duration")
        ph = rng.uniform(0, 2 * np.pi, k.size)
        x = np.empty(t.size)
        step = max(1, 2_000_000 // k.size)  # rows of the (samples x harmonics) sum at a time: bounded memory
        for i in range(0, t.size, step):
            x[i:i + step] = np.cos(2 * np.pi * np.outer(t[i:i + step], k / P) + ph).sum(axis=1)
        x /= np.max(np.abs(x))
    elif kind == "sine":
        x = np.sin(2 * np.pi * freq * t)
    elif kind == "am-sine":
        x = (0.1 + 0.9 * (t - t[0]) / (t[-1] - t[0])) * np.sin(2 * np.pi * freq * t)
    elif kind == "triangle":
        x = scipy.signal.sawtooth(2 * np.pi * freq * t + np.pi / 2, width=0.5)
    elif kind == "square":
        x = scipy.signal.square(2 * np.pi * freq * t)
    elif kind == "random":
        rng = np.random.default_rng(seed)
        w = rng.standard_normal(t.size + 2000)
        sos = scipy.signal.butter(4, min(f1, 0.45 * fs), fs=fs, output="sos")
        x = scipy.signal.sosfiltfilt(sos, w)[1000:-1000]
        x /= np.max(np.abs(x))
    elif kind == "step":
        ts = 0.1 * T if t_step is None else t_step
        x = (t >= ts).astype(float)
    else:
        raise ConfigError(f"unknown excitation '{kind}' (choose from {', '.join(EXCITATIONS)})",
                          field="excitation")
    return offset + amplitude * x
