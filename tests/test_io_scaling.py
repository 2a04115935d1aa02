"""The signal and state scaling of the LMI route leaves the H∞ problem unchanged (properties)."""

import control
import numpy as np
from hypothesis import given, settings, strategies as st

from apt_design.analysis.norms import freq_response
from apt_design.synth.conditioning import lmi_conditionings
from apt_design.synth.io_scaling import controller_unscaled, io_scaled
from apt_design.synth.lft import lft_lower


def _plant(seed, decades):
    rng = np.random.default_rng(seed)
    n, nw, nz, nu, ny = 4, 2, 2, 1, 1
    s = 10.0 ** rng.uniform(-decades, decades, n)
    A = rng.standard_normal((n, n)) - 3 * np.eye(n)
    A, B, C = np.diag(s) @ A @ np.diag(1 / s), np.diag(s) @ rng.standard_normal((n, nw + nu)), \
        rng.standard_normal((nz + ny, n)) @ np.diag(1 / s)
    D = np.zeros((nz + ny, nw + nu))
    D[:nz, nw:] = rng.standard_normal((nz, nu))
    D[nz:, :nw] = rng.standard_normal((ny, nw))
    return control.ss(A, B, C, D), ny, nu


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 6.0))
def test_the_scaled_problem_has_the_same_closed_loops(seed, decades):
    P, ny, nu = _plant(seed, decades)
    s = io_scaled(P, ny, nu)
    Kt = control.ss([[-2.0]], [[0.7]], [[1.3]], [[0.2]])  # any controller of the scaled plant
    K = controller_unscaled(Kt, s.u_scale, s.y_scale)
    w = np.logspace(-2, 2, 40)
    F0 = freq_response(lft_lower(P, K, ny, nu), w)
    F1 = freq_response(lft_lower(s.P, Kt, ny, nu), w)
    assert np.allclose(F0, F1, rtol=1e-8, atol=1e-10 * np.abs(F0).max())


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.floats(0.0, 3.0))
def test_scaling_balances_the_entries(seed, decades):
    # the least-squares optimum is never worse than no scaling: Σ log²|entry| does not grow
    # (entries within 10⁷ of each other here, so the rounding filter keeps them all)
    P, ny, nu = _plant(seed, decades)

    def spread(Q):
        M = np.abs(np.block([[Q.A, Q.B], [Q.C, Q.D]]))
        return float(np.sum(np.log(M[M > 0]) ** 2))

    assert spread(io_scaled(P, ny, nu).P) <= spread(P) * (1 + 1e-9) + 1e-9


def test_the_first_lmi_conditioning_maps_its_controller_back():
    P, ny, nu = _plant(3, 4.0)
    cond = next(lmi_conditionings(P, ny, nu))
    Kt = control.ss([[-1.0]], [[1.0]], [[0.5]], [[0.1]])
    w = np.logspace(-1, 1, 10)
    # the conditioning's plant is time-normalised: its controller runs at s/w0
    F0 = freq_response(lft_lower(P, cond.controller(Kt), ny, nu), w)
    F1 = freq_response(lft_lower(cond.Ps, Kt, ny, nu), w / cond.w0)
    assert np.allclose(F0, F1, rtol=1e-7, atol=1e-10 * np.abs(F0).max())


def test_the_hessenberg_path_equals_the_lu_path_and_routes_by_work():
    # the fast peak-location path against the LU solve it stands in for, on a 40-state loop
    from apt_design.analysis.norms import ResponseEvaluator

    np.random.seed(7)  # control.rss draws from numpy's global generator
    ev = ResponseEvaluator(control.rss(40, 3, 2, strictly_proper=True))
    w = np.logspace(-2, 2, 200)
    assert np.allclose(ev.hessenberg_sigmas(w), ev.sigmas(w), rtol=1e-9, atol=0)
    assert np.array_equal(ev.fast_sigmas(w[:3]), ev.sigmas(w[:3]))  # a few frequencies: the LU path itself
