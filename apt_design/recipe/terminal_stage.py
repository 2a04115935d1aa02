"""The ``simulate-terminal`` recipe stage: the whole terminal, 1…N targets, the coupling loss, the spots."""

from __future__ import annotations

import numpy as np

from .kinds import stage_options
from .stage_io import artefact_path, stage_law
from ..errors import ConfigError
from ..io.atomic import json_safe, write_json_atomic

__all__ = ["simulate_terminal_stage", "TERMINAL_OPTIONS"]

TERMINAL_OPTIONS = {"label": "str", "plant": "str", "n_fsm": "", "coupling": "", "target_loss": "float",
                    "duration": "float", "settle": "float", "disturbances": "", "description": "str"}

PLANTS = ("model", "paper", "prototype")
"""``model`` (default): the recipe's identified model on both axes of every target; the paper's two plants."""
ALIASES = {"paper-fsm": "paper", "prototype-fsm": "prototype"}  # the simulate stage's spelling


def simulate_terminal_stage(recipe, st, done, out, say):
    """Run :func:`apt_design.sim.studies.terminal_study` with the recipe's controller, feedforward and cascade."""
    from ..report.robust_figures import terminal_figures
    from ..export.discretize import discretize_as_exported
    from ..lssvm.inverse_file import load_inverse
    from ..models.modelfile import load_fsm_model
    from ..paper import PAPER_COUPLING_LOSS
    from ..sim.studies import (calibrate_coupling, paper_terminal, prototype_terminal, terminal_study,
                               unit_terminal, with_disturbances)
    from ..sim.terminal import Disturbances
    from ..synth.cascade_file import load_cascade
    from ..synth.controller_file import load_controller

    o = stage_options(st)
    plant = ALIASES.get(o.get("plant", "model"), o.get("plant", "model"))
    if plant not in PLANTS:
        raise ConfigError(f"plant '{plant}' is not one of {', '.join(PLANTS)}", field=f"stages.{st.name}.options.plant")
    model = load_fsm_model(artefact_path(done, st.spec["model"], out))
    make = {"paper": paper_terminal, "prototype": prototype_terminal}.get(plant) or unit_terminal(model)
    if "truth" in st.spec:  # a fleet's true unit on both axes of every target, on the paper's gimbal
        if "plant" in o:
            raise ConfigError("give the FSM as 'truth' (a stage) or options.plant, not both",
                              field=f"stages.{st.name}.truth")
        make, plant = unit_terminal(load_fsm_model(artefact_path(done, st.spec["truth"], out))), st.spec["truth"]
    n_fsm = o.get("n_fsm", [1, 2, 3])
    if not (isinstance(n_fsm, list) and n_fsm and all(isinstance(n, int) and 1 <= n <= 8 for n in n_fsm)):
        raise ConfigError("n_fsm must be a list of target counts between 1 and 8",
                          field=f"stages.{st.name}.options.n_fsm")
    dist = with_disturbances(Disturbances(), o.get("disturbances"))
    k_dc = float(np.real(complex(model.linear(0))))
    got = stage_law(st, done, out)
    if got is not None:  # a whole composite law, with its own feedforward
        kd = got[0]
        kind = f"composite ({kd.structure}, {kd.inverse} inverse)"
    else:
        ctrl = load_controller(artefact_path(done, st.spec["controller"], out))
        kd = discretize_as_exported(ctrl.K, recipe.fs, ctrl.is_pi, ctrl.figures.get("crossover_hz"))
        kind = ctrl.kind
    cascade = load_cascade(artefact_path(done, st.spec["cascade"], out))
    if abs(cascade.fs - recipe.fs) > 1e-9 * recipe.fs:
        raise ConfigError(f"the cascade was designed for {cascade.fs:g} Hz, the recipe runs at {recipe.fs:g} Hz",
                          field=f"stages.{st.name}.cascade")
    inv = load_inverse(artefact_path(done, st.spec["feedforward"], out)) if "feedforward" in st.spec else None
    duration, settle = float(o.get("duration", 2.5)), float(o.get("settle", 0.5))
    c = o.get("coupling", "calibrate")
    cal = None
    if "coupling_from" in st.spec:  # the same mount: reuse the coupling another terminal stage calibrated
        if "coupling" in o:
            raise ConfigError("give either coupling or coupling_from", field=f"stages.{st.name}.coupling_from")
        src = done[st.spec["coupling_from"]]
        if src["kind"] != "simulate-terminal":
            raise ConfigError(f"'{st.spec['coupling_from']}' is not a simulate-terminal stage",
                              field=f"stages.{st.name}.coupling_from")
        c = float(src["summary"]["coupling"])
    elif c == "calibrate":
        target = float(o.get("target_loss", PAPER_COUPLING_LOSS))
        say(f"calibrating the coupling to a two-target loss of {100 * target:.2f} %")
        cal = calibrate_coupling(make, cascade, kd, target_loss=target, duration=duration, settle=settle,
                                 disturbances=dist, inverse=inv, k_dc=k_dc)
        c = cal["coupling"]
    elif not isinstance(c, (int, float)) or c < 0:
        raise ConfigError("coupling must be a non-negative number or 'calibrate'",
                          field=f"stages.{st.name}.options.coupling")
    study = terminal_study(make, cascade, kd, n_fsm=tuple(n_fsm), coupling=float(c), duration=duration,
                           settle=settle, disturbances=dist, inverse=inv, k_dc=k_dc, progress=say)
    res = {"label": o.get("label", st.name), "description": o.get("description", ""), "plant": plant,
           "controller": kind, "feedforward": inv is not None or kind.startswith("composite ("), **study.summary(),
           "coupling_calibration": cal, "paper_coupling_loss": PAPER_COUPLING_LOSS}
    p = write_json_atomic(out / f"{st.name}.json", json_safe(res))
    figs = terminal_figures(study, out / st.name)
    return [p.name, *(f.name for f in figs)], json_safe(res)
