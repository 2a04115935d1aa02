"""``apt-export``: controller files and LS-SVM artefacts to discrete JSON and C99 headers (docs/formats.md, controller file)."""

from __future__ import annotations

import math
from pathlib import Path
from typing import Literal, Optional

import typer

from .common import (JSON, QUIET, VERBOSE, VERSION, echo, entry_point, refuse_overwrite, result, set_json,
                     set_verbosity, single_command_app, warn)

app = single_command_app("Export a controller file (or an LS-SVM inverse) as a discrete JSON system or a C99 header.")


@app.command()
def export(artefact: Path = typer.Argument(..., help="Controller file (JSON, as apt-synth writes) or LS-SVM inverse artefact."),
           fs: Optional[float] = typer.Option(None, "--fs", help="Sample rate (Hz); default: the rate the artefact "
                                                                 "was designed for."),
           format: Optional[Literal["c", "json", "mat"]] = typer.Option(
               None, "--format", help="C99 header, discrete JSON system, or MAT (continuous and discrete A..D, Ts); "
                                      "default: from the output's suffix (.json, .mat), else C."),
           name: Optional[str] = typer.Option(None, "--name", help="C identifier prefix, lower case (NAME_step, "
                                                                  "NAME_state_t); default: the output's file name."),
           output: Path = typer.Option(..., "-o", "--output", help="File to write."),
           method: Literal["tustin", "zoh", "matched"] = typer.Option("tustin", help="Discretisation."),
           prewarp_hz: Optional[float] = typer.Option(None, help="Tustin prewarp (default: the crossover)."),
           precision: Literal["float", "double"] = typer.Option("double", help="C floating type."),
           realization: Optional[str] = typer.Option(None, help="pi | sos | ss (default: pi for PI files, "
                                                                "sos for SISO, ss for MIMO)."),
           umin: float = typer.Option(-math.inf, help="PI output lower limit."),
           umax: float = typer.Option(math.inf, help="PI output upper limit."),
           antiwindup: bool = typer.Option(True, help="PI back-calculation anti-windup."),
           model: Optional[Path] = typer.Option(None, help="FSM model: re-check the discrete loop margins."),
           pole_tol: float = typer.Option(1e-3, help="Largest quantisation pole shift (relative to its distance "
                                                     "from the unit circle)."),
           accept_error: Optional[float] = typer.Option(None, help="Accept a discrete response up to PCT % off the "
                                                                   "continuous one below fs/50 (default: refuse "
                                                                   "beyond 2 %)."),
           force: bool = typer.Option(False, "--force", help="Go past the 2000-state limit on the controller."),
           allow_unstable: bool = typer.Option(False, "--allow-unstable", help="Export an unstable controller, or a PI "
                                               "whose anti-windup would diverge in saturation (refused by default)."),
           version: bool = VERSION, quiet: bool = QUIET, verbose: bool = VERBOSE, json_out: bool = JSON) -> None:
    """Discretise ARTEFACT at --fs and write it as a C99 header or a discrete JSON system.

    Example: apt-export mu.json -o fsm_mu.h
    """
    from ..stages.export import export_artefact
    from ..models.modelfile import MAX_STATES

    set_verbosity(quiet, verbose)
    set_json(json_out)
    refuse_overwrite(output, artefact, model)
    res = export_artefact(artefact, fs=fs, fmt=format, name=name, out=output, method=method, prewarp_hz=prewarp_hz,
                          precision=precision, realization=realization, umin=umin, umax=umax,
                          antiwindup=antiwindup, model=model, pole_tol=pole_tol,
                          accept_error=None if accept_error is None else accept_error / 100.0,
                          max_states=None if force else MAX_STATES, allow_unstable=allow_unstable)
    ops = res.info.get("ops_per_sample", {})
    echo(f"wrote {res.path}: {res.kind}, {res.info.get('realization', ops.get('form', ''))}, "
         f"{res.info.get('precision')} at {res.info.get('fs', fs):g} Hz; {ops.get('mul', '?')} multiplies per sample")
    fe = res.info.get("frequency_error")
    if fe:
        echo(f"  discrete vs continuous: {fe['max_relative']:.3%} max below {fe['below_hz']:g} Hz, "
             f"{fe['max_relative_below_fs_10']:.3%} below {res.info.get('fs', fs) / 10:g} Hz")
    dm = res.info.get("discrete_loop_margins")
    if dm:
        echo(f"  discrete loop (ZOH plant, 1 sample delay): PM {dm['phase_margin_deg']:.2f} deg at "
             f"{dm['crossover_hz']:.2f} Hz, GM {dm['gain_margin_db']:.2f} dB")
    for w in res.warnings:
        warn(w)
    result({"output": str(res.path), "kind": res.kind, **res.info, "warnings": list(res.warnings)})


main = entry_point(app)
