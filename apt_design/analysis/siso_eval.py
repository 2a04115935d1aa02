"""Values C (xI − A)⁻¹ B + D of a SISO state space at many points x (s = jω, or z = e^{jωT}).

python-control evaluates a state space point by point through SLICOT (tb05ad, Laub's Hessenberg
method): right, but its per-call overhead dominated the margin grids (20 000 points per loop) of
every simulate stage. Here the realization is diagonally balanced and brought to Hessenberg form
once (orthogonally), then each point costs one Gaussian elimination with partial pivoting between
neighbouring rows, O(n²), refined once, in compiled code: Laub's method, as SLICOT's, without the
per-call overhead. On 20 000 points: 0.010 s against 0.30 s at 4 states, 0.075 s against 0.34 s
at 20 (the first call compiles). ``tests/test_margins.py`` checks it against python-control's evaluation.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

from ..laws.jit import njit

__all__ = ["siso_values"]

def _balanced(A, B, C):
    with warnings.catch_warnings():  # scipy casts its (unused) permutation of huge scalings to int and warns
        warnings.simplefilter("ignore", RuntimeWarning)
        _, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return A * (1 / sc)[:, None] * sc[None, :], B[:, 0] / sc, C[0] * sc


def siso_values(L, x) -> np.ndarray:
    """L(x) for a SISO ``control.StateSpace`` (any dt) at the complex points ``x`` (1-D).

    Examples
    --------
    >>> import control
    >>> G = control.ss(control.tf([1.0], [1.0, 1.0]))
    >>> complex(siso_values(G, np.array([1j]))[0])   # 1 / (1 + j)
    (0.5-0.5j)
    """
    A, B, C, D = (np.asarray(m, float) for m in (L.A, L.B, L.C, L.D))
    x = np.ascontiguousarray(np.asarray(x, complex).ravel())
    if A.shape[0] == 0:
        return np.full(x.size, complex(D[0, 0]))
    A, b, c = _balanced(A, B, C)
    H, Q = scipy.linalg.hessenberg(A, calc_q=True)
    return _hessenberg_values(np.ascontiguousarray(H), np.ascontiguousarray(Q.T @ b), np.ascontiguousarray(c @ Q),
                              float(D[0, 0]), x)


@njit(cache=True)
def _hess_solve(U, lk, piv, y):
    """Solve with the factors of :func:`_hess_factor` in place on ``y``."""
    n = y.size
    for k in range(n - 1):
        if piv[k]:
            y[k], y[k + 1] = y[k + 1], y[k]
        y[k + 1] -= lk[k] * y[k]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for j in range(i + 1, n):
            acc -= U[i, j] * y[j]
        y[i] = acc / U[i, i]


@njit(cache=True)
def _hess_factor(H, xp, U, lk, piv):
    """U ← the upper-triangular factor of xp·I − H (H upper Hessenberg), neighbouring-row pivoting."""
    n = H.shape[0]
    for i in range(n):
        for j in range(n):
            U[i, j] = -H[i, j]
        U[i, i] += xp
    for k in range(n - 1):
        piv[k] = abs(U[k + 1, k]) > abs(U[k, k])
        if piv[k]:
            for j in range(k, n):
                U[k, j], U[k + 1, j] = U[k + 1, j], U[k, j]
        lk[k] = U[k + 1, k] / U[k, k]
        for j in range(k, n):
            U[k + 1, j] -= lk[k] * U[k, j]


@njit(cache=True)
def _hessenberg_values(H, b, c, d, x):
    n = H.shape[0]
    out = np.empty(x.size, np.complex128)
    U = np.empty((n, n), np.complex128)
    lk = np.empty(n, np.complex128)
    piv = np.zeros(n, np.bool_)
    y = np.empty(n, np.complex128)
    r = np.empty(n, np.complex128)
    for p in range(x.size):
        _hess_factor(H, x[p], U, lk, piv)
        for i in range(n):
            y[i] = b[i]
        _hess_solve(U, lk, piv, y)
        for i in range(n):  # one refinement step: r = b − (xI − H) y, H upper Hessenberg
            acc = b[i] - x[p] * y[i]
            for j in range(max(i - 1, 0), n):
                acc += H[i, j] * y[j]
            r[i] = acc
        _hess_solve(U, lk, piv, r)
        v = d + 0j
        for i in range(n):
            v += c[i] * (y[i] + r[i])
        out[p] = v
    return out
