"""``apt-synth``: controllers from model files (docs/formats.md, controller file)."""

from __future__ import annotations

from pathlib import Path
from typing import Literal, Optional

import typer

from ..paper import RIG_FS_HZ

from .common import JSON, echo, entry_point, make_app, progress_printer, result, set_json, warn

app = make_app("Synthesise controllers: PI baselines, gimbal cascade, H-infinity, mu (D-K), composite laws.")


@app.command()
def pi(model: Path = typer.Argument(..., help="FSM model file (JSON, as apt-identify fsm writes), or paper-fsm | prototype-fsm."),
       output: Path = typer.Option(..., "-o", "--output", help="Controller file to write (JSON; format in the README)."),
       method: Literal["target", "relay-zn", "simc", "given"] = typer.Option("target",
                                  help="target: phase margin at a crossover; relay-zn; simc; given: --kp/--ki."),
       phase_margin: float = typer.Option(60.0, "--phase-margin", help="Target phase margin (deg), method target."),
       crossover_hz: Optional[float] = typer.Option(None, "--crossover-hz", help="Target crossover (Hz), method target "
                                                    "(default: the fastest that keeps --phase-margin and --min-gm)."),
       min_gm: float = typer.Option(6.0, "--min-gm", help="Gain margin (dB) the automatic crossover keeps."),
       fs: float = typer.Option(RIG_FS_HZ, help="Control rate (Hz) of the digital loop."),
       delay_samples: float = typer.Option(1.5, help="Loop delay in samples: computation (1) + ZOH (0.5)."),
       relay: float = typer.Option(1.0, help="Relay amplitude (V), method relay-zn."),
       relay_log: Optional[Path] = typer.Option(None, help="Logged relay test (u = relay, y = output) instead "
                                                          "of simulating the relay on the model."),
       tau_c: Optional[float] = typer.Option(None, help="SIMC closed-loop time constant (s); default θ."),
       input_index: int = typer.Option(0, "--input", help="Model input the PI drives (MIMO models)."),
       output_index: int = typer.Option(0, "--output-channel", help="Model output the PI measures."),
       force: bool = typer.Option(False, "--force", help="Go past the 200-state synthesis limit."),
       kp: Optional[float] = typer.Option(None, help="Proportional gain (V/µrad), method given."),
       ki: Optional[float] = typer.Option(None, help="Integral gain (V/(µrad·s)), method given."),
       figure: bool = typer.Option(True, help="Write a Bode/step figure beside the controller."),
       json_out: bool = JSON) -> None:
    """PI on d·GL to a phase margin at a crossover, or by relay Ziegler-Nichols or SIMC; verified.

    Example: apt-synth pi paper-fsm --method given --kp 0.0052 --ki 23 -o pi.json
    """
    from ..stages.pi import design_fsm_pi

    set_json(json_out)
    res = design_fsm_pi(model, output, method=method, phase_margin=phase_margin, crossover_hz=crossover_hz,
                        fs=fs, delay_samples=delay_samples, relay=relay, relay_log=relay_log, tau_c=tau_c,
                        input_index=input_index, output_index=output_index, figure=figure, kp=kp, ki=ki,
                        force=force, min_gm_db=min_gm)
    d = res.design
    echo(f"wrote {res.path}: PI kp = {d.kp:.6g}, ki = {d.ki:.6g} ({d.method})")
    echo(f"  loop d·GL·K with {delay_samples:g} samples of delay at {fs:g} Hz: crossover "
         f"{d.margins.crossover_hz:.2f} Hz, PM {d.margins.phase_margin_deg:.2f} deg, GM "
         f"{d.margins.gain_margin_db:.2f} dB, disk margin {d.disk_margin.alpha:.3f} "
         f"(±{d.disk_margin.gain_margin_db:.2f} dB, ±{d.disk_margin.phase_margin_deg:.1f} deg)")
    echo(f"  closed-loop bandwidth {d.bandwidth_hz:.1f} Hz, stable: {d.stable}")
    for w in d.details.get("warnings", []):
        warn(w)
    for fig in res.figure_paths:
        echo(f"  figure: {fig}")
    result({"controller": str(res.path), "kp": d.kp, "ki": d.ki, "method": d.method,
            "crossover_hz": d.margins.crossover_hz, "phase_margin_deg": d.margins.phase_margin_deg,
            "gain_margin_db": d.margins.gain_margin_db, "disk_margin_alpha": d.disk_margin.alpha,
            "bandwidth_hz": d.bandwidth_hz, "stable": d.stable, "warnings": list(d.details.get("warnings", [])),
            "figure_paths": [str(x) for x in res.figure_paths]})


