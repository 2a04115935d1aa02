"""The composite law for a model whose Bouc-Wen exponent is not 1.

The exact inverse of the series structure runs the n = 1 kernel (in Python and in the exported C).
For a model with another exponent two n = 1 stand-ins are designed and checked on the model itself
(its n): the n = 1 Bouc-Wen closest to the model's on loops over the range
(:func:`apt_design.identify.hysteresis.equivalent_n1`), and its linear part (slope d, no loop).
The one whose check step overshoots least is kept, and the law says which (``inverse_of``).
"""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np

from ..errors import ConfigError, SynthesisError
from ..identify.hysteresis import equivalent_n1
from ..models.fsm import FSMModel
from ..models.hysteresis import BoucWen
from .composite import DEFAULTS, CompositeDesign, design_composite

__all__ = ["design_composite_any_n", "inverse_stand_ins"]


def inverse_stand_ins(bw: BoucWen, amplitude: float) -> list:
    """(label, n = 1 Bouc-Wen) stand-ins for ``bw``'s inverse over ±``amplitude`` V.

    Examples
    --------
    >>> [label for label, _ in inverse_stand_ins(BoucWen(1.4, -0.24, 2.5e-3, 4e-5, 2.0), 50.0)]
    ['n = 1 equivalent', 'linear part']
    """
    fit = equivalent_n1(bw, amplitude)
    return [("n = 1 equivalent", fit.params), ("linear part", BoucWen(bw.d, 0.0, 1e-12, 0.0, 1.0))]


def design_composite_any_n(model: FSMModel, kd, **options) -> CompositeDesign:
    """:func:`~apt_design.synth.composite.design_composite`, with the stand-ins of the module's docstring for a
    Bouc-Wen model of n ≠ 1 whose law inverts the Bouc-Wen (the series structure's default).

    Examples
    --------
    See :func:`~apt_design.synth.composite.design_composite`; for n = 1 this is the same call.
    """
    bw = model.hysteresis[0] if model.hysteresis else None
    structure = options.get("structure", DEFAULTS["structure"])
    inverse = options.get("inverse") or ("lssvm" if (structure != "series" and options.get("lssvm") is not None)
                                         else "bouc-wen")
    if bw is None or bw.n == 1 or inverse != "bouc-wen":
        return design_composite(model, kd, **options)
    k_dc, g = float(np.real(complex(model.linear(0)))), float(model.nominal_slope[0])
    span = float(options.get("range_urad", DEFAULTS["range_urad"]))
    if not (math.isfinite(span) and span > 0 and k_dc * g != 0):
        raise ConfigError(f"range {span!r} µrad is not a positive number", field="range_urad")
    best, errors = None, []
    for label, stand_in in inverse_stand_ins(bw, span / abs(k_dc * g)):
        try:
            des = design_composite(model, kd, inverse_bw=stand_in, **options)
        except SynthesisError as exc:
            errors.append(f"{label}: {exc.message}")
            continue
        if best is None or des.figures["check_overshoot_pct"] < best[1].figures["check_overshoot_pct"]:
            best = (label, des)
    if best is None:
        raise SynthesisError(f"no n = 1 stand-in for the model's n = {bw.n:g} Bouc-Wen gives a law that settles: "
                             + "; ".join(errors))
    label, des = best
    note = f"the {label} of the model's n = {bw.n:g} Bouc-Wen"
    law = replace(des.law, info={**des.law.info, "inverse_of": note})
    return CompositeDesign(law, {**des.figures, "inverse_of": note})
