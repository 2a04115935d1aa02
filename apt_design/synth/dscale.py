"""Rational fits of μ's D-scales: stable, minimum-phase transfer functions matching |D(jω)| ≈ d(ω).

The fit is a least-squares match of log-magnitudes (natural log) in two families, the better one
kept at each order: products of real first-order factors k·Π(s + z_i)/Π(s + p_i), and products
of second-order sections (s² + 2ζ_z ω_z s + ω_z²)/(s² + 2ζ_p ω_p s + ω_p²) (with one real factor
for odd orders), which follow the resonant bumps that D-scales of lightly damped plants have and
real factors need twice the order for. All parameters are logarithms, so every fit is stable and
minimum phase by construction; the Jacobians are analytic.
"""

from __future__ import annotations

import control
import numpy as np
from scipy.optimize import least_squares

__all__ = ["DScaleFit", "fit_dscale"]

ZETA_BOUNDS = (0.02, 10.0)
"""Damping range of the second-order sections (above 1 a section is a pair of real factors)."""


def _real_logmag(x, order, w2):
    zz, pp = np.exp(2 * x[1:1 + order]), np.exp(2 * x[1 + order:1 + 2 * order])
    lg = x[0] + 0.5 * (np.log(w2[:, None] + zz).sum(axis=1) - np.log(w2[:, None] + pp).sum(axis=1))
    J = np.empty((w2.size, 1 + 2 * order))
    J[:, 0] = 1.0
    J[:, 1:1 + order] = zz / (w2[:, None] + zz)
    J[:, 1 + order:] = -pp / (w2[:, None] + pp)
    return lg, J


def _section(w2, lw, lz):
    """log|s² + 2ζω₀s + ω₀²| at s = jω and its derivatives in log ω₀ and log ζ."""
    w0s, z = np.exp(2 * lw), np.exp(lz)
    a = w0s[None, :] - w2[:, None]
    b2 = 4 * z[None, :] ** 2 * w0s[None, :] * w2[:, None]
    m = a ** 2 + b2
    val = 0.5 * np.log(m)
    d_lw = (a * 2 * w0s[None, :] + b2) / m  # ½·∂m/∂lw / m, with ∂a/∂lw = 2ω₀², ∂b2/∂lw = 2·b2
    d_lz = b2 / m
    return val, d_lw, d_lz


def _sos_logmag(x, order, w2):
    ns = order // 2
    lg = np.full(w2.size, x[0])
    J = np.zeros((w2.size, x.size))
    J[:, 0] = 1.0
    for k, sign in ((0, 1.0), (1, -1.0)):  # zeros then poles
        lw, lz = x[1 + 2 * ns * k: 1 + 2 * ns * k + ns], x[1 + 2 * ns * k + ns: 1 + 2 * ns * (k + 1)]
        v, dw, dz = _section(w2, lw, lz)
        lg += sign * v.sum(axis=1)
        J[:, 1 + 2 * ns * k: 1 + 2 * ns * k + ns] = sign * dw
        J[:, 1 + 2 * ns * k + ns: 1 + 2 * ns * (k + 1)] = sign * dz
    if order % 2:
        zz, pp = np.exp(2 * x[-2]), np.exp(2 * x[-1])
        lg += 0.5 * (np.log(w2 + zz) - np.log(w2 + pp))
        J[:, -2] = zz / (w2 + zz)
        J[:, -1] = -pp / (w2 + pp)
    return lg, J


def _real_tf(x, order):
    k = np.exp(x[0])
    num = np.poly(-np.exp(x[1:1 + order])) if order else np.array([1.0])
    den = np.poly(-np.exp(x[1 + order:1 + 2 * order])) if order else np.array([1.0])
    return control.tf(k * np.real(num), np.real(den))


