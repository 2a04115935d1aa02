"""Seeded plants around a model: the spread a design meets when the identified model is not the truth."""

from __future__ import annotations

import control
import numpy as np

from ..models.fsm import FSMModel
from ..models.hysteresis import BoucWen

__all__ = ["perturbed_fsm"]


def perturbed_fsm(model: FSMModel, rng, bw_err: float, lin_err: float) -> FSMModel:
    """``model`` with each Bouc-Wen parameter (d, α, β, γ) scaled by 1 ± ``bw_err`` and the DC gain and every
    mode's frequency by 1 ± ``lin_err`` (uniform draws from ``rng``; the exponent n is kept).

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> m = perturbed_fsm(paper_sim_fsm(), np.random.default_rng(0), 0.05, 0.01)
    >>> bool(abs(m.hysteresis[0].d / paper_sim_fsm().hysteresis[0].d - 1) <= 0.05)
    True
    """
    bw = model.hysteresis[0]
    s = lambda x, e: x * (1 + rng.uniform(-e, e))  # noqa: E731
    G = control.ss(model.linear)
    f = 1 + rng.uniform(-lin_err, lin_err)
    lin = control.ss(np.asarray(G.A) * f, np.asarray(G.B) * f, G.C, np.asarray(G.D)) * s(1.0, lin_err)
    return FSMModel(lin, (BoucWen(s(bw.d, bw_err), s(bw.alpha, bw_err), s(bw.beta, bw_err), s(bw.gamma, bw_err),
                                  bw.n),))
