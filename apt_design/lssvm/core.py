"""LS-SVM regression with an RBF kernel, exact leave-one-out, and fast exact pruning (docs/physics.md, LS-SVM).

Training solves the bordered KKT system

    [ 0   1ᵀ      ] [ b ]   [ 0 ]
    [ 1   Ω + I/γ ] [ α ] = [ y ],      Ω_ij = exp(−‖x_i − x_j‖² / σ²)

by a Cholesky factorisation of H = Ω + I/γ (never an explicit inverse for a fit):
η = H⁻¹1, ν = H⁻¹y, b = 1ᵀν / 1ᵀη, α = ν − b η.

Pruning (Kuh & De Wilde 2007) needs the diagonal of C, the inverse of the
bordered matrix: with P = H⁻¹, C's lower block is P − ηηᵀ/(1ᵀη). The change of
the model's output at x_i when sample i is removed is Δe(i) = α_i (1/γ − 1/C_ii),
and the exact leave-one-out residual is α_i / C_ii.

:func:`prune` forms P once and downdates it in place for each removed set S by the
Schur complement P_RR − P_RS P_SS⁻¹ P_SR (a rank-|S| symmetric update, one BLAS
``syrk``); removed rows are left as dead weight in the buffer and squeezed out
only when they exceed a third of it. The result equals retraining from scratch
after every round, which :func:`prune_naive` does for the tests.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable

import numpy as np
import scipy.linalg
from scipy.linalg import blas, lapack
from scipy.spatial.distance import cdist

from ..errors import ConfigError

__all__ = ["LSSVMModel", "PruneResult", "rbf_kernel", "fit", "prune", "prune_path", "prune_naive", "loo_residuals"]


def rbf_kernel(X: np.ndarray, Z: np.ndarray, sigma: float) -> np.ndarray:
    """k(x, z) = exp(−‖x − z‖² / σ²) for all pairs of rows of X and Z."""
    K = cdist(np.asarray(X, float), np.asarray(Z, float), "sqeuclidean")
    K *= -1.0 / (sigma * sigma)
    np.exp(K, out=K)
    return K


@dataclass(frozen=True)
class LSSVMModel:
    """A trained LS-SVM: u = Σ α_i k(x_i, x) + b over the support vectors.

    Attributes
    ----------
    alpha : ndarray (s,)
    b : float
    support : ndarray (s,) of int
        Indices of the kept training samples in the original training set.
    X_support : ndarray (s, d)
    gamma, sigma : float
        Regularisation and kernel width.
    """

    alpha: np.ndarray
    b: float
    support: np.ndarray
    X_support: np.ndarray = field(repr=False)
    gamma: float
    sigma: float

    def predict(self, X: np.ndarray, chunk: int = 4096) -> np.ndarray:
        """Model output at the rows of ``X`` (vectorised, chunked to bound memory)."""
        X = np.atleast_2d(np.asarray(X, float))
        out = np.empty(X.shape[0])
        for s in range(0, X.shape[0], chunk):
            out[s:s + chunk] = rbf_kernel(X[s:s + chunk], self.X_support, self.sigma) @ self.alpha + self.b
        return out

    @property
    def n_support(self) -> int:
        return int(self.alpha.size)


def _check(X, y, gamma, sigma):
    X = np.atleast_2d(np.asarray(X, float))
    y = np.asarray(y, float).ravel()
    if X.shape[0] != y.size:
        raise ConfigError(f"X has {X.shape[0]} rows but y has {y.size} values", field="y")
    if not (np.all(np.isfinite(X)) and np.all(np.isfinite(y))):
        raise ConfigError("training data contain NaN or inf", field="X")
    if gamma <= 0 or sigma <= 0:
        raise ConfigError(f"gamma and sigma must be positive (got {gamma:g}, {sigma:g})", field="gamma")
    if X.shape[0] < 2:
        raise ConfigError("at least 2 training samples are needed", field="X")
    return X, y


def _solve_bordered(H: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, float]:
    """α, b of the bordered system from H = Ω + I/γ by Cholesky (H is overwritten)."""
    c, low = scipy.linalg.cho_factor(H, lower=True, overwrite_a=True, check_finite=False)
    rhs = np.column_stack([np.ones(y.size), y])
    sol = scipy.linalg.cho_solve((c, low), rhs, check_finite=False)
    eta, nu = sol[:, 0], sol[:, 1]
    b = float(nu.sum() / eta.sum())
    return nu - b * eta, b


def fit(X, y, gamma: float, sigma: float) -> LSSVMModel:
    """Train an LS-SVM regression model (docs/api.md).

    Parameters
    ----------
    X : array (n, d)
        Training inputs.
    y : array (n,)
        Targets.
    gamma : float
        Regularisation (larger: closer fit).
    sigma : float
        RBF width, k(x, z) = exp(−‖x − z‖²/σ²).

    Returns
    -------
    LSSVMModel

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-1, 1, (200, 1))
    >>> m = fit(X, np.sin(3 * X[:, 0]), gamma=1e4, sigma=0.5)
    >>> float(np.max(np.abs(m.predict(X) - np.sin(3 * X[:, 0])))) < 1e-2
    True
    """
    X, y = _check(X, y, gamma, sigma)
    H = rbf_kernel(X, X, sigma)
    H[np.diag_indices_from(H)] += 1.0 / gamma
    alpha, b = _solve_bordered(H, y)
    return LSSVMModel(alpha, b, np.arange(y.size), X, float(gamma), float(sigma))


def loo_residuals(X, y, gamma: float, sigma: float) -> np.ndarray:
    """Exact leave-one-out residuals y_i − H^(−i)(x_i) = α_i / C_ii (Cawley & Talbot 2004)."""
    X, y = _check(X, y, gamma, sigma)
    H = rbf_kernel(X, X, sigma)
    H[np.diag_indices_from(H)] += 1.0 / gamma
    P = np.linalg.inv(H)
    eta = P.sum(axis=1)
    s = eta.sum()
    b = (eta @ y) / s
    alpha = P @ y - b * eta
    cdiag = np.diag(P) - eta * eta / s
    return alpha / cdiag


@dataclass(frozen=True)
class PruneResult:
    """A pruned model with its path: support size and training RMS error per round."""

    model: LSSVMModel
    sizes: tuple[int, ...]
    rms_error: tuple[float, ...] = ()
    stopped_by: str = "keep"


def _smallest(de: np.ndarray, index: np.ndarray, r: int) -> np.ndarray:
    """Positions of the r smallest |Δe|; values equal to 1e-9 relative are ties, broken by lower index."""
    order = np.argsort(de, kind="stable")
    tol = 1e-9 * max(float(de.max()), 1e-300)
    group = np.r_[0, np.cumsum(np.diff(de[order]) > tol)]
    return order[np.lexsort((index[order], group))][:r]


def _round_size(n: int, keep: int, step: float) -> int:
    return min(max(1, int(np.floor(step * n))), n - keep)


def _validate_prune(n, keep, step):
    if not (1 <= keep <= n):
        raise ConfigError(f"keep must be between 1 and the {n} training samples (got {keep})", field="keep")
    if not (0 < step < 1):
        raise ConfigError(f"step must be in (0, 1) (got {step:g})", field="step")


def prune(X, y, gamma: float, sigma: float, keep: int, step: float = 0.05, *,
          max_error: float | None = None, progress: Callable[[int, int], None] | None = None) -> LSSVMModel:
    """Pruning error minimisation with O(n²) downdates per removed sample (docs/physics.md, LS-SVM).

    Each round removes r = min(max(1, floor(step·n)), n − keep) of the n remaining
    support vectors with the smallest |Δe|, computed for the model of that round,
    until ``keep`` remain. The result equals retraining from scratch every round.

    Parameters
    ----------
    X, y, gamma, sigma
        As :func:`fit`.
    keep : int
        Support vectors to keep.
    step : float
        Fraction removed per round.
    max_error : float, optional
        The paper's second stopping rule: stop before the RMS error of the model on
        the whole original training set would exceed this, returning the last model
        under it.
    progress : callable, optional
        Called as ``progress(n_remaining, n_initial)`` after each round.

    Returns
    -------
    LSSVMModel
        Use :func:`prune_path` for the per-round sizes and errors as well.

    Examples
    --------
    >>> rng = np.random.default_rng(1)
    >>> X = rng.uniform(-1, 1, (400, 2))
    >>> y = np.sin(2 * X[:, 0]) * X[:, 1]
    >>> m = prune(X, y, gamma=1e3, sigma=0.8, keep=40)
    >>> m.n_support, float(np.sqrt(np.mean((m.predict(X) - y) ** 2))) < 0.05
    (40, True)
    """
    return prune_path(X, y, gamma, sigma, keep, step, max_error=max_error, progress=progress).model


def prune_path(X, y, gamma: float, sigma: float, keep: int, step: float = 0.05, *,
               max_error: float | None = None,
               progress: Callable[[int, int], None] | None = None) -> PruneResult:
    """:func:`prune` returning the whole path as a :class:`PruneResult`."""
    X, y = _check(X, y, gamma, sigma)
    n0 = y.size
    _validate_prune(n0, keep, step)
    # P = H⁻¹ in Fortran order, lower triangle only (what potri and syrk maintain)
    H = rbf_kernel(X, X, sigma).T  # symmetric: the transpose is a Fortran-ordered view, no copy
    H[np.diag_indices_from(H)] += 1.0 / gamma
    c, info = lapack.dpotrf(H, lower=1, overwrite_a=1, clean=0)
    if info != 0:
        raise ConfigError(f"kernel matrix not positive definite (dpotrf info {info}); increase 1/gamma",
                          field="gamma")
    P, info = lapack.dpotri(c, lower=1, overwrite_c=1)
    del H, c
    orig = np.arange(n0)  # buffer position -> original sample index
    alive = np.ones(n0, bool)  # buffer positions still in the model
    sizes = [n0]
    errors = []
    stopped = "keep"
    best = None

    def model_now():
        act = np.flatnonzero(alive)
        ones = alive.astype(float)
        yy = np.where(alive, y[orig], 0.0)
        eta = blas.dsymv(1.0, P, ones, lower=1)
        nu = blas.dsymv(1.0, P, yy, lower=1)
        s = eta[act].sum()
        b = nu[act].sum() / s
        alpha = nu[act] - b * eta[act]
        cdiag = np.diag(P)[act] - eta[act] ** 2 / s
        return act, alpha, float(b), cdiag

    while True:
        act, alpha, b, cdiag = model_now()
        n = act.size
        model = LSSVMModel(alpha, b, orig[act], X[orig[act]], float(gamma), float(sigma))
        if max_error is not None:
            err = float(np.sqrt(np.mean((model.predict(X) - y) ** 2)))
            errors.append(err)
            if err > max_error:
                if best is None:
                    best = model  # even the full model misses the threshold
                stopped = "max_error"
                break
            best = model
        else:
            best = model
        if n <= keep:
            break
        r = _round_size(n, keep, step)
        de = np.abs(alpha * (1.0 / gamma - 1.0 / cdiag))
        drop = act[_smallest(de, orig[act], r)]
        # Schur-complement downdate: P_RR -= P_RS P_SS^-1 P_SR, via V = P_:S L_S^-T and syrk
        rows = np.arange(P.shape[0])
        W = np.where(rows[:, None] >= drop[None, :], P[:, drop], P[drop, :].T)  # full columns from lower
        Lq, info = lapack.dpotrf(W[drop, :], lower=1, clean=1)
        if info != 0:
            raise ConfigError("pruning downdate lost positive definiteness; increase 1/gamma", field="gamma")
        alive[drop] = False
        W[~alive, :] = 0.0
        V = scipy.linalg.solve_triangular(Lq, W.T, lower=True, check_finite=False).T
        P = blas.dsyrk(-1.0, np.asfortranarray(V), beta=1.0, c=P, lower=1, overwrite_c=1)
        sizes.append(int(alive.sum()))
        if progress is not None:
            progress(sizes[-1], n0)
        if alive.sum() < (2 * alive.size) // 3:  # squeeze dead rows out of the buffer
            keep_pos = np.flatnonzero(alive)
            P = P.T[np.ix_(keep_pos, keep_pos)].T  # gather on the C view: the result is Fortran, no 2nd copy
            orig = orig[keep_pos]
            alive = np.ones(keep_pos.size, bool)
    return PruneResult(best, tuple(sizes[:len(sizes) - (stopped == "max_error")]), tuple(errors), stopped)


def prune_naive(X, y, gamma: float, sigma: float, keep: int, step: float = 0.05) -> LSSVMModel:
    """Reference pruning: retrain from scratch (explicit bordered inverse) every round. O(n³) a round."""
    X, y = _check(X, y, gamma, sigma)
    _validate_prune(y.size, keep, step)
    idx = np.arange(y.size)
    while True:
        n = idx.size
        A = np.zeros((n + 1, n + 1))
        A[0, 1:] = A[1:, 0] = 1.0
        A[1:, 1:] = rbf_kernel(X[idx], X[idx], sigma) + np.eye(n) / gamma
        C = np.linalg.inv(A)
        sol = C @ np.r_[0.0, y[idx]]
        b, alpha = sol[0], sol[1:]
        if n <= keep:
            return LSSVMModel(alpha, float(b), idx, X[idx], float(gamma), float(sigma))
        de = np.abs(alpha * (1.0 / gamma - 1.0 / np.diag(C)[1:]))
        r = _round_size(n, keep, step)
        idx = np.sort(np.delete(idx, _smallest(de, idx, r)))
