"""Bouc-Wen hysteresis kernels (docs/physics.md, Bouc-Wen), integrated in the input u along a path linear between samples.

- :func:`bw_step` / :func:`bw_path`: n = 1, exact per-branch exponential (twin of
  :meth:`apt_design.models.BoucWen._step_exact`);
- :func:`bw_inverse_step`: any n, the input that reaches a stated output v = d·u + h from the state
  (h, u0): the exact inverse the composite controller's series structure linearises the actuator with,
  through :func:`bw_law_step` (the plant's own kernel for its n);
- :func:`bw_step_n` / :func:`bw_path_n`: any n > 0, RK4 sub-steps in u small against the branch's
  relaxation length (twin of :meth:`apt_design.models.BoucWen._step_rk4`).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import njit

__all__ = ["C_TEMPLATE", "bw_step", "bw_path", "bw_inverse_step", "INVERSE_TOL", "INVERSE_MAX_ITER", "bw_step_n", "bw_path_n", "RK4_STEP", "RK4_MAX_SUBSTEPS",
           "bw_law_step", "INVERSE_MAX_SUBSTEPS"]

C_TEMPLATE = "composite.h.in"
"""The export template that runs :func:`bw_inverse_step` in C (the composite law's series structure)."""

RK4_STEP = 0.1  # sub-step length in units of the branch's relaxation length (local error ~1e-7)
INVERSE_TOL = 1e-12  # relative to 1 + |v|: the inverse's residual in output units
INVERSE_MAX_ITER = 60  # safeguarded Newton: bisection bounds it at 2^-60 of the first bracket
RK4_MAX_SUBSTEPS = 32  # more means h relaxes within 1/3 of an input step: NaN (not a piezo at this rate)
INVERSE_MAX_SUBSTEPS = 4096  # the law's own cap (its trial inputs may be far from the last)


@njit(cache=True)
def bw_step(h, u0, u1, alpha, beta, gamma):
    """Bouc-Wen (n = 1) state after the straight input path u0 → u1 (exact; as BoucWen._step_exact)."""
    du = u1 - u0
    if du == 0.0:
        return h
    s = 1.0 if du > 0 else -1.0
    w = abs(du)
    a = s * alpha
    h_end = h
    for _ in range(4):
        if h > 0:
            sig = 1.0
        elif h < 0:
            sig = -1.0
        else:
            sig = 1.0 if a >= 0 else -1.0
        c = beta + gamma * s * sig
        w_cross = math.inf
        if abs(c) * w < 1e-12:
            h_end = h + (a - c * h) * w
        else:
            hs = a / c
            e = math.exp(-c * w)
            h_end = hs + (h - hs) * e
            if h != 0.0 and h_end * h < 0:
                ratio = -hs / (h - hs)
                if ratio > 0:
                    w_cross = -math.log(ratio) / c
        if not (0.0 < w_cross < w):
            return h_end
        w -= w_cross
        h = 0.0
    return h_end


@njit(cache=True)
def _bw_slope(h, s, d, alpha, beta, gamma, n):
    """dv/du = d + dh/du at the state h moving in the direction s (any n; for n = 1 the branch's slope)."""
    return d + _rate_n(h, s, alpha, beta, gamma, n)


@njit(cache=True)
def bw_law_step(h, u0, u1, alpha, beta, gamma, n):
    """The state update the composite law's inverse runs: :func:`bw_step` for n = 1, else :func:`bw_step_n`'s
    RK4 with the same sub-steps, their number capped at :data:`INVERSE_MAX_SUBSTEPS` instead of NaN (the law
    always returns a voltage; where the cap binds the plant's own simulation is already NaN)."""
    if n == 1.0:
        return bw_step(h, u0, u1, alpha, beta, gamma)
    return _rk4(h, u0, u1, alpha, beta, gamma, n, INVERSE_MAX_SUBSTEPS, False)


@njit(cache=True)
def bw_inverse_step(h, u0, v, d, alpha, beta, gamma, n=1.0):
    """The input u for which d·u + h(u) = v from the state (h, u0), h after the straight path u0 → u
    (:func:`bw_law_step`, any n): safeguarded Newton in u.

    v = d·u + h(u) is increasing in u while its slope d + dh/du stays positive (a physical actuator), so the
    root is unique. The bracket is |v − v0| / m from u0, m the least of d, d + α and the slope at the start,
    cut to (v ± H) / d where |h| is bounded by H = max(|h0|, (|α| / (β − |γ|))^(1/n)) (β > |γ|), and widened
    until it holds the root. Newton steps that leave the bracket are replaced by
    bisection. The C export runs the same iteration.

    Examples
    --------
    >>> u = bw_inverse_step(0.0, 0.0, 5.0, 1.408, -0.475, 0.023, -0.0025)
    >>> abs(1.408 * u + bw_step(0.0, 0.0, u, -0.475, 0.023, -0.0025) - 5.0) < 1e-9
    True
    >>> u = bw_inverse_step(0.3, 1.0, 6.0, 1.4, -0.24, 2.5e-2, 4e-3, 2.0)
    >>> abs(1.4 * u + bw_law_step(0.3, 1.0, u, -0.24, 2.5e-2, 4e-3, 2.0) - 6.0) < 1e-9
    True
    """
    v0 = d * u0 + h
    if v == v0:
        return u0
    s = 1.0 if v > v0 else -1.0
    m = min(d, d + alpha, _bw_slope(h, s, d, alpha, beta, gamma, n))
    if m <= 0.0:
        m = 1e-6 * d
    lo, hi = (u0, u0 + (v - v0) / m) if s > 0 else (u0 + (v - v0) / m, u0)
    if beta > abs(gamma):  # |h| stays within H: the root is within (v -+ H) / d, however the slope goes
        bound = max(abs(h), (abs(alpha) / (beta - abs(gamma))) ** (1.0 / n))
        if s > 0:
            hi = min(hi, (v + bound) / d)
        else:
            lo = max(lo, (v - bound) / d)
    for _ in range(INVERSE_MAX_ITER):  # without a bound on h: widen the slope's bracket until it holds the root
        edge = hi if s > 0 else lo
        fe = d * edge + bw_law_step(h, u0, edge, alpha, beta, gamma, n) - v
        if fe * s >= 0:
            break
        if s > 0:
            lo, hi = hi, hi + 2.0 * (hi - u0)
        else:
            lo, hi = lo - 2.0 * (u0 - lo), lo
    u = u0 + (v - v0) / m
    if not (lo <= u <= hi):
        u = 0.5 * (lo + hi)
    tol = INVERSE_TOL * (1.0 + abs(v))
    for _ in range(INVERSE_MAX_ITER):
        he = bw_law_step(h, u0, u, alpha, beta, gamma, n)
        f = d * u + he - v
        if abs(f) <= tol:
            break
        if f > 0:
            hi = u
        else:
            lo = u
        slope = _bw_slope(he, s, d, alpha, beta, gamma, n)
        un = u - f / slope if slope > 0 else 0.5 * (lo + hi)
        if not (lo < un < hi):
            un = 0.5 * (lo + hi)
        u = un
    return u


@njit(cache=True)
def bw_path(u, h0, alpha, beta, gamma):
    """Bouc-Wen (n = 1) state at every sample of ``u`` (as BoucWen.h_path)."""
    n = u.size
    h = np.empty(n)
    if n == 0:
        return h
    hk = h0
    h[0] = hk
    for k in range(1, n):
        hk = bw_step(hk, u[k - 1], u[k], alpha, beta, gamma)
        h[k] = hk
    return h


@njit(cache=True)
def _rate_n(h, s, alpha, beta, gamma, n):
    ah = abs(h)
    p = ah ** (n - 1.0) if ah > 0.0 else (1.0 if n == 1.0 else 0.0)
    return alpha - beta * s * p * h - gamma * p * ah


@njit(cache=True)
def _rk4_sub(h, hs, s, alpha, beta, gamma, n):
    k1 = _rate_n(h, s, alpha, beta, gamma, n)
    k2 = _rate_n(h + 0.5 * hs * k1, s, alpha, beta, gamma, n)
    k3 = _rate_n(h + 0.5 * hs * k2, s, alpha, beta, gamma, n)
    k4 = _rate_n(h + hs * k3, s, alpha, beta, gamma, n)
    return h + hs * (k1 + 2.0 * k2 + 2.0 * k3 + k4) / 6.0


@njit(cache=True)
def _rk4(h, u0, u1, alpha, beta, gamma, n, max_sub, nan_over):
    """RK4 in u from u0 to u1: whole sub-steps of RK4_STEP relaxation lengths (set by h at u0), then the rest,
    so that h(u1) is continuous in u1 (the inverse's root exists for any n)."""
    du = u1 - u0
    if du == 0.0:
        return h
    s = 1.0 if du > 0 else -1.0
    scale = (beta + abs(gamma)) * max(abs(h), 1.0) ** max(n - 1.0, 0.0)
    w = abs(du)
    whole = int(min(w * scale / RK4_STEP, 1e9)) if scale > 0.0 else 0
    step = RK4_STEP / scale if whole > 0 else w
    if whole + 1 > max_sub:
        if nan_over:
            return math.nan
        whole, step = max_sub - 1, w / max_sub
    for _ in range(whole):
        h = _rk4_sub(h, s * step, s, alpha, beta, gamma, n)
    rest = w - whole * step
    if rest > 0.0:
        h = _rk4_sub(h, s * rest, s, alpha, beta, gamma, n)
    return h


@njit(cache=True)
def bw_step_n(h, u0, u1, alpha, beta, gamma, n):
    """Bouc-Wen state after the straight input path u0 → u1 for any n (RK4 in u); NaN where more than
    :data:`RK4_MAX_SUBSTEPS` sub-steps would be needed."""
    return _rk4(h, u0, u1, alpha, beta, gamma, n, RK4_MAX_SUBSTEPS, True)


@njit(cache=True)
def bw_path_n(u, h0, alpha, beta, gamma, n):
    """Bouc-Wen state at every sample of ``u`` for any n (as BoucWen.h_path)."""
    N = u.size
    h = np.empty(N)
    if N == 0:
        return h
    hk = h0
    h[0] = hk
    for k in range(1, N):
        hk = bw_step_n(hk, u[k - 1], u[k], alpha, beta, gamma, n)
        if not math.isfinite(hk):
            h[k:] = math.nan
            break
        h[k] = hk
    return h
