"""Scaling of a generalized plant's states and signals that leaves the H∞ problem unchanged.

The LMI solvers see the matrices, not the problem: a realization whose entries spread over
twenty decades (a near-integrator weight and a kilohertz plant) defeats an interior-point method
in double precision, while the same problem scaled is solved to six digits. Four scalings leave
the optimal γ and the set of achievable closed loops unchanged:

- the states, x = T x̃ (T diagonal);
- the controlled inputs, u = S_u ũ, and the measured outputs, ỹ = S_y⁻¹ y (the controller
  absorbs both: K = S_u K̃ S_y⁻¹);
- the disturbances and errors together, w = a w̃ and z̃ = z/a (T_zw is unchanged).

They are chosen by least squares on the logarithms of the nonzero entries of [A B; C D] (the
geometric balancing of Osborne's and Parlett–Reinsch's methods, solved directly), so that every
entry is as close to one as the structure allows. Entries below 10⁻¹¹ of their row's and column's
largest (the larger of the two) are rounding left by a realization's construction and are not balanced.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

__all__ = ["IOScaled", "io_scaled", "controller_unscaled"]

ROUNDING_DROP = 1e-11
"""Entries smaller than this fraction of their row's and column's largest are left out of the fit."""


@dataclass(frozen=True)
class IOScaled:
    """The scaled plant ``P`` and the input and output scalings ``u_scale`` (S_u) and ``y_scale`` (S_y)."""

    P: control.StateSpace
    u_scale: np.ndarray
    y_scale: np.ndarray


def _exponents(M, row_var, col_var, nv, fixed=None):
    """Least-squares log-scalings: every kept entry's log|M_ij| + r_i + c_j as close to 0 as possible
    (the variable ``fixed``, when given, held at 0)."""
    absm = np.abs(M)
    keep = (absm > 0) & (absm >= ROUNDING_DROP * np.maximum(absm.max(axis=1)[:, None], absm.max(axis=0)[None, :]))
    i, j = np.nonzero(keep)
    G = np.zeros((i.size, nv))
    np.add.at(G, (np.arange(i.size), row_var[i]), -1.0)
    np.add.at(G, (np.arange(i.size), col_var[j]), 1.0)
    if fixed is not None:
        G[:, fixed] = 0.0
    h = -np.log(absm[i, j])
    G = np.vstack([G, 1e-3 * np.eye(nv)])  # a weak pull to 1 fixes the free directions
    return np.linalg.lstsq(G, np.r_[h, np.zeros(nv)], rcond=None)[0]


def io_scaled(P, nmeas: int, ncon: int, signals: bool = True) -> IOScaled:
    """P with its states, u, y and the pair (w, z) scaled so that its entries are balanced
    (``signals=False``: the states only, a similarity).

    Examples
    --------
    >>> P = control.ss([[-1.0]], [[1e-4, 1e-4]], [[1e4], [0.0], [1e4]], [[0, 0], [0, 1.0], [1.0, 0]])
    >>> Ps = io_scaled(P, 1, 1).P
    >>> bool(np.max(np.abs(Ps.B)) < 10)
    True
    """
    A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
    n, nw, nz = A.shape[0], B.shape[1] - ncon, C.shape[0] - nmeas
    # variables: log t (n), log S_u (ncon), log S_y (nmeas), log a
    i_u, i_y, i_a, nv = n, n + ncon, n + ncon + nmeas, n + ncon + nmeas + 1
    row_var = np.r_[np.arange(n), np.full(nz, i_a), i_y + np.arange(nmeas)]
    col_var = np.r_[np.arange(n), np.full(nw, i_a), i_u + np.arange(ncon)]
    if not signals:  # every signal's exponent in the slot of a, held at 0
        row_var[n:], col_var[n:] = i_a, i_a
    v = _exponents(np.block([[A, B], [C, D]]), row_var, col_var, nv, None if signals else i_a)
    if not signals:
        v[n:] = 0.0
    t, su, sy, a = np.exp(v[:n]), np.exp(v[i_u:i_y]), np.exp(v[i_y:i_a]), float(np.exp(v[i_a]))
    At = A * t[None, :] / t[:, None]
    Bt = np.hstack([B[:, :nw] * a, B[:, nw:] * su[None, :]]) / t[:, None]
    Ct = np.vstack([C[:nz] / a, C[nz:] / sy[:, None]]) * t[None, :]
    Dt = np.block([[D[:nz, :nw], D[:nz, nw:] * su[None, :] / a],
                   [D[nz:, :nw] * a / sy[:, None], D[nz:, nw:] * su[None, :] / sy[:, None]]])
    return IOScaled(control.ss(At, Bt, Ct, Dt), su, sy)


def controller_unscaled(K, u_scale, y_scale) -> control.StateSpace:
    """The controller of the given plant from that of the scaled one: K = S_u K̃ S_y⁻¹."""
    K = control.ss(K)
    su, sy = np.asarray(u_scale, float), np.asarray(y_scale, float)
    A, B, C, D = (np.asarray(x, float) for x in (K.A, K.B, K.C, K.D))
    if not A.size:
        return control.ss([], [], [], su[:, None] * D / sy[None, :])
    return control.ss(A, B / sy[None, :], su[:, None] * C, su[:, None] * D / sy[None, :])
