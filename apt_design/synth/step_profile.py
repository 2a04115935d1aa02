"""The composite law's step profile: the feedforward filter F as the fastest robust step a voltage budget allows.

A step of the reference enters the composite law's feedforward as w = F·step, and the model says the mirror
then moves as M·w/k_dc (M = z⁻¹·GL_zoh, :func:`reference_model`). :func:`optimal_step_filter` chooses F's step
response, sample by sample, by linear programs (HiGHS; the final QP Clarabel), on the model *and* the plants at the
corners of the identification's error (DC gain and every mode's frequency ±``lin_err``):

- every plant's step stays below 1 + ``overshoot`` and is within ±2 % from twice the reach time on;
- the feedforward's hysteresis output stays within ±``budget`` per µrad of step;
- the smallest reach time (first sample from which the model's step stays ≥ 90 %), then the shortest
  10–90 % rise at that reach time;
- among those profiles, the smoothest one (least squared sample-to-sample change).

F is the finite impulse response whose step response is that profile (``length`` samples, constant after).
A budget too small for any profile within half the length is refused with a remedy. The recursive filter
of :func:`apt_design.synth.composite.feedforward_filter` is the alternative (``shaping: filter``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import clarabel
import numpy as np
import scipy.sparse as sp
from scipy.optimize import linprog

from ..errors import SynthesisError

__all__ = ["StepProfile", "optimal_step_filter", "reference_model", "corner_plants"]

_SETTLE_BAND = 0.02


@dataclass(frozen=True)
class StepProfile:
    """F (discrete FIR, unit DC gain) and the figures of its design, in samples of ``dt``."""

    F: control.StateSpace
    reach_samples: int
    rise_samples: int
    settle_samples: int
    budget: float
    n_plants: int


def reference_model(linear, fs: float) -> control.StateSpace:
    """M(z) = z⁻¹·GL_zoh(z): the measured angle a hysteresis output produces one sample after it is computed.

    ``linear`` is GL or an :class:`apt_design.models.fsm.FSMModel` (its ``linear``).

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> M = reference_model(paper_sim_fsm().linear, 10_000.0)
    >>> M.dt, M.nstates == control.ss(paper_sim_fsm().linear).nstates + 1
    (0.0001, True)
    """
    Gd = control.c2d(control.ss(getattr(linear, "linear", linear)), 1.0 / fs, "zoh")
    delay = control.ss(control.tf([1.0], [1.0, 0.0], 1.0 / fs))
    return control.series(delay, Gd)


def corner_plants(linear, lin_err: float) -> list:
    """GL and the four corners of DC gain × every mode's frequency scaled by 1 ± ``lin_err``."""
    G = control.ss(linear)
    out = [G]
    for f in (1 - lin_err, 1 + lin_err):
        for g in (1 - lin_err, 1 + lin_err):
            out.append(control.ss(np.asarray(G.A) * f, np.asarray(G.B) * f, G.C, G.D) * g)
    return out if lin_err > 0 else out[:1]


def _slowest_period(linear, fs: float) -> int:
    """Samples in one period of GL's slowest resonance (0 without one)."""
    w = [abs(p) for p in control.poles(control.ss(linear)) if abs(p.imag) > 1e-9 * abs(p)]
    return int(math.ceil(2 * math.pi / min(w) * fs)) if w else 0


def _pulse(M, n: int) -> np.ndarray:
    A, B, C, D = (np.asarray(x, float) for x in (M.A, M.B, M.C, M.D))
    h = np.empty(n)
    x = B[:, 0].copy()
    h[0] = D[0, 0]
    for k in range(1, n):
        h[k] = C[0] @ x
        x = A @ x
    return h


class _Program:
    """The profile's linear program on the ``length`` free samples of w (w = 1/k_dc after them), for a given
    reach and rise (samples); solved by Clarabel directly (the rows are dense Toeplitz blocks)."""

    def __init__(self, pulses, length: int, budget: float, overshoot: float, k_dc: float):
        H, L = pulses[0].size, length
        self.T, self.c = [], []
        for h in pulses:
            T = np.zeros((H, L))
            for j in range(L):
                T[j:, j] = h[:H - j]
            tail = np.zeros(H)
            tail[L:] = np.cumsum(h[:H - L]) / k_dc  # the constant w after the free samples
            self.T.append(T)
            self.c.append(tail)
        D = np.eye(L) - np.eye(L, k=-1)  # w[k] - w[k-1], w[-1] = 0; and w after L
        D = np.vstack([D, -np.eye(1, L, L - 1)])
        d = np.zeros(L + 1)
        d[-1] = -1.0 / k_dc
        self.P = sp.triu(sp.csc_matrix(2.0 * D.T @ D), format="csc")
        self.q = -2.0 * D.T @ d
        self.L, self.H, self.budget, self.overshoot = L, H, budget, overshoot

    def _rows(self, reach: int, rise: int):
        A, b = [np.eye(self.L), -np.eye(self.L)], [np.full(self.L, self.budget)] * 2
        ks = 2 * reach
        for i, (T, c) in enumerate(zip(self.T, self.c)):
            A += [T, T[ks:], -T[ks:]]
            b += [1 + self.overshoot - c, 1 + _SETTLE_BAND - c[ks:], -(1 - _SETTLE_BAND) + c[ks:]]
            if i == 0:
                k10 = reach - rise + 1
                A += [T[:k10], -T[reach:]]
                b += [0.1 - c[:k10], -0.9 + c[reach:]]
        return np.vstack(A), np.concatenate(b)

    def feasible(self, reach: int, rise: int) -> bool:
        """Whether a profile exists (HiGHS on the rows alone: the searches need no objective)."""
        A, b = self._rows(reach, rise)

        def lp(Ar, br):
            res = linprog(np.zeros(self.L), A_ub=Ar, b_ub=br, bounds=(None, None), method="highs")
            return res.x if res.status == 0 else None
        return _with_rows_as_needed(lp, A, b) is not None

    def solve(self, reach: int, rise: int):
        """The smoothest profile (Clarabel), or None."""
        A, b = self._rows(reach, rise)
        settings = clarabel.DefaultSettings()
        settings.verbose = False

        def qp(Ar, br):
            sol = clarabel.DefaultSolver(self.P, self.q, sp.csc_matrix(Ar), br,
                                         [clarabel.NonnegativeConeT(Ar.shape[0])], settings).solve()
            return np.asarray(sol.x, float) if str(sol.status) == "Solved" else None
        return _with_rows_as_needed(qp, A, b)


