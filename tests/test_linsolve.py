"""The semi-normal tall least-squares solve of the alternating least squares, checked against the
reference it replaces: LAPACK's SVD solve (numpy.linalg.lstsq)."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.identify.linsolve import lstsq_tall


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000), n=st.integers(1, 60), log_cond=st.floats(0, 6), k=st.integers(1, 4))
def test_tall_solve_matches_lapack_svd_solve(seed, n, log_cond, k):
    rng = np.random.default_rng(seed)
    m = 10 * n + 20
    U, _ = np.linalg.qr(rng.standard_normal((m, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    A = (U * np.logspace(0, -log_cond, n)) @ V.T * rng.uniform(0.1, 10, n)[None]  # column scales too
    B = rng.standard_normal((m, k))
    X, Xr = lstsq_tall(A, B), np.linalg.lstsq(A, B, rcond=None)[0]
    cond = np.linalg.cond(A)
    assert np.linalg.norm(X - Xr) <= 1e-12 * cond * np.linalg.norm(Xr) + 1e-300
    # the residual is optimal to rounding (the quantity the fits use)
    assert np.linalg.norm(B - A @ X) <= np.linalg.norm(B - A @ Xr) * (1 + 1e-10)


@pytest.mark.parametrize("shape", [(400, 5), (30, 20)])
def test_tall_solve_falls_back_on_rank_deficiency_and_short_matrices(shape):
    rng = np.random.default_rng(2)
    A = rng.standard_normal(shape)
    A[:, -1] = A[:, 0]  # rank deficient: the minimum-norm solution, as lstsq's
    b = rng.standard_normal(shape[0])
    assert np.allclose(lstsq_tall(A, b), np.linalg.lstsq(A, b, rcond=None)[0], atol=1e-10)
