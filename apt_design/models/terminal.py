"""The multi-target terminal: one gimbal carrying N two-axis FSMs on a shared optical path.

Each FSM k steers its own beam on top of the gimbal's pointing; the line of
sight of target k, in µrad, per axis (az, el) is

    los_k = 1e6 · θ_gimbal + Σ_j C[k, j] · y_j

with ``y_j`` the mirror angles of FSM j (µrad) and C the optical/mechanical
coupling matrix: identity on the diagonal plus a small cross term (the
reaction of each mirror on the shared mount moves the others). The paper gives
no value for it, only its effect (0.77 % accuracy loss); ``coupling`` is the
cross-term's size, set by the study that reproduces that figure.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .fsm import FSMModel, paper_sim_fsm
from .gimbal import PAPER_GIMBAL, GimbalParams

__all__ = ["Terminal", "spot_pixels", "CCD_PIXEL_M", "LENS_FOCAL_M"]

CCD_PIXEL_M = 3.45e-6
LENS_FOCAL_M = 0.5


def spot_pixels(theta_rad, chi: float = LENS_FOCAL_M, pixel: float = CCD_PIXEL_M, delta: float = 0.0):
    """Spot displacement on the CCD in pixels, ε = 2χϑ cos δ / σ (docs/physics.md).

    Examples
    --------
    >>> round(float(spot_pixels(10e-6)), 3)
    2.899
    """
    return 2.0 * chi * np.asarray(theta_rad, float) * np.cos(delta) / pixel


@dataclass(frozen=True)
class Terminal:
    """A gimbal with ``n_fsm`` two-axis FSMs (each axis a SISO :class:`FSMModel`).

    Examples
    --------
    >>> term = Terminal.paper(n_fsm=3, coupling=0.01)
    >>> los = term.line_of_sight(np.zeros((4, 2)), np.ones((4, 3, 2)))
    >>> los.shape, round(float(los[0, 0, 0]), 3)
    ((4, 3, 2), 1.02)
    """

    gimbal: GimbalParams = PAPER_GIMBAL
    fsm_axes: tuple[tuple[FSMModel, FSMModel], ...] = ()
    coupling: float | np.ndarray = 0.0
    _C: np.ndarray = field(init=False, repr=False, compare=False)

    def __post_init__(self):
        n = len(self.fsm_axes)
        c = np.asarray(self.coupling, float)
        if c.ndim == 0:
            C = np.full((n, n), float(c))
            np.fill_diagonal(C, 1.0)
        else:
            C = c
        if C.shape != (n, n):
            raise ValueError(f"coupling matrix must be {n}x{n}, got {C.shape}")
        object.__setattr__(self, "_C", C)

    @classmethod
    def paper(cls, n_fsm: int = 2, coupling: float = 0.0) -> "Terminal":
        """The paper's simulation gimbal with ``n_fsm`` copies of its simulation FSM per axis."""
        fsm = paper_sim_fsm()
        return cls(PAPER_GIMBAL, tuple((fsm, fsm) for _ in range(n_fsm)), coupling)

    @property
    def n_fsm(self) -> int:
        return len(self.fsm_axes)

    @property
    def coupling_matrix(self) -> np.ndarray:
        return self._C.copy()

    def line_of_sight(self, theta_gimbal_rad, fsm_urad) -> np.ndarray:
        """Line of sight of every target, µrad.

        Parameters
        ----------
        theta_gimbal_rad : array (n, 2)
            Gimbal azimuth and elevation angles (rad).
        fsm_urad : array (n, N, 2)
            Mirror angles of each FSM, both axes (µrad).

        Returns
        -------
        ndarray (n, N, 2)
        """
        th = np.asarray(theta_gimbal_rad, float)
        y = np.asarray(fsm_urad, float)
        return 1e6 * th[:, None, :] + np.einsum("kj,nja->nka", self._C, y)
