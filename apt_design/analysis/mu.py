"""Structured singular value bounds for complex scalar and full blocks (SPEC 7.5).

Upper bound: μ(M) ≤ min_D σ̄(D M D⁻¹) over D commuting with the structure (a positive scalar per
block, times identities of the block's sizes; the last block's scale fixed to 1). log σ̄(e^X M e^{−X})
is convex in the log-scales (Sezginer & Overton 1990), so a quasi-Newton descent with the analytic
gradient from the top singular vectors finds it; each frequency starts from the previous one's
scales (warm start), after an Osborne-style balancing at the first.

Lower bound: μ(M) ≥ ρ(Q M) for any structured Q with σ̄(Q) ≤ 1; a power iteration (Packard &
Doyle 1993) on the alignment of the singular vectors improves Q from the upper bound's solution.
Blocks follow MATLAB's mussv convention: ``[r, c]`` for an r×c full complex block
(Δ_i maps c signals to r; M is (Σc) × (Σr)), ``[1, 1]`` a complex scalar, ``[k, 0]`` a repeated
complex scalar δI_k.
"""

from __future__ import annotations

import numpy as np
from scipy.optimize import minimize

from ..errors import ConfigError

__all__ = ["mu_upper", "mu_lower", "mu_bounds", "block_indices"]


def block_indices(blocks, n_rows: int, n_cols: int):
    """Row and column index ranges of each block of M (rows: Δ outputs in; M maps Δ outputs → Δ inputs)."""
    rows, cols = [], []
    r0 = c0 = 0
    for b in blocks:
        r, c = int(b[0]), int(b[1])
        if c == 0:  # repeated scalar δ I_r
            c = r
        # Δ_i is r×c: takes c components of M's output (rows of M) and returns r inputs (columns of M)
        rows.append(np.arange(r0, r0 + c))
        cols.append(np.arange(c0, c0 + r))
        r0 += c
        c0 += r
    if r0 != n_rows or c0 != n_cols:
        raise ConfigError(f"blocks {list(map(list, blocks))} need M of size {r0}x{c0}, got {n_rows}x{n_cols}",
                          field="blocks")
    return rows, cols


def _scaled(M, x, rows, cols):
    dl = np.ones(M.shape[0])
    dr = np.ones(M.shape[1])
    for k, xk in enumerate(np.r_[x, 0.0]):
        dl[rows[k]] = np.exp(xk)
        dr[cols[k]] = np.exp(-xk)
    return (dl[:, None] * M) * dr[None, :]


def _sv_and_grad(M, x, rows, cols):
    S = _scaled(M, x, rows, cols)
    U, s, Vh = np.linalg.svd(S)
    u, v = U[:, 0], Vh[0].conj()
    g = np.empty(x.size)
    for k in range(x.size):
        # d/dx_k of uᴴ S v with S = D M D⁻¹: (E_k S − S E_k)
        g[k] = np.real(np.sum(np.abs(u[rows[k]]) ** 2) * s[0] - np.sum(np.abs(v[cols[k]]) ** 2) * s[0])
    return s[0], g


def _upper_one(M, rows, cols, x0):
    if len(rows) == 1:
        return float(np.linalg.norm(M, 2)), x0
    f = lambda x: (lambda sg: (np.log(sg[0]), sg[1] / sg[0]))(_sv_and_grad(M, x, rows, cols))
    res = minimize(f, x0, jac=True, method="BFGS", options={"gtol": 1e-9, "maxiter": 200})
    return float(np.exp(res.fun)), res.x


def _balance_start(M, rows, cols, iters: int = 20):
    """Osborne-style start: scales that equalise block row and column norms of |M|."""
    x = np.zeros(len(rows) - 1)
    A = np.abs(M)
    for _ in range(iters):
        S = _scaled(A, x, rows, cols)
        for k in range(x.size):
            rn = np.linalg.norm(S[rows[k]], "fro")
            cn = np.linalg.norm(S[:, cols[k]], "fro")
            if rn > 0 and cn > 0:
                x[k] -= 0.5 * np.log(rn / cn)
    return x


def mu_upper(M, blocks, return_scales: bool = False):
    """Upper bound of μ at each frequency: M of shape (nω, n, m) (or (n, m) for one frequency).

    Examples
    --------
    >>> M = np.array([[1.0, 10.0], [0.1, 1.0]])   # two scalar blocks: D-scaling removes the skew
    >>> round(float(mu_upper(M, [[1, 1], [1, 1]])[0]), 6)
    2.0
    """
    M = np.asarray(M, complex)
    if M.ndim == 2:
        M = M[None]
    rows, cols = block_indices(blocks, M.shape[1], M.shape[2])
    out = np.empty(M.shape[0])
    scales = np.empty((M.shape[0], len(rows) - 1))
    x = _balance_start(M[0], rows, cols)
    for k in range(M.shape[0]):
        out[k], x = _upper_one(M[k], rows, cols, x)
        scales[k] = x
    return (out, np.exp(scales)) if return_scales else out


def _q_from(x, y, rows, cols, m, n):
    """Structured Q (σ̄ ≤ 1): block i maps y_i (rows of M) onto the direction of x_i (columns of M)."""
    Q = np.zeros((m, n), complex)
    for r, c in zip(rows, cols):
        nx, ny = np.linalg.norm(x[c]), np.linalg.norm(y[r])
        if nx > 0 and ny > 0:
            Q[np.ix_(c, r)] = np.outer(x[c] / nx, y[r].conj() / ny)
    return Q


def mu_lower(M, blocks, iters: int = 60):
    """Lower bound of μ at each frequency: the best ρ(Q M) over a power iteration of structured alignments.

    Every Q used has rank-one blocks of unit norm, so each ρ(Q M) is a valid lower bound; the iteration
    starts from the upper bound's scaled top singular vectors and aligns each block of the eigenvector
    of Q M with M's response to it.
    """
    M = np.asarray(M, complex)
    if M.ndim == 2:
        M = M[None]
    n, m = M.shape[1], M.shape[2]
    rows, cols = block_indices(blocks, n, m)
    out = np.empty(M.shape[0])
    x_scales = _balance_start(M[0], rows, cols)
    for k in range(M.shape[0]):
        Mk = M[k]
        _, x_scales = _upper_one(Mk, rows, cols, x_scales)
        S = _scaled(Mk, x_scales, rows, cols)
        x = np.linalg.svd(S)[2][0].conj()
        best = float(np.max(np.abs(np.linalg.eigvals(Mk)))) if n == m else 0.0  # Q = I is structured
        for _ in range(iters):
            y = Mk @ x
            Q = _q_from(x, y, rows, cols, m, n)
            lam, vec = np.linalg.eig(Q @ Mk)
            j = int(np.argmax(np.abs(lam)))
            best = max(best, float(np.abs(lam[j])))
            x_new = vec[:, j]
            if np.linalg.norm(np.abs(x_new) - np.abs(x)) < 1e-13:
                break
            x = x_new
        out[k] = best
    return out


def mu_bounds(M, blocks):
    """(lower, upper) bounds of μ at each frequency."""
    return mu_lower(M, blocks), mu_upper(M, blocks)
