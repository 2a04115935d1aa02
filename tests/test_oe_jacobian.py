"""The output-error fit's block-by-block variable-projection Jacobian against independent computations.

References: central differences of the whole residual (step 1e-5, error O(h²)), scipy's own
forward differences (``jac="2-point"``, the previous default), numpy's pseudo-inverse for the projection,
and a plain Python loop for the compiled state recursion.
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.identify.oe_jacobian import block_states, fd_jacobian, projector
from apt_design.identify.output_error import OEProblem, fit_output_error, modal_from_poles
from apt_design.models import paper_sim_fsm
from apt_design.sim import generate_fsm_log
from apt_design.sim.fsm_class import draw_fsm, standard_logs


def _problem(seed, hysteresis=True, fit_n=True):
    d = draw_fsm(seed)
    logs = standard_logs(d).train
    poles = np.linalg.eigvals(d.model.linear.A)
    rng = np.random.default_rng(seed)
    prob = OEProblem(logs, modal_from_poles(poles), d.model.hysteresis[0] if hysteresis else None, fit_n)
    lo, hi = prob.bounds(1.0)
    x = prob.pack(modal_from_poles(poles)) + 0.02 * rng.standard_normal(len(prob.pack(modal_from_poles(poles))))
    return prob, np.clip(x, lo + 1e-6, hi - 1e-6), lo, hi


def _central(prob, x):
    J = np.empty((prob.ys.size, x.size))
    for j in range(x.size):
        h = 1e-5 * max(1.0, abs(x[j]))
        a, b = x.copy(), x.copy()
        a[j] += h
        b[j] -= h
        J[:, j] = (prob.solve(a)[3] - prob.solve(b)[3]) / (2 * h)
    return J


@pytest.mark.parametrize("seed,hysteresis", [(400, True), (401, True), (402, True), (403, False)])
def test_varpro_jacobian_matches_central_differences(seed, hysteresis):
    prob, x, lo, hi = _problem(seed, hysteresis)
    J = prob.jacobian(x, lo, hi)
    Jc = _central(prob, x)
    err = np.linalg.norm(J - Jc, axis=0) / np.linalg.norm(Jc, axis=0)
    assert err.max() < 1e-3, err
    # and at least as close as scipy's forward differences of the whole residual are, overall
    Jf = fd_jacobian(lambda z: prob.solve(z)[3], x, prob.solve(x)[3], lo, hi)
    assert np.linalg.norm(J - Jc) <= 2 * np.linalg.norm(Jf - Jc) + 1e-9 * np.linalg.norm(Jc)


def test_the_class_covers_both_exponents_in_these_seeds():
    # the parametrised seeds above must exercise the RK4 path (n != 1) and the exact one
    ns = {draw_fsm(s).model.hysteresis[0].n == 1 for s in (400, 401, 402)}
    assert ns == {True, False}


def test_both_jacobians_reach_the_same_fit():
    # Gauss-Newton with either Jacobian converges to the same optimum on the paper plant (noise-free logs)
    m = paper_sim_fsm()
    logs = [generate_fsm_log(m, "chirp", duration=0.5, amplitude=0.5, f0=5, f1=1000, noise=0.02, seed=1),
            generate_fsm_log(m, "sine", duration=0.5, amplitude=50, freq=4, noise=0.02, seed=2)]
    p0 = np.linalg.eigvals(m.linear.A) * 1.05
    fits = [fit_output_error(logs, p0, m.hysteresis[0], fit_n=False, jac=j) for j in ("varpro", "2-point")]
    assert fits[0].cost == pytest.approx(fits[1].cost, rel=1e-4)
    f = np.array([10.0, 100.0, 500.0])
    G = [np.array([complex(fit.linear(2j * np.pi * fi)) for fi in f]) for fit in fits]
    assert np.max(np.abs(G[0] / G[1] - 1)) < 1e-4
    with pytest.raises(ValueError, match="jac"):
        fit_output_error(logs, p0, m.hysteresis[0], jac="3-point")


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_projector_is_the_pseudo_inverse(seed):
    rng = np.random.default_rng(seed)
    N, p = 40, int(rng.integers(1, 6))
    Phi = rng.standard_normal((N, p)) * 10.0 ** rng.uniform(-3, 3, p)
    P = projector(Phi)
    a, q = rng.standard_normal((N, 2)), rng.standard_normal((p, 2))
    pinv = np.linalg.pinv(Phi)
    want = a - Phi @ (pinv @ a) - pinv.T @ q
    np.testing.assert_allclose(P.columns(a, q), want, rtol=1e-8, atol=1e-8 * np.abs(want).max())


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_block_states_match_a_plain_loop(seed):
    rng = np.random.default_rng(seed)
    sizes = rng.integers(1, 3, int(rng.integers(1, 4)))
    n = int(sizes.sum())
    starts = np.cumsum(np.r_[0, sizes[:-1]]).astype(np.int64)
    Ad = np.zeros((n, n))
    for i, k in zip(starts, sizes):
        Ad[i:i + k, i:i + k] = 0.5 * rng.standard_normal((k, k))
    bd, g2, v, w = rng.standard_normal(n), rng.standard_normal(n), rng.standard_normal(30), float(rng.uniform(0.1, 2))
    X = block_states(Ad, bd, g2, v, w, starts, sizes.astype(np.int64))
    xi, want = -g2 * v[0], []
    for vk in v:
        want.append(w * (xi + g2 * vk))
        xi = Ad @ xi + bd * vk
    np.testing.assert_allclose(X, np.array(want), rtol=1e-12, atol=1e-12)
