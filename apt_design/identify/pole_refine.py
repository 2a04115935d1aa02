"""Output-error refinement of a scheduled modal model's poles on its FRFs (variable projection).

A vector fit's poles come from a linearised (Sanathanan-Koerner) iteration: they minimise a weighted
equation error, not the error of the model itself, and on a dense, noisy MIMO FRF they stop short of
the output-error optimum. This module minimises the model's own FRF error over every level at once,

    Σ_ℓ Σ_f ‖G(z_f; ℓ) − Ĝ_ℓ(f)‖²_F,   G(z; ℓ) = D + Σ_k R_k/(z − p_k(ℓ)) + conj,
    p_k(ℓ) = exp((s_k0 + c_k ℓ)/fs),

with the residues R_k (full p×m, shared by the levels or affine in the level) and D eliminated by
linear least squares at every step (Golub & Pereyra's variable projection, Kaufman's Jacobian): the
Levenberg-Marquardt search runs over the poles' schedule only (four real numbers per complex mode,
two per real one). Each residue and D solve is one QR of the basis, shared by the p·m elements; a
pole moves only its own columns, so its Jacobian column is two rank-one products, projected once.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np
from scipy.optimize import least_squares

from ..errors import ConfigError

__all__ = ["PoleFit", "refine_schedule", "ScheduleProblem", "modal_basis"]


@dataclass(frozen=True)
class PoleFit:
    """Refined schedule: ``s0`` and ``c`` as :func:`.scheduled.schedule_poles` returns them."""

    s0: np.ndarray
    c: np.ndarray
    rel_error: float  # relative FRF error over every level, after
    rel_error_start: float  # the same, before
    n_eval: int


def modal_basis(z, p, real):
    """Columns per mode: complex modes (a, b) with a = g + ḡ, b = j(g − ḡ); real modes one column."""
    g = 1.0 / (z[:, None] - p[None, :])
    gc = 1.0 / (z[:, None] - np.conj(p)[None, :])
    cols = []
    for k in range(p.size):
        cols.append(g[:, k] if real[k] else g[:, k] + gc[:, k])
        if not real[k]:
            cols.append(1j * (g[:, k] - gc[:, k]))
    return np.column_stack(cols + [np.ones(z.size)]), g, gc


class ScheduleProblem:
    """Residual and Kaufman Jacobian in the parameters θ = (σ_lo, ω_lo, σ_hi, ω_hi) per mode: the
    continuous pole at the lowest and the highest level, linear in the level between them."""

    def __init__(self, blocks, real, moving, fs, weight, level_residues):
        self.blocks, self.real, self.moving, self.fs = blocks, real, moving, fs
        self.weight, self.level_residues = weight, level_residues
        lvs = [b[2] for b in blocks]
        self.lo, self.hi = min(lvs), max(lvs)
        self.ci = np.cumsum([0] + [1 if r else 2 for r in real])[:-1]
        self.n_eval = 0
        self._last = (None, None)

    def t_of(self, lv):
        return 0.0 if self.hi == self.lo else (lv - self.lo) / (self.hi - self.lo)

    def poles(self, theta, lv):
        nm = self.real.size
        s_lo = theta[:nm] + 1j * theta[nm:2 * nm]
        s_hi = theta[2 * nm:3 * nm] + 1j * theta[3 * nm:]
        t = self.t_of(lv)
        s = np.where(self.moving, (1 - t) * s_lo + t * s_hi, s_lo)
        return np.exp(np.minimum(s.real, 0.5 * self.fs) / self.fs + 1j * s.imag / self.fs)  # trial steps may overshoot

    def solve(self, theta):
        """The residue solve at θ; the last one is kept (the search asks for the Jacobian at the point it
        has just evaluated)."""
        key = theta.tobytes()
        if self._last[0] == key:
            return self._last[1]
        self._last = (key, self._solve(theta))
        return self._last[1]

    def _solve(self, theta):
        rows, rhs, parts = [], [], []
        for (z, G, lv), w in zip(self.blocks, self.weight):
            p = self.poles(theta, lv)
            Phi, g, gc = modal_basis(z, p, self.real)
            if self.level_residues:
                Phi = np.hstack([Phi, lv * Phi])
            Y = G.reshape(z.size, -1)
            rows.append(np.vstack([(Phi * w[:, None]).real, (Phi * w[:, None]).imag]))
            rhs.append(np.vstack([(Y * w[:, None]).real, (Y * w[:, None]).imag]))
            parts.append((p, g, gc, w, lv))
        M, B = np.vstack(rows), np.vstack(rhs)
        if not np.all(np.isfinite(M)):
            raise np.linalg.LinAlgError("non-finite basis")
        Q, R = np.linalg.qr(M)
        X = np.linalg.lstsq(R, Q.T @ B, rcond=None)[0]  # colliding poles leave R singular
        return M, B, Q, X, parts

    def residual(self, theta):
        """The residual at θ; a trial point where the solve breaks down (a pole on a data line, a step
        to non-finite θ) gets a residual far above any other, so the search rejects it."""
        self.n_eval += 1
        n = sum(G.size for _, G, _ in self.blocks) * 2
        if not np.all(np.isfinite(theta)):
            return np.full(n, 1e100 / np.sqrt(n))
        try:
            M, B, Q, X, _ = self.solve(theta)
        except np.linalg.LinAlgError:
            return np.full(n, 1e100 / np.sqrt(n))
        r = (B - M @ X).ravel()
        return r if np.all(np.isfinite(r)) else np.full(n, 1e100 / np.sqrt(n))

    def jacobian(self, theta):
        """∂residual/∂θ (rows·p·m, 4·modes), projected on the residues' complement in one product."""
        V = self._projected(theta)
        return np.negative(V, out=V)

    def _projected(self, theta):
        M, B, Q, X, parts = self.solve(theta)
        nm, pm = self.real.size, X.shape[1]
        n_lin = X.shape[0] // 2 if self.level_residues else X.shape[0]
        V = np.empty((M.shape[0], pm, 2, 2, nm))  # (rows, pm, side, σ/ω, mode)
        row = 0
        for p, g, gc, w, lv in parts:
            Xl = X[:n_lin] + lv * X[n_lin:] if self.level_residues else X
            r = Xl[self.ci] + 1j * np.where(self.real[:, None], 0.0, Xl[np.minimum(self.ci + 1, n_lin - 1)])
            dT = (g ** 2 * p / self.fs)[:, :, None] * r[None] * w[:, None, None]  # ∂(r g)/∂s
            dTc = np.where(self.real[None, :, None], 0.0,
                           (gc ** 2 * np.conj(p) / self.fs)[:, :, None] * np.conj(r)[None] * w[:, None, None])
            t = self.t_of(lv)
            sides = np.stack([np.where(self.moving, 1 - t, 1.0), np.where(self.moving, t, 0.0)])  # (2, nm)
            nf = dT.shape[0]
            D = np.stack([dT + dTc, 1j * (dT - dTc)]).transpose(1, 3, 0, 2)  # (f, pm, σ/ω, mode): ∂/∂σ, ∂/∂ω
            D = D[:, :, None] * sides[None, None, :, None, :]  # (f, pm, side, σ/ω, mode)
            V[row:row + nf], V[row + nf:row + 2 * nf] = D.real, D.imag
            row += 2 * nf
        V = V.reshape(M.shape[0], -1)
        V -= Q @ (Q.T @ V)
        return V.reshape(-1, 4 * nm)


