"""The composite law's optimal step profile (apt_design.synth.step_profile), checked outside its programs."""

from __future__ import annotations

import control
import cvxpy as cp
import numpy as np
import pytest

from apt_design.errors import SynthesisError
from apt_design.models import paper_sim_fsm, paper_prototype_fsm
from apt_design.sim.fsm_class import draw_fsm
from apt_design.synth.step_profile import corner_plants, optimal_step_filter, reference_model

FS = 10_000.0


def _responses(prof, linear, n=600):
    """The feedforward's step w = F·1/k_dc and each corner plant's M·w, by python-control's simulation."""
    k_dc = float(np.real(complex(control.ss(linear)(0))))
    t = np.arange(n) / FS
    w = control.forced_response(prof.F, T=t, U=np.ones(n)).outputs / k_dc
    ys = [control.forced_response(reference_model(G, FS), T=t, U=w).outputs for G in corner_plants(linear, 0.01)]
    return w, ys


@pytest.mark.parametrize("linear", [paper_sim_fsm().linear, paper_prototype_fsm().linear, draw_fsm(5).model.linear,
                                    draw_fsm(8).model.linear], ids=["paper", "prototype", "class-5", "class-8"])
def test_the_profile_keeps_every_promise_on_every_corner_plant(linear):
    prof = optimal_step_filter(linear, FS, budget=1.2)
    w, ys = _responses(prof, linear)
    assert float(np.real(complex(prof.F(1)))) == pytest.approx(1.0, abs=1e-9)  # unit DC gain
    assert np.max(np.abs(w)) <= 1.2 * (1 + 1e-6)  # the budget
    assert len(ys) == prof.n_plants == 5
    tol = 1e-6
    for y in ys:
        assert np.max(y) <= 1.03 + tol  # overshoot
        assert np.max(np.abs(y[prof.settle_samples:] - 1.0)) <= 0.02 + tol  # settled from twice the reach
    y0 = ys[0]
    assert np.min(y0[prof.reach_samples:]) >= 0.9 - tol
    assert np.max(y0[:prof.reach_samples - prof.rise_samples + 1]) <= 0.1 + tol


def _cvxpy_feasible(linear, reach, rise, budget, length, H):
    """The same conditions written independently (full Toeplitz in cvxpy, the constant tail as constraints)."""
    k_dc = float(np.real(complex(control.ss(linear)(0))))
    w = cp.Variable(H)
    cons = [w[length:] == 1.0 / k_dc, cp.abs(w) <= budget]
    t = np.arange(H) / FS
    for i, G in enumerate(corner_plants(linear, 0.01)):
        h = control.impulse_response(reference_model(G, FS), T=t).outputs / FS  # python-control scales by 1/dt
        T = np.array([[h[k - j] if k >= j else 0.0 for j in range(H)] for k in range(H)])
        y = T @ w
        cons += [y <= 1.03, cp.abs(y[2 * reach:] - 1) <= 0.02]
        if i == 0:
            cons += [y[:reach - rise + 1] <= 0.1, y[reach:] >= 0.9]
    prob = cp.Problem(cp.Minimize(0), cons)
    prob.solve(solver="CLARABEL")
    return prob.status == "optimal"


def test_the_reach_and_rise_are_the_smallest_an_independent_program_allows():
    linear = paper_sim_fsm().linear
    prof = optimal_step_filter(linear, FS, budget=1.0)
    L = prof.F.nstates
    H = L + max(2 * L, 3 * 34)  # the module's horizon: the 300 Hz mode's period is 34 samples
    assert _cvxpy_feasible(linear, prof.reach_samples, prof.rise_samples, 1.0, L, H)
    assert not _cvxpy_feasible(linear, prof.reach_samples - 1, prof.reach_samples - 2, 1.0, L, H)
    assert not _cvxpy_feasible(linear, prof.reach_samples, prof.rise_samples - 1, 1.0, L, H)


def test_a_larger_budget_never_reaches_later_and_a_tiny_one_is_refused():
    linear = paper_sim_fsm().linear
    reach = [optimal_step_filter(linear, FS, budget=b).reach_samples for b in (0.6, 1.0, 2.0)]
    assert reach == sorted(reach, reverse=True) and reach[0] > reach[-1]
    with pytest.raises(SynthesisError, match="does not hold the step's final value"):
        optimal_step_filter(linear, FS, budget=0.045)  # 1/k_dc = 0.05
    with pytest.raises(SynthesisError, match="raise headroom or use shaping: filter"):
        optimal_step_filter(draw_fsm(7).model.linear, FS, budget=1.2)  # six modes from 143 Hz, ζ down to 0.01
    with pytest.raises(SynthesisError, match="not a positive number"):
        optimal_step_filter(linear, FS, budget=float("nan"))
