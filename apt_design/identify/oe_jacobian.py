"""The Jacobian of the output-error fit's variable-projection residual, built where it is cheap.

The residual of :class:`~apt_design.identify.output_error.OEProblem` is r(θ) = Φ(θ)·c(θ) − y, with c the
least-squares output weights for the regressors Φ(θ) (one column per modal state). Its exact Jacobian
(Golub & Pereyra, SIAM J. Numer. Anal. 10, 1973, eq. (4.3)) is

    ∂r/∂θⱼ = P⊥·(∂Φ/∂θⱼ)·c − (Φ⁺)ᵀ·(∂Φ/∂θⱼ)ᵀ·r,    P⊥ = I − Φ·Φ⁺,

and ∂Φ/∂θⱼ is sparse: a pole moves only its own block's one or two columns, so its derivative costs one
block's simulation; a Bouc-Wen parameter moves the hysteresis output v, and Φ is linear in v, so its
derivative is the regressors of ∂v/∂θⱼ. Finite differences of the whole residual (``least_squares``'s
``"2-point"``) re-simulate every block and re-solve the weights once per parameter (on the FSM class the whole
identification takes a median 0.85× the CPU time with this Jacobian, ``benchmarks/identify_class.py --compare``).
The column derivatives here are forward differences with scipy's step, so both agree to the difference
error (tests/test_oe_jacobian.py checks them against each other and against central differences).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..laws.jit import njit

__all__ = ["block_states", "modal_blocks", "Projector", "projector", "fd_step", "fd_jacobian"]

EPS_STEP = float(np.sqrt(np.finfo(float).eps))
"""Relative forward-difference step, scipy's ``"2-point"`` one."""

GRAM_RCOND = 1e-13
"""Eigenvalues of ΦᵀΦ (unit-norm columns) below this fraction of the largest are dropped, as the weights'
solve on the normal equations drops them."""


@njit(cache=True)
def block_states(Ad, bd, g2, v, w, starts, sizes):
    """Physical states x = ξ + Γ2·v, times the weight ``w``, of the block-diagonal FOH recursion
    ξ_{k+1} = Ad ξ_k + bd v_k (blocks of size 1 or 2) from rest at v[0] (ξ_0 = −Γ2·v_0).

    Examples
    --------
    >>> X = block_states(np.array([[0.5]]), np.array([1.0]), np.zeros(1), np.ones(3), 1.0,
    ...                  np.array([0]), np.array([1]))
    >>> X[:, 0].tolist()
    [0.0, 1.0, 1.5]
    """
    n = v.size
    X = np.empty((n, g2.size))
    for b in range(starts.size):
        i = starts[b]
        if sizes[b] == 1:
            a, g, c2 = Ad[i, i], bd[i], g2[i]
            x = -c2 * v[0]
            for k in range(n):
                X[k, i] = w * (x + c2 * v[k])
                x = a * x + g * v[k]
        else:
            a11, a12, a21, a22 = Ad[i, i], Ad[i, i + 1], Ad[i + 1, i], Ad[i + 1, i + 1]
            g1, g2_, c1, c2 = bd[i], bd[i + 1], g2[i], g2[i + 1]
            x1, x2 = -c1 * v[0], -c2 * v[0]
            for k in range(n):
                X[k, i] = w * (x1 + c1 * v[k])
                X[k, i + 1] = w * (x2 + c2 * v[k])
                y1 = a11 * x1 + a12 * x2 + g1 * v[k]
                x2 = a21 * x1 + a22 * x2 + g2_ * v[k]
                x1 = y1
    return X


def modal_blocks(reals, pairs):
    """(A, B) of the modal form with real poles at −a and pairs (ω, ζ), every block of unit DC gain.

    Examples
    --------
    >>> A, B = modal_blocks((2.0,), ((10.0, 0.5),))
    >>> A.tolist(), B[:, 0].tolist()
    ([[-2.0, 0.0, 0.0], [0.0, 0.0, 10.0], [0.0, -10.0, -10.0]], [2.0, 0.0, 10.0])
    """
    n = len(reals) + 2 * len(pairs)
    A, B = np.zeros((n, n)), np.zeros((n, 1))
    k = 0
    for a in reals:
        A[k, k], B[k, 0] = -a, a
        k += 1
    for w, z in pairs:
        A[k:k + 2, k:k + 2] = [[0.0, w], [-w, -2 * z * w]]
        B[k + 1, 0] = w
        k += 2
    return A, B


@dataclass(frozen=True)
class Projector:
    """Range of Φ (columns scaled to unit norm by ``sc``): Φ/sc = U·diag(s)·Vᵀ on the kept directions."""

    U: np.ndarray
    s: np.ndarray
    V: np.ndarray
    sc: np.ndarray

    def columns(self, dphi_c: np.ndarray, dphit_r: np.ndarray) -> np.ndarray:
        """P⊥·(∂Φ·c) − (Φ⁺)ᵀ·(∂Φᵀ·r) for q parameters at once, from ∂Φ·c (N × q) and ∂Φᵀ·r (p × q)."""
        U = self.U
        return dphi_c - U @ (U.T @ dphi_c + (self.V.T @ (dphit_r / self.sc[:, None])) / self.s[:, None])


def projector(Phi: np.ndarray) -> Projector:
    """The :class:`Projector` of ``Phi`` from the eigen-decomposition of its Gram matrix (p × p, cheap for
    N ≫ p).

    Examples
    --------
    >>> Phi = np.array([[1.0, 0.0], [0.0, 2.0], [0.0, 0.0]])
    >>> P = projector(Phi)
    >>> P.columns(np.ones((3, 1)), np.zeros((2, 1)))[:, 0].tolist()
    [0.0, 0.0, 1.0]
    """
    sc = np.maximum(np.sqrt(np.einsum("ij,ij->j", Phi, Phi)), 1e-300)
    Ps = Phi / sc
    lam, V = np.linalg.eigh(Ps.T @ Ps)
    keep = lam > GRAM_RCOND * max(float(lam[-1]), 1e-300)
    s, V = np.sqrt(lam[keep]), V[:, keep]
    return Projector(Ps @ (V / s), s, V, sc)


def fd_step(x: np.ndarray, j: int, hi: np.ndarray) -> float:
    """scipy's ``"2-point"`` step for parameter ``j``, turned backward where forward leaves the bounds."""
    h = EPS_STEP * max(1.0, abs(float(x[j])))
    return -h if x[j] + h > hi[j] else h


def fd_jacobian(resid, x: np.ndarray, r0: np.ndarray, lo: np.ndarray, hi: np.ndarray) -> np.ndarray:
    """Forward differences of the whole residual, one evaluation per parameter (the naive reference and the
    fallback where the hysteresis diverges at ``x``)."""
    J = np.empty((r0.size, x.size))
    for j in range(x.size):
        h = fd_step(x, j, hi)
        xp = x.copy()
        xp[j] += h
        J[:, j] = (resid(xp) - r0) / h
    return J
