"""The fleet's robust controller: every unit's identified model in, one verified μ controller file out."""

from __future__ import annotations

from dataclasses import dataclass, replace
from pathlib import Path

import control
import numpy as np

from ..errors import ConfigError
from ..models.modelfile import load_fsm_model
from ..report.sweep_figures import fleet_spread_figure
from ..synth.fleet import FleetUncertainty, fleet_uncertainty
from .robust import design_fsm_robust, load_weights

__all__ = ["FleetStageResult", "design_fleet_robust"]


@dataclass(frozen=True)
class FleetStageResult:
    """The controller file, its figures (the robust stage's, with the fleet's), the figures drawn and the
    fleet's uncertainty."""

    path: Path
    figures: dict
    figure_paths: tuple
    uncertainty: FleetUncertainty


def design_fleet_robust(model_paths, out_path, *, cover: float = 1.2, weights="paper-sim", progress=None,
                        **robust) -> FleetStageResult:
    """μ-synthesis for the whole fleet on its nominal unit, with the paper's Δu weight w_u replaced by the
    weight covering ``cover`` times the identified units' spread (:mod:`apt_design.synth.fleet`).

    ``robust`` goes to :func:`apt_design.stages.robust.design_fsm_robust` (``design_scale``, ``fs``,
    ``design_delay``, ``max_iter``, …); its checks (stability, μ with the returned controller, the digital
    loop's margins) hold for the fleet controller too.
    """
    paths = [Path(p) for p in model_paths]
    if len(paths) < 2:
        raise ConfigError(f"a fleet needs at least two identified units, got {len(paths)}", field="models")
    models = [load_fsm_model(p) for p in paths]
    fu = fleet_uncertainty([m.plant() for m in models], cover=cover)
    if progress:
        progress(f"fleet of {len(models)} units: nominal {paths[fu.nominal].parent.name}, relative spread peak "
                 f"{fu.peak:.3g}; designing for it")
    W = replace(load_weights(weights), wu=fu.weight)
    r = design_fsm_robust(paths[fu.nominal], out_path, weights=W, mu=True, progress=progress, **robust)
    fig = fleet_spread_figure(fu, Path(out_path).with_name(Path(out_path).stem + "_spread.png"))
    num, den = (np.asarray(x, float).ravel().tolist() for x in (fu.weight.num[0][0], fu.weight.den[0][0]))
    figs = r.figures | {"fleet_units": len(models), "fleet_nominal": str(paths[fu.nominal]),
                        "fleet_spread_peak": fu.peak, "fleet_cover": cover, "fleet_wu": {"num": num, "den": den}}
    return FleetStageResult(r.path, figs, tuple(r.figure_paths) + (fig,), fu)
