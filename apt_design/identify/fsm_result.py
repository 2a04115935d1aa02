"""What ``identify_fsm`` returns: the model with its fit record, checked for a usable response."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import LogError
from ..models.fsm import FSMModel
from ..models.hysteresis import BoucWen
from ..progress import reporter
from ..sim.hold import common_intersample
from ..sim.predict import nrmse, predict, with_trend
from .frf import FRF
from .oe_uncertainty import ResponseBand

__all__ = ["FSMIdentification", "NO_RESPONSE_NRMSE_PCT", "NORMALISATION", "finish_identification", "LEVEL_HINT_NRMSE_PCT",
           "LEVEL_HINT_SPREAD", "level_hint"]

NORMALISATION = ("small-signal: K is the DC gain seen by small-amplitude excitation (the slope right after a "
                 "reversal is d + alpha = 1); compare parameters to another model after scaling K by c and "
                 "(d, alpha) by 1/c")


@dataclass(frozen=True)
class FSMIdentification:
    """Everything ``identify_fsm`` found, for the model file, the summary and the figures.

    ``band`` is the 1σ uncertainty of K·d·GL from the output-error fit (SISO), on the FRF's frequencies.
    """

    model: FSMModel
    frf: FRF
    order_table: list
    n_poles: int
    linear_form: str
    factors: dict | None
    per_log: list
    hysteresis_records: list = field(default_factory=list)
    warnings: list = field(default_factory=list)
    band: ResponseBand | None = None



NO_RESPONSE_NRMSE_PCT = 50.0
"""A broadband log the identified model predicts worse than this (NRMSE, %) holds no usable response."""

LEVEL_HINT_NRMSE_PCT = 5.0
"""A broadband log predicted worse than this (NRMSE, %), where the logs' input levels differ by
:data:`LEVEL_HINT_SPREAD`, gets the hint that the response depends on the level (well above the noise
floors of the class, 0.01–0.4 %, and far below :data:`NO_RESPONSE_NRMSE_PCT`)."""
LEVEL_HINT_SPREAD = 1.5
"""Ratio of the broadband logs' largest to smallest input RMS from which they count as several levels."""


def level_hint(logs, is_bb, per_log) -> str | None:
    """The warning for broadband logs at several input levels that one linear model explains poorly, or None."""
    bb = [(lg, r) for lg, r, b in zip(logs, per_log, is_bb) if b]
    rms = [float(np.sqrt(np.mean(np.asarray(lg.u, float) ** 2))) for lg, _ in bb]
    if len(bb) < 2 or min(rms) <= 0:
        return None
    worst, spread = max(r["nrmse_pct"] for _, r in bb), max(rms) / min(rms)
    if worst <= LEVEL_HINT_NRMSE_PCT or spread < LEVEL_HINT_SPREAD:
        return None
    return (f"one linear model leaves up to {worst:.1f} % of a broadband log unexplained (NRMSE), and the broadband "
            f"logs span input levels from {min(rms):.4g} to {max(rms):.4g} RMS (x{spread:.1f}): the response may "
            "change with the level; `apt-identify scheduled` fits one model across levels (shared modes, poles "
            "moving with the input RMS)")


def finish_identification(logs, is_bb, sys, bw, io_names, units, frf, table, n, vf_err, form, factors, joint, records, warnings,
            band, progress, trend: int | None = None, delay: float = 0.0) -> FSMIdentification:
    """The model with its fit record (per-log NRMSE, orders, factors), as the model file stores it."""
    hyst: tuple[BoucWen, ...] = ()
    if bw is not None:
        hyst = (bw,)
        reporter(progress)(f"Bouc-Wen: d={bw.d:.5g} alpha={bw.alpha:.5g} beta={bw.beta:.5g} gamma={bw.gamma:.5g} "
                       f"n={bw.n:.4g} (d + alpha = {bw.d + bw.alpha:.4f})")
    hold = common_intersample(logs)
    model = FSMModel(sys, hyst, *io_names, units, NORMALISATION if hyst else "linear only", intersample=hold,
                     delay=delay)
    per_log = [{"log": lg.name, "role": "linear" if b else "hysteresis",
                "nrmse_pct": 100 * nrmse(lg.y, with_trend(lg.y, predict(model, lg.t, lg.u).y, trend))} for lg, b in zip(logs, is_bb)]
    hint = level_hint(logs, is_bb, per_log)
    if hint:
        warnings.append(hint)
    worst = max(((r["nrmse_pct"], lg) for r, lg, b in zip(per_log, logs, is_bb) if b), default=None, key=lambda x: x[0])
    if worst is not None and worst[0] > NO_RESPONSE_NRMSE_PCT:
        lg = worst[1]
        r = lg.y[:, 0] - predict(model, lg.t, lg.u).y[:, 0]
        if trend is None and abs(float(np.mean(r))) > 0.5 * float(np.sqrt(np.mean(r ** 2))):
            why = (f"; its residual is mostly an offset ({float(np.mean(r)):.4g} {units.get('y', 'urad')}): fit each "
                   "log's offset with --trend 0, or its drift too with --trend 2")
        elif hint:
            why = f"; {hint}, or raise --max-order (the model has {sys.nstates} states)"
        else:
            why = "; check that y is the mirror's response to u (columns, units, sensor)"
        raise LogError(f"holds no usable response to its input: the best model leaves {worst[0]:.0f} % of the output "
                       f"unexplained (NRMSE){why}", path=worst[1].path or worst[1].name, field="y")
    fit = {"method": form, "n_poles": int(sys.nstates), "vf_order": n, "frf_rel_error": vf_err,
           "joint_refinement": joint,
           "order_table": [{"n": k, "fit": a, "validation": b} for k, a, b in table],
           "factors": factors, "per_log": per_log, "warnings": warnings}
    if band is not None:  # the stated 1-sigma band of K*d*GL, on the FRF's frequencies
        fit["band"] = {"f_hz": [float(f"{x:.6g}") for x in band.f], "rel_1sigma": [float(f"{x:.4g}") for x in band.rel]}
    model = FSMModel(sys, hyst, *io_names, units, model.normalisation, fit,
                     {"logs": [lg.path or lg.name for lg in logs]}, intersample=hold, delay=delay)
    return FSMIdentification(model, frf, table, n, form, factors, per_log, records, warnings, band)
