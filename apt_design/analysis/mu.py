"""Structured singular value bounds for complex scalar and full blocks (docs/api.md).

Upper bound: μ(M) ≤ min_D σ̄(D M D⁻¹) over D commuting with the structure (a positive scalar per
block, times identities of the block's sizes; the last block's scale fixed to 1). log σ̄(e^X M e^{−X})
is convex in the log-scales (Sezginer & Overton 1990), so a quasi-Newton descent with the analytic
gradient from the top singular vectors finds it. All frequencies are optimised at once (batched
SVDs and a batched BFGS from an Osborne-style balancing); :func:`mu_upper_sequential`, one scipy
BFGS per frequency warm-started from the previous one, is the reference it is tested against.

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

__all__ = ["mu_upper", "mu_upper_sequential", "mu_lower", "mu_bounds", "block_indices"]


def block_indices(blocks, n_rows: int, n_cols: int):
    """Row and column index ranges of each block of M (rows: Δ outputs in; M maps Δ outputs → Δ inputs).

    ``blocks`` in MATLAB's mussv convention: ``[-k, 0]`` real repeated scalar (``[-1, 0]`` a real
    scalar), ``[k, 0]`` complex repeated scalar, ``[r, c]`` r×c full complex block (r, c ≥ 1).
    """
    rows, cols = [], []
    r0 = c0 = 0
    for i, b in enumerate(blocks):
        try:
            r, c = (int(x) for x in b)
            ok = len(b) == 2 and all(float(x) == int(x) for x in b)
        except (TypeError, ValueError):
            ok = False
        if not ok or r == 0 or c < 0 or (r < 0 and c != 0):
            raise ConfigError(f"block {i + 1} is {b!r}: give [-k, 0] (real repeated scalar), [k, 0] (complex "
                              "repeated scalar) or [r, c] (r×c full complex block), k, r, c ≥ 1", field="blocks")
        r = abs(r)
        if c == 0:  # repeated scalar δ I_r
            c = r
        # Δ_i is r×c: takes c components of M's output (rows of M) and returns r inputs (columns of M)
        rows.append(np.arange(r0, r0 + c))
        cols.append(np.arange(c0, c0 + r))
        r0 += c
        c0 += r
    if r0 != n_rows or c0 != n_cols:
        raise ConfigError(f"blocks {[list(b) for b in blocks]} need M of size {r0}x{c0}, got {n_rows}x{n_cols}",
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


def _selectors(rows, cols, n, m):
    """0/1 matrices picking each free block's rows (n × k) and columns (m × k); the last block is fixed."""
    k = len(rows) - 1
    Er, Ec = np.zeros((n, k)), np.zeros((m, k))
    for j in range(k):
        Er[rows[j], j] = 1.0
        Ec[cols[j], j] = 1.0
    return Er, Ec


def _balance_batch(A, Er, Ec, iters: int = 20):
    """Osborne-style start for every frequency at once: equalise block row and column norms of |M|."""
    X = np.zeros((A.shape[0], Er.shape[1]))
    A2 = np.abs(A) ** 2
    for _ in range(iters):
        dl, dr = np.exp(X @ Er.T), np.exp(-X @ Ec.T)
        S2 = A2 * (dl ** 2)[:, :, None] * (dr ** 2)[:, None, :]
        rn = S2.sum(axis=2) @ Er
        cn = S2.sum(axis=1) @ Ec
        ok = (rn > 0) & (cn > 0)
        X = X - np.where(ok, 0.25 * np.log(np.where(ok, rn, 1.0) / np.where(ok, cn, 1.0)), 0.0)
    return X


def _f_and_grad(M, X, Er, Ec):
    """log σ̄(D M D⁻¹) and its gradient in the log-scales, for a stack of frequencies."""
    dl, dr = np.exp(X @ Er.T), np.exp(-X @ Ec.T)
    S = dl[:, :, None] * M * dr[:, None, :]
    # the top singular triplet from the Gram matrix's top eigenpair: σ̄² = λ_max(SᴴS) to working precision
    # relative to σ̄² (only the largest is needed, and Hermitian eigh is cheaper than the full SVD)
    lam, V = np.linalg.eigh(np.conj(np.swapaxes(S, 1, 2)) @ S)
    s1 = np.sqrt(np.maximum(lam[:, -1], 0.0))
    v = V[:, :, -1]
    u = np.einsum("wij,wj->wi", S, v) / np.where(s1 > 0, s1, 1.0)[:, None]
    # d log σ̄ / dx_k = |u on block k's rows|² − |v on block k's columns|²
    return np.log(s1), (np.abs(u) ** 2) @ Er - (np.abs(v) ** 2) @ Ec


