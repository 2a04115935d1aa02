"""What ``identify_fsm`` returns: the model with its fit record, checked for a usable response."""

from __future__ import annotations

from dataclasses import dataclass, field

from ..errors import LogError
from ..models.fsm import FSMModel
from ..models.hysteresis import BoucWen
from ..progress import reporter
from ..sim.predict import nrmse, predict
from .frf import FRF
from .oe_uncertainty import ResponseBand

__all__ = ["FSMIdentification", "NO_RESPONSE_NRMSE_PCT", "NORMALISATION", "finish_identification"]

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


def finish_identification(logs, is_bb, sys, bw, io_names, units, frf, table, n, vf_err, form, factors, joint, records, warnings,
            band, progress) -> FSMIdentification:
    """The model with its fit record (per-log NRMSE, orders, factors), as the model file stores it."""
    hyst: tuple[BoucWen, ...] = ()
    if bw is not None:
        hyst = (bw,)
        reporter(progress)(f"Bouc-Wen: d={bw.d:.5g} alpha={bw.alpha:.5g} beta={bw.beta:.5g} gamma={bw.gamma:.5g} "
                       f"n={bw.n:.4g} (d + alpha = {bw.d + bw.alpha:.4f})")
    model = FSMModel(sys, hyst, *io_names, units, NORMALISATION if hyst else "linear only")
    per_log = [{"log": lg.name, "role": "linear" if b else "hysteresis",
                "nrmse_pct": 100 * nrmse(lg.y, predict(model, lg.t, lg.u).y)} for lg, b in zip(logs, is_bb)]
    worst = max(((r["nrmse_pct"], lg) for r, lg, b in zip(per_log, logs, is_bb) if b), default=None, key=lambda x: x[0])
    if worst is not None and worst[0] > NO_RESPONSE_NRMSE_PCT:
        raise LogError(f"holds no usable response to its input: the best model leaves {worst[0]:.0f} % of the output "
                       "unexplained (NRMSE); check that y is the mirror's response to u (columns, units, sensor)",
                       path=worst[1].path or worst[1].name, field="y")
    fit = {"method": form, "n_poles": int(sys.nstates), "vf_order": n, "frf_rel_error": vf_err,
           "joint_refinement": joint,
           "order_table": [{"n": k, "fit": a, "validation": b} for k, a, b in table],
           "factors": factors, "per_log": per_log, "warnings": warnings}
    model = FSMModel(sys, hyst, *io_names, units, model.normalisation, fit,
                     {"logs": [lg.path or lg.name for lg in logs]})
    return FSMIdentification(model, frf, table, n, form, factors, per_log, records, warnings, band)