def refine_schedule(blocks: Sequence[tuple], s0: np.ndarray, c: np.ndarray, fs: float, *,
                    moving: np.ndarray | None = None, weights: Sequence[np.ndarray] | None = None,
                    max_nfev: int = 30, level_residues: bool = False, method: str = "lm",
                    say: Callable[[str], None] | None = None, sigma_min: float | None = None,
                    ftol: float = 1e-8) -> PoleFit:
    """Refine the pole schedule ``s0 + c·ℓ`` by output error on FRFs at several levels.

    With ``sigma_min``, every pole stays stable (σ ≤ −``sigma_min`` rad/s) at every level from the
    lowest to the highest: the damping is searched as σ = −σ_min − e^ρ. Without, the search is free
    (an FRF fit may place a pole outside the unit circle, an anticausal term on the data's lines).

    Parameters
    ----------
    blocks : sequence of (z, G, level)
        Per level: unit-circle points ``exp(2jπf/fs)``, the FRF (nf, p, m) and the level ℓ.
    s0, c : ndarray
        Continuous poles at level 0 (upper half-plane or real) and their sensitivity to the level.
    moving : ndarray of bool, optional
        Modes whose pole moves with the level (default: ``c != 0``).
    weights : sequence of ndarray (nf,), optional
        Per-line weights per level (default uniform: the periodic time-domain error's).
    level_residues : bool
        Residues and D affine in the level (else shared by every level).
    method : str
        "lm": MINPACK's Levenberg-Marquardt on the compressed problem (see ``_search``); "lm-full": the same
        on the whole Jacobian (a QR of rows × parameters at every iteration, about twice the time);
        "trf": :func:`scipy.optimize.least_squares`'s trust-region reflective.
    say : callable, optional
        Progress every third evaluation (about every 5 s at CubeSpec's size).
    sigma_min : float, optional
        Least damping (rad/s) of any pole (none: unconstrained).
    ftol : float
        The search stops once an iteration lowers the squared error by less than this fraction (MINPACK's
        ``ftol``; 1e-3 is 0.05 % of the error).

    Examples
    --------
    >>> fs = 1000.0
    >>> f = np.linspace(5, 450, 300); z = np.exp(2j * np.pi * f / fs)
    >>> s = np.array([-30 + 2j * np.pi * 120])
    >>> p = np.exp(s / fs)
    >>> G = (2 / (z - p) + 2 / (z - p.conj()))[:, None, None]
    >>> fit = refine_schedule([(z, G, 0.0)], s * 1.05, np.zeros(1), fs)
    >>> bool(abs(fit.s0[0] - s[0]) < 1e-6 * abs(s[0])), fit.rel_error < 1e-9
    (True, True)
    """
    if method not in ("lm", "lm-full", "trf"):
        raise ConfigError(f"unknown method {method!r}: lm, lm-full or trf", field="method")
    s0, c = np.asarray(s0, complex), np.asarray(c, complex)
    real = np.abs(s0.imag) <= 1e-10
    moving = (np.abs(c) > 0) if moving is None else np.asarray(moving, bool)
    weights = [np.ones(b[0].size) for b in blocks] if weights is None else list(weights)
    pb = ScheduleProblem(list(blocks), real, moving, fs, weights, level_residues)
    s_lo, s_hi = s0 + c * pb.lo, s0 + c * pb.hi
    theta0 = np.concatenate([s_lo.real, s_lo.imag, s_hi.real, s_hi.imag])
    free = np.concatenate([np.ones(real.size, bool), ~real, moving, moving & ~real])
    tot = np.sqrt(sum(np.sum(np.abs(G * w[:, None, None]) ** 2) for (_, G, _), w in zip(blocks, weights)))
    r0 = pb.residual(theta0)
    nm = real.size
    # σ = −σ_min − e^ρ, ρ at most where |z| = 1e-3 (a pole at the origin is a delay term: no further damping)
    damp = np.concatenate([np.ones(nm, bool), np.zeros(nm, bool)] * 2)[free] & (sigma_min is not None)
    sigma_min = 1.0 if sigma_min is None else sigma_min
    rho_max = np.log(fs * np.log(1e3))

    def full(x):
        th = theta0.copy()
        th[free] = np.where(damp, -sigma_min - np.exp(np.minimum(x, rho_max)), x)
        return th

    def dfull(x):  # ∂θ[free]/∂x, diagonal
        return np.where(damp, -np.exp(np.minimum(x, rho_max)) * (x < rho_max), 1.0)

    x0 = np.where(damp, np.log(np.clip(-sigma_min - theta0[free], 1e-3 * sigma_min, np.exp(rho_max))), theta0[free])
    scale = np.where(damp, 1.0, np.maximum(np.abs(np.concatenate([s_lo, s_lo, s_hi, s_hi]))[free], 1.0))
    if not np.allclose(full(x0), theta0):
        r0 = pb.residual(full(x0))  # a start pole at σ > −σ_min moved onto the stable side
    x, r = _search(pb, full, dfull, free, x0, scale, method, (max_nfev, ftol), say, tot)
    s0n, cn = _schedule_of(full(x), real, moving, pb.lo, pb.hi)
    return PoleFit(s0n, cn, float(np.linalg.norm(r) / tot), float(np.linalg.norm(r0) / tot), pb.n_eval)