@app.command()
def cascade(model: Path = typer.Argument(..., help="Gimbal model file, or paper-gimbal."),
            output: Path = typer.Option(..., "-o", "--output", help="Cascade file to write."),
            current_hz: float = typer.Option(500.0, help="Current-loop crossover (Hz)."),
            separation: float = typer.Option(5.0, help="Crossover ratio between nested loops (>= 3)."),
            pm_current: float = typer.Option(70.0, help="Current-loop phase margin (deg)."),
            pm_velocity: float = typer.Option(60.0, help="Velocity-loop phase margin (deg)."),
            pm_position: float = typer.Option(60.0, help="Position-loop phase margin (deg)."),
            fs: float = typer.Option(RIG_FS_HZ, help="Control rate (Hz)."),
            delay_samples: float = typer.Option(1.5, help="Digital delay of the current loop (samples)."),
            theta_el: float = typer.Option(0.0, help="Elevation (rad) for the azimuth inertia."),
            voltage_limit: float = typer.Option(24.0, help="Motor voltage limit (V)."),
            current_limit: float = typer.Option(2.0, help="Current command limit (A)."),
            rate_limit: float = typer.Option(2.0, help="Rate command limit (rad/s)."),
            friction_ff: bool = typer.Option(True, help="LuGre friction feedforward."),
            figure: bool = typer.Option(True, help="Write step and disturbance responses beside the file.")) -> None:
    """Gimbal current/velocity/position PI cascade with anti-windup, limits and friction feedforward.

    Example: apt-synth cascade paper-gimbal -o cascade.json
    """
    from ..paper import PAPER_CASCADE_PROTO, PAPER_CASCADE_SIM
    from ..stages.cascade import design_gimbal_cascade
    from ..synth.cascade import Limits

    res = design_gimbal_cascade(model, output, current_hz=current_hz, separation=separation,
                                phase_margins=(pm_current, pm_velocity, pm_position), fs=fs,
                                delay_samples=delay_samples, theta_el=theta_el, friction_ff=friction_ff,
                                limits=Limits(voltage_limit, current_limit, rate_limit), figure=figure)
    c = res.design
    echo(f"wrote {res.path}")
    echo(f"{'axis':<5}{'loop':<10}{'kp':>12}{'ki':>12}{'fc (Hz)':>10}{'PM':>8}{'GM (dB)':>9}{'BW (Hz)':>9}")
    for name, ax in c.axes.items():
        for ld in ax.loops:
            echo(f"{name:<5}{ld.name:<10}{ld.kp:>12.5g}{ld.ki:>12.5g}{ld.crossover_hz:>10.2f}"
                 f"{ld.phase_margin_deg:>8.1f}{ld.gain_margin_db:>9.2f}{ld.bandwidth_hz:>9.1f}")
            for w in ld.warnings:
                warn(w)
    for label, gains in (("simulation, Sec. V", PAPER_CASCADE_SIM), ("prototype, Sec. VI", PAPER_CASCADE_PROTO)):
        echo(f"paper ({label}): " + ", ".join(f"{k} kp={v[0]:g} ki={v[1]:.5g}" for k, v in gains.items()))
    for f in res.figure_paths:
        echo(f"figure: {f}")


