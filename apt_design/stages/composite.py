"""The composite-law stage: model and feedback controller files (and an LS-SVM inverse) in, a law file out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..paper import RIG_FS_HZ
from ..analysis.margins import step_metrics
from ..errors import ConfigError
from ..export.discretize import discretize_as_exported
from ..io.files import check_outputs
from ..io.limits import check_rate
from ..lssvm.inverse_file import load_inverse
from ..models.modelfile import load_fsm_or_builtin
from ..sim.composite import simulate_composite
from ..synth.composite import CompositeDesign, design_composite
from ..synth.composite_file import save_composite
from ..synth.controller_file import load_controller

__all__ = ["CompositeStageResult", "design_fsm_composite", "COMPOSITE_OPTIONS", "step_response"]

COMPOSITE_OPTIONS = ("structure", "inverse", "shaping", "speedup", "real_speedup", "damping", "u_limit", "range_urad", "rate",
                     "headroom",
                     "step_rate", "blend_s", "hold_s")


@dataclass(frozen=True)
class CompositeStageResult:
    design: CompositeDesign
    path: Path


def design_fsm_composite(model_path, controller_path, out_path, *, fs: float = RIG_FS_HZ, feedforward_path=None,
                         **options) -> CompositeStageResult:
    """Design the composite law around the controller file's feedback and write the law file.

    ``options`` are :func:`apt_design.synth.composite.design_composite`'s (:data:`COMPOSITE_OPTIONS`).
    """
    bad = set(options) - set(COMPOSITE_OPTIONS)
    if bad:
        raise ConfigError(f"unknown composite option(s) {sorted(bad)} (allowed: {', '.join(COMPOSITE_OPTIONS)})",
                          field=sorted(bad)[0])
    check_rate(fs)
    check_outputs([out_path], [model_path, controller_path, feedforward_path])
    model = load_fsm_or_builtin(model_path)
    ctrl = load_controller(controller_path)
    if ctrl.K.ninputs != 1 or ctrl.K.noutputs != 1:
        raise ConfigError(f"the composite law needs a SISO feedback; {controller_path} is "
                          f"{ctrl.K.noutputs}x{ctrl.K.ninputs}", path=controller_path)
    kd = discretize_as_exported(ctrl.K, fs, ctrl.is_pi, ctrl.figures.get("crossover_hz"))
    inv = load_inverse(feedforward_path) if feedforward_path is not None else None
    if isinstance(options.get("u_limit"), list):
        options["u_limit"] = tuple(options["u_limit"])
    des = design_composite(model, kd, lssvm=inv, **options)
    prov = {"model": str(model_path), "controller": str(controller_path),
            "feedforward": None if feedforward_path is None else str(feedforward_path)}
    p = save_composite(out_path, des.law, feedback_continuous=ctrl.K, figures=des.figures, provenance=prov)
    return CompositeStageResult(des, p)


def step_response(plant, law, *, amplitude: float = 100.0, duration: float = 0.03, t0: float = 0.005):
    """The law's step of ``amplitude`` on ``plant``: (t from the step, y, u, metrics)."""
    fs = law.fs
    t = np.arange(int(round(duration * fs))) / fs
    run = simulate_composite(plant, law, t, np.where(t >= t0, amplitude, 0.0))
    m = t >= t0
    return t[m] - t0, run.y[m], run.u[m], step_metrics(t[m] - t0, run.y[m], final_value=amplitude)

