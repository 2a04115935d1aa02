"""Seeded FSMs across the class users bring, with the standard excitation set.

A draw is an FSM in the factor form of docs/physics.md (DC gain, one or two electrical lags,
one to four mechanical modes, up to two zero pairs, among them lightly damped
antiresonances next to a mode) with a Bouc-Wen hysteresis (n = 1 or not) and a sensor
noise level. :func:`standard_logs` simulates the campaign a commissioning engineer
records: a small chirp and a multisine for the linear part, two large sines for the
hysteresis, and a triangle and a random log held out for validation. The truth is
simulated at ``oversample`` times the log rate and sampled.

:func:`shape_error` compares an identified model with the truth on the product K·d·GL,
which the Bouc-Wen scale ambiguity (docs/physics.md, Bouc-Wen) leaves invariant.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.signal

from ..paper import RIG_FS_HZ
from ..io.logs import Log
from ..models.fsm import FSMModel, Mode, fsm_linear
from ..models.hysteresis import BoucWen
from .generate import generate_fsm_log
from .predict import nrmse, predict_log, with_trend

__all__ = ["FSMDraw", "draw_fsm", "fsm_class", "ClassLogs", "standard_logs", "campaign_logs", "shape_error",
           "held_out_scores", "kdgl"]

LARGE_V = 50.0   # the large sines' amplitude: half a 0-100 V piezo amplifier's swing
SMALL_V = 0.5    # the broadband logs' amplitude: small signal, hysteresis barely opens


@dataclass(frozen=True)
class FSMDraw:
    """One generated FSM: the true model, its factors and the log noise (µrad RMS)."""

    model: FSMModel
    K: float
    taus: tuple
    modes: tuple
    noise: float
    seed: int

    @property
    def n_zero_pairs(self) -> int:
        return sum(m.wz is not None for m in self.modes)

    def describe(self) -> str:
        """One line: gain, lags, modes (Hz, ζ, zeros), Bouc-Wen and noise."""
        bw = self.model.hysteresis[0]
        md = ", ".join(f"{m.w / 2 / np.pi:.0f} Hz ζ{m.xi:.2f}" +
                       (f" (zero {m.wz / 2 / np.pi:.0f} Hz ζ{m.xiz:.2f})" if m.wz else "") for m in self.modes)
        lags = ", ".join(f"{1 / (2 * np.pi * t):.0f} Hz" for t in self.taus)
        return (f"seed {self.seed}: K {self.K:.1f}, lags {lags}, modes {md}; Bouc-Wen d {bw.d:.3f} "
                f"alpha {bw.alpha:.3f} beta {bw.beta:.3g} gamma {bw.gamma:.3g} n {bw.n:.2f}; noise {self.noise:.3f}")


def _log_uniform(rng, lo, hi):
    return float(np.exp(rng.uniform(np.log(lo), np.log(hi))))


def _modes(rng) -> list:
    n_modes = int(rng.integers(1, 5))
    # frequencies log-uniform in 100 Hz-5 kHz, at least a factor 1.3 apart
    while True:
        f = np.sort([_log_uniform(rng, 100.0, 4500.0) for _ in range(n_modes)])
        if np.all(np.diff(np.log(f)) > np.log(1.3)):
            break
    modes = [[2 * np.pi * fi, _log_uniform(rng, 0.01, 0.6), None, None] for fi in f]
    n_zeros = int(rng.integers(0, min(2, n_modes) + 1))
    for i in rng.choice(n_modes, size=n_zeros, replace=False):
        # an antiresonance next to its mode, lightly damped, never closer than 3 % in frequency
        ratio = float(np.exp(rng.choice([-1, 1]) * rng.uniform(np.log(1.03), np.log(1.4))))
        modes[i][2] = modes[i][0] * ratio
        modes[i][3] = _log_uniform(rng, 0.01, 0.3)
    return [Mode(*m) for m in modes]


def _bouc_wen(rng) -> BoucWen:
    d = rng.uniform(1.05, 1.5)
    alpha = -rng.uniform(0.1, 0.5) * d / 1.4
    beta1 = rng.uniform(0.01, 0.04)
    gamma1 = beta1 * rng.uniform(-0.4, 0.4)
    n = 1.0 if rng.uniform() < 0.6 else float(rng.choice([1.5, 2.0]))
    # keep the saturation level |alpha|/(beta + gamma) of h where n = 1 puts it
    h_sat = abs(alpha) / (beta1 + gamma1)
    scale = h_sat ** (1.0 - n)
    return BoucWen(float(d), float(alpha), float(beta1 * scale), float(gamma1 * scale), n)


def draw_fsm(seed: int) -> FSMDraw:
    """One seeded FSM of the class.

    Examples
    --------
    >>> d = draw_fsm(3)
    >>> d.model.ninputs, 1 <= len(d.modes) <= 4, d.n_zero_pairs <= 2
    (1, True, True)
    """
    rng = np.random.default_rng([20261216, int(seed)])
    K = _log_uniform(rng, 5.0, 40.0)
    taus = tuple(1 / (2 * np.pi * _log_uniform(rng, 200.0, 5000.0)) for _ in range(int(rng.integers(1, 3))))
    modes = tuple(_modes(rng))
    bw = _bouc_wen(rng)
    noise = _log_uniform(rng, 0.01, 0.2)
    G = fsm_linear(K, None, 0.0, taus, modes)
    model = FSMModel(G, (bw,), provenance={"source": f"generated FSM class, seed {seed}"})
    return FSMDraw(model, K, taus, modes, noise, int(seed))


def fsm_class(n: int, seed: int = 0):
    """``n`` draws with seeds ``seed, seed + 1, ...``."""
    return [draw_fsm(seed + i) for i in range(n)]


@dataclass(frozen=True)
class ClassLogs:
    """The campaign for one draw: logs to identify from, held-out logs with their noise-free outputs."""

    train: list
    held: list
    held_clean: list


def standard_logs(draw: FSMDraw, *, fs: float = RIG_FS_HZ, oversample: int = 10, f1: float = 2000.0,
                  intersample: str = "foh", offset_y: float = 0.0, drift_y: float = 0.0,
                  delay: float = 0.0, offset_u: float = 0.0) -> ClassLogs:
    """The campaign of :func:`campaign_logs` for a draw, seeded by the draw's seed at its noise."""
    return campaign_logs(draw.model, seed=draw.seed, noise=draw.noise, fs=fs, oversample=oversample, f1=f1,
                         intersample=intersample, offset_y=offset_y, drift_y=drift_y, delay=delay, offset_u=offset_u)


