"""The signal at GL's input from the measured angle: the identified linear model inverted, zero-phase.

Used to train the LS-SVM inverse (:mod:`apt_design.lssvm.training`) and to start the Bouc-Wen fit
(:mod:`apt_design.identify.fsm`), both from the same logs.
"""

from __future__ import annotations

import numpy as np

from ..errors import ModelError
from .fsm import FSMModel

__all__ = ["hysteresis_output_from_angle", "default_cutoff_hz", "edge_samples"]


def hysteresis_output_from_angle(model: FSMModel, t, y, *, cutoff_hz: float | None = None,
                                 input_index: int = 0, output_index: int = 0) -> np.ndarray:
    """h (the signal at GL's input) from the measured angle: zero-phase GL⁻¹ in the frequency domain.

    The record is mirrored (even extension) to avoid a wrap-around jump, divided by
    GL(jω) and low-passed with a zero-phase 4th-order Butterworth magnitude at
    ``cutoff_hz``, where 1/GL would amplify sensor noise. The default cutoff is the
    frequency where |GL| has fallen to half its DC value (capped at a fifth of the
    sample rate). The last ``edge_samples(fs, cutoff)`` samples are unreliable (the
    mirror has a kink there); :func:`train_inverse` drops them.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float).reshape(t.size, -1)[:, output_index]
    dt = (t[-1] - t[0]) / (t.size - 1)
    fs = 1.0 / dt
    G = model.linear
    fc = default_cutoff_hz(model, fs, input_index, output_index) if cutoff_hz is None else float(cutoff_hz)
    ext = np.r_[y, y[::-1]]
    f = np.fft.rfftfreq(ext.size, dt)
    Gi = np.asarray(G[output_index, input_index](1j * 2 * np.pi * f)).ravel()
    if np.any(np.abs(Gi) == 0):
        raise ModelError("the linear model has a zero on the frequency grid; cannot invert", field="linear")
    W = 1.0 / np.sqrt(1.0 + (f / fc) ** 8)
    return np.fft.irfft(np.fft.rfft(ext) / Gi * W, n=ext.size)[:y.size]


def default_cutoff_hz(model: FSMModel, fs: float, input_index: int = 0, output_index: int = 0) -> float:
    """Where |GL| first falls to half its DC gain, capped at fs/5 (the default GL⁻¹ low-pass)."""
    G = model.linear[output_index, input_index]
    f = np.logspace(-1, np.log10(0.2 * fs), 400)
    mag = np.abs(np.asarray(G(1j * 2 * np.pi * f)).ravel())
    below = np.flatnonzero(mag < 0.5 * abs(complex(G(0.0))))
    return float(f[below[0]]) if below.size else 0.2 * fs


def edge_samples(fs: float, cutoff_hz: float) -> int:
    """Samples at the record's end spoiled by the zero-phase inversion (four cutoff periods)."""
    return int(np.ceil(4.0 * fs / cutoff_hz))
