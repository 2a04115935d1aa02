"""The ``apt-synth pi`` stage: model file in, verified PI controller file (and figure) out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..signals import PI_METHODS
from ..paper import RIG_FS_HZ
from ..analysis.margins import LOOP_DELAY_SAMPLES
from ..errors import ConfigError, SynthesisError, check_option
from ..io.files import check_outputs
from ..io.limits import check_rate
from ..io.logs import load_log
from ..models.modelfile import SYNTH_MAX_STATES, check_states, load_fsm_or_builtin
from ..synth.controller_file import save_controller
from ..synth.pi import (PI_MIN_GM_DB, PIDesign, RelayResult, design_pi_fastest, design_pi_margin, design_pi_relay_zn,
                        design_pi_simc, verify_pi)

__all__ = ["PIStageResult", "design_fsm_pi", "relay_from_log", "PI_METHODS"]



@dataclass(frozen=True)
class PIStageResult:
    """The design, the controller file written, and the loop figure's path (``None`` when not drawn)."""

    design: PIDesign
    path: Path
    figure_path: Path | None

    @property
    def figure_paths(self) -> tuple[Path, ...]:
        return (self.figure_path,) if self.figure_path else ()


def relay_from_log(path) -> RelayResult:
    """Relay amplitude, oscillation amplitude and period from a logged relay test (second half)."""
    log = load_log(path, min_samples=100)
    u, y = log.u[:, 0], log.y[:, 0]
    half = slice(log.n // 2, None)
    yy = y[half] - np.mean(y[half])
    zc = np.flatnonzero((yy[:-1] < 0) & (yy[1:] >= 0))
    if zc.size < 3:
        raise ConfigError("no sustained oscillation in the second half of the relay log", path=log.path, field="y")
    return RelayResult(float(np.max(np.abs(u[half]))), float((yy.max() - yy.min()) / 2),
                       float(np.mean(np.diff(zc))) * log.dt)


def design_fsm_pi(model_path, out_path, *, method: str = "target", phase_margin: float = 60.0,
                  crossover_hz: float | None = None, fs: float = RIG_FS_HZ, delay_samples: float = LOOP_DELAY_SAMPLES,
                  relay: float = 1.0, relay_log=None, tau_c: float | None = None, input_index: int = 0,
                  output_index: int = 0, figure: bool = True, kp: float | None = None,
                  ki: float | None = None, force: bool = False, min_gm_db: float = PI_MIN_GM_DB) -> PIStageResult:
    """Design a PI on d·GL of the model file (with its input delay, where it states one), verify it, and write the
    controller file.

    Method ``target`` puts the crossover at ``crossover_hz`` with ``phase_margin``; without
    ``crossover_hz`` (the default) at the fastest crossover that keeps ``phase_margin`` and
    ``min_gm_db`` on the loop with the delay (:func:`~apt_design.synth.pi.design_pi_fastest`).
    """
    if method not in PI_METHODS:
        raise ConfigError(f"unknown method '{method}' (choose from {', '.join(PI_METHODS)})", field="--method")
    check_rate(fs)
    check_option(delay_samples, "--delay-samples", minimum=0, exclusive=False)
    if crossover_hz is not None:
        check_option(crossover_hz, "--crossover-hz", minimum=0, maximum=fs / 2)
        if method != "target":
            raise ConfigError(f"--crossover-hz is only used by --method target (the {method} method sets its own "
                              "crossover): drop it, or add --method target", field="--crossover-hz")
    check_option(min_gm_db, "--min-gm", minimum=0, maximum=40)
    check_option(phase_margin, "--phase-margin", minimum=0, maximum=90, exclusive=True)
    check_option(relay, "--relay", minimum=0)
    if tau_c is not None:
        check_option(tau_c, "--tau-c", minimum=0)
    for opt, v in (("--kp", kp), ("--ki", ki)):
        if v is not None:
            check_option(v, opt)
            if method != "given":
                raise ConfigError(f"{opt} is only used by --method given (the {method} method designs its own "
                                  "gains): add --method given, or drop the gains", field=opt)
    fig_path = Path(out_path).with_suffix(".png")
    check_outputs([out_path, *([(fig_path, "the loop figure")] if figure else [])], [model_path, relay_log])
    m = load_fsm_or_builtin(model_path)
    check_states(m.linear.nstates, model_path, "linear.A", None if force else SYNTH_MAX_STATES)
    if not (0 <= input_index < m.ninputs and 0 <= output_index < m.noutputs):
        raise ConfigError(f"channel ({output_index}, {input_index}) outside the {m.noutputs}x{m.ninputs} model",
                          path=model_path, field="--input")
    G = m.plant(output_index, input_index)  # d·GL, with the model's own input delay where it states one
    delay = delay_samples / fs
    if method == "target" and crossover_hz is None:
        d = design_pi_fastest(G, phase_margin, delay, min_gm_db=min_gm_db, f_min=fs / 1e5, f_max=fs / 2)
    elif method == "target":
        d = design_pi_margin(G, crossover_hz, phase_margin, delay=delay)
    elif method == "given":
        if kp is None or ki is None:
            raise ConfigError("method given needs kp and ki", field="kp")
        d = verify_pi(G, float(kp), float(ki), delay, "given")
    elif method == "relay-zn":
        d = design_pi_relay_zn(G, relay, delay, relay_from_log(relay_log) if relay_log else None)
    else:
        d = design_pi_simc(G, delay, tau_c)
    if not (np.isfinite(d.kp) and np.isfinite(d.ki) and d.stable):
        hint = {"simc": "SIMC assumes a first-order-plus-delay response; try --method target or relay-zn",
                "given": "choose other gains", "target": "lower --crossover-hz or the phase margin",
                "relay-zn": "try --method target"}[method]
        raise SynthesisError(f"the {d.method} PI (kp = {d.kp:.4g}, ki = {d.ki:.4g}) does not stabilise d·GL with "
                             f"{delay_samples:g} samples of delay at {fs:g} Hz; nothing written; {hint}")
    figures = {"gain_margin_db": d.margins.gain_margin_db, "phase_margin_deg": d.margins.phase_margin_deg,
               "crossover_hz": d.margins.crossover_hz, "phase_crossover_hz": d.margins.w_phase_crossover / (2 * np.pi),
               "disk_margin_alpha": d.disk_margin.alpha, "disk_gain_margin_db": d.disk_margin.gain_margin_db,
               "disk_phase_margin_deg": d.disk_margin.phase_margin_deg, "bandwidth_hz": d.bandwidth_hz,
               "closed_loop_stable": d.stable, "fs_hz": fs, "delay_s": delay, "loop": "d*GL*K",
               "method": d.method, "warnings": d.details.get("warnings", []),
               **{k: v for k, v in d.details.items() if k not in ("warnings",)}}
    path = save_controller(out_path, kind="pi", kp=d.kp, ki=d.ki, figures=figures,
                           provenance={"model": str(model_path), "channel": [output_index, input_index]})
    fig = None
    if figure:
        from ..report.figures import loop_figure

        fig = fig_path
        loop_figure(G, d.K, delay, fig, title=f"PI ({d.method}): kp={d.kp:.4g}, ki={d.ki:.4g}")
    return PIStageResult(d, path, fig)