def campaign_logs(m: FSMModel, *, seed: int, noise: float, fs: float = RIG_FS_HZ, oversample: int = 10,
                  f1: float = 2000.0, intersample: str = "foh", offset_y: float = 0.0,
                  drift_y: float = 0.0, delay: float = 0.0, offset_u: float = 0.0) -> ClassLogs:
    """Chirp and multisine (1 Hz-f1, small), sines at 1 and 10 Hz (large); held out: a 2 Hz triangle
    and 0-10 Hz random noise at 60 % of the large amplitude; ``noise`` µrad RMS on every output; the
    input between samples as ``intersample``, a sensor offset and drift on every log
    (:func:`apt_design.sim.generate.generate_fsm_log`); the noise-free outputs are without them. ``delay`` (s)
    delays every response (an input-to-output latency on top of the model's own), the noise-free ones too;
    ``offset_u`` (V) offsets the input the mirror sees on every log; the noise-free outputs are then the
    generator's without the sensor's noise, offset and drift."""
    if delay:
        m = replace(m, delay=m.delay + delay)
    s, nz = 100 * int(seed), noise
    kw = dict(fs=fs, noise=nz, oversample=oversample, intersample=intersample, offset_y=offset_y, drift_y=drift_y,
              offset_u=offset_u)
    train = [generate_fsm_log(m, "chirp", duration=2, amplitude=SMALL_V, f0=1, f1=f1, seed=s + 1, **kw),
             generate_fsm_log(m, "multisine", duration=2, amplitude=SMALL_V, f0=1, f1=f1, periods=4, seed=s + 2,
                              **kw),
             generate_fsm_log(m, "sine", duration=2, amplitude=LARGE_V, freq=1, seed=s + 3, **kw),
             generate_fsm_log(m, "sine", duration=1, amplitude=LARGE_V, freq=10, seed=s + 4, **kw)]
    held_specs = [dict(kind="triangle", duration=1, amplitude=0.6 * LARGE_V, freq=2, seed=s + 5),
                  dict(kind="random", duration=2, amplitude=0.6 * LARGE_V, f1=10, seed=s + 6)]
    held = [generate_fsm_log(m, **h, **kw) for h in held_specs]
    if offset_u:  # what the mirror did, the sensor's noise, offset and drift left out
        quiet = {**kw, "noise": 0.0, "offset_y": 0.0, "drift_y": 0.0}
        clean = [generate_fsm_log(m, **h, **quiet).y for h in held_specs]
    else:
        clean = [predict_log(m, lg, oversample=oversample).y for lg in held]  # under the hold each log states
    return ClassLogs(train, held, clean)


