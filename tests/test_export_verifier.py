"""The export's discretization check, itself checked: on a controller designed in discrete time whose continuous
image is badly graded (the bilinear pre-images of poles near z = ±1 span 10⁻² to 10¹¹ rad/s, as the CubeSpec μ
controller's did), the error it reports must be the one a 30-digit evaluation (mpmath) gives. python-control's
evaluation of the same continuous system errs by percents there, which refused a correct export."""

from __future__ import annotations

import control
import mpmath as mp
import numpy as np
import pytest

from apt_design.export.discretize import discrete_frequency_error, discretize

FS = 6400.0


def _graded_controller(seed: int) -> control.StateSpace:
    """The continuous (inverse bilinear) image of a stable discrete 2×2 controller with poles at z ≈ −1
    (huge continuous poles) and z ≈ 1 (near-integrators), plus ordinary ones."""
    rng = np.random.default_rng(seed)
    zp = np.concatenate([[-1 + 10 ** rng.uniform(-9, -7), 1 - 10 ** rng.uniform(-6, -5)],
                         rng.uniform(0.3, 0.95, 4) * np.exp(1j * rng.uniform(0.05, 2.5, 4))])
    s = 2 * FS * (zp - 1) / (zp + 1)  # the poles' continuous images
    blocks = []
    for p in s:
        if abs(p.imag) > 0:
            blocks.append(np.array([[p.real, p.imag], [-p.imag, p.real]]))
        else:
            blocks.append(np.array([[p.real]]))
    from scipy.linalg import block_diag

    A = block_diag(*blocks)
    n = A.shape[0]
    B, C = rng.normal(size=(n, 2)), rng.normal(size=(2, n))
    return control.ss(A, B, C, rng.normal(size=(2, 2)) * 0.1)


def _mp_error(K: control.StateSpace, Kd: control.StateSpace, f: np.ndarray) -> float:
    mp.mp.dps = 30
    A, B, C, D = (mp.matrix(np.asarray(x, float).tolist()) for x in (K.A, K.B, K.C, K.D))
    Ad, Bd, Cd, Dd = (mp.matrix(np.asarray(x, float).tolist()) for x in (Kd.A, Kd.B, Kd.C, Kd.D))
    def solve(M, R):  # one LU for every column (mpmath's lu_solve factors again per right-hand side)
        LU, piv = mp.mp.LU_decomp(M.copy())
        X = mp.matrix(R.rows, R.cols)
        for j in range(R.cols):
            x = mp.mp.U_solve(LU, mp.mp.L_solve(LU, R.column(j), piv))
            for i in range(R.rows):
                X[i, j] = x[i]
        return X

    worst = mp.mpf(0)
    for fi in f:
        w = 2 * mp.pi * mp.mpf(float(fi))
        gc = C * solve(1j * w * mp.eye(A.rows) - A, B) + D
        z = mp.exp(1j * w / FS)
        gd = Cd * solve(z * mp.eye(Ad.rows) - Ad, Bd) + Dd
        diff = np.array((gd - gc).tolist(), dtype=complex)
        ref = np.array(gc.tolist(), dtype=complex)
        worst = max(worst, mp.mpf(np.linalg.norm(diff, 2) / np.linalg.norm(ref, 2)))
    return float(worst)


@pytest.mark.parametrize("seed", range(3))
def test_the_reported_error_is_the_30_digit_one(seed):
    K = _graded_controller(seed)
    assert np.max(np.abs(np.linalg.eigvals(K.A))) > 1e9  # the graded case the check must survive
    kd = discretize(K, FS, "tustin", None, None)
    got = discrete_frequency_error(K, kd, 0.02 * FS, n=25)
    ref = _mp_error(K, kd.ss, np.logspace(-1, np.log10(0.02 * FS), 25))
    assert abs(got - ref) <= 1e-6 * ref + 1e-9, (got, ref)
    assert ref < 0.02  # the exact round trip: the export must not be refused


def test_the_cubespec_mu_controllers_reported_error_is_the_30_digit_one():
    """The real case: the μ controller recipes/cubespec.yaml designed (69 states, from near-integrators to the
    bilinear pre-images of poles near z = −1;
    tests/data/cubespec_mu_controller.npz, derived from the CubeSpec logs, CC BY 4.0, M. Floren, KU Leuven).
    python-control's evaluation of it is off by percents at low frequency, which made the export refuse it at 10.7 %."""
    from pathlib import Path

    z = np.load(Path(__file__).parent / "data" / "cubespec_mu_controller.npz")
    K = control.ss(z["A"], z["B"], z["C"], z["D"])
    kd = discretize(K, FS, "tustin", None, None)
    got = discrete_frequency_error(K, kd, 0.1, n=1)  # at 0.1 Hz, where the old evaluation erred by 5 %
    ref = _mp_error(K, kd.ss, np.array([0.1]))
    assert abs(got - ref) <= 1e-9, (got, ref)  # the old evaluation: 0.05-0.07
    assert ref < 0.02
