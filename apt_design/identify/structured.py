"""Structured SISO fit in the factor form (docs/physics.md), refined on the FRF.

G(s) = K · Π_lags 1/(τ s + 1) · Π_pairs (ω²/ω̄²)(s² + 2ξ̄ω̄ s + ω̄²)/(s² + 2ξω s + ω²)

(a pair without zeros has the plain ω²/(s² + 2ξω s + ω²)). The parameters are fitted by
weighted nonlinear least squares to the measured FRF through the same first-order-hold
discretisation the simulator uses, in log-parameters so that frequencies and damping
stay positive. Initial values come from the poles and zeros of the vector fit.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np
from scipy.optimize import least_squares

from ..models.fsm import Mode, balance_ss, fsm_linear
from ..sim.hold import discretize_hold
from .vectfit import frf_of_ss

__all__ = ["Factors", "FactorFit", "factors_from_poles_zeros", "factors_to_ss", "factor_abcd", "factor_frf", "fit_factors",
           "fit_factors_delay", "pack", "unpack", "bounds"]


@dataclass(frozen=True)
class Factors:
    """Factor-form parameters: gain, lag time constants (s), and pole pairs with optional zero pairs (rad/s)."""

    K: float
    taus: tuple[float, ...]
    pairs: tuple[tuple[float, float, float | None, float | None], ...]  # (ω, ξ, ω̄, ξ̄)

    def to_dict(self) -> dict:
        return {"K": self.K, "lags_tau_s": list(self.taus),
                "pairs": [{"w": w, "xi": xi, "wz": wz, "xiz": xiz} for w, xi, wz, xiz in self.pairs]}

    @property
    def n_poles(self) -> int:
        return len(self.taus) + 2 * len(self.pairs)

    @property
    def n_zeros(self) -> int:
        return 2 * sum(1 for p in self.pairs if p[2] is not None)


def factors_to_ss(fa: Factors) -> control.StateSpace:
    """Balanced state space of the factor form (each factor unit DC gain, times K)."""
    sys = fsm_linear(fa.K, None, 0.0, None, [Mode(w, xi, wz, xiz) for w, xi, wz, xiz in fa.pairs])
    for tau in fa.taus:
        sys = control.series(sys, control.ss([[-1 / tau]], [[1 / tau]], [[1.0]], [[0.0]]))
    return balance_ss(sys)


def factors_from_poles_zeros(poles, zeros, dc_gain: float, f_max_hz: float) -> Factors:
    """Initial factors from continuous poles/zeros: real poles → lags, pairs → modes; zero pairs go to the
    nearest pole pair. Zeros beyond 3·f_max (not resolved by the data) and unstable zeros are dropped."""
    poles = np.asarray(poles, complex)
    zeros = np.asarray(zeros, complex)
    taus = tuple(sorted(float(-1 / p.real) for p in poles if abs(p.imag) < 1e-9 * abs(p) and p.real < 0))
    pp = [p for p in poles if p.imag > 1e-9 * abs(p)]
    zz = [z for z in zeros if z.imag > 1e-9 * abs(z) and abs(z) < 3 * 2 * np.pi * f_max_hz and z.real < 0]
    pairs = []
    used = set()
    for p in sorted(pp, key=abs):
        w, xi = abs(p), -p.real / abs(p)
        best = None
        for k, z in enumerate(zz):
            if k not in used and (best is None or abs(np.log(abs(z) / w)) < abs(np.log(abs(zz[best]) / w))):
                best = k
        if best is not None and abs(np.log(abs(zz[best]) / w)) < np.log(3):
            used.add(best)
            z = zz[best]
            pairs.append((float(w), float(xi), float(abs(z)), float(-z.real / abs(z))))
        else:
            pairs.append((float(w), float(xi), None, None))
    return Factors(float(dc_gain), taus, tuple(pairs))


def pack(fa: Factors):
    """Search vector of the factors: log K, log τ, log ω, log ξ (and the zero pairs')."""
    x = [np.log(abs(fa.K))]
    x += [np.log(t) for t in fa.taus]
    for w, xi, wz, xiz in fa.pairs:
        x += [np.log(w), np.log(max(xi, 1e-4))]
        if wz is not None:
            x += [np.log(wz), np.log(max(xiz, 1e-5))]
    return np.array(x)


def unpack(x, template: Factors) -> Factors:
    """Factors of the structure of ``template`` from a search vector of :func:`pack`."""
    k = 0
    K = np.sign(template.K) * np.exp(x[k])
    k += 1
    taus = []
    for _ in template.taus:
        taus.append(float(np.exp(x[k])))
        k += 1
    pairs = []
    for w, xi, wz, xiz in template.pairs:
        pw, pxi = float(np.exp(x[k])), float(np.exp(x[k + 1]))
        k += 2
        if wz is not None:
            pairs.append((pw, pxi, float(np.exp(x[k])), float(np.exp(x[k + 1]))))
            k += 2
        else:
            pairs.append((pw, pxi, None, None))
    return Factors(float(K), tuple(taus), tuple(pairs))


def bounds(template: Factors, f_lo: float, f_hi: float):
    """Frequencies (rad/s) of every lag, pair and zero pair kept within [f_lo/2, 3 f_hi]; damping in [1e-3, 2]."""
    wlo, whi = np.log(2 * np.pi * f_lo / 2), np.log(2 * np.pi * f_hi * 3)
    lo, hi = [-np.inf], [np.inf]
    for _ in template.taus:
        lo.append(-whi)
        hi.append(-wlo)
    for _, _, wz, _ in template.pairs:
        lo += [wlo, np.log(1e-3)]
        hi += [whi, np.log(2.0)]
        if wz is not None:
            lo += [wlo, np.log(1e-4)]
            hi += [whi, np.log(2.0)]
    return np.array(lo), np.array(hi)


def factor_abcd(fa: Factors) -> tuple:
    """The factor form as plain arrays (A, B, C, D): its factors in cascade, each pair in the scaled companion
    form x₁' = ω x₂, x₂' = −ω x₁ − 2ξω x₂ + ω u (the same transfer function as :func:`factors_to_ss`, built
    without python-control for the fits' inner loops).

    Examples
    --------
    >>> fa = Factors(3.0, (1e-3,), ((2 * np.pi * 500, 0.1, 2 * np.pi * 400, 0.05),))
    >>> A, B, C, D = factor_abcd(fa)
    >>> A.shape, round(float((D - C @ np.linalg.solve(A, B))[0, 0]), 9)
    ((3, 3), 3.0)
    """
    blocks = [(np.array([[-1 / t]]), np.array([[1 / t]]), np.array([[1.0]]), 0.0) for t in fa.taus]
    for w, xi, wz, xiz in fa.pairs:
        A, B = np.array([[0.0, w], [-w, -2 * xi * w]]), np.array([[0.0], [w]])
        if wz is None:
            blocks.append((A, B, np.array([[1.0, 0.0]]), 0.0))
        else:
            g = w * w / (wz * wz)
            blocks.append((A, B, g * np.array([[(wz * wz - w * w) / (w * w), (2 * xiz * wz - 2 * xi * w) / w]]), g))
    A, B, C, D = np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((1, 0)), float(fa.K)
    for A2, B2, C2, D2 in blocks:
        n1, n2 = A.shape[0], A2.shape[0]
        A = np.block([[A, np.zeros((n1, n2))], [B2 @ C, A2]])
        B = np.vstack([B, B2 * D])
        C = np.hstack([D2 * C, C2])
        D = D2 * D
    return A, B, C, np.array([[D]])


def factor_frf(fa: Factors, f, fs: float, intersample: str = "foh", delay: float = 0.0) -> np.ndarray:
    """The factor form's response at ``f`` (Hz) as logs with that hold at ``fs`` see it (the discrete model's, or
    for ``bl`` the continuous one's), times e^{−j2πfτ} for an input delay of ``delay`` seconds.

    Examples
    --------
    >>> fa = Factors(2.0, (), ((2 * np.pi * 500, 0.1, None, None),))
    >>> g = factor_frf(fa, np.array([1.0]), 1e4, "zoh", delay=1e-4)
    >>> round(float(abs(g[0])), 3)
    2.0
    """
    A, B, C, D = factor_abcd(fa)
    f = np.asarray(f, float)
    if intersample == "bl":
        g = frf_of_ss(A, B, C, D, f)[:, 0, 0]
    else:
        dt = 1.0 / fs
        d = discretize_hold(A, B, C, D, dt, intersample)
        g = frf_of_ss(d.Ad, d.Bd, d.Cd, d.Dd, f, dt)[:, 0, 0]
    return g if not delay else g * np.exp(-2j * np.pi * f * delay)


def fit_factors(f, G, weight, fs: float, init: Factors, max_nfev: int = 60,
                intersample: str = "foh") -> tuple[Factors, float]:
    """Weighted NLS of the factors to the FRF of logs with that hold (:func:`factor_frf`); returns the factors
    and the relative error.

    Every corner frequency is bounded to [f_min/2, 3 f_max] of the data: outside it the FRF
    cannot tell a pole from a gain or a zero, and a free fit wanders there."""
    fit = fit_factors_delay(f, G, weight, fs, init, max_nfev=max_nfev, intersample=intersample)
    return fit.factors, fit.rel_error


@dataclass(frozen=True)
class FactorFit:
    """A factor-form fit to an FRF: the ``factors``, the input ``delay`` (s; fitted or held) and the weighted
    relative error ``rel_error``."""

    factors: Factors
    delay: float
    rel_error: float


def fit_factors_delay(f, G, weight, fs: float, init: Factors, *, delay: float = 0.0, free_delay: bool = False,
                      max_delay: float = 0.0, max_nfev: int = 60, intersample: str = "foh") -> FactorFit:
    """:func:`fit_factors` with an input delay: held at ``delay`` (s), or with ``free_delay`` fitted from there
    within [0, ``max_delay``] as one more parameter (in samples, so that its step is the factors' size)."""
    G = np.asarray(G, complex).reshape(-1)
    w = np.asarray(weight, float).reshape(-1)
    nf = pack(init).size

    def resid(x):
        tau = x[nf] / fs if free_delay else delay
        r = (factor_frf(unpack(x[:nf], init), f, fs, intersample, tau) - G) * w
        return np.concatenate([r.real, r.imag])

    lo, hi = bounds(init, float(np.min(f)), float(np.max(f)))
    x0 = pack(init)
    if free_delay:
        lo, hi, x0 = np.r_[lo, 0.0], np.r_[hi, max(max_delay * fs, 1e-6)], np.r_[x0, delay * fs]
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    sol = least_squares(resid, x0, bounds=(lo, hi), method="trf", max_nfev=max_nfev * x0.size, x_scale="jac")
    err = float(np.linalg.norm(sol.fun) / np.linalg.norm(np.concatenate([(G * w).real, (G * w).imag])))
    return FactorFit(unpack(sol.x[:nf], init), float(sol.x[nf] / fs) if free_delay else float(delay), err)