def _search(pb, full, dfull, free, x0, scale, method, limits, say, tot):
    """The search over the free parameters x (θ = full(x)): the refined x and its residual.

    With ``method="lm"`` MINPACK works on an equivalent problem of n + 1 rows, (J̃, r̃) with
    ‖J̃δ + r̃‖ = ‖Jδ + r‖ for every step δ (:func:`_compress`): its steps are those on the whole Jacobian,
    its own (unblocked) QR is of an (n + 1) × n matrix, and the tall factorization is LAPACK's blocked one.
    ``limits`` is ``(max_nfev, ftol)``.
    """
    max_nfev, ftol = limits

    def fun(x):
        r = pb.residual(full(x))
        if say and pb.n_eval % 3 == 0:
            say(f"  pole refinement: evaluation {pb.n_eval} of at most {max_nfev}, "
                f"relative FRF error {np.linalg.norm(r) / tot:.4%}")
        return r

    if method == "lm-full" or method == "trf":
        def jac(x):
            J, d = pb.jacobian(full(x))[:, free], dfull(x)
            return J if np.all(d == 1.0) else J * d[None, :]

        sol = least_squares(fun, x0, jac=jac, method="lm" if method == "lm-full" else method, x_scale=scale,
                            max_nfev=max_nfev, ftol=ftol)
        return sol.x, sol.fun
    last = {}

    def compressed(x):
        if last.get("key") != x.tobytes():
            r = fun(x)
            try:
                J = pb.jacobian(full(x))[:, free] * dfull(x)[None, :]
            except np.linalg.LinAlgError:  # a rejected trial point (see ScheduleProblem.residual): no step from it
                J = np.zeros((r.size, x.size))
            last.update(key=x.tobytes(), r=r, c=_compress(J, r))
        return last["c"]

    sol = least_squares(lambda x: compressed(x)[0], x0, jac=lambda x: compressed(x)[1], method="lm",
                        x_scale=scale, max_nfev=max_nfev, ftol=ftol)
    compressed(sol.x)
    return sol.x, last["r"]


