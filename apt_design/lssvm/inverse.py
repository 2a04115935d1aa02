"""Inverse-hysteresis feedforward by a pruned LS-SVM (SPEC 2.3): training, artefact, runtime, check.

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
model, zero-phase in the frequency domain (:func:`hysteresis_output_from_angle`).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from .. import __version__
from ..errors import ConfigError, ModelError
from ..io.atomic import write_json_atomic
from ..io.logs import Log
from ..models.fsm import FSMModel
from ..models.hysteresis import BoucWen
from ..progress import reporter
from ..threads import blas_limited
from .core import LSSVMModel, prune_path
from .hyper import loo_grid

__all__ = ["PathMemory", "InverseHysteresis", "InverseFit", "hysteresis_output_from_angle", "training_set",
           "default_cutoff_hz", "edge_samples", "train_inverse", "save_inverse", "load_inverse",
           "compensation_check", "CompensationCase", "INVERSE_SCHEMA"]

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


def hysteresis_output_from_angle(model: FSMModel, t, y, *, cutoff_hz: float | None = None,
                                 input_index: int = 0, output_index: int = 0) -> np.ndarray:
    """h (the signal at GL's input) from the measured angle: zero-phase GL⁻¹ in the frequency domain.

    The record is mirrored (even extension) to avoid a wrap-around jump, divided by
    GL(jω) and low-passed with a zero-phase 4th-order Butterworth magnitude at
    ``cutoff_hz``, where 1/GL would amplify sensor noise. The default cutoff is the
    frequency where |GL| has fallen to half its DC value (capped at a fifth of the
    sample rate). The last ``edge_samples(fs, cutoff)`` samples are unreliable (the
    mirror has a kink there); :func:`train_inverse` drops them.
    """
    t = np.asarray(t, float)
    y = np.asarray(y, float).reshape(t.size, -1)[:, output_index]
    dt = (t[-1] - t[0]) / (t.size - 1)
    fs = 1.0 / dt
    G = model.linear
    fc = default_cutoff_hz(model, fs, input_index, output_index) if cutoff_hz is None else float(cutoff_hz)
    ext = np.r_[y, y[::-1]]
    f = np.fft.rfftfreq(ext.size, dt)
    Gi = np.asarray(G[output_index, input_index](1j * 2 * np.pi * f)).ravel()
    if np.any(np.abs(Gi) == 0):
        raise ModelError("the linear model has a zero on the frequency grid; cannot invert", field="linear")
    W = 1.0 / np.sqrt(1.0 + (f / fc) ** 8)
    return np.fft.irfft(np.fft.rfft(ext) / Gi * W, n=ext.size)[:y.size]


def default_cutoff_hz(model: FSMModel, fs: float, input_index: int = 0, output_index: int = 0) -> float:
    """Where |GL| first falls to half its DC gain, capped at fs/5 (the default GL⁻¹ low-pass)."""
    G = model.linear[output_index, input_index]
    f = np.logspace(-1, np.log10(0.2 * fs), 400)
    mag = np.abs(np.asarray(G(1j * 2 * np.pi * f)).ravel())
    below = np.flatnonzero(mag < 0.5 * abs(complex(G(0.0))))
    return float(f[below[0]]) if below.size else 0.2 * fs


def edge_samples(fs: float, cutoff_hz: float) -> int:
    """Samples at the record's end spoiled by the zero-phase inversion (four cutoff periods)."""
    return int(np.ceil(4.0 * fs / cutoff_hz))


def training_set(h_list: Sequence[np.ndarray], u_list: Sequence[np.ndarray], nh: int, delta: float,
                 rev: float, mode: str = "path", lag: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Regressors (unscaled) and increment targets u(t) − u_1 from (h, u) records, teacher-forced."""
    X, Y = [], []
    for h, u in zip(h_list, u_list):
        mem = PathMemory(nh, delta, rev, mode, lag, h0=float(h[0]), u0=float(u[0]))
        for hk, uk in zip(h, u):
            X.append(mem.features(hk))
            Y.append(uk - mem.last_u)
            mem.update(hk, uk)
    return np.asarray(X), np.asarray(Y)


@dataclass(frozen=True)
class InverseFit:
    """Result of :func:`train_inverse`: the inverse and how it was chosen."""

    inverse: InverseHysteresis
    nh: int
    loo_rmse: float
    train_rmse: float
    n_train: int
    sizes: tuple[int, ...]
    search: dict


@blas_limited
def train_inverse(model: FSMModel | None, logs: Sequence[Log] | None = None, *,
                  records: Sequence[tuple[np.ndarray, np.ndarray]] | None = None, nh: int | None = None,
                  delta: float | None = None, mode: str = "path", lag: int = 10, gamma: float | None = None,
                  sigma: float | None = None, n_train: int = 3000, keep: int = 300, step: float = 0.05,
                  max_error: float | None = None, seed: int = 0, cutoff_hz: float | None = None,
                  progress: Callable[[str], None] | None = None) -> InverseFit:
    """Train and prune the inverse hysteresis from FSM logs and an identified model.

    Parameters
    ----------
    model : FSMModel
        Identified model; its linear part turns the logged angle into h, and its
        hysteresis gives the nominal slope d.
    logs : sequence of Log
        Large-amplitude FSM logs (SISO).
    records : sequence of (h, u), optional
        Use these (h, u) records instead of logs (h already known).
    nh : int, optional
        Regressor depth; chosen among 1 and 2 by LOO error when not given.
    delta : float, optional
        Path step between memory points (V of h); default 2 % of the training range of h.
    mode : {"path", "time"}
        Lags along the path (default) or every ``lag`` samples in time (the paper's literal form).
    gamma, sigma : float, optional
        LS-SVM hyperparameters; chosen by exact LOO on a grid when not given.
    n_train, keep, step, max_error
        Training subsample size and the pruning rule (SPEC 7.5).
    seed : int
        Seed of the subsample.
    progress : callable, optional
        Receives one-line progress messages.

    Returns
    -------
    InverseFit
    """
    say = reporter(progress)
    if mode not in ("path", "time"):
        raise ConfigError(f"regressor mode '{mode}' is not 'path' or 'time'", field="regressor")
    recs = list(records or [])
    for lg in logs or []:
        if model is None:
            raise ConfigError("a model is needed to turn logged angles into hysteresis output", field="model")
        if lg.u.shape[1] != 1 or lg.y.shape[1] != 1:
            raise ConfigError(f"inverse hysteresis is per input: log has {lg.u.shape[1]} inputs, "
                              f"{lg.y.shape[1]} outputs (give SISO logs)", path=lg.path, field="u")
        fc = default_cutoff_hz(model, lg.fs) if cutoff_hz is None else cutoff_hz
        edge = edge_samples(lg.fs, fc)
        if lg.n <= 2 * edge:
            raise ConfigError(f"log of {lg.n} samples is too short for the GL inversion ({edge} edge samples)",
                              path=lg.path)
        h = hysteresis_output_from_angle(model, lg.t, lg.y, cutoff_hz=fc)
        recs.append((h[:-edge], lg.u[:-edge, 0]))
    if not recs:
        raise ConfigError("no training data: give logs or records", field="logs")
    h_all = np.concatenate([r[0] for r in recs])
    span = float(np.ptp(h_all))
    if span <= 0:
        raise ConfigError("the logs carry no hysteresis excitation (h is constant)", field="logs")
    delta = 0.02 * span if delta is None else float(delta)
    rev = 0.1 * delta
    d_nom = model.hysteresis[0].d if (model is not None and model.hysteresis) else 1.0
    rng = np.random.default_rng(seed)
    best = None
    search = {}
    for depth in ([nh] if nh else [1, 2]):
        X, Y = training_set([r[0] for r in recs], [r[1] for r in recs], depth, delta, rev, mode, lag)
        pick = np.sort(rng.choice(Y.size, min(n_train, Y.size), replace=False))
        mean, std = X.mean(axis=0), X.std(axis=0)
        std = np.where(std > 0, std, 1.0)
        Xn = (X - mean) / std
        if gamma is None or sigma is None:
            say(f"nh={depth}: leave-one-out search over gamma, sigma on {min(1000, pick.size)} samples")
            res = loo_grid(Xn[pick], Y[pick], [gamma] if gamma else np.logspace(0, 8, 9),
                           [sigma] if sigma else [0.25, 0.5, 1.0, 2.0, 4.0, 8.0], seed=seed)
            g, s, loo = res.gamma, res.sigma, res.loo_rmse
            search[f"nh={depth}"] = {"gamma": g, "sigma": s, "loo_rmse": loo,
                                     "table": res.table.tolist(), "gammas": res.gammas.tolist(),
                                     "sigmas": res.sigmas.tolist()}
        else:
            g, s, loo = gamma, sigma, float("nan")
        if best is None or loo < best[0] or np.isnan(best[0]):
            best = (loo, depth, g, s, Xn, Y, pick, mean, std)
    loo, depth, g, s, Xn, Y, pick, mean, std = best
    say(f"pruning {pick.size} -> {min(keep, pick.size)} support vectors (nh={depth}, gamma={g:g}, sigma={s:g})")
    path = prune_path(Xn[pick], Y[pick], g, s, min(keep, pick.size), step, max_error=max_error,
                      progress=(lambda n, n0: say(f"  {n}/{n0} support vectors")) if progress else None)
    m = path.model
    m = LSSVMModel(m.alpha, m.b, pick[m.support], m.X_support, m.gamma, m.sigma)
    train_rmse = float(np.sqrt(np.mean((m.predict(Xn) - Y) ** 2)))
    fit_info = {"loo_rmse_V": loo, "train_rmse_V": train_rmse, "n_train": int(pick.size),
                "n_support": m.n_support, "nh": depth, "delta_V": delta, "search": search,
                "pruning_sizes": list(path.sizes), "stopped_by": path.stopped_by}
    inv = InverseHysteresis(m, depth, delta, rev, mode, lag, mean, std, d_nom, {"fit": fit_info})
    return InverseFit(inv, depth, loo, train_rmse, int(pick.size), path.sizes, search)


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
                       fs: float = 10_000.0,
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
