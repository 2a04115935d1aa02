"""One model for several excitation levels: a modal model whose poles move with the input level.

Piezo hysteresis makes a mirror's resonances soften with amplitude (the CubeSpec FSM's 1 kHz mode
moves 7 Hz between 100 and 300 mV). Under stationary broadband excitation, statistical (equivalent)
linearisation of a hysteretic stiffness gives a linear system whose natural frequencies and damping
depend on the excitation's RMS level; this module fits that form:

    G(z; ℓ) = D + Σ_k R_k / (z − e^{s_k(ℓ)/fs}),   s_k(ℓ) = s_k0 + c_k ℓ

with ℓ the input RMS (all channels), mode shapes R_k and D shared by all levels, and two complex
numbers per mode (s_k0, c_k). Fit: vector fitting at a reference level, the poles re-converged at
every other level from there and matched mode by mode, s_k(ℓ) regressed on ℓ (a mode whose implied
shift over the levels exceeds ``max_shift`` of its frequency is taken as fitting noise and kept at
its reference value), then the residues by one least-squares fit over all levels' FRFs. A record's
level is the input RMS over its first period (or the whole record when it has no period), so
simulation is causal after the first period.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import control
import numpy as np
from scipy.optimize import linear_sum_assignment

from ..progress import reporter
from ..threads import blas_limited
from ..errors import ConfigError
from ..io.logs import Log
from .frf import estimate_frf, period_of
from .vectfit import pf_basis, pf_real_block, vector_fit

__all__ = ["LevelScheduledModel", "fit_level_scheduled", "group_by_level", "schedule_poles", "expand_poles",
           "complex_pairs", "input_level", "select_level_scheduled",
           "save_scheduled_model", "load_scheduled_model", "SCHEDULED_SCHEMA"]

SCHEDULED_SCHEMA = "apt-design/level-scheduled-model/1"


def input_level(log: Log) -> float:
    """RMS of all inputs over the first period (whole record if aperiodic), mean removed."""
    per = period_of(log) or log.n
    u = log.u[:per] - log.u[:per].mean(axis=0)
    return float(np.sqrt(np.mean(u ** 2)))


def _reps(p: np.ndarray) -> np.ndarray:
    """One pole per mode: the real poles and the upper half-plane member of each pair."""
    return p[p.imag > -1e-10]


def expand_poles(z: np.ndarray) -> np.ndarray:
    out = []
    for x in z:
        out += [complex(x.real)] if abs(x.imag) <= 1e-10 else [x, np.conj(x)]
    return np.array(out, complex)


@dataclass(frozen=True)
class LevelScheduledModel:
    """Discrete-time MIMO modal model with level-dependent poles (module docstring)."""

    s0: np.ndarray  # (n_modes,) continuous-time poles at level 0 (rad/s), upper half-plane or real
    c: np.ndarray  # (n_modes,) pole sensitivity to the level (rad/s per input unit)
    C: np.ndarray  # (p, m, n_states_per_input) residues in the real partial-fraction basis
    D: np.ndarray  # (p, m)
    fs: float
    levels: tuple = ()
    info: dict = field(default_factory=dict)

    @property
    def n_modes(self) -> int:
        return int(self.s0.size)

    def poles_z(self, level: float) -> np.ndarray:
        s = self.s0 + self.c * level
        s = np.where(s.real >= -1.0, -1.0 + 1j * s.imag, s)  # stable at any level
        return expand_poles(np.exp(s / self.fs))

    def at(self, level: float) -> control.StateSpace:
        """The linear model at one input level (discrete, dt = 1/fs)."""
        p, m = self.D.shape
        Ab, bb = pf_real_block(self.poles_z(level))
        A = np.kron(np.eye(m), Ab)
        B = np.kron(np.eye(m), bb[:, None])
        C = np.hstack([self.C[:, j, :] for j in range(m)])
        return control.ss(A, B, C, self.D, 1.0 / self.fs)

    def frf(self, f, level: float) -> np.ndarray:
        """(nf, p, m) response at level ``level``."""
        Phi = pf_basis(np.exp(2j * np.pi * np.asarray(f, float) / self.fs), self.poles_z(level))
        return np.einsum("fn,ijn->fij", Phi, self.C) + self.D[None]

    def simulate(self, log: Log) -> np.ndarray:
        """Outputs (n, p) for the log's inputs, from rest, at the log's :func:`input_level`."""
        if abs(log.fs - self.fs) > 1e-9 * self.fs:
            raise ConfigError(f"log sampled at {log.fs:g} Hz, model at {self.fs:g} Hz", path=log.path, field="fs")
        r = control.forced_response(self.at(input_level(log)), U=log.u.T)
        return np.asarray(r.outputs).reshape(self.D.shape[0], -1).T


def group_by_level(logs: Sequence[Log]) -> dict:
    """Logs grouped by :func:`input_level` (levels within 2 % are one group), keyed by level, sorted."""
    groups: dict[float, list[Log]] = {}
    for lg in logs:
        lv = input_level(lg)
        key = next((k for k in groups if abs(k - lv) <= 0.02 * max(k, lv)), lv)
        groups.setdefault(key, []).append(lg)
    if len(groups) < 2:
        raise ConfigError("a level-scheduled model needs logs at two or more excitation levels "
                          f"(all {len(logs)} logs have input RMS ≈ {next(iter(groups)):.4g})", field="logs")
    return dict(sorted(groups.items()))


def schedule_poles(frfs: dict, fs: float, n_poles: int, *, n_iter: int = 3, ref_iter: int = 15,
                   max_shift: float = 0.03, say=None):
    """Poles at each level's FRF (vector fits started from the reference level's) regressed on the level.

    Returns ``(s0, c, frozen, ref)``: continuous poles (one per mode) at level 0, their sensitivity to
    the level, which modes were frozen (implied shift above ``max_shift``) and the reference level.
    """
    levels = sorted(frfs)
    ref = levels[len(levels) // 2]
    if say:
        say(f"levels {', '.join(f'{lv:.4g}' for lv in levels)}; vector fitting {n_poles} poles at {ref:.4g}")
    r0 = vector_fit(frfs[ref].f, frfs[ref].G, fs, n_poles, frfs[ref].weight, n_iter=ref_iter)
    R0 = _reps(r0.poles)
    S = {ref: fs * np.log(R0.astype(complex))}
    for lv in levels:
        if lv == ref:
            continue
        ra = vector_fit(frfs[lv].f, frfs[lv].G, fs, n_poles, frfs[lv].weight, init_poles=r0.poles, n_iter=n_iter)
        Ra = _reps(ra.poles)
        i, j = linear_sum_assignment(np.abs(R0[:, None] - Ra[None, :]))
        z = R0.copy()
        z[i] = Ra[j]
        S[lv] = fs * np.log(z.astype(complex))
    lv_arr = np.array(levels)
    X = np.column_stack([np.ones(lv_arr.size), lv_arr])
    coef = np.linalg.lstsq(X, np.stack([S[lv] for lv in levels]), rcond=None)[0]
    s_ref = S[ref]
    shift = np.abs(coef[1]) * (lv_arr.max() - lv_arr.min()) / np.abs(s_ref)
    frozen = shift > max_shift
    return np.where(frozen, s_ref, coef[0]), np.where(frozen, 0.0, coef[1]), frozen, ref


@blas_limited
def fit_level_scheduled(logs: Sequence[Log], n_poles: int, *, n_iter: int = 3, max_shift: float = 0.03,
                        progress: Callable[[str], None] | None = None) -> LevelScheduledModel:
    """Fit :class:`LevelScheduledModel` to periodic multisine logs at two or more excitation levels.

    Logs are grouped by level (their input RMS, rounded to 2 %); each group gives one FRF.

    Examples
    --------
    See ``benchmarks/identify_cubespec.py`` (real data, three levels).
    """
    say = reporter(progress)
    groups = group_by_level(logs)
    levels = list(groups)
    fs = float(logs[0].fs)
    frfs = {lv: estimate_frf(groups[lv], "uniform") for lv in levels}
    s0, c, frozen, ref = schedule_poles(frfs, fs, n_poles, n_iter=n_iter, max_shift=max_shift, say=say)
    probe = LevelScheduledModel(s0, c, np.zeros((1, 1, 1)), np.zeros((1, 1)), fs)
    # shared residues: one least-squares fit over every level's FRF
    p, m = frfs[ref].G.shape[1:]
    Phis = {lv: pf_basis(np.exp(2j * np.pi * frfs[lv].f / fs), probe.poles_z(lv)) for lv in levels}
    n = Phis[ref].shape[1]
    Cm, Dm = np.zeros((p, m, n)), np.zeros((p, m))
    for i_ in range(p):
        for j_ in range(m):
            rows, rhs = [], []
            for lv in levels:
                g = frfs[lv].G[:, i_, j_]
                w = np.broadcast_to(frfs[lv].weight, frfs[lv].G.shape)[:, i_, j_]
                Ael = np.column_stack([Phis[lv], np.ones(g.size)]) * w[:, None]
                rows += [Ael.real, Ael.imag]
                rhs += [(g * w).real, (g * w).imag]
            x = np.linalg.lstsq(np.vstack(rows), np.concatenate(rhs), rcond=None)[0]
            Cm[i_, j_], Dm[i_, j_] = x[:n], x[n]
    model = LevelScheduledModel(s0, c, Cm, Dm, fs, tuple(levels),
                                {"n_poles": n_poles, "modes": int(s0.size), "moving_modes": int((~frozen).sum()),
                                 "reference_level": ref})
    err = []
    for lv in levels:
        G = model.frf(frfs[lv].f, lv)
        err.append(float(np.linalg.norm(G - frfs[lv].G) / np.linalg.norm(frfs[lv].G)))
    return LevelScheduledModel(s0, c, Cm, Dm, fs, tuple(levels), dict(model.info, frf_rel_error=err))


@blas_limited
def select_level_scheduled(logs: Sequence[Log], validation: Sequence[Log], candidates=(40, 50, 60, 80),
                           progress: Callable[[str], None] | None = None, **kw):
    """Order by simulation error on held-out logs; returns (best model fitted on ``logs``, table)."""
    from ..sim.predict import nrmse

    table = []
    best = None
    for n in candidates:
        try:
            mdl = fit_level_scheduled(logs, n, **kw)
        except (ConfigError, np.linalg.LinAlgError) as exc:
            table.append((n, float("nan"), str(exc)[:60]))
            continue
        errs = []
        for lg in validation:
            per = period_of(lg) or 0
            errs.append(nrmse(lg.y[per:], mdl.simulate(lg)[per:]))
        e = float(np.mean(errs)) if np.all(np.isfinite(errs)) else float("inf")
        table.append((n, e, ""))
        if progress:
            progress(f"{n} poles: validation NRMSE {100 * e:.2f} %")
        if best is None or e < best[1]:
            best = (n, e, mdl)
    if best is None:
        raise ConfigError("no candidate order could be fitted", field="--poles")
    return best, table


def complex_pairs(a) -> list:
    """Complex numbers as JSON-ready [re, im] pairs."""
    return [[float(x.real), float(x.imag)] for x in np.asarray(a, complex).ravel()]


def save_scheduled_model(path, model: LevelScheduledModel, inputs=(), outputs=(), units=None, provenance=None):
    """Write the model as JSON (``apt-design/level-scheduled-model/1``), atomically."""
    from ..io.atomic import json_safe, write_json_atomic

    p, m = model.D.shape
    d = {"schema": SCHEDULED_SCHEMA, "inputs": list(inputs) or [f"u{j + 1}" for j in range(m)],
         "outputs": list(outputs) or [f"y{i + 1}" for i in range(p)], "units": units or {"t": "s", "u": "V"},
         "fs": model.fs, "level": "RMS of all inputs over the first period (whole record if aperiodic), mean removed",
         "poles_at_zero_level_rad_s": complex_pairs(model.s0), "pole_sensitivity_rad_s_per_unit": complex_pairs(model.c),
         "residues": np.asarray(model.C).tolist(), "D": np.asarray(model.D).tolist(),
         "form": "G(z; l) = D + sum_k partial fractions of exp(s_k(l)/fs), s_k(l) = s_k0 + c_k l",
         "levels": list(model.levels), "fit": model.info, "provenance": provenance or {}}
    return write_json_atomic(path, json_safe(d))


def load_scheduled_model(path) -> tuple[LevelScheduledModel, dict]:
    """Read a model written by :func:`save_scheduled_model`; returns (model, the JSON mapping)."""
    from ..errors import ModelError
    from ..models.modelfile import read_json

    d = read_json(path)
    if d.get("schema") != SCHEDULED_SCHEMA:
        raise ModelError(f"schema '{d.get('schema')}' is not '{SCHEDULED_SCHEMA}'", path=path, field="schema")
    try:
        s0 = np.array([complex(a, b) for a, b in d["poles_at_zero_level_rad_s"]])
        c = np.array([complex(a, b) for a, b in d["pole_sensitivity_rad_s_per_unit"]])
        C, D = np.asarray(d["residues"], float), np.asarray(d["D"], float)
        fs = float(d["fs"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"malformed level-scheduled model ({exc.__class__.__name__}: {exc})", path=path) from None
    if s0.shape != c.shape or C.ndim != 3 or C.shape[:2] != D.shape:
        raise ModelError("inconsistent shapes of poles, residues and D", path=path, field="residues")
    return LevelScheduledModel(s0, c, C, D, fs, tuple(d.get("levels", ())), dict(d.get("fit", {}))), d

