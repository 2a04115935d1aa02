"""A compact level-scheduled MIMO model: the modes' poles move with the input level, low-rank residues.

:mod:`.scheduled` realises its modes input by input (m states per pole); a piezo mirror's modes each
act through one mode shape, so the same poles hold in one state per pole and rank (see
:mod:`.modal_mimo`). This model keeps the level schedule of the poles,

    s_k(ℓ) = s_k0 + c_k ℓ,   G(z; ℓ) = D + Σ_t c_t b_tᵀ / (z − e^{s_k(t)(ℓ)/fs}) + conj,

the equivalent linearisation of the piezo stacks' hysteretic stiffness under broadband excitation
(softening and added damping growing with the level ℓ, the input RMS), with the rank-one terms
(c_t, b_t) and D shared by all levels and chosen within a state budget. With ``slopes`` the input
factors and D are affine in the level, b_t(ℓ) = b_t + ℓ b'_t (the stacks' gain grows with it).

Fit: the pole schedule of :func:`.scheduled.schedule_poles`, optionally refined by output error on
every level's FRF (:func:`refine_existing`, :mod:`.pole_refine`); the terms ranked at the reference
level; the factors refined by alternating least squares on every level's FRF at once. The
structure (number of poles, state budget, plain or refined schedule) is chosen by the simulation
error on logs the fit did not see (:func:`select_compact_scheduled`).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import control
import numpy as np
from scipy.signal import lfilter

from ..errors import ConfigError
from ..io.logs import Log
from ..progress import reporter
from ..threads import blas_limited
from .frf import estimate_frf, period_of
from .modal_mimo import ModalFactors, factors_frf, factors_ss, rank_terms, refine_factors
from .pole_refine import refine_schedule
from .pole_relocate import relocate_spare_modes
from .scheduled import complex_pairs, group_by_level, input_level, schedule_poles

__all__ = ["CompactScheduledModel", "fit_compact_scheduled", "refined_schedule", "refine_existing",
           "select_compact_scheduled", "nrmse_periodic",
           "simulate_terms", "level_frfs", "save_compact_scheduled", "load_compact_scheduled", "COMPACT_SCHEMA"]


def _poles_at(s0, c, fs: float, level: float):
    """z-plane poles at a level: (complex members, zero at real modes), (real members, zero elsewhere)."""
    s = s0 + c * level
    s = np.where(s.real > -1.0, np.minimum(-np.abs(s.real), -1.0) + 1j * s.imag, s)  # reflected: stable at any level
    z = np.exp(s / fs)
    real = np.abs(s0.imag) <= 1e-10
    return np.where(real, 0, z), np.where(real, z.real, 0).real


@dataclass(frozen=True)
class CompactScheduledModel:
    """Discrete-time MIMO model with level-dependent poles and low-rank residues (module docstring)."""

    s0: np.ndarray  # (n_modes,) continuous poles at level 0 (rad/s): upper half-plane or real
    c: np.ndarray  # (n_modes,) pole sensitivity to the level (rad/s per input unit)
    factors: ModalFactors  # terms refer to modes by index into s0
    fs: float
    levels: tuple = ()
    info: dict = field(default_factory=dict)

    @property
    def n_states(self) -> int:
        return self.factors.n_states

    def _poles(self, level: float):
        return _poles_at(self.s0, self.c, self.fs, level)

    def at(self, level: float) -> control.StateSpace:
        """The linear model at input level ``level`` (discrete, dt = 1/fs, :attr:`n_states` states)."""
        pc, pr = self._poles(level)
        return factors_ss(self.factors.at_level(level), pc, pr, 1.0 / self.fs)

    def frf(self, f, level: float) -> np.ndarray:
        """(nf, p, m) response at level ``level``."""
        pc, pr = self._poles(level)
        return factors_frf(np.exp(2j * np.pi * np.asarray(f, float) / self.fs), self.factors.at_level(level), pc, pr)

    def simulate(self, log: Log) -> np.ndarray:
        """Outputs (n, p) for the log's inputs, from rest, at the log's :func:`.scheduled.input_level`."""
        if abs(log.fs - self.fs) > 1e-9 * self.fs:
            raise ConfigError(f"log sampled at {log.fs:g} Hz, model at {self.fs:g} Hz", path=log.path, field="fs")
        return simulate_terms(self, log.u, input_level(log))


def simulate_terms(model: CompactScheduledModel, u: np.ndarray, level: float) -> np.ndarray:
    """Response to ``u`` (n, m) from rest: each term a first-order complex recursion (exact, O(n·K))."""
    fac = model.factors.at_level(level)
    pc, pr = model._poles(level)
    y = u @ fac.D.T
    if fac.mode.size:
        v = u @ fac.bc.T  # (n, K) complex drive of each term
        xi = np.column_stack([lfilter([0.0, 1.0], [1.0, -pc[k]], v[:, t]) for t, k in enumerate(fac.mode)])
        y = y + 2.0 * (xi @ fac.cc.T).real
    if fac.mode_r.size:
        v = u @ fac.br.T
        xr = np.column_stack([lfilter([0.0, 1.0], [1.0, -pr[k]], v[:, t]) for t, k in enumerate(fac.mode_r)])
        y = y + xr @ fac.cr.T
    return y


def nrmse_periodic(log: Log, y_model: np.ndarray) -> float:
    """NRMSE of a simulated multisine log over its periods after the first (whole log if aperiodic)."""
    from ..sim.predict import nrmse

    per = period_of(log) or 0
    return nrmse(log.y[per:], y_model[per:])


def level_frfs(logs: Sequence[Log], f_min: float = 0.0) -> dict:
    """One FRF per excitation level (uniform weights: the time-domain error's), lines below ``f_min`` dropped."""
    out = {}
    for lv, g in group_by_level(logs).items():
        fr = estimate_frf(g, "uniform")
        out[lv] = fr.select(fr.f >= f_min)
        if out[lv].f.size < 8:
            raise ConfigError(f"{out[lv].f.size} FRF lines above f_min = {f_min:g} Hz at level {lv:.4g}",
                              field="f_min")
    return out


def refined_schedule(frfs: dict, fs: float, n_poles: int, *, n_iter: int = 8, ref_iter: int = 40,
                     max_shift: float = 0.03, refine: int = 0, slopes: bool = False, say=None) -> tuple:
    """:func:`.scheduled.schedule_poles`, then (``refine`` > 0) :func:`refine_existing`.

    Returns ``(s0, c, frozen, ref, info)``; ``info`` has the relative FRF error before and after.
    """
    sched = schedule_poles(frfs, fs, n_poles, n_iter=n_iter, ref_iter=ref_iter, max_shift=max_shift, say=say)
    return refine_existing(frfs, fs, sched, refine, slopes, say) if refine > 0 else (*sched, {})


REFINE_FTOL = 1e-3  # the refinement stops once an iteration gains less than 0.05 % of the FRF error


def refine_existing(frfs: dict, fs: float, schedule: tuple, refine: int, slopes: bool = False, say=None) -> tuple:
    """The output-error refinement of a schedule ``(s0, c, frozen, ref)`` on every level's FRF.

    First the spare modes (:func:`.pole_relocate.relocate_spare_modes`) are moved to where the error is
    and may then move with the level; the modes the vector fits froze (implied shift above
    ``max_shift``) stay frozen. Poles the refinement moves across the stability boundary are kept there in
    the search (the FRF does not mind) and reflected by the model (``_poles_at``), whose factors are then
    fitted with them; which of the refined and the plain schedules predicts better is for held-out logs to
    say (:func:`select_compact_scheduled`).
    """
    s0, c, frozen, ref = schedule[:4]
    say = say or (lambda msg: None)
    blocks = [(np.exp(2j * np.pi * fr.f / fs), fr.G, lv) for lv, fr in frfs.items()]
    rl = relocate_spare_modes(blocks, s0, c, fs, ~frozen, level_residues=slopes)
    start = (rl.s0, rl.c, rl.moving) if rl.rel_error_after < rl.rel_error_before else (s0, c, ~frozen)
    if rl.spare_hz:
        say(f"{len(rl.spare_hz)} spare modes (at {', '.join(f'{v:g}' for v in rl.spare_hz)} Hz) moved to "
            f"{', '.join(f'{v:g}' for v in rl.placed_hz)} Hz: relative FRF error {rl.rel_error_before:.2%} -> "
            f"{rl.rel_error_after:.2%}{'' if start[0] is rl.s0 else ', not kept'}")
    say(f"refining {s0.size} modes' schedule by output error on {len(frfs)} levels (at most {refine} evaluations)")
    pf = refine_schedule(blocks, start[0], start[1], fs, moving=start[2], max_nfev=refine, level_residues=slopes,
                         say=say, ftol=REFINE_FTOL)
    info = {"rel_error_start": rl.rel_error_before, "rel_error": pf.rel_error, "evaluations": pf.n_eval,
            "spare_hz": list(rl.spare_hz), "relocated_hz": list(rl.placed_hz) if start[0] is rl.s0 else []}
    if not pf.rel_error < rl.rel_error_before:
        return s0, c, frozen, ref, {**info, "kept": "start"}
    return pf.s0, pf.c, ~start[2], ref, info


@blas_limited
def fit_compact_scheduled(logs: Sequence[Log], n_poles: int, states: int = 60, *, ref_iter: int = 40,
                          n_iter: int = 8, als_iter: int = 8, max_shift: float = 0.03,
                          progress: Callable[[str], None] | None = None, frfs: dict | None = None,
                          schedule: tuple | None = None, f_min: float = 0.0, refine: int = 0,
                          slopes: bool = False) -> CompactScheduledModel:
    """Fit :class:`CompactScheduledModel` to periodic multisine logs at two or more levels.

    Parameters
    ----------
    logs : sequence of Log
        MIMO multisine realizations (at least m per level), grouped by input RMS.
    n_poles : int
        Poles of the vector fits that find the modes.
    states : int
        State budget of the compact model.
    frfs : dict, optional
        Per-level FRFs already estimated from ``logs`` (keyed by level), to save the estimation.
    schedule : tuple, optional
        The result of :func:`.scheduled.schedule_poles` on those FRFs with ``n_poles``, to reuse it.
    f_min : float
        Lines below this frequency (Hz) are left out of the fit (where drift and the start-up transient
        make the realizations disagree; the fit then places no mode there).
    refine : int
        Evaluations of the output-error refinement of the pole schedule on every level's FRF
        (:func:`.pole_refine.refine_schedule`; 0: the vector fits' poles as they are).
    slopes : bool
        Input factors and D affine in the level (the piezo stacks' gain grows with the level), else shared.

    Examples
    --------
    See ``benchmarks/identify_cubespec.py`` (real data, three levels).
    """
    say = reporter(progress)
    fs = float(logs[0].fs)
    if frfs is None:
        frfs = level_frfs(logs, f_min)
    if schedule is None:
        schedule = refined_schedule(frfs, fs, n_poles, n_iter=n_iter, ref_iter=ref_iter, max_shift=max_shift,
                                    refine=refine, slopes=slopes, say=say)
    s0, c, frozen, ref = schedule[:4]
    blocks = []
    for lv, fr in frfs.items():
        pc, pr = _poles_at(s0, c, fs, lv)
        blocks.append((np.exp(2j * np.pi * fr.f / fs), fr.G, pc, pr))
    z_ref, G_ref, pc_ref, pr_ref = blocks[list(frfs).index(ref)]
    real = np.abs(s0.imag) <= 1e-10
    idx_c, idx_r = np.flatnonzero(~real), np.flatnonzero(real)
    fac0 = rank_terms(z_ref, G_ref, pc_ref[idx_c], pr_ref[idx_r], states)
    fac0 = ModalFactors(idx_c[fac0.mode], fac0.cc, fac0.bc, idx_r[fac0.mode_r], fac0.cr, fac0.br, fac0.D)
    say(f"{fac0.n_states} states in {fac0.mode.size} complex and {fac0.mode_r.size} real terms; refining the factors")
    fac = refine_factors(blocks, fac0, als_iter, levels=list(frfs) if slopes else None)
    model = CompactScheduledModel(s0, c, fac, fs, tuple(frfs))
    err = [float(np.linalg.norm(model.frf(fr.f, lv) - fr.G) / np.linalg.norm(fr.G)) for lv, fr in frfs.items()]
    info = {"n_poles": n_poles, "states": fac.n_states, "state_budget": states, "modes": int(s0.size),
            "moving_modes": int((~frozen).sum()), "reference_level": ref, "frf_rel_error": err,
            "level_slopes": bool(slopes), "pole_refinement": schedule[4] if len(schedule) > 4 else {}}
    return CompactScheduledModel(s0, c, fac, fs, tuple(frfs), info)


@blas_limited
def select_compact_scheduled(logs: Sequence[Log], validation: Sequence[Log], poles=(32, 40), states=(40, 60),
                             progress: Callable[[str], None] | None = None, **kw):
    """Structure (poles × state budget, and with ``refine`` > 0 the plain or the refined pole schedule) by
    the mean simulation NRMSE on ``validation`` logs the fit did not see.

    With ``refine`` each pole count's schedule is refined (the refinement changes which pole count predicts
    best) and tried at every state budget beside the plain ones.

    Returns ``(best, table)``: ``best`` is ``(n_poles, states, nrmse, model fitted on logs)``, ``table``
    one ``(n_poles, states, nrmse, note)`` row per candidate (note: "refined schedule", or why it failed).
    """
    say = reporter(progress)
    frfs = level_frfs(logs, kw.get("f_min", 0.0))
    refine = int(kw.pop("refine", 0))
    table, best, plain = [], None, {}
    fs = float(logs[0].fs)
    for n in poles:
        try:
            plain[n] = refined_schedule(frfs, fs, n, n_iter=kw.get("n_iter", 8), ref_iter=kw.get("ref_iter", 40),
                                        max_shift=kw.get("max_shift", 0.03), say=say)
        except (ConfigError, np.linalg.LinAlgError) as exc:
            table += [(n, ns, float("nan"), str(exc)[:60]) for ns in states]
            continue
        for ns in states:
            best = _try_structure(logs, validation, frfs, n, ns, plain[n], "", table, best, say, progress, kw)
    for n in plain if refine > 0 else ():  # each pole count's schedule refined, at every state budget
        try:
            sched = refine_existing(frfs, fs, plain[n], refine, kw.get("slopes", False), say)
        except (ConfigError, np.linalg.LinAlgError) as exc:
            table += [(n, ns, float("nan"), "refined schedule: " + str(exc)[:40]) for ns in states]
        else:
            for ns in states:
                best = _try_structure(logs, validation, frfs, n, ns, sched, "refined schedule", table, best, say,
                                      progress, kw)
    if best is None:
        raise ConfigError("no candidate structure could be fitted", field="--poles")
    return best, table


def _try_structure(logs, validation, frfs, n, ns, sched, note, table, best, say, progress, kw):
    """Fit one candidate, append its row to ``table``; the better of it and ``best``."""
    t0 = time.perf_counter()
    try:
        mdl = fit_compact_scheduled(logs, n, ns, frfs=frfs, schedule=sched, progress=progress, **kw)
    except (ConfigError, np.linalg.LinAlgError) as exc:
        table.append((n, ns, float("nan"), str(exc)[:60]))
        return best
    e = float(np.mean([nrmse_periodic(lg, mdl.simulate(lg)) for lg in validation]))
    e = e if np.isfinite(e) else float("inf")
    table.append((n, ns, e, note))
    say(f"{n} poles, {mdl.n_states} states{', ' + note if note else ''}: validation NRMSE {100 * e:.2f} % "
        f"({time.perf_counter() - t0:.1f} s)")
    return (n, ns, e, mdl) if best is None or e < best[2] else best


COMPACT_SCHEMA = "apt-design/compact-scheduled-model/1"


def _slopes_json(fac: ModalFactors) -> dict:
    """The input factors' and D's slopes in the level (keys absent when the model has none)."""
    if not fac.has_slopes:
        return {}
    return {"slopes": {"form": "b_t(l) = b_t + l b_slope_t, D(l) = D + l D_slope",
                       "b_slope": [complex_pairs(r) for r in fac.bc1], "b_real_slope": fac.br1.tolist(),
                       "D_slope": fac.D1.tolist()}}


def save_compact_scheduled(path, model: CompactScheduledModel, inputs=(), outputs=(), units=None, provenance=None):
    """Write the model as JSON (``apt-design/compact-scheduled-model/1``), atomically."""
    from ..io.atomic import json_safe, write_json_atomic

    fac = model.factors
    p, m = fac.D.shape
    d = {"schema": COMPACT_SCHEMA, "inputs": list(inputs) or [f"u{j + 1}" for j in range(m)],
         "outputs": list(outputs) or [f"y{i + 1}" for i in range(p)], "units": units or {"t": "s", "u": "V"},
         "fs": model.fs, "level": "RMS of all inputs over the first period (whole record if aperiodic), mean removed",
         "form": "G(z; l) = D + sum_t c_t b_t^T / (z - exp(s_k(t)(l)/fs)) + conj, s_k(l) = s_k0 + c_k l",
         "poles_at_zero_level_rad_s": complex_pairs(model.s0), "pole_sensitivity_rad_s_per_unit": complex_pairs(model.c),
         "terms": {"mode": fac.mode.tolist(), "c": [complex_pairs(col) for col in fac.cc.T], "b": [complex_pairs(r) for r in fac.bc],
                   "mode_real": fac.mode_r.tolist(), "c_real": fac.cr.T.tolist(), "b_real": fac.br.tolist()},
         "D": fac.D.tolist(), **_slopes_json(fac), "states": model.n_states, "levels": list(model.levels), "fit": model.info,
         "provenance": provenance or {}}
    return write_json_atomic(path, json_safe(d))


def load_compact_scheduled(path) -> tuple[CompactScheduledModel, dict]:
    """Read a model written by :func:`save_compact_scheduled`; returns (model, the JSON mapping)."""
    from ..errors import ModelError
    from ..models.modelfile import read_json

    d = read_json(path)
    if d.get("schema") != COMPACT_SCHEMA:
        raise ModelError(f"schema '{d.get('schema')}' is not '{COMPACT_SCHEMA}'", path=path, field="schema")
    try:
        cx = lambda rows: np.array([complex(a, b) for a, b in rows], complex)  # noqa: E731
        s0, c = cx(d["poles_at_zero_level_rad_s"]), cx(d["pole_sensitivity_rad_s_per_unit"])
        t, D = d["terms"], np.asarray(d["D"], float)
        p, m = D.shape
        fac = ModalFactors(np.asarray(t["mode"], int), np.array([cx(col) for col in t["c"]]).reshape(-1, p).T,
                           np.array([cx(r) for r in t["b"]]).reshape(-1, m), np.asarray(t["mode_real"], int),
                           np.asarray(t["c_real"], float).reshape(-1, p).T, np.asarray(t["b_real"], float).reshape(-1, m), D)
        if "slopes" in d:
            sl = d["slopes"]
            fac = ModalFactors(fac.mode, fac.cc, fac.bc, fac.mode_r, fac.cr, fac.br, D,
                               np.array([cx(r) for r in sl["b_slope"]]).reshape(fac.bc.shape),
                               np.asarray(sl["b_real_slope"], float).reshape(fac.br.shape),
                               np.asarray(sl["D_slope"], float).reshape(D.shape))
        fs = float(d["fs"])
    except (KeyError, TypeError, ValueError) as exc:
        raise ModelError(f"malformed compact scheduled model ({exc.__class__.__name__}: {exc})", path=path) from None
    if s0.shape != c.shape or np.any(fac.mode >= s0.size) or np.any(fac.mode_r >= s0.size):
        raise ModelError("terms refer to modes the model does not have", path=path, field="terms")
    return CompactScheduledModel(s0, c, fac, fs, tuple(d.get("levels", ())), dict(d.get("fit", {}))), d
