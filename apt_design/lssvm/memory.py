"""The LS-SVM inverse's path memory (SPEC 2.3): the regressor's history of (h, u) points.

Lags are taken along the *path* (a point each time h has travelled ``delta``, and at every reversal),
or every ``lag`` samples in time (``mode="time"``, the paper's literal regressor); see
:mod:`apt_design.lssvm.inverse`. Used identically to build training sets and at run time; the compiled
twin is :func:`apt_design.sim.kernels.lssvm_step`.
"""

from __future__ import annotations

import numpy as np

__all__ = ["PathMemory"]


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
