"""Checks of the foundation's models against the paper's reported figures (``apt-sim paper-check``).

``make demo`` runs it before the main recipe: every figure is computed here from the models; the
paper's values printed beside them come from :mod:`apt_design.paper`.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np

from ..io.logs import load_log
from ..models.fsm import paper_prototype_fsm, paper_sim_fsm
from ..paper import PAPER_PI_PROTO, PAPER_PI_SIM
from ..models.gimbal import PAPER_GIMBAL, GimbalPlant
from ..models.hysteresis import PAPER_SIM_BOUC_WEN
from ..sim.predict import nrmse, predict_log
from ..laws.pi import pi_controller
from .margins import closed_loop_step, loop_margins, step_metrics

__all__ = ["Check", "PaperCheck", "paper_check", "render_markdown", "PAPER_PI_SIM", "PAPER_PI_PROTO"]



@dataclass(frozen=True)
class Check:
    """One figure: what it is, our value, the paper's (or docs/physics.md's) value, the unit and a note."""

    name: str
    value: float
    reference: float | None
    unit: str
    note: str = ""


@dataclass(frozen=True)
class PaperCheck:
    checks: tuple[Check, ...]
    log_checks: tuple[Check, ...] = field(default=())
    bode: dict = field(default_factory=dict)
    step: dict = field(default_factory=dict)
    loops: dict = field(default_factory=dict)


def paper_check(data_dir: str | Path | None = None) -> PaperCheck:
    """Compute the foundation's paper figures; with ``data_dir``, also predict its FSM logs.

    Examples
    --------
    >>> pc = paper_check()
    >>> [c.name for c in pc.checks][:2]
    ['PI gain margin (L = d·GL·KPI)', 'PI phase margin (L = d·GL·KPI)']
    """
    fsm = paper_sim_fsm()
    G = control.tf(fsm.linear)
    d = fsm.hysteresis[0].d
    K = pi_controller(*PAPER_PI_SIM)
    t = np.linspace(0, 0.05, 50001)
    checks = []
    step = {}
    for label, gain, ref_gm, ref_pm in (("d·GL·KPI", d, 1.9, 52.0), ("GL·KPI", 1.0, None, None)):
        L = gain * G * K
        m = loop_margins(L)
        tt, y = closed_loop_step(L, t)
        s = step_metrics(tt, y, final_value=1.0)
        step[label] = (tt, y)
        checks += [
            Check(f"PI gain margin (L = {label})", m.gain_margin_db, ref_gm, "dB"),
            Check(f"PI phase margin (L = {label})", m.phase_margin_deg, ref_pm, "deg"),
            Check(f"PI crossover (L = {label})", m.crossover_hz, None, "Hz"),
            Check(f"PI linear step rise 10-90 % (L = {label})", s.rise_time_s * 1e3, 1.3 if gain == 1 else None,
                  "ms", "fine grid, interpolated"),
            Check(f"PI linear step overshoot (L = {label})", s.overshoot_pct, None, "%"),
        ]
    loops = {}
    for amp, ref in ((10.0, 6.0), (50.0, 16.0)):
        tt = np.arange(0, 20, 1e-4)  # Bouc-Wen settles onto its periodic loop over several cycles
        u = amp * np.sin(2 * np.pi * tt)
        v = PAPER_SIM_BOUC_WEN.apply(u)
        last = tt >= 19.0
        width = PAPER_SIM_BOUC_WEN.loop_width(u[last], v[last]) / np.ptp(v[last]) * 100
        loops[amp] = (u[last], v[last])
        checks.append(Check(f"Bouc-Wen loop width, 1 Hz sine {amp:g} V", width, ref, "% of range",
                            "docs/physics.md, Bouc-Wen; periodic loop (20th cycle)"))
    proto = paper_prototype_fsm()
    Lp = control.tf(proto.linear) * proto.hysteresis[0].d * pi_controller(*PAPER_PI_PROTO)
    checks.append(Check("prototype GL DC gain as printed", float(np.real(proto.linear(0))), 0.939, ""))
    checks.append(Check("prototype PI crossover with printed gain", loop_margins(Lp).crossover_hz, None, "Hz",
                        "too low for the reported 1.5 ms rise: the printed gain is ambiguous (docs/physics.md, FSM)"))
    plant = GimbalPlant(PAPER_GIMBAL)
    f, mot = PAPER_GIMBAL.friction_az, PAPER_GIMBAL.motor_az
    tg = np.arange(10000) * 1e-4
    for frac, level, what in ((0.8, f.Tc, "0.8x Coulomb torque (sticks)"),
                              (1.2, f.Ts, "1.2x static torque (breaks away)")):
        volts = frac * level / mot.kt * mot.Rm
        x = plant.simulate(tg, np.tile([volts, 0.0], (tg.size, 1)))[-1]
        checks.append(Check(f"gimbal az rate after 1 s at {what}", abs(x[1]), None, "rad/s", "LuGre"))
    w = np.logspace(0, 4.5, 400) * 2 * np.pi
    bode = {"w": w, "G": np.asarray(fsm.linear(1j * w)).ravel()}
    log_checks = []
    if data_dir is not None:
        for p in sorted(Path(data_dir).glob("fsm_*.npz")):
            log = load_log(p)
            pred = predict_log(fsm, log)
            noise = float(log.meta.get("noise_urad", 0.0))
            floor = noise / np.std(log.y) * 100 if noise else 0.0
            log_checks.append(Check(f"predict {p.name}", nrmse(log.y, pred.y) * 100, floor, "% NRMSE",
                                    "reference = sensor-noise floor"))
    return PaperCheck(tuple(checks), tuple(log_checks), bode, step, loops)


def _fmt(v):
    if v is None:
        return "–"
    return f"{v:.4g}"


def render_markdown(pc: PaperCheck, figures: dict | None = None) -> str:
    """A human report of :func:`paper_check`'s figures, paper values beside ours."""
    lines = ["# apt-design paper check", "",
             "Figures computed from the paper's simulation plants (Li et al., IEEE TII 2018) "
             "by `apt-sim paper-check`; reference values from the paper or docs/physics.md.", "",
             "| figure | apt-design | paper | unit | note |", "|---|---|---|---|---|"]
    for c in pc.checks:
        lines.append(f"| {c.name} | {_fmt(c.value)} | {_fmt(c.reference)} | {c.unit} | {c.note} |")
    if pc.log_checks:
        lines += ["", "## Prediction of the shipped logs by the true model", "",
                  "| log | NRMSE | noise floor | unit |", "|---|---|---|---|"]
        for c in pc.log_checks:
            lines.append(f"| {c.name.removeprefix('predict ')} | {_fmt(c.value)} | {_fmt(c.reference)} | {c.unit} |")
    for title, path in (figures or {}).items():
        lines += ["", f"## {title}", "", f"![{title}]({path})"]
    return "\n".join(lines) + "\n"
