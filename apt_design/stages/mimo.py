"""The MIMO controller of an identified multi-level mirror as stages: design and verify, then the closed loops.

``design_mimo_controller``: μ-synthesis on the compact level-scheduled model at its reference level
(:mod:`apt_design.synth.mimo`), then the digital loop checked on the model at every identified level
(stability, multi-loop disk margins at the plant input and output) and refused below the margins
asked; the controller file is the continuous image whose Tustin map at the control rate is the
designed discrete controller (``apt-export`` with ``method: tustin`` and no prewarping gives it back).

``simulate_mimo``: the exported controller's digital loop on each plant given (the compact model at
each level and any independent model): margins, bandwidth, cross-coupling, steps, figures; a loop that
is unstable or below the margins is refused there too, unless `allow_unstable` is set.
"""

from __future__ import annotations

import itertools
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import control
import numpy as np

from ..analysis.mimo_loop import mimo_loop, step_matrix
from ..errors import ConfigError, SynthesisError
from ..identify.scheduled import LevelScheduledModel, SCHEDULED_SCHEMA, load_scheduled_model
from ..identify.scheduled_compact import COMPACT_SCHEMA, load_compact_scheduled
from ..models.modelfile import read_json
from ..report.mimo_figures import bandwidth_trade_figure, loop_shapes_figure, step_matrix_figure, uncertainty_figure
from ..synth.controller_file import load_controller, save_controller
from ..synth.mimo import design_mimo_mu

__all__ = ["MimoStageResult", "design_mimo_controller", "simulate_mimo", "level_plants", "loop_figures",
           "plants_from_files", "MARGIN_FLOOR", "MIMO_BAND"]

MARGIN_FLOOR = (3.0, 30.0)
"""Multi-loop disk margins (dB, °) at the plant input and output below which a design is refused."""


@dataclass(frozen=True)
class MimoStageResult:
    """The file written, its figures (a flat mapping of numbers), the figure files and, for a loop
    simulated with ``allow_unstable``, why it would have been refused."""

    path: Path | None
    figures: dict
    figure_paths: tuple
    refusal: str | None = None


def level_plants(path) -> dict:
    """Discrete plants of a scheduled model file (compact or per-input) at each identified level: name → ss."""
    schema = read_json(path).get("schema")
    if schema == COMPACT_SCHEMA:
        m, _ = load_compact_scheduled(path)
    elif schema == SCHEDULED_SCHEMA:
        m, _ = load_scheduled_model(path)
    else:
        raise ConfigError(f"schema '{schema}' is not a level-scheduled model (apt-identify scheduled)", path=path,
                          field="schema")
    tag = "per-input" if isinstance(m, LevelScheduledModel) else "compact"
    return {f"{tag} {1e3 * lv:.0f} mV": m.at(lv) for lv in m.levels}


def loop_figures(loops: dict) -> dict:
    """The numbers of each loop, flattened: ``<plant>: <figure>``."""
    out = {}
    for name, lp in loops.items():
        out[name] = {"stable": lp.stable, "spectral_radius": lp.spectral_radius,
                     "input_disk_gm_db": lp.input_gm_db, "input_disk_pm_deg": lp.input_pm_deg,
                     "output_disk_gm_db": lp.output_gm_db, "output_disk_pm_deg": lp.output_pm_deg,
                     "bandwidth_hz": lp.bandwidth_hz, "coupling_peak": lp.coupling_peak}
    return out


def _refusal(loops: dict, floor) -> str | None:
    for name, lp in loops.items():
        if not lp.stable:
            return f"the loop on {name} is unstable (spectral radius {lp.spectral_radius:.4f})"
        worst = min((lp.input_gm_db, lp.input_pm_deg, "input"), (lp.output_gm_db, lp.output_pm_deg, "output"))
        if worst[0] < floor[0] or worst[1] < floor[1]:
            return (f"the loop on {name} has multi-loop disk margins {worst[0]:.2f} dB / {worst[1]:.1f}° at the "
                    f"plant {worst[2]}, below {floor[0]:g} dB / {floor[1]:g}°")
    return None


