"""The LS-SVM inverse's path memory (docs/physics.md, LS-SVM) and its per-sample kernels.

The regressor's history of (h, u) points: a point each time h has travelled ``delta`` along the
path and at every reversal (``mode="path"``), or every ``lag`` samples (``mode="time"``, the
paper's literal regressor). :class:`PathMemory` is the plain-Python form, used to build training
sets (:mod:`apt_design.lssvm.training`); :func:`memory_update`, :func:`lssvm_step`,
:func:`inverse_run_direct` and :func:`inverse_run` are the compiled twins the loops and
:meth:`apt_design.lssvm.inverse.InverseHysteresis.run` use (tested equal).
"""

from __future__ import annotations

import math

import numpy as np

from .jit import njit

__all__ = ["C_TEMPLATE", "PathMemory", "memory_update", "lssvm_step", "inverse_run_direct", "inverse_run"]

C_TEMPLATE = "lssvm.h.in"
"""The export template that runs :func:`lssvm_step` with its path memory in C."""


class PathMemory:
    """The regressor's history: the last ``nh`` memory points (h, u), the direction and the running extreme.

    Used identically to build training sets (teacher forcing) and at run time, so
    both see the same regressors. All state is a few floats (what the C export keeps).
    """

    def __init__(self, nh: int, delta: float, rev: float, mode: str = "path", lag: int = 10,
                 h0: float = 0.0, u0: float = 0.0):
        self.nh, self.delta, self.rev, self.mode, self.lag = nh, delta, rev, mode, lag
        self.hs = [h0] * nh
        self.us = [u0] * nh
        self.direction = 0
        self.ext_h, self.ext_u = h0, u0
        self.count = 0

    def features(self, h: float) -> np.ndarray:
        return np.array([h - self.hs[0], *self.hs, *self.us])

    @property
    def last_u(self) -> float:
        return self.us[0]

    def _push(self, h: float, u: float) -> None:
        self.hs = [h] + self.hs[:-1]
        self.us = [u] + self.us[:-1]

    def update(self, h: float, u: float) -> None:
        """Record the sample (h, u) just taken."""
        if self.mode == "time":
            self.count += 1
            if self.count >= self.lag:
                self.count = 0
                self._push(h, u)
            return
        if self.direction == 0 or (h - self.ext_h) * self.direction > 0:
            self.ext_h, self.ext_u = h, u
        if self.direction != 0 and (self.ext_h - h) * self.direction >= self.rev:
            self._push(self.ext_h, self.ext_u)  # the reversal point carries the memory
            self.direction = -self.direction
            self.ext_h, self.ext_u = h, u
            return
        if abs(h - self.hs[0]) >= self.delta:
            self.direction = 1 if h > self.hs[0] else -1
            self._push(h, u)
            self.ext_h, self.ext_u = h, u


@njit(cache=True)
def memory_update(hk, uk, hs, us, mem, delta, rev, time_mode, lag):
    """PathMemory.update(hk, uk) in place on (hs, us, mem); True when a memory point was pushed."""
    push = False
    ph = 0.0
    pu = 0.0
    direction, ext_h, ext_u = mem[0], mem[1], mem[2]
    if time_mode:
        mem[3] += 1
        if mem[3] >= lag:
            mem[3] = 0
            push, ph, pu = True, hk, uk
    else:
        if direction == 0 or (hk - ext_h) * direction > 0:
            ext_h, ext_u = hk, uk
        if direction != 0 and (ext_h - hk) * direction >= rev:
            push, ph, pu = True, ext_h, ext_u
            direction = -direction
            ext_h, ext_u = hk, uk
        elif abs(hk - hs[0]) >= delta:
            direction = 1.0 if hk > hs[0] else -1.0
            push, ph, pu = True, hk, uk
            ext_h, ext_u = hk, uk
    mem[0], mem[1], mem[2] = direction, ext_h, ext_u
    if push:
        for i in range(hs.size - 1, 0, -1):
            hs[i] = hs[i - 1]
            us[i] = us[i - 1]
        hs[0] = ph
        us[0] = pu
    return push


@njit(cache=True)
def lssvm_step(hk, hs, us, mem, x, Xs, alpha, b, inv_s2, mean, std, nh, delta, rev, time_mode, lag):
    """One sample of the LS-SVM inverse: the voltage for the desired output ``hk``; updates the memory.

    ``hs``, ``us`` (nh,) and ``mem`` (4,: direction, extreme h, u at the extreme, samples since the last
    push) are the path memory, ``x`` (1 + 2 nh,) a work buffer. Every kernel is evaluated.
    """
    x[0] = (hk - hs[0] - mean[0]) / std[0]
    for i in range(nh):
        x[1 + i] = (hs[i] - mean[1 + i]) / std[1 + i]
        x[1 + nh + i] = (us[i] - mean[1 + nh + i]) / std[1 + nh + i]
    acc = 0.0
    for s in range(Xs.shape[0]):
        d2 = 0.0
        for j in range(x.size):
            t = Xs[s, j] - x[j]
            d2 += t * t
        acc += math.exp(-d2 * inv_s2) * alpha[s]
    uk = us[0] + acc + b
    memory_update(hk, uk, hs, us, mem, delta, rev, time_mode, lag)
    return uk


