"""Bouc-Wen identification (docs/physics.md, Bouc-Wen): a linear initialiser, then output-error least squares.

With h = v − d·u the rate equation dh = α du − β |du| h − γ du |h| (n = 1) is linear in
(α, β, γ) for a fixed d, so a scan over d with one least-squares solve each gives a start;
the parameters are then refined by output error on v (the signal at GL's input,
recovered from the angle) and finally through GL on the measured angle itself.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from ..errors import ConfigError
from ..models.hysteresis import BoucWen

__all__ = ["BWFit", "bouc_wen_initial", "fit_bouc_wen"]


@dataclass(frozen=True)
class BWFit:
    params: BoucWen
    rms_error: float
    init: BoucWen


def bouc_wen_initial(u_list, v_list, d_grid=None, n: float = 1.0) -> BoucWen:
    """Scan d; for each, (α, β, γ) by linear least squares on the discretised rate equation (exponent n)."""
    if d_grid is None:
        d_grid = np.linspace(0.2, 4.0, 77)
    best = None
    for d in d_grid:
        rows, rhs = [], []
        for u, v in zip(u_list, v_list):
            h = v - d * u
            du = np.diff(u)
            hm = 0.5 * (h[1:] + h[:-1])
            p = np.abs(hm) ** (n - 1.0) if n != 1.0 else 1.0
            rows.append(np.column_stack([du, -np.abs(du) * p * hm, -du * p * np.abs(hm)]))
            rhs.append(np.diff(h))
        M, b = np.vstack(rows), np.concatenate(rhs)
        x, *_ = np.linalg.lstsq(M, b, rcond=None)
        r = float(np.sum((M @ x - b) ** 2))
        if best is None or r < best[0]:
            best = (r, d, x)
    _, d, (a, be, ga) = best
    return BoucWen(float(d), float(a), float(be), float(ga), float(n))


def fit_bouc_wen(u_list, v_list, init: BoucWen | None = None, n: float | None = None) -> BWFit:
    """Output-error fit of (d, α, β, γ) to records of input u and hysteresis output v.

    The exponent n is held at ``n`` (default: the initial value's, 1 without one).

    Examples
    --------
    >>> true = BoucWen(1.408, -0.475, 0.023, -0.0025)
    >>> u = 40 * np.sin(np.linspace(0, 6 * np.pi, 3000)) * np.linspace(0.3, 1, 3000)
    >>> fit = fit_bouc_wen([u], [true.apply(u)])
    >>> [round(x, 4) for x in (fit.params.d, fit.params.alpha, fit.params.beta, fit.params.gamma)]
    [1.408, -0.475, 0.023, -0.0025]
    """
    u_list = [np.asarray(u, float).ravel() for u in u_list]
    v_list = [np.asarray(v, float).ravel() for v in v_list]
    if not u_list or max(np.ptp(u) for u in u_list) == 0:
        raise ConfigError("no input motion to identify hysteresis from", field="u")
    n = float(n if n is not None else (init.n if init is not None else 1.0))
    start = init or bouc_wen_initial(u_list, v_list, n=n)
    scale = max(np.std(np.concatenate(v_list)), 1e-12)

    def resid(x):
        bw = BoucWen(*x, n)
        return np.concatenate([(bw.apply(u) - v) / scale for u, v in zip(u_list, v_list)])

    x0 = np.array([start.d, start.alpha, start.beta, start.gamma])
    lo, hi = np.array([1e-3, -50.0, -1.0, -1.0]), np.array([50.0, 50.0, 1.0, 1.0])  # physical: d > 0
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    sol = least_squares(resid, x0, bounds=(lo, hi), x_scale=np.maximum(np.abs(x0), 1e-3), method="trf")
    bw = BoucWen(*map(float, sol.x), n)
    return BWFit(bw, float(np.sqrt(np.mean(sol.fun ** 2)) * scale), start)
