"""Joint output-error fit of the linear part and the Bouc-Wen hysteresis on every log at once.

The FRF of a small-amplitude log is not the linear part: the hysteresis still opens a little and
biases it by about β·Δu (a few percent), and the large-amplitude logs see the linear part only
through the hysteresis. Only a fit of the whole chain u → H → GL → y on all logs at once removes
both biases. It is done here by variable projection:

- GL in modal form, a sum of first-order terms a/(s + a) and second-order terms
  ω²/(s² + 2ζω s + ω²) and their derivatives, each with unit DC gain, times free output weights:
  every strictly proper stable SISO GL with distinct poles is one of these (no direct term: a
  free one would fit the fast dynamics the data barely see and jump with any input step);
- for given poles and Bouc-Wen parameters, the output is linear in the weights (and the direct
  term), so they are solved by linear least squares inside the residual; only the poles
  (log ω, log ζ) and the Bouc-Wen parameters are searched by Gauss-Newton;
- every model is simulated as the simulator does, under the logs' hold (:mod:`apt_design.sim.hold`), from rest;
  a band-limited input on the grid :data:`~apt_design.sim.hold.BL_OVERSAMPLE` times finer.

The Bouc-Wen scale ambiguity is fixed by the small-signal normalisation d + α = 1; β and γ are
searched at a reference level h_ref of the hysteresis state (β = β_r · h_ref^(1 − n)), so that the
exponent n moves without rescaling them.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from typing import Callable, Sequence

import control
import numpy as np
from scipy.optimize import least_squares

from ..io.logs import Log
from ..models.hysteresis import BoucWen
from ..sim.delay import delay_states
from ..sim.hold import BL_OVERSAMPLE, common_intersample, discretize_hold, fine_grid
from ..sim.predict import trend_basis
from .oe_weights import log_weights
from .oe_jacobian import block_states, fd_jacobian, fd_step, projector
from .oe_modal import Modal, modal_from_poles, modal_ss, modal_state_space

__all__ = ["Modal", "modal_from_poles", "modal_ss", "OEFit", "OEProblem", "fit_output_error", "JACOBIAN"]


@dataclass(frozen=True)
class OEFit:
    """Result of :func:`fit_output_error`: the linear part, the hysteresis and the fit's figures."""

    linear: control.StateSpace
    hysteresis: BoucWen | None
    modal: Modal
    cost: float
    cost_start: float
    rms_rel: tuple
    evaluations: int
    stopped_by_budget: bool
    x: np.ndarray = field(repr=False, default=None)
    c: np.ndarray = field(repr=False, default=None)
    problem: "OEProblem" = field(repr=False, default=None, compare=False)

    @property
    def delay(self) -> float:
        """The input delay (log samples) the fit held."""
        return 0.0 if self.problem is None else self.problem.delay

    @property
    def trends(self) -> list:
        """Per log, the fitted offset and drift: coefficients (units of y) of :func:`trend_basis`'s columns;
        empty lists without a trend."""
        k = self.modal.n_states
        if self.problem is None or self.problem.trend is None:
            return [[] for _ in range(len(self.problem.logs) if self.problem else 0)]
        q = self.problem.trend + 1
        return [list(map(float, self.c[k + q * i:k + q * (i + 1)])) for i in range(len(self.problem.logs))]


JACOBIAN = "varpro"
"""Default Jacobian of :func:`fit_output_error` (``benchmarks/identify_class.py --compare`` times the other)."""


class _Budget(Exception):
    pass


