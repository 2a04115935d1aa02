"""Model order from the FRF: vector fits of increasing order judged on held-out frequencies."""

from __future__ import annotations

import control
import numpy as np

from ..errors import ConfigError
from ..models.fsm import balance_ss
from .frf import FRF
from .vectfit import frf_of_ss, hold_to_continuous, relative_fit_error, vector_fit

__all__ = ["select_order", "continuous_from_vf"]


def select_order(frf: FRF, max_order: int = 12, orders=None) -> tuple[int, list]:
    """Vector-fit orders 1..max_order on 4/5 of the points; pick the smallest whose error on the held-out
    fifth is within 10 % of the best (plus a 1e-6 floor)."""
    idx = np.arange(frf.f.size)
    val = idx % 5 == 2
    tr = frf.select(~val)
    va = frf.select(val)
    W_tr, W_va = tr.weight, va.weight
    table = []
    for n in orders or range(1, max_order + 1):
        try:
            r = vector_fit(tr.f, tr.G, frf.fs, n, W_tr)
        except ConfigError:
            break
        Gv = frf_of_ss(r.A, r.B, r.C, r.D, va.f, r.dt)
        table.append((n, r.rms_rel_error, relative_fit_error(Gv, va.G, W_va)))
    if not table:
        raise ConfigError("too few frequency points to fit any model", field="--poles")
    best = min(e for _, _, e in table)
    n = next(n for n, _, e in table if e <= 1.1 * best + 1e-6)
    return n, table


def continuous_from_vf(frf: FRF, n: int):
    """The continuous, balanced model whose discretisation under the logs' hold (``frf.intersample``) is
    the order-n vector fit; with the fit."""
    r = vector_fit(frf.f, frf.G, frf.fs, n, frf.weight)
    A, B, C, D = hold_to_continuous(r.A, r.B, r.C, r.D, r.dt, frf.intersample)
    sys = balance_ss(control.ss(A, B, C, D))
    if np.any(np.real(np.linalg.eigvals(sys.A)) >= 0):
        raise ConfigError(f"the order-{n} fit has a continuous pole in the right half-plane; lower --poles",
                          field="--poles")
    return sys, r