def _sos_tf(x, order):
    ns = order // 2
    num, den = np.array([np.exp(x[0])]), np.array([1.0])
    for k in range(ns):
        wz, zz = np.exp(x[1 + k]), np.exp(x[1 + ns + k])
        wp, zp = np.exp(x[1 + 2 * ns + k]), np.exp(x[1 + 3 * ns + k])
        num = np.polymul(num, [1.0, 2 * zz * wz, wz ** 2])
        den = np.polymul(den, [1.0, 2 * zp * wp, wp ** 2])
    if order % 2:
        num = np.polymul(num, [1.0, np.exp(x[-2])])
        den = np.polymul(den, [1.0, np.exp(x[-1])])
    return control.tf(num, den)


class DScaleFit(tuple):
    """(tf, order, rms): the fitted transfer function, its order and the weighted log-magnitude RMS error."""

    __slots__ = ()

    def __new__(cls, tf, order, rms):
        return super().__new__(cls, (tf, order, rms))


def _fit_family(family, omega, ld, wt, order):
    wlo, whi = np.log(omega.min()), np.log(omega.max())
    w2 = omega ** 2
    if family == "real":
        mid = np.linspace(wlo, whi, order + 2)[1:-1]
        x0 = np.r_[np.mean(ld), mid, mid]
        lo = np.r_[-np.inf, np.full(2 * order, wlo)]
        hi = np.r_[np.inf, np.full(2 * order, whi)]
        model = _real_logmag
    else:
        ns = order // 2
        mid = np.linspace(wlo, whi, ns + 2)[1:-1]
        lz0 = np.full(ns, np.log(0.7))
        x0 = np.r_[np.mean(ld), mid, lz0, mid, lz0]
        zl, zh = np.log(ZETA_BOUNDS[0]), np.log(ZETA_BOUNDS[1])
        lo = np.r_[-np.inf, np.full(ns, wlo), np.full(ns, zl), np.full(ns, wlo), np.full(ns, zl)]
        hi = np.r_[np.inf, np.full(ns, whi), np.full(ns, zh), np.full(ns, whi), np.full(ns, zh)]
        if order % 2:  # one real zero and pole, started mid-range
            c = 0.5 * (wlo + whi)
            x0, lo, hi = np.r_[x0, c, c], np.r_[lo, wlo, wlo], np.r_[hi, whi, whi]
        model = _sos_logmag
    x0 = np.clip(x0, lo, hi)
    sol = least_squares(lambda x: (model(x, order, w2)[0] - ld) * wt, x0,
                        jac=lambda x: model(x, order, w2)[1] * wt[:, None], bounds=(lo, hi))
    rms = float(np.sqrt(np.sum(sol.fun ** 2) / np.sum(wt ** 2)))
    return (_real_tf if family == "real" else _sos_tf)(sol.x, order), rms


def fit_dscale(omega, d, max_order: int = 3, tol: float = 0.05, weight=None) -> DScaleFit:
    """Fit |D(jω)| ≈ d(ω) by a stable minimum-phase rational of the lowest order within ``tol``
    (weighted RMS of the log-magnitude error). Returns (tf, order, rms).

    ``weight`` (e.g. (μ/μ_peak)⁴) concentrates the fit where μ is high: only there does the scale matter.

    Examples
    --------
    >>> w = np.logspace(-2, 2, 80)
    >>> d = np.abs(control.tf([1.0, 0.2, 1.0], [1.0, 1.4, 1.0])(1j * w))
    >>> tf, order, rms = fit_dscale(w, d, max_order=4, tol=1e-3)
    >>> order, bool(rms < 1e-3)
    (2, True)
    """
    omega = np.asarray(omega, float)
    ld = np.log(np.maximum(np.asarray(d, float), 1e-300))
    wt = np.ones_like(ld) if weight is None else np.sqrt(np.asarray(weight, float) / np.max(weight))
    best = None
    for order in range(max_order + 1):
        fits = [_fit_family("real", omega, ld, wt, order)]
        if order >= 2:
            fits.append(_fit_family("sos", omega, ld, wt, order))
        tf, rms = min(fits, key=lambda f: f[1])
        if best is None or rms < best[2] - 1e-12:
            best = DScaleFit(tf, order, rms)
        if rms <= tol:
            break
    return best
