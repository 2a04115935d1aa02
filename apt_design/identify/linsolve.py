"""Tall linear least squares by the semi-normal equations with one step of refinement.

The alternating least squares of the compact models solve hundreds of problems with 10⁴–10⁵ rows
and 10²–10³ columns. LAPACK's SVD-based ``gelsd`` (:func:`numpy.linalg.lstsq`) spends most of its time
bidiagonalising the tall matrix; the Gram matrix AᵀA is one blocked product, about ten times
cheaper. Its Cholesky factor solves the normal equations; one correction step on the residual
(Björck's corrected semi-normal equations) recovers the accuracy of a QR solve for condition
numbers up to about 1/√ε after column equilibration. Past that (the Cholesky factorization fails or
its diagonal collapses) the SVD solve is used, which also handles rank deficiency.
"""

from __future__ import annotations

import numpy as np
from scipy.linalg import cho_solve, cholesky

__all__ = ["lstsq_tall"]


def lstsq_tall(A: np.ndarray, B: np.ndarray) -> np.ndarray:
    """The least-squares solution X of A X ≈ B for a tall real A (m ≫ n).

    Parameters
    ----------
    A : ndarray (m, n)
    B : ndarray (m,) or (m, k)

    Returns
    -------
    ndarray (n,) or (n, k)
        As :func:`numpy.linalg.lstsq`'s first result (its minimum-norm solution if A is rank deficient).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> A = rng.standard_normal((500, 4)); x = np.array([1.0, -2.0, 3.0, 0.5])
    >>> bool(np.allclose(lstsq_tall(A, A @ x), x))
    True
    """
    d = np.linalg.norm(A, axis=0)
    if A.shape[0] < 4 * A.shape[1] or not np.all(d > 0) or not np.all(np.isfinite(d)):
        return np.linalg.lstsq(A, B, rcond=None)[0]
    As = A / d
    try:
        L = cholesky(As.T @ As, lower=True, check_finite=False)
    except np.linalg.LinAlgError:
        return np.linalg.lstsq(A, B, rcond=None)[0]
    diag = np.abs(np.diag(L))
    if diag.min() <= 1e-7 * diag.max():  # condition past ~1e7: the normal equations lose the solution
        return np.linalg.lstsq(A, B, rcond=None)[0]
    X = cho_solve((L, True), As.T @ B, check_finite=False)
    X = X + cho_solve((L, True), As.T @ (B - As @ X), check_finite=False)
    return X / (d if X.ndim == 1 else d[:, None])
