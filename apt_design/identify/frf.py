"""Nonparametric frequency responses: H1 with Welch averaging and coherence; periodic multisines.

For periodic excitation the spectra are averaged over periods (the first, carrying the
transient, dropped) and over realizations; the period-to-period scatter gives the noise
variance, and the scatter over random-phase realizations beyond it the nonlinear
distortion (best-linear-approximation practice, Pintelon & Schoukens, ch. 4). MIMO
responses come from several realizations: G = Y U⁺ per frequency.
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import scipy.signal

from ..errors import ConfigError, LogError
from ..io.logs import Log
from ..sim.hold import common_intersample

__all__ = ["FRF", "frf_h1", "frf_periodic", "excitation_band", "is_broadband", "period_of", "estimate_frf"]


@dataclass(frozen=True)
class FRF:
    """A measured frequency response.

    Attributes
    ----------
    f : ndarray (nf,)
        Frequencies (Hz).
    G : ndarray (nf, p, m)
        Response (output units per input unit).
    weight : ndarray (nf, p, m)
        Fit weight per point, 1/σ of G up to a constant: from the coherence (H1) or from the
        period-to-period scatter (periodic).
    fs : float
        Sample rate of the data (Hz).
    coherence : ndarray (nf, p, m) or None
    noise_std : ndarray (nf, p, m) or None
        Standard deviation of G from noise (periodic excitation).
    distortion_std : ndarray (nf, p, m) or None
        Standard deviation from nonlinear distortion (several realizations).
    intersample : {"zoh", "foh", "bl"}
        How the logs' input moved between samples (:mod:`apt_design.sim.hold`): which discrete model
        of a continuous plant these points are the response of (``bl``: the continuous one itself).
    """

    f: np.ndarray
    G: np.ndarray
    weight: np.ndarray
    fs: float
    coherence: np.ndarray | None = None
    noise_std: np.ndarray | None = None
    distortion_std: np.ndarray | None = None
    intersample: str = "foh"

    def without_delay(self, delay: float) -> "FRF":
        """The response with an input delay of ``delay`` seconds taken out (its phase e^{−jωτ} undone)."""
        if not delay:
            return self
        return replace(self, G=self.G * np.exp(2j * np.pi * self.f * delay)[:, None, None])

    def select(self, mask) -> "FRF":
        pick = lambda a: None if a is None else a[mask]
        return replace(self, f=self.f[mask], G=self.G[mask], weight=self.weight[mask], coherence=pick(self.coherence),
                       noise_std=pick(self.noise_std), distortion_std=pick(self.distortion_std))


def excitation_band(u: np.ndarray, fs: float, level: float = 1e-3) -> tuple[float, float]:
    """Band (Hz) where the input power spectrum is within ``level`` of its peak."""
    f, P = scipy.signal.welch(u, fs=fs, nperseg=min(4096, u.size))
    on = np.flatnonzero(P >= level * P.max())
    on = on[f[on] > 0]
    if on.size == 0:
        return 0.0, 0.0
    return float(f[on[0]]), float(f[on[-1]])


def is_broadband(log: Log) -> bool:
    """True when every input excites more than a decade (chirp, multisine, noise): a log for the FRF."""
    for j in range(log.u.shape[1]):
        lo, hi = excitation_band(log.u[:, j] - log.u[:, j].mean(), log.fs)
        if not (lo > 0 and hi / lo > 10):
            return False
    return True


def frf_h1(logs, nperseg: int | None = None, min_coherence: float = 0.5) -> FRF:
    """H1 estimate G = S_yu / S_uu with Welch averaging over the given SISO logs.

    Points with coherence under ``min_coherence`` keep a small weight (γ²/(1 − γ²)
    is the usual inverse-variance weight).
    """
    logs = list(logs)
    fs = logs[0].fs
    for lg in logs:
        if lg.u.shape[1] != 1:
            raise LogError("H1 estimation here is SISO; use periodic multisine realizations for MIMO",
                           path=lg.path, field="u")
        if abs(lg.fs - fs) > 1e-9 * fs:
            raise LogError(f"sample rate {lg.fs:g} Hz differs from the first log's {fs:g} Hz", path=lg.path, field="t")
    n = min(lg.n for lg in logs)
    nps = nperseg or int(2 ** np.floor(np.log2(max(256, n // 8))))
    p = logs[0].y.shape[1]
    Suu = Syu = Syy = 0
    for lg in logs:
        u = lg.u[:, 0] - lg.u[:, 0].mean()
        f, puu = scipy.signal.welch(u, fs=fs, nperseg=nps)
        Suu = Suu + puu
        cols_yu, cols_yy = [], []
        for k in range(p):
            y = lg.y[:, k] - lg.y[:, k].mean()
            cols_yu.append(scipy.signal.csd(u, y, fs=fs, nperseg=nps)[1])
            cols_yy.append(scipy.signal.welch(y, fs=fs, nperseg=nps)[1])
        Syu = Syu + np.column_stack(cols_yu)
        Syy = Syy + np.column_stack(cols_yy)
    keep = f > 0
    f, Suu, Syu, Syy = f[keep], Suu[keep], Syu[keep], Syy[keep]
    with np.errstate(divide="ignore", invalid="ignore"):
        G = Syu / Suu[:, None]
        coh = np.abs(Syu) ** 2 / (Suu[:, None] * Syy)
    coh = np.nan_to_num(np.clip(coh, 0, 1))
    # var(G_H1) ∝ (1 − γ²)/γ² · |G|²: the weight is 1/σ up to a constant
    w = np.sqrt(coh / np.maximum(1 - coh, 1e-6)) / np.maximum(np.abs(G), 1e-300)
    w = np.where(coh >= min_coherence, w, 0.01 * w)
    return FRF(f, G[:, :, None], w[:, :, None], fs, coherence=coh[:, :, None])


def frf_periodic(logs, period: int, skip_periods: int = 1) -> FRF:
    """FRF of periodic (multisine) logs at the excited harmonics, averaged over periods and realizations.

    With m inputs, at least m realizations (logs) are needed: per frequency G = Y U⁺.
    """
    logs = list(logs)
    fs = logs[0].fs
    m, p = logs[0].u.shape[1], logs[0].y.shape[1]
    if len(logs) < m:
        raise LogError(f"{m} inputs need at least {m} realizations, got {len(logs)}", path=logs[0].path, field="u")
    U_r, Y_r, var_r = [], [], []
    for lg in logs:
        nper = lg.n // period
        if nper - skip_periods < 1:
            raise LogError(f"{lg.n} samples hold {nper} periods of {period}; need more than {skip_periods}",
                           path=lg.path, field="t")
        seg = slice(skip_periods * period, nper * period)
        # a slow drift (transients, the hysteresis settling onto its loop) leaks into the lowest
        # harmonics; remove the ramp through the means of the first and last analysed periods
        # (zero for a periodic steady state, so exact data stay exact)
        yseg = lg.y[seg].reshape(nper - skip_periods, period, p)
        if nper - skip_periods > 1:
            slope = (yseg[-1].mean(axis=0) - yseg[0].mean(axis=0)) / ((nper - skip_periods - 1) * period)
            ramp = (np.arange((nper - skip_periods) * period) - (nper - skip_periods) * period / 2)[:, None] * slope
            yseg = yseg - ramp.reshape(nper - skip_periods, period, p)
        U = np.fft.rfft(lg.u[seg].reshape(nper - skip_periods, period, m), axis=1)  # (P, nf, m)
        Y = np.fft.rfft(yseg, axis=1)
        U_r.append(U.mean(axis=0))
        Y_r.append(Y.mean(axis=0))
        P = U.shape[0]
        var_r.append(Y.var(axis=0, ddof=1) / P if P > 1 else np.zeros_like(Y[0].real))
    U_r, Y_r, var_r = np.array(U_r), np.array(Y_r), np.array(var_r)  # (R, nf, m/p)
    f = np.fft.rfftfreq(period, 1 / fs)
    power = np.sum(np.abs(U_r) ** 2, axis=(0, 2))
    exc = np.flatnonzero((power > 1e-6 * power.max()) & (f > 0))
    G = np.empty((exc.size, p, m), complex)
    noise = np.empty((exc.size, p, m))
    dist = np.full((exc.size, p, m), np.nan)
    for q, k in enumerate(exc):
        Uk = U_r[:, k, :].T  # (m, R)
        Yk = Y_r[:, k, :].T  # (p, R)
        Up = np.linalg.pinv(Uk)  # (R, m)
        G[q] = Yk @ Up
        # noise on G: var(Y) propagated through U⁺ (per output), averaged over realizations
        vy = var_r[:, k, :].T  # (p, R)
        noise[q] = np.sqrt(vy @ np.abs(Up) ** 2)
        R = Uk.shape[1]
        if R > m:
            # more realizations than inputs: the least-squares residual measures noise plus nonlinear
            # distortion (and any inconsistency between realizations) without needing repeated periods
            res = Yk - G[q] @ Uk
            s2 = np.sum(np.abs(res) ** 2, axis=1) / (R - m)  # (p,)
            cov = np.real(np.diag(np.linalg.pinv(Uk @ Uk.conj().T)))  # (m,)
            dist[q] = np.sqrt(np.maximum(np.outer(s2, cov) - noise[q] ** 2, 0.0))
        if m == 1 and R == 1:
            pass
    sigma = noise if np.all(np.isnan(dist)) else np.sqrt(noise ** 2 + np.nan_to_num(dist) ** 2)
    w = 1.0 / np.maximum(sigma, 1e-12 * np.abs(G).max())
    return FRF(f[exc], G, w, fs, noise_std=noise, distortion_std=None if np.all(np.isnan(dist)) else dist)


def period_of(log: Log) -> int | None:
    """Samples per period of a periodic (multisine) log, from its metadata; None otherwise."""
    m = log.meta
    if "period_samples" in m:
        return int(float(m["period_samples"]))
    if str(m.get("excitation", "")).startswith("multisine") and float(m.get("periods", 1)) > 1:
        return int(round(log.n / float(m["periods"])))
    return None


def estimate_frf(logs: Sequence[Log], weighting: str = "variance") -> FRF:
    """FRF of broadband logs: periodic averaging where periods are known, H1 otherwise; points pooled.

    A single multisine realization cannot separate nonlinear distortion from the linear
    response (it is periodic, so period averaging keeps it). Where an H1 estimate covers the
    same band, periodic points that disagree with it by more than 3σ (and at least 2 %) are
    dropped as distorted, and so are those below the H1 band (where they cannot be checked
    and where a hysteretic plant distorts most).
    """
    periodic = [lg for lg in logs if period_of(lg)]
    rest = [lg for lg in logs if not period_of(lg)]
    h1 = None
    if rest:
        if rest[0].u.shape[1] > 1:
            raise LogError("MIMO logs need periodic multisine realizations (meta period_samples)",
                           path=rest[0].path, field="meta")
        fr = frf_h1(rest)
        lo = min(excitation_band(lg.u[:, 0] - lg.u[:, 0].mean(), lg.fs)[0] for lg in rest)
        hi = max(excitation_band(lg.u[:, 0] - lg.u[:, 0].mean(), lg.fs)[1] for lg in rest)
        h1 = fr.select((fr.f >= lo) & (fr.f <= hi))
    parts = [] if h1 is None else [h1]
    if periodic:
        by_period = {}
        for lg in periodic:
            by_period.setdefault(period_of(lg), []).append(lg)
        for per, group in by_period.items():
            fr = frf_periodic(group, per)
            rel = np.max(fr.noise_std / np.maximum(np.abs(fr.G), 1e-300), axis=(1, 2))
            keep = rel < 0.2  # harmonics drowned in noise or drift carry no information
            if h1 is not None and fr.distortion_std is None and h1.f.size > 2:
                inside = (fr.f >= h1.f.min()) & (fr.f <= h1.f.max())
                lf = np.log(fr.f)
                ref = (np.interp(lf, np.log(h1.f), h1.G[:, 0, 0].real) +
                       1j * np.interp(lf, np.log(h1.f), h1.G[:, 0, 0].imag))
                dis = np.abs(fr.G[:, 0, 0] - ref) / np.maximum(np.abs(ref), 1e-300)
                below = fr.f < h1.f.min()  # unverifiable, and where distortion is worst: drop
                keep &= ~below & (~inside | (dis <= np.maximum(3 * rel, 0.02)))
            parts.append(fr.select(keep))
    if weighting not in ("variance", "uniform"):
        raise ConfigError(f"weighting '{weighting}' is not variance or uniform", field="--weighting")
    if weighting == "uniform":  # absolute error on G: what a time-domain output error weighs
        parts = [FRF(p.f, p.G, np.ones_like(p.weight), p.fs, p.coherence, p.noise_std, p.distortion_std)
                 for p in parts]
    fs = logs[0].fs
    f = np.concatenate([p.f for p in parts])
    order = np.argsort(f)
    G = np.concatenate([p.G for p in parts])[order]
    W = np.concatenate([p.weight / np.median(p.weight) for p in parts])[order]
    keep = (f[order] > 0) & (f[order] < 0.45 * fs)
    # coherence where H1 measured it; NaN at periodic points (their scatter is in noise_std)
    coh = np.concatenate([p.coherence if p.coherence is not None else np.full(p.G.shape, np.nan) for p in parts])
    hold = common_intersample(logs)
    if np.all(np.isnan(coh)):
        return FRF(f[order][keep], G[keep], W[keep], fs, intersample=hold)
    return FRF(f[order][keep], G[keep], W[keep], fs, coherence=coh[order][keep], intersample=hold)