def _robust(model, output, weights, method, eps, mu, max_iter, design_scale=1.0, reduce=True, fs=RIG_FS_HZ,
            design_delay=False, allow_unstable_digital=False, json_out=False, force=False, targets=None):
    from ..stages.robust import design_fsm_robust, is_auto, targets_from_options

    set_json(json_out)
    tg = targets_from_options(*targets) if targets and is_auto(weights) else None
    res = design_fsm_robust(model, output, weights=weights, mu=mu, method=method, eps=eps, max_iter=max_iter,
                            design_scale=design_scale, reduce=reduce, fs=fs, design_delay=design_delay,
                            progress=progress_printer(), allow_unstable_digital=allow_unstable_digital,
                            force=force, targets=tg)
    f = res.figures
    for w in f.get("warnings", []):
        typer.echo(f"warning: {w}", err=True)
    shift = (f"; weights' near-axis poles moved to -{f['weight_eps']:g} rad/s, gamma with the original weights "
             f"{f['gamma_original_weights']:.4g}") if f["weight_eps"] else ""
    echo(f"wrote {res.path}: {'mu (D-K)' if mu else 'H-infinity'} controller, verified gamma {f['gamma']:.5g} "
         f"(optimum {f['gamma_solver']:.5g}, central controller at +{100 * f['gamma_backoff']:.3g} %{shift})")
    if f.get("weights") == "auto":
        t = f["targets"]
        echo(f"  weights auto: bandwidth {f['design_bandwidth_hz']:.4g} Hz, the largest of {len(f['bandwidth_trials'])} "
             f"tried whose verified design keeps GM {t['gain_margin_db']:g} dB / PM {t['phase_margin_deg']:g} deg "
             f"with the delay; plant gain {f['plant_gain']:.5g}")
    if mu:
        echo(f"  mu peak {f['mu_peak']:.4f} (lower bound {f['mu_lower_peak']:.4f}); history "
             + ", ".join(f"{h:.4f}" for h in f["mu_history"]))
        if "order_reduced" in f:
            echo(f"  order {f['order_full']} -> {f['order_reduced']} by balanced truncation, mu re-checked "
                 f"{f['mu_peak_reduced']:.4f}")
    echo(f"  loop d*GL*K: GM {f['gain_margin_db']:.2f} dB, PM {f['phase_margin_deg']:.2f} deg at "
         f"{f['crossover_hz']:.1f} Hz, bandwidth {f['bandwidth_hz']:.1f} Hz, stable {f['closed_loop_stable']}")
    if "gain_margin_db_with_delay" in f:
        echo(f"  digital loop at {f['delay_fs_hz']:g} Hz (Tustin K, ZOH, one sample of computation): GM "
             f"{f['gain_margin_db_with_delay']:.2f} dB, PM {f['phase_margin_deg_with_delay']:.2f} deg"
             + (" (the loop this design is for)" if f.get("design_delay") else ""))
    figs = [str(x) for x in res.figure_paths]
    for fig in figs:
        echo(f"  figure: {fig}")
    result({"controller": str(res.path), "figure_paths": figs, **{k: v for k, v in f.items() if not k.startswith("mu_curve")}})