def _compress(J, r):
    """(r̃, J̃) of n + 1 rows with ‖J̃δ + r̃‖ = ‖Jδ + r‖ for every δ: the R factor of [J | r].

    R comes from the Cholesky factor of the column-equilibrated Gram matrix of [J | r] (one blocked
    product; the equilibrated Jacobian of a pole schedule is well conditioned (on CubeSpec's, a few tens),
    so this is accurate to about cond²·ε), zero columns (a parameter the residual does not see) left
    zero; where the factor is poorly conditioned, R comes from LAPACK's QR.
    """
    n = J.shape[1]
    G = np.empty((n + 1, n + 1))
    G[:n, :n] = J.T @ J
    G[:n, n] = G[n, :n] = J.T @ r
    G[n, n] = r @ r
    d = np.sqrt(np.diag(G))
    cols = np.flatnonzero(d > 1e-150 + 1e-13 * d.max())
    R = np.zeros((n + 1, n + 1))
    try:
        L = np.linalg.cholesky(G[np.ix_(cols, cols)] / np.outer(d[cols], d[cols]))
        ok = np.diag(L).min() > 1e-5 * np.diag(L).max()
    except np.linalg.LinAlgError:
        ok = False
    if ok:
        R[:cols.size, cols] = L.T * d[cols][None, :]
    else:
        R = np.linalg.qr(np.column_stack([J, r]), mode="r")
    return R[:, -1], R[:, :-1]


def _schedule_of(th, real, moving, lo: float, hi: float):
    """(s0, c) of the poles θ = (σ_lo, ω_lo, σ_hi, ω_hi) at the lowest and the highest level."""
    nm = real.size
    s_lo, s_hi = th[:nm] + 1j * th[nm:2 * nm], th[2 * nm:3 * nm] + 1j * th[3 * nm:]
    cn = np.where(moving, (s_hi - s_lo) / (hi - lo), 0.0) if hi > lo else np.zeros(nm, complex)
    s0n = s_lo - cn * lo
    return np.where(real, s0n.real, s0n), np.where(real, cn.real, cn)
