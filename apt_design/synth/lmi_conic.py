"""LMIs in Clarabel's conic form, assembled directly from their matrices (no modelling layer).

An LMI program here has symmetric-matrix and scalar variables and constraints

    F₀ + Σ (P X Qᵀ + Q X Pᵀ) + Σ x·F ⪰ 0,

the congruence form every H∞ LMI takes. Each constraint is one PSD cone in Clarabel's convention
(upper triangle column by column, off-diagonal entries scaled by √2). cvxpy reaches the same
problem (the same variables and cones), but its canonicalization took as long as Clarabel's solve on
the paper's 32-state problem (0.07 s of 0.15 s per solve). The assembly here is a few vectorised
products. ``tests/test_lmi_conic.py`` checks it against cvxpy on the same programs.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

__all__ = ["LMIProgram", "ConicSolution", "svec", "STATUS"]

STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate", "PrimalInfeasible": "infeasible",
          "AlmostPrimalInfeasible": "infeasible_inaccurate", "DualInfeasible": "unbounded",
          "AlmostDualInfeasible": "unbounded_inaccurate", "MaxIterations": "user_limit", "MaxTime": "user_limit"}
"""Clarabel's statuses under cvxpy's names (any other is ``solver_error``), so callers read either alike."""


def _triu(d: int) -> tuple[np.ndarray, np.ndarray]:
    """Row and column indices of the upper triangle, column by column (Clarabel's order)."""
    cols = np.repeat(np.arange(d), np.arange(1, d + 1))
    rows = np.concatenate([np.arange(j + 1) for j in range(d)]) if d else np.zeros(0, int)
    return rows, cols


def _side(m: int) -> int:
    """The side d of a symmetric matrix whose triangle has m = d(d + 1)/2 entries."""
    return int(round((math.sqrt(8 * m + 1) - 1) / 2))


def svec(M: np.ndarray) -> np.ndarray:
    """The scaled upper-triangle vector of a symmetric matrix, in Clarabel's PSD-triangle order.

    Examples
    --------
    >>> svec(np.array([[1.0, 2.0], [2.0, 3.0]])).round(6).tolist()
    [1.0, 2.828427, 3.0]
    """
    M = np.asarray(M, float)
    r, c = _triu(M.shape[0])
    return np.where(r == c, 1.0, math.sqrt(2.0)) * M[r, c]


@dataclass(frozen=True)
class ConicSolution:
    """A solve: the status (cvxpy's names, :data:`STATUS`) and each variable's value (None when no point)."""

    status: str
    values: dict

    @property
    def solved(self) -> bool:
        return self.status in ("optimal", "optimal_inaccurate")


class LMIProgram:
    """Variables, PSD constraints and a linear objective, solved by Clarabel.

    Examples
    --------
    Minimise t with [[t, 1], [1, X]] ⪰ 0 and X ⪯ 4 (optimum t = 1/4):

    >>> lp = LMIProgram()
    >>> X, t = lp.sym(1), lp.scalar()
    >>> e0, e1 = np.array([[1.0], [0.0]]), np.array([[0.0], [1.0]])
    >>> lp.psd(np.array([[0.0, 1.0], [1.0, 0.0]]), mats=[(X, e1, e1 / 2)], scalars=[(t, e0 @ e0.T)])
    >>> lp.psd(4 * np.eye(1), mats=[(X, -np.eye(1), np.eye(1) / 2)])
    >>> sol = lp.solve(minimize=t)
    >>> sol.status, round(float(sol.values[t]), 6)
    ('optimal', 0.25)
    """

    def __init__(self) -> None:
        self._sizes: list[int] = []  # matrix dimension per variable, 0 for a scalar
        self._offsets: list[int] = []
        self._nv = 0
        self._blocks: list[tuple[np.ndarray, list]] = []

    def _add(self, n: int, width: int) -> int:
        self._sizes.append(n)
        self._offsets.append(self._nv)
        self._nv += width
        return len(self._sizes) - 1

    def sym(self, n: int) -> int:
        """A symmetric n×n variable (its upper triangle, unscaled); returns its handle."""
        return self._add(n, n * (n + 1) // 2)

    def scalar(self) -> int:
        """A scalar variable; returns its handle."""
        return self._add(0, 1)

    def psd(self, const, mats=(), scalars=()) -> None:
        """The constraint const + Σ (P X Qᵀ + Q X Pᵀ) + Σ x·F ⪰ 0.

        ``mats``: (handle, P, Q) with P, Q d×n; ``scalars``: (handle, F) with F d×d symmetric.
        """
        const = np.asarray(const, float)
        d = const.shape[0]
        r, c = _triu(d)
        w = np.where(r == c, 1.0, math.sqrt(2.0))
        cols = []
        for h, Pm, Qm in mats:
            n = self._sizes[h]
            vi, vj = _triu(n)
            Pm, Qm = np.asarray(Pm, float), np.asarray(Qm, float)
            if Pm.shape != (d, n) or Qm.shape != (d, n):
                raise ValueError(f"the congruence factors are {Pm.shape} and {Qm.shape}, not {(d, n)}")
            Pr, Pc, Qr, Qc = Pm[r], Pm[c], Qm[r], Qm[c]
            # coefficient of X_ij (X_ij = X_ji one variable) in entry (r, c) of P X Qᵀ + Q X Pᵀ
            k = Pr[:, vi] * Qc[:, vj] + Qr[:, vj] * Pc[:, vi]
            k += np.where(vi != vj, Pr[:, vj] * Qc[:, vi] + Qr[:, vi] * Pc[:, vj], 0.0)
            cols.append((h, w[:, None] * k))
        for h, F in scalars:
            cols.append((h, svec(F)[:, None]))
        self._blocks.append((svec(const), cols))

    def solve(self, minimize: int | None = None, maximize: int | None = None,
              reg: float | None = None) -> ConicSolution:
        """Minimise (or maximise) one scalar variable; ``reg``: Clarabel's static KKT regularization."""
        import clarabel

        if not self._blocks:
            raise ValueError("the program has no constraint")
        A = sp.vstack([self._block_matrix(const.size, cols) for const, cols in self._blocks]).tocsc()
        A.eliminate_zeros()
        b = np.concatenate([const for const, _ in self._blocks])
        cones = [clarabel.PSDTriangleConeT(_side(const.size)) for const, _ in self._blocks]
        q = np.zeros(self._nv)
        target = minimize if minimize is not None else maximize
        if target is not None:
            q[self._offsets[target]] = 1.0 if minimize is not None else -1.0
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        if reg is not None:
            settings.static_regularization_constant = reg
        sol = clarabel.DefaultSolver(sp.csc_matrix((self._nv, self._nv)), q, A, b, cones, settings).solve()
        status = STATUS.get(str(sol.status), "solver_error")
        x = np.asarray(sol.x, float) if sol.x is not None else None
        if x is None or not np.all(np.isfinite(x)) or status not in ("optimal", "optimal_inaccurate"):
            return ConicSolution(status, {h: None for h in range(len(self._sizes))})
        return ConicSolution(status, {h: self._value(h, x) for h in range(len(self._sizes))})

    def matrices(self, values: dict) -> list[np.ndarray]:
        """Each constraint's matrix at ``values`` (handle → value), from the rows Clarabel is given: the
        assembly's own check (every one must be PSD at a feasible point).

        Examples
        --------
        >>> lp = LMIProgram()
        >>> x = lp.scalar()
        >>> lp.psd(np.eye(2), scalars=[(x, np.diag([1.0, -1.0]))])
        >>> lp.matrices({x: 0.5})[0].tolist()
        [[1.5, 0.0], [0.0, 0.5]]
        """
        x = np.zeros(self._nv)
        for h, n in enumerate(self._sizes):
            o = self._offsets[h]
            if n == 0:
                x[o] = float(values[h])
            else:
                i, j = _triu(n)
                x[o:o + i.size] = np.asarray(values[h], float)[i, j]
        out = []
        for const, cols in self._blocks:
            v = const - self._block_matrix(const.size, cols) @ x
            d = _side(const.size)
            r, c = _triu(d)
            v = v / np.where(r == c, 1.0, math.sqrt(2.0))
            M = np.zeros((d, d))
            M[r, c], M[c, r] = v, v
            out.append(M)
        return out

    def _block_matrix(self, d: int, cols: list) -> sp.csc_matrix:
        """Clarabel's rows of one constraint (A x + s = b, s the constraint's svec: A = −coefficients)."""
        by: dict = {}
        for h, k in cols:  # a variable in several terms: their coefficients add
            by[h] = by[h] + k if h in by else k
        parts = []
        for h, n in enumerate(self._sizes):
            width = n * (n + 1) // 2 if n else 1
            parts.append(sp.csc_matrix(-by[h]) if h in by else sp.csc_matrix((d, width)))
        return sp.hstack(parts, format="csc")

    def _value(self, h: int, x: np.ndarray):
        n, o = self._sizes[h], self._offsets[h]
        if n == 0:
            return float(x[o])
        i, j = _triu(n)
        X = np.zeros((n, n))
        X[i, j] = x[o:o + i.size]
        X[j, i] = x[o:o + i.size]
        return X
