"""Multi-target studies on the whole terminal: scanning and pointing for 1…N targets, the coupling loss.

The paper reports the two-target scanning error 0.77 % above the one-target one (Table III:
7.76 → 7.82 µrad) and attributes it to the coupling between the FSMs; it gives no coupling
coefficient. Here the coupling loss with N targets is the mean scanning error with the coupling
against the same run (same references, same noise) without it, which isolates the coupling from
the targets' different scan phases. :func:`calibrate_coupling` finds the coefficient that gives a
stated two-target loss, :func:`terminal_study` reports every target's line-of-sight error and the
loss per number of targets.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from ..errors import ConfigError
from ..models.terminal import Terminal
from ..paper import PAPER_COUPLING_LOSS
from .terminal import Disturbances, TerminalRun, pointing_references, scan_references, simulate_terminal

__all__ = ["TerminalStudy", "terminal_study", "calibrate_coupling", "paper_terminal", "unit_terminal",
           "prototype_terminal", "with_disturbances"]



@dataclass(frozen=True)
class TerminalStudy:
    """Per number of targets and scenario: every target's LOS error RMS (µrad) and its CCD spot RMS (px)."""

    n_fsm: tuple
    coupling: float
    rms_urad: dict  # {"scanning": {n: [per target]}, "pointing": {...}}
    spot_rms_px: dict
    coupling_loss: dict  # {n: mean scanning error with the coupling / without it − 1}
    runs: dict = field(default_factory=dict, repr=False)  # (scenario, n) -> TerminalRun
    info: dict = field(default_factory=dict)

    def summary(self) -> dict:
        return {"n_fsm": list(self.n_fsm), "coupling": self.coupling,
                "rms_urad": {s: {str(n): list(map(float, v)) for n, v in d.items()} for s, d in self.rms_urad.items()},
                "spot_rms_px": {s: {str(n): list(map(float, v)) for n, v in d.items()}
                                for s, d in self.spot_rms_px.items()},
                "coupling_loss": {str(n): float(v) for n, v in self.coupling_loss.items()}, **self.info}


def _run(terminal, cascade, kd, scenario, t, dist, inverse, k_dc) -> TerminalRun:
    n = terminal.n_fsm
    if scenario == "scanning":  # the gimbal holds the cluster's centre, the FSMs micro-scan
        refs = scan_references(t, n)
        point = np.zeros((t.size, 2))
    elif scenario == "pointing":  # the gimbal follows the cluster's centre, each FSM its target
        refs = pointing_references(t, n)
        point = None
    else:
        raise ConfigError(f"scenario '{scenario}' is not scanning or pointing", field="scenario")
    return simulate_terminal(terminal, cascade, kd, refs, t=t, disturbances=dist, inverse=inverse, k_dc=k_dc,
                             pointing_rad=point)


def terminal_study(make_terminal, cascade, kd, *, n_fsm=(1, 2, 3), coupling: float = 0.0, duration: float = 2.5,
                   settle: float = 0.5, disturbances: Disturbances = Disturbances(), inverse=None,
                   k_dc: float | None = None, scenarios=("scanning", "pointing"), keep_runs: bool = True,
                   progress=None) -> TerminalStudy:
    """Scanning and pointing with 1…N targets on the terminal ``make_terminal(n, coupling)``.

    Errors are RMS over ``settle`` … ``duration`` s, both axes together.

    Examples
    --------
    >>> import control
    >>> from apt_design.export import discretize
    >>> from apt_design.synth.cascade import design_cascade
    >>> from apt_design.models.gimbal import PAPER_GIMBAL
    >>> kd = discretize(control.ss(control.tf([0.0052, 23.0], [1, 0])), 10_000.0)
    >>> st = terminal_study(lambda n, c: Terminal.paper(n, c), design_cascade(PAPER_GIMBAL), kd,
    ...                     n_fsm=(1, 2), coupling=0.01, duration=0.6, settle=0.3, scenarios=("scanning",))
    >>> sorted(st.rms_urad["scanning"]), bool(st.coupling_loss[2] != 0)
    ([1, 2], True)
    """
    if duration <= settle:
        raise ConfigError(f"duration {duration} s must exceed the settling time {settle} s", field="duration")
    fs = float(cascade.fs)
    t = np.arange(int(round(duration * fs))) / fs
    rms, px, runs = {}, {}, {}
    for scen in scenarios:
        rms[scen], px[scen] = {}, {}
        for n in n_fsm:
            if progress:
                progress(f"terminal: {scen}, {n} target{'s' if n > 1 else ''}, coupling {coupling:g}")
            run = _run(make_terminal(int(n), coupling), cascade, kd, scen, t, disturbances, inverse, k_dc)
            rms[scen][int(n)] = run.rms(settle)
            m = t >= settle
            px[scen][int(n)] = np.sqrt(np.mean(run.spot_px()[m] ** 2, axis=(0, 2)))
            if keep_runs:
                runs[(scen, int(n))] = run
    loss = {}
    if "scanning" in rms:
        for n in n_fsm:
            if int(n) < 2:
                continue
            if coupling == 0.0:
                loss[int(n)] = 0.0
                continue
            ref = _run(make_terminal(int(n), 0.0), cascade, kd, "scanning", t, disturbances, inverse, k_dc)
            loss[int(n)] = float(np.mean(rms["scanning"][int(n)]) / np.mean(ref.rms(settle)) - 1.0)
    return TerminalStudy(tuple(int(n) for n in n_fsm), float(coupling), rms, px, loss, runs,
                         {"duration_s": duration, "settle_s": settle, "disturbances": disturbances.__dict__.copy(),
                          "feedforward": inverse is not None})