@njit(cache=True)
def inverse_run_direct(h_des, Xs, alpha, b, inv_s2, mean, std, nh, delta, rev, time_mode, lag):
    """The LS-SVM inverse from rest (as InverseHysteresis.run): every kernel evaluated at every sample."""
    n = h_des.size
    hs = np.zeros(nh)
    us = np.zeros(nh)
    mem = np.zeros(4)  # direction, extreme h, u at the extreme, samples since the last push
    u = np.empty(n)
    x = np.empty(1 + 2 * nh)
    for k in range(n):
        u[k] = lssvm_step(h_des[k], hs, us, mem, x, Xs, alpha, b, inv_s2, mean, std, nh, delta, rev, time_mode, lag)
    return u


_N_MOM = 27  # series terms: (2^m / m!) < 1e-18 beyond, for |z q| ≤ _Z_MAX
_Z_MAX = 2.0


@njit(cache=True)
def inverse_run(h_des, Xs, alpha, b, inv_s2, mean, std, nh, delta, rev, time_mode, lag):
    """The LS-SVM inverse from rest (as InverseHysteresis.run, path memory included), fast.

    Between two pushes of the path memory only the first feature, x0 = h − h_mem, moves. At each
    push the kernel sum is re-expanded around the current x0 = x_ref: with q_i = x_ref − s_i0 and
    Δ = x0 − x_ref,

        Σ α_i k(s_i, x) = exp(−Δ²/σ²) Σ_m (−2Δ/σ²)^m / m! · M_m,   M_m = Σ_i α_i e^{−(c_i + q_i²)/σ²} q_i^m

    (c_i the frozen features' squared distance), so a sample costs a short polynomial instead of one
    exponential per support vector. Where |2Δ q|/σ² could exceed 2 the direct sum is used.
    Agrees with :func:`inverse_run_direct` to rounding (tested).
    """
    n = h_des.size
    nf = 1 + 2 * nh
    ns = Xs.shape[0]
    hs = np.zeros(nh)
    us = np.zeros(nh)
    mem = np.zeros(4)  # direction, extreme h, u at the extreme, samples since the last push
    u = np.empty(n)
    xf = np.empty(nf)
    cfz = np.empty(ns)
    mom = np.zeros(_N_MOM)
    inv_fact = np.empty(_N_MOM)
    f = 1.0
    for m in range(_N_MOM):
        inv_fact[m] = 1.0 / f
        f *= m + 1
    refresh = True
    x_ref = 0.0
    qmax = 0.0
    for k in range(n):
        hk = h_des[k]
        x0 = (hk - hs[0] - mean[0]) / std[0]
        if refresh:
            for i in range(nh):
                xf[1 + i] = (hs[i] - mean[1 + i]) / std[1 + i]
                xf[1 + nh + i] = (us[i] - mean[1 + nh + i]) / std[1 + nh + i]
            x_ref = x0
            qmax = 0.0
            for m in range(_N_MOM):
                mom[m] = 0.0
            for s in range(ns):
                c = 0.0
                for j in range(1, nf):
                    t = Xs[s, j] - xf[j]
                    c += t * t
                cfz[s] = c
                q = x_ref - Xs[s, 0]
                if abs(q) > qmax:
                    qmax = abs(q)
                p = alpha[s] * math.exp(-(c + q * q) * inv_s2)
                for m in range(_N_MOM):
                    mom[m] += p
                    p *= q
            refresh = False
        dlt = x0 - x_ref
        z = -2.0 * dlt * inv_s2
        if abs(z) * qmax <= _Z_MAX:
            acc = 0.0
            for m in range(_N_MOM - 1, -1, -1):
                acc = acc * z + mom[m] * inv_fact[m]
            acc *= math.exp(-dlt * dlt * inv_s2)
        else:
            acc = 0.0
            for s in range(ns):
                t = x0 - Xs[s, 0]
                acc += math.exp(-(cfz[s] + t * t) * inv_s2) * alpha[s]
        uk = us[0] + acc + b
        u[k] = uk
        if memory_update(hk, uk, hs, us, mem, delta, rev, time_mode, lag):
            refresh = True
    return u
