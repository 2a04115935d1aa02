"""Hyperparameters of the LS-SVM by exact closed-form leave-one-out error.

For a fixed σ, one eigendecomposition Ω = Q Λ Qᵀ gives H⁻¹ = Q (Λ + I/γ)⁻¹ Qᵀ for
every γ, so each γ costs O(n²): η = H⁻¹1, ν = H⁻¹y, diag(H⁻¹) = (Q∘Q)(λ + 1/γ)⁻¹,
and the LOO residuals α_i / C_ii follow without refitting (Cawley & Talbot 2004).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import ConfigError
from .core import rbf_kernel

__all__ = ["LOOSearch", "loo_grid"]


@dataclass(frozen=True)
class LOOSearch:
    """Result of :func:`loo_grid`: the best pair and the whole table of LOO RMS errors."""

    gamma: float
    sigma: float
    loo_rmse: float
    gammas: np.ndarray
    sigmas: np.ndarray
    table: np.ndarray  # (len(sigmas), len(gammas))


def loo_grid(X, y, gammas, sigmas, *, max_samples: int = 1000, seed: int = 0) -> LOOSearch:
    """Exact LOO RMS error over a (σ, γ) grid; returns the minimiser.

    Larger sets are subsampled to ``max_samples`` rows (LOO error is a mean,
    so a random subset estimates it without bias at a fraction of the O(n³) cost).

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-1, 1, (300, 1))
    >>> y = np.sin(4 * X[:, 0]) + 0.05 * rng.standard_normal(300)
    >>> res = loo_grid(X, y, gammas=np.logspace(-1, 5, 13), sigmas=[0.05, 0.3, 3.0])
    >>> res.sigma, bool(res.loo_rmse < 0.07)
    (0.3, True)
    """
    X = np.atleast_2d(np.asarray(X, float))
    y = np.asarray(y, float).ravel()
    gammas = np.asarray(gammas, float).ravel()
    sigmas = np.asarray(sigmas, float).ravel()
    if gammas.size == 0 or sigmas.size == 0 or np.any(gammas <= 0) or np.any(sigmas <= 0):
        raise ConfigError("gamma and sigma grids must be non-empty and positive", field="gammas")
    if y.size > max_samples:
        pick = np.sort(np.random.default_rng(seed).choice(y.size, max_samples, replace=False))
        X, y = X[pick], y[pick]
    ones = np.ones(y.size)
    table = np.full((sigmas.size, gammas.size), np.inf)
    for i, s in enumerate(sigmas):
        lam, Q = np.linalg.eigh(rbf_kernel(X, X, s))
        lam = np.clip(lam, 0.0, None)
        Q2 = Q * Q
        q1, qy = Q.T @ ones, Q.T @ y
        for j, g in enumerate(gammas):
            w = 1.0 / (lam + 1.0 / g)
            eta = Q @ (w * q1)
            nu = Q @ (w * qy)
            ssum = eta.sum()
            b = nu.sum() / ssum
            alpha = nu - b * eta
            cdiag = Q2 @ w - eta * eta / ssum
            table[i, j] = np.sqrt(np.mean((alpha / cdiag) ** 2))
    i, j = np.unravel_index(np.argmin(table), table.shape)
    return LOOSearch(float(gammas[j]), float(sigmas[i]), float(table[i, j]), gammas, sigmas, table)