def _with_rows_as_needed(solve, A, b, stride: int = 8, tol: float = 1e-7):
    """``solve(A[S], b[S])`` on a growing subset S of the rows until its point keeps every row (to ``tol``).

    The responses' rows are dense and smooth in time, so every ``stride``-th row (and the budget's) holds
    nearly all the information; the violated rows are added until none is left. The answer is that of the
    full program: a subset that is infeasible proves the whole infeasible, and a point returned keeps every row
    (for the strictly convex QP it is the unique optimum, as the rows left out are inactive there).
    """
    keep = np.zeros(A.shape[0], bool)
    keep[::stride] = True
    keep[:2 * A.shape[1]] = True  # the budget's box rows come first
    while True:
        x = solve(A[keep], b[keep])
        if x is None:
            return None
        violated = A @ x - b > tol
        if not violated.any():
            return x
        if not (violated & ~keep).any():  # the solver's own rows missed by more than tol: not a point to trust
            return None
        keep |= violated


def _smallest(feasible, lo: int, hi: int):
    """The smallest k in [lo, hi] with feasible(k) (feasibility monotone in k), or None."""
    if not feasible(hi):
        return None
    while lo < hi:
        mid = (lo + hi) // 2
        lo, hi = (lo, mid) if feasible(mid) else (mid + 1, hi)
    return hi


def optimal_step_filter(linear, fs: float, *, budget: float, overshoot: float = 0.03, lin_err: float = 0.01,
                        length_s: float = 4e-3) -> StepProfile:
    """F whose step is the fastest robust step of the module's programs; ``budget`` is the largest
    hysteresis output per µrad of step.

    F has ``length_s`` of samples, or one period of GL's slowest resonance if longer (at most 10 ms); the
    programs check the responses over that and three such periods (or twice the length) after it.

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> p = optimal_step_filter(paper_sim_fsm().linear, 10_000.0, budget=1.0)
    >>> p.reach_samples <= 12, round(float(np.real(complex(p.F(1)))), 9)
    (True, 1.0)
    """
    if not (budget > 0 and math.isfinite(budget)):
        raise SynthesisError(f"step budget {budget!r} is not a positive number")
    k_dc = float(np.real(complex(control.ss(linear)(0))))
    if budget < 1.0 / abs(k_dc):
        raise SynthesisError(f"step budget {budget:.4g} per µrad does not hold the step's final value "
                             f"(1/k_dc = {1 / abs(k_dc):.4g}): raise headroom")
    period = _slowest_period(linear, fs)
    length = min(max(4, int(round(length_s * fs)), period), int(0.01 * fs))
    plants = corner_plants(linear, lin_err)
    H = length + max(2 * length, 3 * period)  # the residual ring's envelope only decays after that
    prog = _Program([_pulse(reference_model(G, fs), H) for G in plants], length, budget, overshoot, k_dc)
    top = length // 2
    reach = _smallest(lambda r: prog.feasible(r, r - 1), 2, top)
    if reach is None:
        raise SynthesisError(f"no step profile reaches 90 % within {top / fs * 1e3:.1f} ms with a budget of "
                             f"{budget:.3g} per µrad and ≤ {100 * overshoot:g} % overshoot on the model's error "
                             "corners: raise headroom or use shaping: filter")
    rise = _smallest(lambda n: prog.feasible(reach, n), 1, reach - 1)
    w = prog.solve(reach, rise)
    while w is None and rise < reach - 1:  # at the fastest rise the set can be a sliver an interior point misses
        rise += 1
        w = prog.solve(reach, rise)
    if w is None:
        raise SynthesisError(f"the step profile's program (reach {reach}, rise {rise} samples) is feasible but "
                             "Clarabel did not solve it: use shaping: filter")
    s = k_dc * np.r_[np.asarray(w, float), 1.0 / k_dc]
    f = np.diff(np.r_[0.0, s])
    # the FIR as a delay line (x holds the last ``length`` inputs): exact, and F(1) = Σf = 1
    F = control.ss(np.eye(length, k=-1), np.eye(length, 1), f[None, 1:], f[:1, None], 1.0 / fs)
    return StepProfile(F, reach, rise, 2 * reach, float(budget), len(plants))