class OEProblem:
    """The residual of one output-error fit, with the best point seen (for the time budget)."""

    def __init__(self, logs, modal0: Modal, bw0: BoucWen | None, fit_n: bool, sigma=None, trend: int | None = None,
                 delay: float = 0.0):
        self.logs = list(logs)
        self.trend = trend
        self.delay = float(delay)  # the input delay, in log samples, held
        self.nr, self.np_ = len(modal0.reals), len(modal0.pairs)
        self.hyst = bw0 is not None
        self.fit_n = fit_n and self.hyst
        self.hold = common_intersample(self.logs)
        self.r = BL_OVERSAMPLE if self.hold == "bl" else 1  # fine-grid steps per log sample (fine_grid's)
        self.dt = 1.0 / self.logs[0].fs / self.r
        self.w = log_weights(self.logs, sigma)
        self.ys = np.concatenate([lg.y[:, 0] * w for lg, w in zip(self.logs, self.w)])
        self.u = [np.ascontiguousarray(lg.u[:, 0]) for lg in self.logs]
        self.T = None
        if trend is not None:  # each log's own offset and drift: columns non-zero on its rows only
            q, ends = trend + 1, np.cumsum([0] + [lg.n for lg in self.logs])
            self.T = np.zeros((int(ends[-1]), q * len(self.logs)))
            for i, (lg, w) in enumerate(zip(self.logs, self.w)):
                self.T[ends[i]:ends[i + 1], q * i:q * (i + 1)] = w * trend_basis(lg.n, trend)
        sizes = [1] * self.nr + [2] * self.np_
        self.sizes = np.array(sizes, np.int64)
        self.starts = np.cumsum([0] + sizes[:-1]).astype(np.int64)
        self.h_ref = 1.0
        if self.hyst:
            s = bw0.d + bw0.alpha  # rescale v so that d + α = 1
            bw0 = BoucWen(bw0.d / s, bw0.alpha / s, bw0.beta * s ** (bw0.n - 1), bw0.gamma * s ** (bw0.n - 1), bw0.n)
            self.h_ref = max(float(np.median([np.max(np.abs(bw0.h_path(u))) for u in self.u])), 1e-6)
        self.bw0 = bw0
        self.best = (np.inf, None)
        self._v_cache = (None, None)
        self._d_cache = (None, None)
        self._last = (None, None)

    def pack(self, m: Modal) -> np.ndarray:
        x = [np.log(a) for a in m.reals]
        for w, z in m.pairs:
            x += [np.log(w), np.log(max(z, 1e-5))]
        if self.hyst:
            b, n = self.bw0, self.bw0.n
            x += [b.alpha, b.beta * self.h_ref ** (n - 1), b.gamma * self.h_ref ** (n - 1)]
            if self.fit_n:
                x.append(n)
        return np.array(x)

    def unpack(self, x):
        k = self.nr + 2 * self.np_
        reals = tuple(np.exp(x[:self.nr]))
        pairs = tuple((float(np.exp(x[self.nr + 2 * i])), float(np.exp(x[self.nr + 2 * i + 1])))
                      for i in range(self.np_))
        bw = None
        if self.hyst:
            n = float(np.clip(x[k + 3], 0.3, 4.0)) if self.fit_n else self.bw0.n
            sc = self.h_ref ** (1 - n)
            a = float(min(x[k], 0.95))  # d = 1 - α stays positive
            bw = BoucWen(1 - a, a, float(x[k + 1] * sc), float(x[k + 2] * sc), n)
        return Modal(tuple(map(float, reals)), pairs), bw

    def bounds(self, f_lo: float):
        wlo, whi = np.log(2 * np.pi * f_lo / 3), np.log(2 * np.pi * 2 / self.dt)
        lo = [wlo] * self.nr + [wlo, np.log(1e-4)] * self.np_
        hi = [whi] * self.nr + [whi, np.log(5.0)] * self.np_
        if self.hyst:
            lo += [-5.0, -np.inf, -np.inf] + ([0.3] if self.fit_n else [])
            hi += [0.95, np.inf, np.inf] + ([4.0] if self.fit_n else [])
        return np.array(lo), np.array(hi)

    def _hysteresis_outputs(self, bw: BoucWen | None):
        # a finite-difference Jacobian moves one parameter at a time: keep the last paths
        key = None if bw is None else (bw.alpha, bw.beta, bw.gamma, bw.n)
        if self._v_cache[0] != key or self._v_cache[1] is None:
            with np.errstate(over="ignore", invalid="ignore"):
                vs = [bw.apply(u) if bw is not None else u for u in self.u]
                if self.r > 1:  # the linear part's input on the fine grid
                    vs = [np.ascontiguousarray(fine_grid(v[:, None], self.hold)[0][:, 0]) for v in vs]
            self._v_cache = (key, vs)
        return self._v_cache[1]

    def _discrete(self, m: Modal):
        if self._d_cache[0] != m:
            A, B = modal_state_space(m)
            d = discretize_hold(A, B, np.zeros((1, A.shape[0])), [[0.0]], self.dt, self.hold)
            self._d_cache = (m, (d.Ad, np.ascontiguousarray(d.Bd[:, 0]), d.G2[:, 0].copy()))
        return self._d_cache[1]

    def regressors(self, m: Modal, bw: BoucWen | None) -> np.ndarray:
        Phi = self.regressors_of(m, self._hysteresis_outputs(bw))
        return Phi if self.T is None else np.hstack([Phi, self.T])

    def regressors_of(self, m: Modal, vs, block: int | None = None) -> np.ndarray:
        """Weighted regressors of the hysteresis outputs ``vs`` (one per log; Φ is linear in them); with
        ``block``, only that block's columns, discretised on their own."""
        if block is None:
            (Ad, bd, g2), starts, sizes = self._discrete(m), self.starts, self.sizes
        else:
            i, k = int(self.starts[block]), int(self.sizes[block])
            A, B = modal_state_space(m)
            d = discretize_hold(A[i:i + k, i:i + k], B[i:i + k], np.zeros((1, k)), [[0.0]], self.dt, self.hold)
            Ad, bd, g2 = d.Ad, np.ascontiguousarray(d.Bd[:, 0]), d.G2[:, 0].copy()
            starts, sizes = np.zeros(1, np.int64), self.sizes[block:block + 1]
        # no direct term: a mirror does not move within the sample it is driven
        X = [block_states(Ad, bd, g2, v, w, starts, sizes) for v, w in zip(vs, self.w)]
        if self.delay:
            A, B = modal_state_space(m)
            if block is not None:
                A, B = A[i:i + k, i:i + k], B[i:i + k]
            X = [delay_states(x, w * v[:, None], A, B, self.dt, self.hold, self.delay * self.r)[0]
                 for x, v, w in zip(X, vs, self.w)]
        return np.vstack([x[::self.r] for x in X])

    def solve(self, x):
        m, bw = self.unpack(x)
        with np.errstate(over="ignore", invalid="ignore"):
            Phi = self.regressors(m, bw)
            ok = np.all(np.isfinite(Phi))
        if not ok:  # a diverging hysteresis: as bad as predicting nothing, tenfold
            self._last = (None, None)
            return m, bw, np.zeros(Phi.shape[1]), -10.0 * self.ys
        # normal equations on unit-norm columns (a handful of columns, ~1e5 rows)
        sc = np.maximum(np.sqrt(np.einsum("ij,ij->j", Phi, Phi)), 1e-300)
        Ps = Phi / sc
        c = np.linalg.lstsq(Ps.T @ Ps, Ps.T @ self.ys, rcond=1e-13)[0] / sc
        r = Phi @ c - self.ys
        self._last = (np.array(x, float).tobytes(), (Phi, m, bw, c, r))
        return m, bw, c, r

    def rms_per_log(self, r) -> tuple:
        """RMS of the residual ``r`` relative to each log's output standard deviation."""
        out, k = [], 0
        for lg, w in zip(self.logs, self.w):
            out.append(float(np.sqrt(np.mean((r[k:k + lg.n] / w) ** 2)) / max(np.std(lg.y[:, 0]), 1e-300)))
            k += lg.n
        return tuple(out)

    def jacobian(self, x, lo, hi) -> np.ndarray | None:
        """The residual's Jacobian at ``x`` (:mod:`~apt_design.identify.oe_jacobian`); None where the
        hysteresis diverges at ``x`` (no projection to build)."""
        x = np.array(x, float)
        if self._last[0] != x.tobytes():
            self.solve(x)
        if self._last[0] is None:
            return None
        Phi, m, bw, c, r = self._last[1]
        P = projector(Phi)
        p = Phi.shape[1]
        dc, dr = np.zeros((r.size, x.size)), np.zeros((p, x.size))  # ∂Φ·c and ∂Φᵀ·r per parameter
        vs, saved = self._hysteresis_outputs(bw), self._v_cache
        for b in range(self.starts.size):  # a pole: its block's columns only
            cols = slice(int(self.starts[b]), int(self.starts[b] + self.sizes[b]))
            base = self.regressors_of(m, vs, block=b)
            for j in range(cols.start, cols.stop):  # a block's parameters are its columns' indices
                h = fd_step(x, j, hi)
                xp = x.copy()
                xp[j] += h
                d = (self.regressors_of(self.unpack(xp)[0], vs, block=b) - base) / h
                dc[:, j], dr[cols, j] = d @ c[cols], d.T @ r
        k = m.n_states  # parameters past the poles' are Bouc-Wen's; the trend's columns move with none
        for j in range(k, x.size):  # a Bouc-Wen parameter: every state column, through v
            D = self._hysteresis_derivative(x, j, lo, hi, m, vs)
            if D is not None:
                dc[:, j], dr[:k, j] = D @ c[:k], D.T @ r
        self._v_cache = saved  # x's paths, for the next step's evaluations
        return P.columns(dc, dr)

    def _hysteresis_derivative(self, x, j, lo, hi, m, vs) -> np.ndarray | None:
        """∂Φ/∂θⱼ for a Bouc-Wen parameter, forward (backward where forward diverges); None where both do."""
        h0 = fd_step(x, j, hi)
        for h in (h0, -h0):
            if not lo[j] <= x[j] + h <= hi[j]:
                continue
            xp = x.copy()
            xp[j] += h
            with np.errstate(over="ignore", invalid="ignore"):
                dv = [(vp - v) / h for vp, v in zip(self._hysteresis_outputs(self.unpack(xp)[1]), vs)]
                if all(np.all(np.isfinite(d)) for d in dv):
                    return self.regressors_of(m, dv)
        return None


