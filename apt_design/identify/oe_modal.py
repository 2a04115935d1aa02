"""The output-error fit's modal form of GL: its poles, its blocks and its state space."""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from ..models.fsm import balance_ss
from .oe_jacobian import modal_blocks

__all__ = ["Modal", "modal_from_poles", "modal_state_space", "modal_ss"]


@dataclass(frozen=True)
class Modal:
    """Poles of a modal form: real poles at −a (rad/s) and pairs (ω rad/s, ζ)."""

    reals: tuple
    pairs: tuple

    @property
    def n_states(self) -> int:
        return len(self.reals) + 2 * len(self.pairs)


def modal_from_poles(poles) -> Modal:
    """Modal form of a set of stable continuous poles (conjugates counted once)."""
    poles = np.asarray(poles, complex)
    reals = tuple(sorted(float(-p.real) for p in poles if abs(p.imag) <= 1e-9 * abs(p)))
    pairs = tuple(sorted((float(abs(p)), float(-p.real / abs(p))) for p in poles if p.imag > 1e-9 * abs(p)))
    return Modal(reals, pairs)


def modal_state_space(m: Modal) -> tuple[np.ndarray, np.ndarray]:
    """(A, B) of the modal form's blocks, each of unit DC gain (:func:`~apt_design.identify.oe_jacobian.modal_blocks`).

    Examples
    --------
    >>> A, B = modal_state_space(Modal((2.0,), ()))
    >>> A.tolist(), B.tolist()
    ([[-2.0]], [[2.0]])
    """
    return modal_blocks(m.reals, m.pairs)


def modal_ss(m: Modal, c, d: float) -> control.StateSpace:
    """State space of the modal form with output weights ``c`` and direct term ``d``, balanced."""
    A, B = modal_state_space(m)
    return balance_ss(control.ss(A, B, np.reshape(np.asarray(c, float)[:m.n_states], (1, -1)), [[float(d)]]))