MIMO_BAND = (1 / 500, 1 / 8)
"""The automatic bandwidth's search band, in fractions of the control rate (the bottom lowered to fs/20000 if
need be, as the SISO search's)."""


@dataclass(frozen=True)
class _Trial:
    bandwidth_hz: float
    passed: bool
    mu: float
    worst_gm_db: float
    worst_pm_deg: float
    reason: str

    def to_dict(self) -> dict:
        return {"bandwidth_hz": self.bandwidth_hz, "passed": self.passed, "mu": self.mu,
                "worst_disk_gm_db": self.worst_gm_db, "worst_disk_pm_deg": self.worst_pm_deg, "reason": self.reason}


def _design_at(m, G0, others, bw: float, margin_floor, design: dict, progress):
    """One verified design at ``bw``: (trial, design or None, loops or None)."""
    try:
        d = design_mimo_mu(G0, others, bandwidth_hz=bw, progress=progress, **design)
    except SynthesisError as exc:
        return _Trial(bw, False, math.inf, -math.inf, -math.inf, exc.message), None, None
    loops = {f"compact {1e3 * lv:.0f} mV": mimo_loop(m.at(lv), d.K) for lv in m.levels}
    gm = min(min(lp.input_gm_db, lp.output_gm_db) for lp in loops.values())
    pm = min(min(lp.input_pm_deg, lp.output_pm_deg) for lp in loops.values())
    problem = _refusal(loops, margin_floor) or (None if d.mu < 1.0 else f"μ = {d.mu:.3f} ≥ 1")
    return _Trial(bw, problem is None, float(d.mu), float(gm), float(pm), problem or ""), d, loops


WALK_FACTOR, WALK_STEPS = 0.9, 6
"""Below the largest bandwidth with μ < 1, the search steps down by this factor, at most this many times, for a
design that also keeps the margin floor."""


def _search(m, G0, others, band, steps: int, margin_floor, design: dict, progress):
    """The largest bandwidth in ``band`` whose verified design keeps the margin floor and μ < 1 at every level.

    Robust performance falls with the bandwidth (μ grows with the performance it is asked for), the margins
    need not (a design can miss them at a resonance a faster one damps): a scan of the margins is fooled by a
    near miss between passing bandwidths. So the search bisects (in log, ``steps`` times) for the largest
    bandwidth with μ < 1, the bottom continued by factors of 4 to fs/20000 when the band is the default one,
    then steps down from it by :data:`WALK_FACTOR` (then by halves) until a design also keeps the margin floor."""
    lo, hi, floor = band
    trials, kept = [], None  # kept: (bandwidth, design, loops) of the largest bandwidth that passed

    def attempt(bw):
        nonlocal kept
        t, d, loops = _design_at(m, G0, others, bw, margin_floor, design, None)
        trials.append(t)
        if t.passed and (kept is None or bw > kept[0]):
            kept = (bw, d, loops)
        if progress:
            progress(f"bandwidth {bw:.4g} Hz: " + (f"μ {t.mu:.3f}, worst disk margins {t.worst_gm_db:.2f} dB / "
                                                   f"{t.worst_pm_deg:.1f}°" if t.passed else f"refused ({t.reason})"))
        return t

    if attempt(hi).passed:
        return kept[1], kept[2], trials
    good, bad = (hi, None) if trials[-1].mu < 1 else (None, hi)
    if good is None:
        bottom = lo
        while attempt(bottom).mu >= 1:
            if bottom / 4 < floor * (1 - 1e-9):
                raise SynthesisError(f"no bandwidth from {bottom:.4g} to {hi:.4g} Hz keeps μ < 1 at every level "
                                     f"({trials[-1].reason}): lower min_hz, raise peak_sensitivity or effort")
            bad, bottom = bottom, bottom / 4
        good = bottom
        for _ in range(steps):
            mid = float(np.sqrt(good * bad))
            good, bad = (mid, bad) if attempt(mid).mu < 1 else (good, mid)
    bw = good
    for k in itertools.count():  # down by WALK_FACTOR, then (nothing kept yet) by halves to the bottom
        if kept is not None and (kept[0] >= bw * (1 - 1e-12) or k >= WALK_STEPS):
            break
        bw *= WALK_FACTOR if k < WALK_STEPS else 0.5
        if bw < floor * (1 - 1e-9):
            break
        attempt(bw)
    if kept is None:
        raise SynthesisError(f"no bandwidth from {bw:.4g} to {hi:.4g} Hz keeps {margin_floor[0]:g} dB / "
                             f"{margin_floor[1]:g}° and μ < 1 at every level ({trials[-1].reason}): lower min_hz, "
                             "raise peak_sensitivity or effort")
    return kept[1], kept[2], trials