def kdgl(model: FSMModel, f) -> np.ndarray:
    """K·d·GL(j2πf) of a model (d = 1 without hysteresis): the product the Bouc-Wen scale leaves invariant."""
    f = np.asarray(f, float)
    d = model.hysteresis[0].d if model.hysteresis else 1.0
    G = model.linear
    s = 2j * np.pi * f
    out = np.empty(f.size, complex)
    A, B, C, D = (np.asarray(x, float) for x in (G.A, G.B, G.C, G.D))
    eye = np.eye(A.shape[0])
    for i, si in enumerate(s):
        out[i] = (C @ np.linalg.solve(si * eye - A, B) + D)[0, 0] if A.size else D[0, 0]
    return d * out


def shape_error(identified: FSMModel, truth: FSMModel, chirp: Log, *, min_coherence: float = 0.99,
                n_points: int = 200) -> tuple[float, tuple]:
    """Largest complex relative error of K·d·GL over the band where the chirp's coherence exceeds
    ``min_coherence``; returns (error, (f_lo, f_hi))."""
    nps = int(2 ** np.floor(np.log2(max(256, chirp.n // 8))))  # the Welch segments of identify.frf_h1
    fc, coh = scipy.signal.coherence(chirp.u[:, 0], chirp.y[:, 0], fs=chirp.fs, nperseg=nps)
    ok = (fc > 0) & (coh >= min_coherence)
    if not np.any(ok):
        return float("nan"), (float("nan"), float("nan"))
    f = np.logspace(np.log10(fc[ok].min()), np.log10(fc[ok].max()), n_points)
    f = f[np.interp(f, fc, coh) >= min_coherence]
    ref = kdgl(truth, f)
    err = np.abs(kdgl(identified, f) - ref) / np.abs(ref)
    return float(err.max()), (float(f.min()), float(f.max()))


def held_out_scores(model: FSMModel, logs: ClassLogs, trend: int | None = None) -> list:
    """Per held-out log: (NRMSE of the model under the log's hold, NRMSE of the noise-free truth = the noise
    floor), fractions; with ``trend``, each with the log's offset and drift of that degree fitted to its
    residual (:func:`apt_design.sim.predict.with_trend`), the model's and the truth's alike."""
    return [(nrmse(lg.y, with_trend(lg.y, predict_log(model, lg).y, trend)), nrmse(lg.y, with_trend(lg.y, yc, trend)))
            for lg, yc in zip(logs.held, logs.held_clean)]
