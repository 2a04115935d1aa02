"""One controller for a fleet: the identified units' spread as an input-multiplicative uncertainty weight.

With the nominal unit G₀ (the medoid: the unit whose worst relative distance to the others is least),
every unit is G_i = G₀·(1 + δ_i) with |δ_i(jω)| ≤ r(ω) = max_i |G_i/G₀ − 1|. A first-order weight
W(s) = r∞ (s + ω_b r₀/r∞)/(s + ω_b), r₀ at low frequency and r∞ the peak, with the largest ω_b that
keeps |W| ≥ ``cover``·r on the grid, takes the place of the paper's constant w_u = 0.05 in the
Δu channel: μ < 1 then proves the loop stable and performing on every identified unit (and on any
plant within the weight).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import control
import numpy as np

from ..errors import ConfigError

__all__ = ["FleetUncertainty", "fleet_uncertainty", "covering_weight"]


@dataclass(frozen=True)
class FleetUncertainty:
    """The fleet's nominal unit (index), the grid (rad/s), each unit's relative distance to it, their envelope
    ``spread``, and the covering ``weight``."""

    nominal: int
    omega: np.ndarray
    relative: np.ndarray
    spread: np.ndarray
    weight: control.TransferFunction
    cover: float

    @property
    def peak(self) -> float:
        return float(self.spread.max())


def _frf(G, omega) -> np.ndarray:
    return np.asarray(control.ss(G).frequency_response(omega).complex).reshape(-1)


def covering_weight(omega, target, *, low_fraction: float = 0.1) -> control.TransferFunction:
    """The first-order weight of the module's docstring with |W(jω)| ≥ ``target`` on the grid.

    Examples
    --------
    >>> w = np.logspace(1, 5, 200)
    >>> t = 0.1 + 0.9 * w / (w + 3e3)
    >>> W = covering_weight(w, t)
    >>> bool(np.all(np.abs(W(1j * w)) >= t * (1 - 1e-9)))
    True
    """
    omega, target = np.asarray(omega, float), np.asarray(target, float)
    k = max(1, int(low_fraction * omega.size))
    # |W| only approaches r∞ from below: 2 % of headroom lets the corner sit where the target rises
    r0, rinf = float(target[:k].max()), 1.02 * float(target.max())
    if rinf <= r0 * 1.03:
        return control.tf([rinf], [1.0])

    def covers(wb):
        W = rinf * (1j * omega + wb * r0 / rinf) / (1j * omega + wb)
        return bool(np.all(np.abs(W) >= target))

    lo, hi = np.log(omega[0] / 1e3), np.log(omega[-1] * 1e3)
    if not covers(np.exp(lo)):
        return control.tf([rinf], [1.0])
    for _ in range(60):  # |W| at every ω falls as ω_b grows: the covering ω_b form an interval from 0
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if covers(np.exp(mid)) else (lo, mid)
    wb = float(np.exp(lo))
    return control.tf([rinf, wb * r0], [1.0, wb])


def fleet_uncertainty(plants: Sequence, *, omega=None, cover: float = 1.2) -> FleetUncertainty:
    """The nominal unit and the covering weight of a fleet of SISO plants (each d·GL of one unit).

    Examples
    --------
    >>> Gs = [control.tf([k * 1e3], [1, 1e3]) for k in (0.9, 1.0, 1.1)]
    >>> fu = fleet_uncertainty(Gs, omega=np.logspace(0, 5, 100))
    >>> fu.nominal, round(fu.peak, 3)
    (1, 0.1)
    """
    if len(plants) < 2:
        raise ConfigError(f"a fleet needs at least two units, got {len(plants)}", field="models")
    if not (np.isfinite(cover) and cover >= 1):
        raise ConfigError(f"cover must be a number >= 1, got {cover!r}", field="cover")
    if omega is None:
        lam = np.concatenate([np.abs(control.poles(control.ss(G))) for G in plants])
        lam = lam[lam > 0]
        omega = np.logspace(np.log10(lam.min()) - 2, np.log10(lam.max()) + 1, 400)
    omega = np.asarray(omega, float)
    F = np.array([_frf(G, omega) for G in plants])
    rel = np.abs(F[:, None, :] / F[None, :, :] - 1)          # rel[i, j] = |G_i/G_j - 1|
    nominal = int(np.argmin(rel.max(axis=(0, 2))))
    relative = rel[:, nominal, :]
    spread = relative.max(axis=0)
    return FleetUncertainty(nominal, omega, relative, spread, covering_weight(omega, cover * spread), float(cover))