def calibrate_coupling(make_terminal, cascade, kd, *, target_loss: float = PAPER_COUPLING_LOSS,
                       duration: float = 1.5, settle: float = 0.5, disturbances: Disturbances = Disturbances(),
                       inverse=None, k_dc=None, c_max: float = 0.2, tol: float = 0.02, progress=None) -> dict:
    """The coupling coefficient for which two-target scanning loses ``target_loss`` against one target.

    Bisection on log c (the loss grows with c). Returns ``{"coupling", "loss", "target_loss", "iterations"}``.
    """
    def loss_at(c):
        st = terminal_study(make_terminal, cascade, kd, n_fsm=(2,), coupling=c, duration=duration, settle=settle,
                            disturbances=disturbances, inverse=inverse, k_dc=k_dc, scenarios=("scanning",),
                            keep_runs=False)
        return st.coupling_loss[2]

    hi = c_max
    lhi = loss_at(hi)
    if lhi < target_loss:
        raise ConfigError(f"coupling {c_max:g} gives only {100 * lhi:.3g} % loss (target {100 * target_loss:.3g} %)",
                          field="coupling")
    lo = hi / 1024
    while loss_at(lo) > target_loss and lo > 1e-9:
        lo /= 16
    it = 0
    mid, lm = hi, lhi
    while it < 40:
        it += 1
        mid = float(np.sqrt(lo * hi))
        lm = loss_at(mid)
        if progress:
            progress(f"coupling {mid:.4g}: two-target loss {100 * lm:.3f} %")
        if abs(lm - target_loss) <= tol * abs(target_loss):
            break
        if lm < target_loss:
            lo = mid
        else:
            hi = mid
        if hi / lo < 1.001:
            break
    return {"coupling": mid, "loss": lm, "target_loss": target_loss, "iterations": it}


def prototype_terminal(n: int, coupling: float) -> Terminal:
    """The prototype's FSMs (docs/physics.md) on the paper's gimbal (the prototype gimbal's parameters are not given)."""
    from ..models.fsm import paper_prototype_fsm
    from ..models.gimbal import PAPER_GIMBAL

    fsm = paper_prototype_fsm()
    return Terminal(PAPER_GIMBAL, tuple((fsm, fsm) for _ in range(n)), coupling)


def unit_terminal(fsm):
    """A ``make_terminal(n, coupling)`` with ``fsm`` (a fleet's unit) on both axes of every target, on the
    paper's gimbal."""
    from ..models.gimbal import PAPER_GIMBAL

    def make(n: int, coupling: float) -> Terminal:
        return Terminal(PAPER_GIMBAL, tuple((fsm, fsm) for _ in range(n)), coupling)
    return make


def paper_terminal(n: int, coupling: float) -> Terminal:
    """The paper's simulation gimbal and FSMs."""
    return Terminal.paper(n, coupling)


def with_disturbances(d: Disturbances, spec: dict | None) -> Disturbances:
    """``d`` with the entries of a recipe's ``disturbances`` mapping replaced (unknown keys refused)."""
    if not spec:
        return d
    allowed = set(Disturbances.__dataclass_fields__)
    unknown = set(spec) - allowed
    if unknown:
        raise ConfigError(f"unknown disturbance keys {sorted(unknown)} ({', '.join(sorted(allowed))})",
                          field=f"disturbances.{sorted(unknown)[0]}")
    vals = {k: (tuple(v) if isinstance(v, list) else v) for k, v in spec.items()}
    return replace(d, **vals)