def _upper_batch(M, Er, Ec, X0, gtol: float = 1e-7, max_iter: int = 200):
    """Batched BFGS with Armijo backtracking, all frequencies at once (converged ones drop out)."""
    nw, k = X0.shape
    X = X0.copy()
    f, g = _f_and_grad(M, X, Er, Ec)
    H = np.broadcast_to(np.eye(k), (nw, k, k)).copy()
    fresh = np.zeros(nw, bool)  # H was just reset
    active = np.arange(nw)
    for _ in range(max_iter):
        gn = np.max(np.abs(g[active]), axis=1)
        active = active[gn > gtol]
        if not active.size:
            break
        Ma, Xa, fa, ga, Ha = M[active], X[active], f[active], g[active], H[active]
        p = -np.einsum("wij,wj->wi", Ha, ga)
        slope = np.einsum("wi,wi->w", p, ga)
        bad = slope >= 0  # not a descent direction: restart from the gradient
        if bad.any():
            Ha[bad] = np.eye(k)
            p[bad] = -ga[bad]
            slope[bad] = -np.einsum("wi,wi->w", ga[bad], ga[bad])
        t = np.ones(active.size)
        fn, gnw = _f_and_grad(Ma, Xa + t[:, None] * p, Er, Ec)
        for _ in range(30):
            fail = fn > fa + 1e-4 * t * slope
            if not fail.any():
                break
            t[fail] *= 0.5
            fn_f, g_f = _f_and_grad(Ma[fail], Xa[fail] + t[fail, None] * p[fail], Er, Ec)
            fn[fail], gnw[fail] = fn_f, g_f
        stuck = fn > fa + 1e-4 * t * slope  # no decrease found: at the (non-smooth) minimum
        step = t[:, None] * p
        yv = gnw - ga
        sy = np.einsum("wi,wi->w", step, yv)
        upd = (sy > 1e-12) & ~stuck
        if upd.any():
            rho = 1.0 / sy[upd]
            I = np.eye(k)
            V = I - rho[:, None, None] * np.einsum("wi,wj->wij", step[upd], yv[upd])
            Ha[upd] = V @ Ha[upd] @ np.transpose(V, (0, 2, 1)) + rho[:, None, None] * np.einsum(
                "wi,wj->wij", step[upd], step[upd])
        tiny = (fa - fn) < 1e-11  # log σ̄ no longer moves: converged to 1e-11 relative
        keep = ~stuck
        Xa[keep] += step[keep]
        fa[keep], ga[keep] = fn[keep], gnw[keep]
        # a frequency that stalls gets one restart from the gradient (a stale quasi-Newton matrix can
        # stall short of the minimum); it drops out when it stalls again right after
        stall = stuck | tiny
        fr = fresh[active]
        Ha[stall & ~fr] = np.eye(k)
        fresh[active] = stall & ~fr
        X[active], f[active], g[active], H[active] = Xa, fa, ga, Ha
        active = active[~(stall & fr)]
    return np.exp(f), X


def mu_upper(M, blocks, return_scales: bool = False):
    """Upper bound of μ at each frequency: M of shape (nω, n, m) (or (n, m) for one frequency).

    All frequencies are optimised together (batched SVDs, batched BFGS from an Osborne start).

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
    if len(rows) == 1:
        out = np.linalg.norm(M, 2, axis=(1, 2))
        return (out, np.ones((M.shape[0], 0))) if return_scales else out
    Er, Ec = _selectors(rows, cols, M.shape[1], M.shape[2])
    out, X = _upper_batch(M, Er, Ec, _balance_batch(M, Er, Ec))
    # frequencies left clearly short of a smooth minimum (badly scaled M): polish them with the
    # one-frequency optimiser, started from the batched scales. Where the top singular value is
    # repeated the minimum is non-smooth and a non-zero gradient is expected: those are left alone.
    _, g = _f_and_grad(M, X, Er, Ec)
    cand = np.flatnonzero(np.max(np.abs(g), axis=1) > 1e-5)
    if cand.size:
        S = np.exp(X[cand] @ Er.T)[:, :, None] * M[cand] * np.exp(-X[cand] @ Ec.T)[:, None, :]
        sv = np.linalg.svd(S, compute_uv=False)
        cand = cand[(sv[:, 0] - sv[:, 1]) > 1e-3 * sv[:, 0]] if sv.shape[1] > 1 else cand
    for i in cand:
        v, x = _upper_one(M[i], rows, cols, X[i])
        if v < out[i]:
            out[i], X[i] = v, x
    return (out, np.exp(X)) if return_scales else out


def mu_upper_sequential(M, blocks):
    """The reference: one BFGS per frequency, warm-started from the previous one (slower; for tests)."""
    M = np.asarray(M, complex)
    if M.ndim == 2:
        M = M[None]
    rows, cols = block_indices(blocks, M.shape[1], M.shape[2])
    out = np.empty(M.shape[0])
    x = _balance_start(M[0], rows, cols)
    for k in range(M.shape[0]):
        out[k], x = _upper_one(M[k], rows, cols, x)
    return out


def _q_from(x, y, rows, cols, m, n):
    """Structured Q (σ̄ ≤ 1): block i maps y_i (rows of M) onto the direction of x_i (columns of M)."""
    Q = np.zeros((m, n), complex)
    for r, c in zip(rows, cols):
        nx, ny = np.linalg.norm(x[c]), np.linalg.norm(y[r])
        if nx > 0 and ny > 0:
            Q[np.ix_(c, r)] = np.outer(x[c] / nx, y[r].conj() / ny)
    return Q


def mu_lower(M, blocks, iters: int = 60, scales=None):
    """Lower bound of μ at each frequency: the best ρ(Q M) over a power iteration of structured alignments.

    Every Q used has rank-one blocks of unit norm, so each ρ(Q M) is a valid lower bound; the iteration
    starts from the upper bound's scaled top singular vectors and aligns each block of the eigenvector
    of Q M with M's response to it. ``scales``: the upper bound's D-scales when already computed
    (``mu_upper(..., return_scales=True)``).
    """
    M = np.asarray(M, complex)
    if M.ndim == 2:
        M = M[None]
    n, m = M.shape[1], M.shape[2]
    rows, cols = block_indices(blocks, n, m)
    out = np.empty(M.shape[0])
    dsc = mu_upper(M, blocks, return_scales=True)[1] if scales is None else np.asarray(scales, float)
    for k in range(M.shape[0]):
        Mk = M[k]
        S = _scaled(Mk, np.log(dsc[k]), rows, cols)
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
    up, dsc = mu_upper(M, blocks, return_scales=True)
    return mu_lower(M, blocks, scales=dsc), up
