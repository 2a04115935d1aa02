"""Inverse-hysteresis feedforward by a pruned LS-SVM (SPEC 2.3): its path memory, runtime, artefact and check
(training: :mod:`apt_design.lssvm.training`).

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
model, zero-phase in the frequency domain (:func:`apt_design.lssvm.training.hysteresis_output_from_angle`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..paper import RIG_FS_HZ
from .. import __version__
from ..errors import ModelError
from ..io.atomic import write_json_atomic
from ..models.hysteresis import BoucWen
from .core import LSSVMModel

__all__ = ["PathMemory", "InverseHysteresis", "save_inverse", "load_inverse", "compensation_check", "CompensationCase",
           "INVERSE_SCHEMA"]

INVERSE_SCHEMA = "apt-design/inverse-hysteresis/1"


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

        ``fast`` runs the compiled twin (:func:`apt_design.sim.kernels.inverse_run`) of the loop below.
        """
        h_desired = np.asarray(h_desired, float).ravel()
        if fast:
            from ..sim.kernels import inverse_run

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

    def to_dict(self) -> dict:
        return {"schema": INVERSE_SCHEMA, "kernel": "rbf", "regressor": self.mode, "nh": self.nh,
                "delta": self.delta, "rev": self.rev, "lag": self.lag,
                "sigma": self.model.sigma, "gamma": self.model.gamma, "b": self.model.b,
                "alpha": self.model.alpha.tolist(), "support_vectors": self.model.X_support.tolist(),
                "support_index": self.model.support.tolist(),
                "input_scaling": {"mean": self.mean.tolist(), "std": self.std.tolist()},
                "d_nominal": self.d_nominal, "units": {"h": "V", "u": "V"},
                "output": "u = u_1 + sum(alpha_i k(sv_i, (x - mean)/std)) + b",
                "fit": self.info.get("fit", {}), "provenance": {"tool": f"apt-design {__version__}",
                                                               **self.info.get("provenance", {})}}

    @classmethod
    def from_dict(cls, d: dict, path=None) -> "InverseHysteresis":
        if d.get("schema") != INVERSE_SCHEMA:
            raise ModelError(f"schema '{d.get('schema')}' is not '{INVERSE_SCHEMA}'", path=path, field="schema")
        try:
            sv = np.array(d["support_vectors"], float)
            model = LSSVMModel(np.array(d["alpha"], float), float(d["b"]),
                               np.array(d.get("support_index", range(len(sv))), int), sv,
                               float(d["gamma"]), float(d["sigma"]))
            sc = d["input_scaling"]
            inv = cls(model, int(d["nh"]), float(d["delta"]), float(d["rev"]), str(d["regressor"]),
                      int(d["lag"]), np.array(sc["mean"], float), np.array(sc["std"], float),
                      float(d["d_nominal"]), {"fit": d.get("fit", {}), "provenance": d.get("provenance", {})})
        except KeyError as exc:
            raise ModelError("missing required key", path=path, field=str(exc.args[0])) from None
        except (TypeError, ValueError) as exc:
            raise ModelError(f"invalid value ({exc})", path=path) from None
        if inv.mode not in ("path", "time"):
            raise ModelError(f"regressor {inv.mode!r} is not path or time", path=path, field="regressor")
        nums = [model.alpha, model.X_support, inv.mean, inv.std, [model.b, model.sigma, inv.delta, inv.rev]]
        if not all(np.all(np.isfinite(np.asarray(v, float))) for v in nums) or inv.nh < 1 or (inv.mode == "time" and inv.lag < 1):
            raise ModelError("non-finite or out-of-range number (alpha, support vectors, scaling, nh, lag)",
                             path=path, field="alpha")
        if sv.ndim != 2 or sv.shape[0] != model.alpha.size or sv.shape[1] != 2 * inv.nh + 1:
            raise ModelError(f"support_vectors shape {sv.shape} does not fit {model.alpha.size} alphas "
                             f"and nh={inv.nh}", path=path, field="support_vectors")
        return inv


def save_inverse(path, inv: InverseHysteresis, provenance: dict | None = None) -> Path:
    """Write the inverse-hysteresis artefact (JSON), atomically."""
    d = inv.to_dict()
    d["provenance"].update(provenance or {})
    return write_json_atomic(path, d)


def load_inverse(path) -> InverseHysteresis:
    """Read an inverse-hysteresis artefact written by :func:`save_inverse`."""
    from ..models.modelfile import read_json

    return InverseHysteresis.from_dict(read_json(path), path)


@dataclass(frozen=True)
class CompensationCase:
    """Residual hysteresis (widest branch gap, % of range) without and with the feedforward."""

    name: str
    before_pct: float
    after_pct: float
    max_error_pct: float


def compensation_check(inv: InverseHysteresis, true_hysteresis: BoucWen, *, amplitude_V: float = 40.0,
                       fs: float = RIG_FS_HZ,
                       cases=(("sine 1 Hz", "sine", 1.0), ("sine 5 Hz", "sine", 5.0),
                              ("sine 10 Hz", "sine", 10.0), ("triangle 2 Hz", "triangle", 2.0))
                       ) -> list[CompensationCase]:
    """Apply the inverse as feedforward to the true hysteresis and measure what is left.

    The desired hysteresis output is d·(amplitude·waveform); "before" drives the
    plant with u = h_desired/d (no compensation), "after" with the inverse's output.
    Measured over the last two of three cycles.
    """
    from ..sim.excitation import excitation

    out = []
    for name, kind, f in cases:
        t = np.arange(int(round(3.0 / f * fs))) / fs
        h_des = inv.d_nominal * excitation(kind, t, amplitude_V, freq=f)
        last = t >= 1.0 / f
        res = []
        for u in (h_des / inv.d_nominal, inv.run(h_des)):
            v = true_hysteresis.apply(u)
            res.append((BoucWen.loop_width(h_des[last], v[last]) / np.ptp(v[last]) * 100,
                        np.max(np.abs(v[last] - h_des[last])) / np.ptp(h_des[last]) * 100))
        out.append(CompensationCase(name, res[0][0], res[1][0], res[1][1]))
    return out
