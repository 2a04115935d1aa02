"""Inverse-hysteresis feedforward by a pruned LS-SVM (docs/physics.md, LS-SVM): the trained inverse and its run.

Its path memory is :mod:`apt_design.laws.path_memory`, its file :mod:`apt_design.lssvm.inverse_file`, its
check against a hysteresis :mod:`apt_design.lssvm.check`, its training :mod:`apt_design.lssvm.training`.

The paper's regressor is x(t) = [h(t), h(t−1), …, h(t−Nh), u(t−1), …, u(t−Nh)]
with h the hysteresis output (the input of GL). Taken literally at 10 kHz, the
"previous" samples are nearly equal to the current ones, so the model learns
u(t) ≈ u(t−1) and, run as a feedforward on its own outputs, drifts (on the paper's
plant: residual loop 91 % of range at 1 Hz, 40 V; `benchmarks/lssvm_inverse.py`).
Hysteresis is rate independent, so this module takes the lags along the
*path* instead of in time (``regressor="path"``, the default): a new memory point
(h_k, u_k) is recorded each time h has travelled ``delta`` since the last one, and
at every reversal (the extreme becomes a memory point). The regressor is then

    x(t) = [h(t) − h_1, h_1, …, h_Nh, u_1, …, u_Nh]     (standardised)
    u(t) = u_1 + Σ_i α_i k(x_i, x(t)) + b

a linear re-coordinatisation of the paper's x with the lags measured in travel, and
the LS-SVM models the increment from the last memory point (the part that is
hard to learn), which is what keeps the recursion from drifting. ``regressor="time"``
keeps the paper's literal time lags (every ``lag`` samples) for comparison.

h is computed offline from the measured angle through the inverse of the identified linear
model, zero-phase in the frequency domain (:func:`apt_design.models.linear_inverse.hysteresis_output_from_angle`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..laws.path_memory import PathMemory, inverse_run
from .core import LSSVMModel

__all__ = ["InverseHysteresis"]


@dataclass(frozen=True)
class InverseHysteresis:
    """A trained inverse: run it on a desired hysteresis output to get the voltage.

    Examples
    --------
    See :func:`train_inverse` and :func:`compensation_check`.
    """

    model: LSSVMModel
    nh: int
    delta: float
    rev: float
    mode: str
    lag: int
    mean: np.ndarray
    std: np.ndarray
    d_nominal: float
    info: dict = field(default_factory=dict)

    def memory(self) -> PathMemory:
        return PathMemory(self.nh, self.delta, self.rev, self.mode, self.lag)

    def run(self, h_desired, fast: bool = True) -> np.ndarray:
        """Feedforward voltages u(t) for the desired hysteresis output h_desired(t), from rest.

        ``fast`` runs the compiled twin (:func:`apt_design.laws.path_memory.inverse_run`) of the loop below.
        """
        h_desired = np.asarray(h_desired, float).ravel()
        if fast:
            s = self.model.sigma
            return inverse_run(np.ascontiguousarray(h_desired), np.ascontiguousarray(self.model.X_support, dtype=float),
                               np.ascontiguousarray(self.model.alpha, dtype=float), float(self.model.b), 1.0 / (s * s),
                               np.ascontiguousarray(self.mean, dtype=float), np.ascontiguousarray(self.std, dtype=float),
                               int(self.nh), float(self.delta), float(self.rev), self.mode == "time", int(self.lag))
        u = np.empty_like(h_desired)
        mem = self.memory()
        Xs, a, b, s = self.model.X_support, self.model.alpha, self.model.b, self.model.sigma
        inv_s2 = 1.0 / (s * s)
        for k, hk in enumerate(h_desired):
            x = (mem.features(hk) - self.mean) / self.std
            d2 = np.sum((Xs - x) ** 2, axis=1)
            u[k] = mem.last_u + float(np.exp(-d2 * inv_s2) @ a) + b
            mem.update(hk, u[k])
        return u