@app.command()
def hinf(model: Path = typer.Argument(..., help="FSM model file (JSON, as apt-identify fsm writes), or paper-fsm | prototype-fsm."),
         output: Path = typer.Option(..., "-o", "--output", help="Controller file to write (JSON; format in the README)."),
         weights: str = typer.Option("auto", help="auto (from the model and the loop: the fastest bandwidth that keeps "
                                                  "the margin targets) | paper-sim | paper-prototype | weights file."),
         method: Literal["riccati", "lmi"] = typer.Option("riccati",
                                    help="Riccati (SLICOT, γ bisection) or LMI (Gahinet-Apkarian, Clarabel)."),
         eps: Optional[float] = typer.Option(None, help="Move weight poles above -eps to -eps (default: automatic)."),
         design_scale: float = typer.Option(1.0, help="Design on scale*d*GL (the weights' output unit: 1 = urad, "
                                                      "1e-3 = mrad); K is mapped back."),
         fs: float = typer.Option(RIG_FS_HZ, help="Control rate (Hz) for the margins with the sampling delay."),
         design_delay: bool = typer.Option(False, help="Design with the 1.5-sample delay of the loop in the plant."),
         allow_unstable_digital: bool = typer.Option(False, help="Write the controller even if its loop at --fs "
                                                                  "is unstable or below 3 dB / 30 deg (warned)."),
         target_gm: float = typer.Option(6.0, "--target-gm", help="weights auto: gain margin (dB) kept on the digital loop."),
         target_pm: float = typer.Option(45.0, "--target-pm", help="weights auto: phase margin (deg) kept on the digital loop."),
         min_hz: Optional[float] = typer.Option(None, help="weights auto: lowest bandwidth searched (Hz; default fs/500)."),
         max_hz: Optional[float] = typer.Option(None, help="weights auto: highest bandwidth searched (Hz; default fs/8)."),
         force: bool = typer.Option(False, "--force", help="Go past the 200-state synthesis limit."),
         json_out: bool = JSON) -> None:
    """Weighted H-infinity synthesis (mixed sensitivity W1 S, W2 KS, Wu T) on d*GL, verified on the closed loop and in its digital loop.

    Example: apt-synth hinf fsm.json -o hinf.json
    """
    _robust(model, output, weights, method, eps, False, 0, design_scale, False, fs, design_delay,
            allow_unstable_digital, json_out, force, (target_gm, target_pm, min_hz, max_hz))


@app.command()
def mu(model: Path = typer.Argument(..., help="FSM model file (JSON, as apt-identify fsm writes), or paper-fsm | prototype-fsm."),
       output: Path = typer.Option(..., "-o", "--output", help="Controller file to write (JSON; format in the README)."),
       weights: str = typer.Option("auto", help="auto (from the model and the loop: the fastest bandwidth that keeps "
                                                "the margin targets) | paper-sim | paper-prototype | weights file."),
       eps: Optional[float] = typer.Option(None, help="Move weight poles above -eps to -eps (default: automatic)."),
       max_iter: int = typer.Option(6, help="D-K iteration cap."),
       design_scale: float = typer.Option(1.0, help="Design on scale*d*GL (the weights' output unit: 1 = urad, "
                                                    "1e-3 = mrad); K is mapped back."),
       reduce: bool = typer.Option(True, help="Balanced truncation to the lowest order keeping mu within 2 %."),
       fs: float = typer.Option(RIG_FS_HZ, help="Control rate (Hz) for the margins with the sampling delay."),
       design_delay: bool = typer.Option(False, help="Design with the 1.5-sample delay of the loop in the plant."),
       allow_unstable_digital: bool = typer.Option(False, help="Write the controller even if its loop at --fs "
                                                                "is unstable or below 3 dB / 30 deg (warned)."),
       target_gm: float = typer.Option(6.0, "--target-gm", help="weights auto: gain margin (dB) kept on the digital loop."),
       target_pm: float = typer.Option(45.0, "--target-pm", help="weights auto: phase margin (deg) kept on the digital loop."),
       min_hz: Optional[float] = typer.Option(None, help="weights auto: lowest bandwidth searched (Hz; default fs/500)."),
       max_hz: Optional[float] = typer.Option(None, help="weights auto: highest bandwidth searched (Hz; default fs/8)."),
       force: bool = typer.Option(False, "--force", help="Go past the 200-state synthesis limit."),
       json_out: bool = JSON) -> None:
    """mu-synthesis by D-K iteration over diag(Delta_u, Delta_perf); mu recomputed with the returned K.

    Example: apt-synth mu fsm.json -o mu.json
    """
    _robust(model, output, weights, "riccati", eps, True, max_iter, design_scale, reduce, fs, design_delay,
            allow_unstable_digital, json_out, force, (target_gm, target_pm, min_hz, max_hz))


