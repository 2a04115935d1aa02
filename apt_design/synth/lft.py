"""The lower linear fractional transformation F_l(P, K) of a generalized plant and a controller."""

from __future__ import annotations

import control

__all__ = ["lft_lower"]


def lft_lower(P: control.StateSpace, K: control.StateSpace, nmeas: int, ncon: int) -> control.StateSpace:
    """Lower LFT F_l(P, K): the closed loop from P's first inputs to its first outputs (u = K y).

    python-control's ``StateSpace.lft`` with the partition named as the synthesis routines name it
    (``nmeas`` measurements, ``ncon`` controls); states are P's, then K's.

    Examples
    --------
    >>> P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    >>> float(lft_lower(P, control.ss([], [], [], [[-1.0]]), 1, 1).A[0, 0])
    -2.0
    """
    return control.ss(P).lft(control.ss(K), nu=ncon, ny=nmeas)