def design_mimo_controller(model_path, out_path, *, bandwidth_hz: float | str = "auto", min_hz: float | None = None,
                           max_hz: float | None = None, steps: int = 5, peak_sensitivity: float = 2.0,
                           effort: float = 0.05, rolloff: float = 5.0, order: int = 30, max_iter: int = 2,
                           margin_floor=MARGIN_FLOOR, progress: Callable[[str], None] | None = None
                           ) -> MimoStageResult:
    """μ-synthesis and verification of a p×p controller for a compact scheduled model file (module docstring).

    ``bandwidth_hz="auto"`` (default) searches the largest bandwidth from ``min_hz`` to ``max_hz`` (default
    :data:`MIMO_BAND` of the control rate) whose verified design keeps ``margin_floor`` and μ < 1 on the model
    at every level (:func:`_search`: bisection for μ < 1, then steps down to the margin floor); the trials are in ``figures["bandwidth_trials"]`` and the trade-curve figure. A number
    designs at that bandwidth and refuses if it misses them.

    Examples
    --------
    See ``recipes/cubespec.yaml``.
    """
    m, _ = load_compact_scheduled(model_path)
    ref = float(m.info.get("reference_level", m.levels[len(m.levels) // 2]))
    G0 = m.at(ref)
    others = [m.at(lv) for lv in m.levels if abs(lv - ref) > 1e-12]
    design = {"peak_sensitivity": peak_sensitivity, "effort": effort, "rolloff": rolloff, "order": order,
              "max_iter": max_iter}
    trials = []
    if bandwidth_hz == "auto":
        band = _band(m.fs, min_hz, max_hz)
        d, loops, trials = _search(m, G0, others, band, steps, margin_floor, design, progress)
        bandwidth_hz = d.weights.bandwidth_hz
    else:
        if isinstance(bandwidth_hz, str) or not 0 < bandwidth_hz < 0.25 * m.fs:
            raise ConfigError(f"bandwidth_hz must be auto or in (0, {0.25 * m.fs:g}) Hz, got {bandwidth_hz!r}",
                              field="bandwidth_hz")
        t, d, loops = _design_at(m, G0, others, float(bandwidth_hz), margin_floor, design, progress)
        if not t.passed:
            mu = "" if d is None or t.reason.startswith("μ") else f" (μ = {d.mu:.3f})"
            raise SynthesisError(f"at {bandwidth_hz:g} Hz, {t.reason}{mu}: lower bandwidth_hz (or bandwidth_hz: auto), "
                                 "raise peak_sensitivity or effort")
    figs = {"kind": "mu-mimo", "mu_peak": d.mu, "mu_history": d.info["mu_history"], "controller_states": d.K.nstates,
            "design_states": d.design_states, "bandwidth_target_hz": bandwidth_hz,
            "peak_sensitivity": peak_sensitivity, "effort": effort, "rolloff_hz": d.weights.rolloff_hz,
            "control_rate_hz": m.fs, "bilinear_rate_hz": m.fs, "export": "tustin without prewarping at control_rate_hz",
            "uncertainty_at_bandwidth": d.info["uncertainty_at_bandwidth"], "W_I": d.info["W_I"],
            "loops": loop_figures(loops), "bandwidth": "auto" if trials else "given",
            "bandwidth_trials": [t.to_dict() for t in sorted(trials, key=lambda t: t.bandwidth_hz)]}
    path = save_controller(out_path, d.K_continuous, kind="mu-mimo", figures=figs,
                           provenance={"model": str(model_path)})
    omega = d.omega
    f = np.arctan(omega / (2 * m.fs)) * m.fs / np.pi  # the bilinear image's frequencies, in Hz at the control rate
    stem = Path(out_path).with_suffix("")
    fig = uncertainty_figure(f, np.maximum(d.uncertainty, 1e-6), np.abs(d.weights.W_I(1j * omega)),
                             stem.parent / f"{stem.name}_uncertainty.png")
    extra = (bandwidth_trade_figure(figs["bandwidth_trials"], bandwidth_hz, margin_floor,
                                    stem.parent / f"{stem.name}_bandwidth.png"),) if trials else ()
    return MimoStageResult(Path(path), figs, (fig, *extra))


def _band(fs: float, min_hz, max_hz) -> tuple:
    """(bottom, top, lowest bottom) of the automatic search, checked."""
    lo = float(min_hz) if min_hz is not None else MIMO_BAND[0] * fs
    hi = float(max_hz) if max_hz is not None else MIMO_BAND[1] * fs
    if not (0 < lo < hi < 0.25 * fs):
        raise ConfigError(f"the bandwidth search needs 0 < min_hz < max_hz < {0.25 * fs:g} Hz, got {lo:g}, {hi:g}",
                          field="min_hz" if not 0 < lo < hi else "max_hz")
    return lo, hi, (lo if min_hz is not None else fs / 20000)


def simulate_mimo(controller_path, plants: dict, out_dir, name: str, *, duration: float = 0.02,
                  fs: float | None = None, allow_unstable: bool = False,
                  margin_floor=MARGIN_FLOOR) -> MimoStageResult:
    """The controller file's digital loop (Tustin at the plants' rate) on every plant: figures and steps.

    ``plants`` maps a label to a discrete p×p model at the control rate. A loop that is unstable, or
    whose multi-loop disk margins fall below ``margin_floor``, is refused (:class:`SynthesisError`,
    nothing written) unless ``allow_unstable``: then it is simulated and reported, its problem in
    the result's ``refusal``.
    """
    if not plants:
        raise ConfigError("no plant to simulate", field="plants")
    dt = float(next(iter(plants.values())).dt)
    c = load_controller(controller_path)
    Kd = control.sample_system(c.K, dt, method="tustin")
    loops = {k: mimo_loop(G, Kd) for k, G in plants.items()}
    problem = _refusal(loops, margin_floor)
    if problem and not allow_unstable:
        raise SynthesisError(f"{problem}: the controller {Path(controller_path).name} does not hold on every plant; "
                             "redesign on a model that covers it, or set allow_unstable: true to report the loop")
    n = max(8, int(round(duration / dt)))
    steps = {k: step_matrix(G, Kd, n) for k, G in plants.items()}
    t = np.arange(n) * dt
    figs = loop_figures(loops)
    for k, Y in steps.items():
        p = Y.shape[0]
        diag = np.stack([Y[j, :, j] for j in range(p)])
        off = max((np.max(np.abs(Y[j, :, i])) for j in range(p) for i in range(p) if i != j), default=0.0)
        figs[k].update(step_overshoot_pct=float(100 * (np.max(diag) - 1)), step_cross_peak=float(off),
                       step_rise_ms=_rise_ms(t, diag), step_final=float(np.min(diag[:, -1])))
    out_dir = Path(out_dir)
    bw = next(iter(loops.values())).bandwidth_hz
    f1 = loop_shapes_figure(loops, out_dir / f"{name}_loop_shapes.png", bw if math.isfinite(bw) else None)
    f2 = step_matrix_figure(t, steps, out_dir / f"{name}_steps.png")
    return MimoStageResult(None, figs, (f1, f2), problem)


def _rise_ms(t: np.ndarray, diag: np.ndarray) -> float:
    """The slowest axis's 10–90 % rise time (ms); nan if an axis never reaches 90 %."""
    worst = 0.0
    for y in diag:
        a, b = np.flatnonzero(y >= 0.1), np.flatnonzero(y >= 0.9)
        if not a.size or not b.size:
            return float("nan")
        worst = max(worst, t[b[0]] - t[a[0]])
    return float(1e3 * worst)


def plants_from_files(paths: Sequence) -> dict:
    """Every level of every scheduled model file, labelled."""
    out = {}
    for p in paths:
        out.update(level_plants(p))
    return out