@app.command()
def composite(model: Path = typer.Argument(..., help="FSM model file (JSON, as apt-identify fsm writes), or "
                                                     "paper-fsm | prototype-fsm."),
              controller: Path = typer.Option(..., "--controller", "-k", help="Feedback controller file (designed "
                                                                             "on d·GL: apt-synth mu, hinf or pi)."),
              output: Path = typer.Option(..., "-o", "--output", help="Composite-law file to write (JSON)."),
              structure: Literal["series", "two-dof", "additive"] = typer.Option(
                  "series", help="series: the inverse linearises the actuator; two-dof: feedforward plus reference "
                                 "model; additive: the paper's."),
              inverse: Optional[Literal["bouc-wen", "lssvm"]] = typer.Option(
                  None, help="bouc-wen (the model's exact inverse) or lssvm (needs --feedforward); default: "
                             "bouc-wen for series, lssvm otherwise when --feedforward is given."),
              feedforward: Optional[Path] = typer.Option(None, help="LS-SVM inverse-hysteresis artefact."),
              u_limit: Optional[float] = typer.Option(None, help="Voltage limit ±V (default: 3x the voltage that "
                                                                 "holds the mirror at --range-urad)."),
              range_urad: float = typer.Option(1000.0, help="Mirror range ±µrad (sets the default voltage limit)."),
              rate: Optional[float] = typer.Option(None, help="Reference rate limit (µrad/s; default: from the "
                                                              "voltage headroom)."),
              headroom: float = typer.Option(0.5, help="Share of the voltage range a shaped step's overdrive may use."),
              shaping: Literal["auto", "optimal", "filter"] = typer.Option(
                  "auto", help="Feedforward F: optimal (the fastest step robust to the model's error, by linear "
                               "programs), filter (the model's slow poles moved), auto (optimal where it is better)."),
              speedup: float = typer.Option(3.0, help="Feedforward filter: resonances made this much faster."),
              fs: float = typer.Option(RIG_FS_HZ, help="Control rate (Hz)."),
              json_out: bool = JSON) -> None:
    """Composite law around a feedback: rate shaping, feedforward filter, reference model, inverse, limits; verified.

    Example: apt-synth composite fsm.json -k mu.json -o law.json
    """
    from ..stages.composite import design_fsm_composite

    set_json(json_out)
    opts = {"structure": structure, "inverse": inverse, "range_urad": range_urad, "rate": rate,
            "headroom": headroom, "shaping": shaping, "speedup": speedup}
    if u_limit is not None:
        opts["u_limit"] = u_limit
    res = design_fsm_composite(model, controller, output, fs=fs, feedforward_path=feedforward, **opts)
    law, f = res.design.law, res.design.figures
    echo(f"wrote {res.path}: composite law, {law.structure}, {law.inverse} inverse, limits ±{law.u_max:.4g} V, "
         f"reference rate {law.rate:.4g} µrad/s, step hold {law.hold} samples")
    if f.get("shaping_choice"):
        echo(f"  feedforward F: {f['shaping_choice']}")
    echo(f"  check on the model, {f['check_step_urad']:g} µrad step: rise {1e3 * f['check_rise_s']:.3f} ms, "
         f"overshoot {f['check_overshoot_pct']:.2f} %, settling (2 %) {1e3 * f['check_settling_s']:.2f} ms, "
         f"peak {f['check_peak_u_V']:.4g} V")
    if f.get("check_spread_overshoot_pct") is not None:
        echo(f"  the same step on 8 plants around the model (Bouc-Wen ±5 %, gain and modes ±1 %): worst overshoot "
             f"{f['check_spread_overshoot_pct']:.2f} %")
    echo(f"  digital loop gain·GL·K with one sample of delay: GM {f['gain_margin_db']:.2f} dB, "
         f"PM {f['phase_margin_deg']:.2f} deg")
    result({"composite": str(res.path), "structure": law.structure, "inverse": law.inverse, **f})


main = entry_point(app)
