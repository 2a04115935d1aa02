"""Bouc-Wen hysteresis (docs/physics.md, Bouc-Wen), integrated in the input, not in time.

    v = d·u + h
    dh/dt = α u̇ − β |u̇| |h|^(n−1) h − γ u̇ |h|^n

The model is rate independent, so ``h`` depends only on the path of ``u``:
dividing by u̇ gives, on a branch of fixed direction s = sign(u̇),

    dh/du = α − β s |h|^(n−1) h − γ |h|^n.

For n = 1 and a fixed sign σ of h this is linear in h, and each piece is solved
exactly (an exponential in u); the path between samples is taken as linear in u
(first-order hold), and a sign change of h inside a step is located exactly.
Other n use adaptive RK4 sub-steps in u. Neither drifts: a periodic input
gives a closed loop after any number of cycles.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..laws.bouc_wen import RK4_MAX_SUBSTEPS, RK4_STEP, bw_path, bw_path_n

__all__ = ["BoucWen", "PAPER_SIM_BOUC_WEN", "PAPER_PROTOTYPE_BOUC_WEN"]


@dataclass(frozen=True)
class BoucWen:
    """Bouc-Wen hysteresis parameters (docs/physics.md, Bouc-Wen; ``gamma`` is the Bouc-Wen γ).

    Examples
    --------
    >>> import numpy as np
    >>> bw = BoucWen(d=1.408, alpha=-0.475, beta=0.023, gamma=-0.0025)
    >>> u = 10 * np.sin(2 * np.pi * np.linspace(0, 2, 2001))
    >>> v = bw.apply(u)
    >>> round(float(bw.loop_width(u[1000:], v[1000:])), 3) > 0
    True
    """

    d: float
    alpha: float
    beta: float
    gamma: float
    n: float = 1.0

    @property
    def bounded(self) -> bool:
        """Whether h stays bounded for every bounded input: β + γ > 0 and β − γ ≥ 0 (Ikhouane & Rodellar)."""
        return self.beta + self.gamma > 0 and self.beta - self.gamma >= 0

    @property
    def slope_after_reversal(self) -> float:
        """dv/du right after a reversal from h = 0: d + α."""
        return self.d + self.alpha

    def to_dict(self) -> dict:
        """The model-file entry (docs/formats.md)."""
        return {"model": "bouc-wen", "d": self.d, "alpha": self.alpha, "beta": self.beta,
                "gamma": self.gamma, "n": self.n}

    def h_path(self, u, h0: float = 0.0, fast: bool = True) -> np.ndarray:
        """Hysteresis state h at each sample of ``u`` (path linear between samples).

        ``fast`` runs the compiled twin of this loop (:mod:`apt_design.laws.bouc_wen`). For n ≠ 1 the
        path is NaN from the first input step across which h would relax more than 3.2 times over
        (:data:`~apt_design.laws.bouc_wen.RK4_MAX_SUBSTEPS`): sample faster or check the parameters.
        """
        u = np.asarray(u, dtype=float).ravel()
        if fast and u.size:
            uc = np.ascontiguousarray(u)
            if self.n == 1:
                return bw_path(uc, float(h0), float(self.alpha), float(self.beta), float(self.gamma))
            return bw_path_n(uc, float(h0), float(self.alpha), float(self.beta), float(self.gamma), float(self.n))
        h = np.empty_like(u)
        if u.size == 0:
            return h
        step = self._step_exact if self.n == 1 else self._step_rk4
        hk = float(h0)
        h[0] = hk
        for k in range(1, u.size):
            hk = step(hk, u[k - 1], u[k])
            if not math.isfinite(hk):
                h[k:] = math.nan
                break
            h[k] = hk
        return h

    def apply(self, u, h0: float = 0.0) -> np.ndarray:
        """Output v = d·u + h for the input samples ``u``."""
        u = np.asarray(u, dtype=float).ravel()
        return self.d * u + self.h_path(u, h0)

    def step(self, h: float, u0: float, u1: float) -> float:
        """Advance h along the straight input path from ``u0`` to ``u1``."""
        return self._step_exact(h, u0, u1) if self.n == 1 else self._step_rk4(h, u0, u1)

    # exact solution for n = 1 ------------------------------------------------------
    def _step_exact(self, h: float, u0: float, u1: float) -> float:
        du = u1 - u0
        if du == 0.0:
            return h
        s = 1.0 if du > 0 else -1.0
        w = abs(du)  # path length along the branch; dh/dw = s·α − (β + γ·s·σ)·h
        a = s * self.alpha
        for _ in range(4):  # h changes sign at most once for β > |γ|; a few pieces always suffice
            sig = 1.0 if h > 0 else (-1.0 if h < 0 else (1.0 if a >= 0 else -1.0))
            c = self.beta + self.gamma * s * sig
            if abs(c) * w < 1e-12:
                h_end = h + (a - c * h) * w
                w_cross = math.inf
            else:
                hs = a / c
                e = math.exp(-c * w)
                h_end = hs + (h - hs) * e
                w_cross = math.inf
                if h != 0.0 and h_end * h < 0:  # crosses zero: -hs/(h-hs) = exp(-c w_z)
                    ratio = -hs / (h - hs)
                    if ratio > 0:
                        w_cross = -math.log(ratio) / c
            if not (0.0 < w_cross < w):
                return h_end
            w -= w_cross
            h = 0.0
        return h_end

    # general n: adaptive RK4 in u ----------------------------------------------------
    def _rate(self, h: float, s: float) -> float:
        ah = abs(h)
        p = ah ** (self.n - 1) if ah > 0.0 else (1.0 if self.n == 1 else 0.0)  # |h|^(n-1)·h → 0 at h = 0 for any n
        return self.alpha - self.beta * s * p * h - self.gamma * p * ah

    def _step_rk4(self, h: float, u0: float, u1: float) -> float:
        du = u1 - u0
        if du == 0.0:
            return h
        s = 1.0 if du > 0 else -1.0
        # whole sub-steps of RK4_STEP relaxation lengths 1/(β·|h|^(n-1)), then the rest: h(u1) is continuous
        scale = (self.beta + abs(self.gamma)) * max(abs(h), 1.0) ** max(self.n - 1, 0.0)
        w = abs(du)
        whole = int(min(w * scale / RK4_STEP, 1e9)) if scale > 0.0 else 0
        step = RK4_STEP / scale if whole > 0 else w
        if whole + 1 > RK4_MAX_SUBSTEPS:  # h would relax within a fraction of the input step
            return math.nan
        for hs in [s * step] * whole + [s * (w - whole * step)]:
            if hs == 0.0:
                continue
            k1 = self._rate(h, s)
            k2 = self._rate(h + 0.5 * hs * k1, s)
            k3 = self._rate(h + 0.5 * hs * k2, s)
            k4 = self._rate(h + hs * k3, s)
            h += hs * (k1 + 2 * k2 + 2 * k3 + k4) / 6.0
        return h

    @staticmethod
    def loop_width(u, v, bins: int = 200) -> float:
        """Widest vertical gap between the rising and falling branches of one loop.

        ``u`` and ``v`` cover whole cycles of a periodic input. Returns the gap
        in the units of ``v``; divide by ``np.ptp(v)`` for a fraction of range.
        """
        u = np.asarray(u, float).ravel()
        v = np.asarray(v, float).ravel()
        du = np.gradient(u)
        lo, hi = u.min(), u.max()
        grid = np.linspace(lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo), bins)
        branches = []
        for mask in (du > 0, du < 0):
            uu, vv = u[mask], v[mask]
            order = np.argsort(uu)
            branches.append(np.interp(grid, uu[order], vv[order]))
        return float(np.max(np.abs(branches[0] - branches[1])))


PAPER_SIM_BOUC_WEN = BoucWen(d=1.408, alpha=-0.475, beta=0.023, gamma=-0.0025)
"""Simulation plant of the paper (Sec. V-A)."""

PAPER_PROTOTYPE_BOUC_WEN = BoucWen(d=1.193, alpha=-0.384, beta=0.0275, gamma=-0.0038)
"""Identified on the prototype (Sec. VI-B)."""
