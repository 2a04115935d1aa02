"""The realization a synthesis starts from, whatever realization the user built: minimal, split by time scale,
balanced within each time scale.

H∞ and D-K results depend on the state coordinates although the problem does not: Skogestad &
Postlethwaite's distillation problem reached μ 1.013 as given, 1.03–1.09 in other coordinates of the same
transfer function (dense similarity transforms, a build from transfer functions), because each K step's
Riccati solve on the D-scaled plant failed differently (SLICOT claimed γ 30 where 1.03 is reachable). The
realization built here depends on the transfer function only (up to rounding):

1. the minimal realization (:func:`~apt_design.synth.conditioning.minimal_realization`);
2. the poles grouped into time scales, a new group wherever consecutive pole magnitudes are more than
   :data:`SCALE_GAP` apart, and the groups decoupled (ordered real Schur form, then a Sylvester equation
   per split), so that no state mixes a 10⁻⁶ rad/s weight pole with a 2 rad/s plant pole;
3. each group Gramian-balanced (:func:`~apt_design.synth.conditioning.gramian_balanced`: unique up to the
   states' signs for distinct Hankel singular values), then each state's sign fixed by its largest B or C entry.

The result is accepted only when its frequency response equals the minimal realization's to
:data:`CANONICAL_MATCH`; otherwise the minimal realization, diagonally balanced, is returned.
"""

from __future__ import annotations

import math

import control
import numpy as np
import scipy.linalg

from ..models.fsm import balance_ss
from .conditioning import gramian_balanced, minimal_realization

__all__ = ["CANONICAL_MATCH", "SCALE_GAP", "canonical_realization", "time_scale_cuts"]

SCALE_GAP = 10.0
"""Consecutive pole magnitudes further apart than this ratio belong to different time scales."""

CANONICAL_MATCH = 1e-6
"""Largest frequency-response difference (relative to the response's size at each frequency) accepted."""


def time_scale_cuts(poles, gap: float = SCALE_GAP) -> list[float]:
    """Magnitudes (rad/s) between the time scales of ``poles``: the geometric middle of every gap over ``gap``.

    Examples
    --------
    >>> [round(c, 6) for c in time_scale_cuts([-1e-6, -1e-6, -0.0133, -2.0, -2.0])]
    [0.000115, 0.163095]
    """
    mags = np.sort(np.maximum(np.abs(np.asarray(poles, complex)), 1e-300))
    lm = np.log10(mags)
    return [float(10 ** (0.5 * (lm[i] + lm[i + 1]))) for i in range(lm.size - 1)
            if lm[i + 1] - lm[i] > math.log10(gap)]


def _split(A, B, C, cut):
    """(slow, fast) parts of (A, B, C), the modes of magnitude below ``cut`` first, decoupled."""
    T, Z, k = scipy.linalg.schur(A, output="real", sort=lambda re, im: math.hypot(re, im) < cut)
    Bt, Ct = Z.T @ B, C @ Z
    A11, A12, A22 = T[:k, :k], T[:k, k:], T[k:, k:]
    X = scipy.linalg.solve_sylvester(A11, -A22, -A12)  # A11 X − X A22 = −A12: diag(A11, A22) in x₁ + X x₂, x₂
    return (A11, Bt[:k] - X @ Bt[k:], Ct[:, :k]), (A22, Bt[k:], Ct[:, :k] @ X + Ct[:, k:])


def _signed(A, B, C):
    """The states' signs fixed: each state's largest entry of its B row and C column is positive."""
    s = np.ones(A.shape[0])
    for i in range(A.shape[0]):
        row = np.r_[B[i], C[:, i]]
        s[i] = -1.0 if row[int(np.argmax(np.abs(row)))] < 0 else 1.0
    return A * s[:, None] * s[None, :], B * s[:, None], C * s[None, :]


def _mismatch(P0, P1) -> float:
    lam = np.abs(np.linalg.eigvals(np.asarray(P0.A, float)))
    lam = lam[lam > 0] if np.any(lam > 0) else np.array([1.0])
    w = np.logspace(math.log10(lam.min()) - 1, math.log10(lam.max()) + 1, 60) * (1 + 1e-3 * np.pi)

    def resp(P):
        A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
        M = 1j * w[:, None, None] * np.eye(A.shape[0])[None] - A[None]
        return C[None] @ np.linalg.solve(M, np.broadcast_to(B.astype(complex), (w.size,) + B.shape)) + D[None]

    F0, F1 = resp(P0), resp(P1)
    scale = np.maximum(np.max(np.abs(F0), axis=(1, 2)), 1e-300)
    err = float(np.max(np.max(np.abs(F1 - F0), axis=(1, 2)) / scale))
    return err if math.isfinite(err) else math.inf


def canonical_realization(P) -> control.StateSpace:
    """P in the coordinates every synthesis starts from (module docstring): the same, up to rounding, for every
    realization of P's transfer function.

    Examples
    --------
    >>> G = control.ss(control.tf([1.0, 3.0], [1.0, 1001.0, 1000.0]))
    >>> T = np.array([[2.0, 1.0], [0.5, 3.0]])
    >>> G2 = control.ss(np.linalg.solve(T, G.A @ T), np.linalg.solve(T, G.B), G.C @ T, G.D)
    >>> a, b = canonical_realization(G), canonical_realization(G2)
    >>> bool(np.allclose(a.A, b.A) and np.allclose(a.B, b.B) and np.allclose(a.C, b.C))
    True
    """
    Pm = minimal_realization(control.ss(P)).P
    A, B, C, D = (np.asarray(x, float) for x in (Pm.A, Pm.B, Pm.C, Pm.D))
    if not A.shape[0]:
        return Pm
    parts, rest = [], (A, B, C)
    try:
        for cut in time_scale_cuts(np.linalg.eigvals(A)):
            slow, rest = _split(*rest, cut)
            parts.append(slow)
        parts.append(rest)
    except (np.linalg.LinAlgError, ValueError):  # an ordering LAPACK could not make: one time scale
        parts = [(A, B, C)]
    blocks = []
    for a, b, c in parts:
        g = gramian_balanced(control.ss(a, b, c, np.zeros((c.shape[0], b.shape[1]))))
        blocks.append(_signed(*(np.asarray(x, float) for x in (g.A, g.B, g.C))))
    Pc = control.ss(scipy.linalg.block_diag(*[x[0] for x in blocks]), np.vstack([x[1] for x in blocks]),
                    np.hstack([x[2] for x in blocks]), D)
    return Pc if _mismatch(Pm, Pc) <= CANONICAL_MATCH else balance_ss(Pm)