class _Run:
    """One fit's residual and Jacobian for ``least_squares``: the best point kept, the time budget enforced,
    progress said every 5 s."""

    def __init__(self, prob: OEProblem, lo, hi, time_budget: float, progress):
        self.prob, self.lo, self.hi, self.budget, self.progress = prob, lo, hi, time_budget, progress
        self.t0 = self.last = time.monotonic()
        self.n = 0

    def resid(self, x):
        if time.monotonic() - self.t0 > self.budget:
            raise _Budget
        r = self.prob.solve(x)[3]
        cost = float(r @ r)
        self.n += 1
        if cost < self.prob.best[0]:
            self.prob.best = (cost, np.array(x))
        if self.progress is not None and time.monotonic() - self.last > 5.0:
            self.last = time.monotonic()
            self.progress(f"output error: {self.n} evaluations, cost {self.prob.best[0]:.3e}")
        return r

    def jacobian(self, x):
        if time.monotonic() - self.t0 > self.budget:
            raise _Budget
        J = self.prob.jacobian(x, self.lo, self.hi)
        return J if J is not None else fd_jacobian(self.resid, np.array(x, float), self.resid(x), self.lo, self.hi)


def fit_output_error(logs: Sequence[Log], poles0, bw0: BoucWen | None = None, *, fit_n: bool = True,
                     f_lo: float = 1.0, max_nfev: int | None = None, ftol: float = 1e-6, time_budget: float = 60.0,
                     progress: Callable[[str], None] | None = None, jac: str | None = None, sigma=None,
                     trend: int | None = None, delay: float = 0.0) -> OEFit:
    """Output-error fit of GL (modal form, starting at ``poles0``) and Bouc-Wen (from ``bw0``) on SISO logs.

    Parameters
    ----------
    logs : sequence of Log
        SISO logs from rest, one sample rate; weighted by :func:`log_weights` (``sigma``).
    poles0 : array of complex
        Starting continuous poles of GL (stable).
    bw0 : BoucWen, optional
        Starting hysteresis; ``None`` fits a linear model.
    fit_n : bool
        Search the Bouc-Wen exponent n too.
    f_lo : float
        Lowest frequency (Hz) a pole may move to, a third of it.
    max_nfev, ftol : int, float
        Gauss-Newton stops (scipy's ``least_squares``); a relative cost change of 1e-6 moves the
        BIC of 1e5 samples by 0.1, far below any choice it makes.
    time_budget : float
        Seconds of wall time after which the best point so far is returned (``stopped_by_budget``).
    progress : callable, optional
        Called with a line at most every 5 s.
    jac : {"varpro", "2-point"}, optional
        Default :data:`JACOBIAN`: the variable-projection Jacobian built block by block (:mod:`.oe_jacobian`);
        ``"2-point"``, differences of the whole residual (its tested reference).
    sigma : array, optional
        Each log's residual level (units of y), e.g. :func:`residual_levels` of an earlier fit: the
        fit is then maximum likelihood for that noise; default, every log's relative error weighs the same.
    trend : int, optional
        Fit each log's output offset and drift with the dynamics, as Legendre polynomials of this degree
        over the log (:func:`apt_design.sim.predict.trend_basis`; 0: an offset); in :attr:`OEFit.trends`.
    delay : float
        The logs' input delay (log samples, :mod:`apt_design.sim.delay`), held: with every residue free the
        modal form's zeros take up a delay (held 0.3 samples off, noise-free logs are fitted to 4e-9),
        so the fit cannot find it; it is stated.

    Returns
    -------
    OEFit

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> from apt_design.sim import generate_fsm_log
    >>> m = paper_sim_fsm()
    >>> logs = [generate_fsm_log(m, "chirp", duration=0.5, amplitude=0.5, f0=5, f1=1000),
    ...         generate_fsm_log(m, "sine", duration=0.5, amplitude=50, freq=4)]
    >>> fit = fit_output_error(logs, np.linalg.eigvals(m.linear.A), m.hysteresis[0], fit_n=False)
    >>> fit.cost < 1e-10
    True
    """
    prob = OEProblem(logs, modal_from_poles(poles0), bw0, fit_n, sigma, trend, delay)
    lo, hi = prob.bounds(f_lo)
    x0 = np.clip(prob.pack(modal_from_poles(poles0)), lo + 1e-9, hi - 1e-9)
    run = _Run(prob, lo, hi, time_budget, progress)
    jac = jac or JACOBIAN
    if jac not in ("varpro", "2-point"):
        raise ValueError(f"jac {jac!r} is not 'varpro' or '2-point'")
    r0 = run.resid(x0)
    c0 = float(r0 @ r0)
    budget = False
    try:
        least_squares(run.resid, x0, jac=run.jacobian if jac == "varpro" else "2-point", bounds=(lo, hi),
                      method="trf", x_scale="jac", ftol=ftol, xtol=1e-8, max_nfev=max_nfev or 30 * x0.size)
    except _Budget:
        budget = True
    m, bw, c, r = prob.solve(prob.best[1])
    return OEFit(modal_ss(m, c, 0.0), bw, m, float(r @ r), c0, prob.rms_per_log(r), run.n, budget,
                 np.array(prob.best[1]), c, prob)
