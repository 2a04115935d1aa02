"""Compact MIMO modal models: shared poles, each pole's residue matrix of low rank, under a state budget.

A common-pole vector fit of a p×m FRF realised column by column has m states per pole; a lightly
damped structure's mode has a residue of rank one (its mode shape times its participation), so the
same fit holds in one state per pole (two per complex pair), m times fewer. This module turns a vector
fit into that compact form:

1. the full residues at the fitted poles by least squares;
2. each residue's singular values, ranked by what that rank-one term contributes at its resonance
   (σ / (1 − |z_k|)); terms are kept in that order until the state budget is spent (closely spaced
   or repeated modes keep rank two or three, insignificant ones drop);
3. alternating least squares on the output factors (with D) and the input factors, each one linear
   solve for all outputs (or inputs) at once, over one or several FRFs that share the factors but
   may have their own poles (the level-scheduled model).

The model is  G(z) = D + Σ_k c_k b_kᵀ/(z − z_k) + conj,  with z_k = e^{s_k/fs}.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import control
import numpy as np

from ..errors import ConfigError
from .linsolve import lstsq_tall

__all__ = ["ModalFactors", "rank_terms", "refine_factors", "factors_frf", "factors_ss"]


@dataclass(frozen=True)
class ModalFactors:
    """Rank-one terms sharing poles: term k uses pole ``mode[k]`` with output and input factors.

    ``cc`` (p, K) and ``bc`` (K, m) are complex (one state pair per term, its conjugate implied);
    ``cr`` (p, Kr) and ``br`` (Kr, m) are real terms on the real poles ``mode_r``; ``D`` is (p, m).
    ``bc1``, ``br1`` and ``D1``, where given, are the input factors' and D's slopes in a scheduling
    level ℓ (the factors at ℓ are ``bc + ℓ·bc1``, ...; :meth:`at_level`).
    """

    mode: np.ndarray
    cc: np.ndarray
    bc: np.ndarray
    mode_r: np.ndarray
    cr: np.ndarray
    br: np.ndarray
    D: np.ndarray
    bc1: np.ndarray | None = None
    br1: np.ndarray | None = None
    D1: np.ndarray | None = None

    @property
    def n_states(self) -> int:
        return 2 * int(self.mode.size) + int(self.mode_r.size)

    @property
    def has_slopes(self) -> bool:
        return self.bc1 is not None

    def at_level(self, level: float) -> "ModalFactors":
        """The factors at scheduling level ``level`` (themselves when they have no slopes)."""
        if not self.has_slopes:
            return self
        return ModalFactors(self.mode, self.cc, self.bc + level * self.bc1, self.mode_r, self.cr,
                            self.br + level * self.br1, self.D + level * self.D1)


def _bases(z, pc, pr):
    F = 1.0 / (z[:, None] - pc[None, :])
    Fc = 1.0 / (z[:, None] - np.conj(pc)[None, :])
    Fr = 1.0 / (z[:, None] - pr[None, :])
    return F, Fc, Fr


def rank_terms(z, G, poles_c, poles_r, budget: int) -> ModalFactors:
    """Full residues at the given poles, then the rank-one terms that matter most within ``budget`` states.

    ``poles_c`` are the upper-half-plane members of the complex pairs (z-plane), ``poles_r`` the real
    poles. Examples in :func:`factors_ss`.
    """
    nf, p, m = G.shape
    nk, nr = poles_c.size, poles_r.size
    F, Fc, Fr = _bases(z, poles_c, poles_r)
    M = np.column_stack([F + Fc, 1j * (F - Fc), Fr, np.ones(nf)])
    rhs = G.reshape(nf, -1)
    X = np.linalg.lstsq(np.vstack([M.real, M.imag]), np.vstack([rhs.real, rhs.imag]), rcond=None)[0]
    R = (X[:nk] + 1j * X[nk:2 * nk]).reshape(nk, p, m)
    Rr = X[2 * nk:2 * nk + nr].reshape(nr, p, m)
    cand = []  # (score, states, is_complex, pole index, output factor, input factor)
    for k in range(nk):
        U, s, Vh = np.linalg.svd(R[k])
        cand += [(s[r] / max(1.0 - abs(poles_c[k]), 1e-9), 2, True, k, U[:, r] * s[r], Vh[r]) for r in range(s.size)]
    for k in range(nr):
        U, s, Vh = np.linalg.svd(Rr[k])
        cand += [(s[r] / max(1.0 - abs(poles_r[k]), 1e-9), 1, False, k, (U[:, r] * s[r]).real, Vh[r].real)
                 for r in range(s.size)]
    cand.sort(key=lambda t: -t[0])
    used, cs, rs = 0, [], []
    for t in cand:
        if t[0] > 0 and used + t[1] <= budget:
            (cs if t[2] else rs).append(t)
            used += t[1]
    if not cs and not rs:
        raise ConfigError(f"a state budget of {budget} holds no mode", field="--states")
    return ModalFactors(np.array([t[3] for t in cs], int), np.array([t[4] for t in cs], complex).T.reshape(p, -1),
                        np.array([t[5] for t in cs], complex).reshape(-1, m), np.array([t[3] for t in rs], int),
                        np.array([t[4] for t in rs], float).T.reshape(p, -1),
                        np.array([t[5] for t in rs], float).reshape(-1, m), X[-1].reshape(p, m).copy())


def _design(bases, fac_c, fac_r, ndir):
    """Rows of the linear problem for one factor side: (Σ_blocks nf·ndir complex rows, 2K + Kr + ndir)."""
    rows = []
    for F, Fc, Fr in bases:
        for j in range(ndir):
            a = F * fac_c[None, :, j]
            ac = Fc * np.conj(fac_c[None, :, j])
            e = np.zeros((F.shape[0], ndir))
            e[:, j] = 1.0
            rows.append(np.hstack([a + ac, 1j * (a - ac), Fr * fac_r[None, :, j], e]))
    return np.vstack(rows)


def _solve(Mc, rhs):
    return lstsq_tall(np.vstack([Mc.real, Mc.imag]), np.vstack([rhs.real, rhs.imag]))


def refine_factors(blocks: Sequence[tuple], fac: ModalFactors, n_iter: int = 8,
                   levels: Sequence[float] | None = None) -> ModalFactors:
    """Alternating least squares on the factors over FRF blocks ``(z, G, poles_c, poles_r)``.

    Each block has its own poles (aligned with the pole indices that ``fac.mode``/``fac.mode_r`` refer
    to); the output factors are shared by all blocks. With ``levels`` (one scheduling level per block),
    the input factors and D are affine in the level (the result has slopes, :meth:`ModalFactors.at_level`);
    without, they are shared too.
    """
    sl = levels is not None
    lv = np.asarray(levels if sl else np.zeros(len(blocks)), float)
    K, Kr = fac.cc.shape[1], fac.cr.shape[1]
    p, m = fac.D.shape
    cur = fac if fac.has_slopes or not sl else ModalFactors(
        fac.mode, fac.cc, fac.bc, fac.mode_r, fac.cr, fac.br, fac.D, 0 * fac.bc, 0 * fac.br, 0 * fac.D)
    bases = [_bases(z, pc[fac.mode], pr[fac.mode_r]) for z, _, pc, pr in blocks]
    # right-hand sides: output i's row over (block, input j, f) and input j's column over (block, output i, f)
    rhs_out = np.vstack([G[:, :, j] for _, G, _, _ in blocks for j in range(m)])  # (Σ nf·m, p)
    rhs_in = np.vstack([G[:, i, :] for _, G, _, _ in blocks for i in range(p)])  # (Σ nf·p, m)
    n_c = 2 * K + Kr
    for _ in range(n_iter):
        rows = []
        for b, ell in zip(bases, lv):
            f = cur.at_level(ell)
            r = _design([b], f.bc, f.br, m)
            rows.append(np.hstack([r, ell * r[:, n_c:]]) if sl else r)
        X = _solve(np.vstack(rows), rhs_out)  # solves every output row at once
        cc, cr = (X[:K] + 1j * X[K:2 * K]).T, X[2 * K:n_c].T
        rows = []
        for b in bases:
            rows.append(_design([b], cc.T, cr.T, p))
        if sl:
            rows = [np.hstack([r, ell * r]) for r, ell in zip(rows, lv)]
        X = _solve(np.vstack(rows), rhs_in)
        n_x = n_c + p
        bc, br, D = X[:K] + 1j * X[K:2 * K], X[2 * K:n_c], X[n_c:n_x]
        if sl:
            X1 = X[n_x:]
            cur = ModalFactors(fac.mode, cc, bc, fac.mode_r, cr, br, D,
                               X1[:K] + 1j * X1[K:2 * K], X1[2 * K:n_c], X1[n_c:n_x])
        else:
            cur = ModalFactors(fac.mode, cc, bc, fac.mode_r, cr, br, D)
    return cur


def factors_frf(z, fac: ModalFactors, poles_c, poles_r) -> np.ndarray:
    """(nf, p, m) response of the factored model with the given pole sets."""
    F, Fc, Fr = _bases(z, poles_c[fac.mode], poles_r[fac.mode_r])
    G = np.einsum("fk,ik,kj->fij", F, fac.cc, fac.bc) + np.einsum("fk,ik,kj->fij", Fc, fac.cc.conj(), fac.bc.conj())
    if fac.mode_r.size:
        G = G + np.einsum("fk,ik,kj->fij", Fr, fac.cr, fac.br)
    return G + fac.D[None]


def factors_ss(fac: ModalFactors, poles_c, poles_r, dt: float) -> control.StateSpace:
    """Real discrete state space of the factored model: one 2×2 block per complex term, one state per real.

    Examples
    --------
    >>> fs = 1000.0
    >>> f = np.linspace(1, 450, 300)
    >>> z = np.exp(2j * np.pi * f / fs)
    >>> pc = np.array([0.95 * np.exp(0.6j)])
    >>> c, b = np.array([[1.0], [0.5j]]), np.array([[1.0, -2.0]])
    >>> G = (np.einsum("f,ik,kj->fij", 1 / (z - pc[0]), c, b) + np.einsum("f,ik,kj->fij", 1 / (z - pc[0].conj()),
    ...      c.conj(), b.conj()))
    >>> fac = refine_factors([(z, G, pc, np.zeros(0))], rank_terms(z, G, pc, np.zeros(0), 2))
    >>> sys = factors_ss(fac, pc, np.zeros(0), 1 / fs)
    >>> sys.nstates, bool(np.allclose(sys(z[10]), G[10]))
    (2, True)
    """
    pc, pr = poles_c[fac.mode], poles_r[fac.mode_r]
    K, Kr = pc.size, pr.size
    n = 2 * K + Kr
    p, m = fac.D.shape
    A, B, C = np.zeros((n, n)), np.zeros((n, m)), np.zeros((p, n))
    for k in range(K):
        s = slice(2 * k, 2 * k + 2)
        A[s, s] = [[pc[k].real, -pc[k].imag], [pc[k].imag, pc[k].real]]
        B[2 * k], B[2 * k + 1] = fac.bc[k].real, fac.bc[k].imag
        C[:, 2 * k], C[:, 2 * k + 1] = 2 * fac.cc[:, k].real, -2 * fac.cc[:, k].imag
    for k in range(Kr):
        A[2 * K + k, 2 * K + k] = pr[k]
        B[2 * K + k] = fac.br[k]
        C[:, 2 * K + k] = fac.cr[:, k]
    return control.ss(A, B, C, fac.D, dt)
