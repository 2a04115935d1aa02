"""The direct conic assembly of the H∞ LMIs (apt_design.synth.lmi_conic) against an independent build.

The reference here builds the Gahinet-Apkarian LMIs the textbook way, as cvxpy block matrices
(Gahinet & Apkarian 1994, eqs. (4.1)-(4.3); Scherer & Weiland, "Linear Matrix Inequalities in
Control", Sec. 4.2), and lets cvxpy canonicalize them. The fast path must give the same matrices
at any point, and the same optimum.
"""

import warnings

import control
import numpy as np
import pytest
import scipy.linalg
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.synth.hinf import hinf
from apt_design.synth.hinf_lmi import _rs_program, gamma_problem_cvxpy, lmi_gamma
from apt_design.synth.lmi_conic import LMIProgram, svec


def _problem(seed):
    """A random stabilisable generalized plant: n states, one or two of each signal, D22 = 0."""
    rng = np.random.default_rng(seed)
    n, nw, nz = int(rng.integers(2, 6)), int(rng.integers(1, 3)), int(rng.integers(1, 3))
    A = rng.standard_normal((n, n)) - 2.0 * np.eye(n)
    B = rng.standard_normal((n, nw + 1))
    C = rng.standard_normal((nz + 1, n))
    D = np.zeros((nz + 1, nw + 1))
    D[:nz, nw:] = 1.0  # D12 full column rank
    D[nz:, :nw] = 1.0  # D21 full row rank
    return control.ss(A, B, C, D)


def _blocks(P, R, S, g):
    """L1, L2 and the coupling at a point, from the block matrices written out as the papers do."""
    nw, nz = P.ninputs - 1, P.noutputs - 1
    A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
    B1, B2, C1, C2 = B[:, :nw], B[:, nw:], C[:nz], C[nz:]
    D11, D12, D21 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw]
    NR = scipy.linalg.null_space(np.hstack([B2.T, D12.T]))
    NS = scipy.linalg.null_space(np.hstack([C2, D21]))
    Iw, Iz, n = np.eye(nw), np.eye(nz), A.shape[0]
    M1 = np.block([[A @ R + R @ A.T, R @ C1.T, B1], [C1 @ R, -g * Iz, D11], [B1.T, D11.T, -g * Iw]])
    M2 = np.block([[A.T @ S + S @ A, S @ B1, C1.T], [B1.T @ S, -g * Iw, D11.T], [C1, D11, -g * Iz]])
    T1, T2 = scipy.linalg.block_diag(NR, Iw), scipy.linalg.block_diag(NS, Iz)
    return T1.T @ M1 @ T1, T2.T @ M2 @ T2, np.block([[R, np.eye(n)], [np.eye(n), S]])


def _program(P):
    return _rs_program(P, 1, 1)


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(0, 10_000))
def test_the_assembled_rows_are_the_block_matrices_at_any_point(seed, point):
    P = _problem(seed)
    lp, R, S, g = _program(P)
    rng = np.random.default_rng(point)
    n = P.nstates
    Rv, Sv = (lambda X: X + X.T)(rng.standard_normal((n, n))), (lambda X: X + X.T)(rng.standard_normal((n, n)))
    gv = float(rng.uniform(0.1, 10.0))
    got = lp.matrices({R: Rv, S: Sv, g: gv})
    L1, L2, Cpl = _blocks(P, Rv, Sv, gv)
    # the program states −L1 − εI ⪰ 0, −L2 − εI ⪰ 0, coupling ⪰ 0 (ε = 1e-9)
    for a, b in zip(got, (-L1 - 1e-9 * np.eye(len(L1)), -L2 - 1e-9 * np.eye(len(L2)), Cpl)):
        np.testing.assert_allclose(a, b, rtol=1e-12, atol=1e-12 * max(1.0, np.abs(b).max()))


@pytest.mark.parametrize("seed", range(8))
def test_the_optimum_is_cvxpys_and_the_verified_riccati_routes(seed):
    P = _problem(seed)
    prob, _, _, g = gamma_problem_cvxpy(P, 1, 1)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        prob.solve(solver="CLARABEL")
    lp, Rh, Sh, gh = _program(P)
    sol = lp.solve(minimize=gh)
    # one interior-point solve of the same program each: equal to the solver's accuracy ("inaccurate" at 1e-4)
    assert prob.status in ("optimal", "optimal_inaccurate") and sol.solved
    assert abs(sol.values[gh] - g.value) <= 1e-3 * g.value
    # the LMI route's optimum (rebalanced passes, re-checked by eigenvalues) against an independent method: the
    # Riccati route's verified closed-loop norm, within the cross-check's own gap (CROSS_CHECK_GAP = 5e-4)
    ric = hinf(P, 1, 1, "riccati")
    assert abs(lmi_gamma(P, 1, 1).gamma - ric.gamma) <= 5e-4 * ric.gamma


def test_svec_is_clarabels_scaled_triangle():
    # ⟨svec(X), svec(Y)⟩ = trace(X Y): the inner product Clarabel's PSD-triangle cone is self-dual under
    rng = np.random.default_rng(0)
    X, Y = (lambda M: M + M.T)(rng.standard_normal((5, 5))), (lambda M: M + M.T)(rng.standard_normal((5, 5)))
    assert abs(svec(X) @ svec(Y) - np.trace(X @ Y)) <= 1e-12 * np.abs(X).sum() * np.abs(Y).sum()


def test_an_infeasible_program_is_reported_not_solved():
    lp = LMIProgram()
    x = lp.scalar()
    lp.psd(-np.eye(1), scalars=[(x, np.zeros((1, 1)))])  # −1 ⪰ 0 whatever x
    sol = lp.solve(minimize=x)
    assert not sol.solved and sol.values[x] is None
