"""LS-SVM: fit against an independent KKT solve, exact LOO, fast pruning equal to naive retraining."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.errors import ConfigError
from apt_design.io import load_log
from apt_design.lssvm import (compensation_check, fit, load_inverse, loo_grid, loo_residuals, prune,
                              prune_naive, prune_path, rbf_kernel, save_inverse, train_inverse)
from apt_design.models import PAPER_SIM_BOUC_WEN, paper_sim_fsm, save_fsm_model

ROOT = Path(__file__).resolve().parents[1]


def problem(n, d=3, seed=0, noise=0.01):
    rng = np.random.default_rng(seed)
    X = rng.uniform(-1, 1, (n, d))
    y = np.sin(2 * X[:, 0]) + X[:, 1] * X[:, -1] + noise * rng.standard_normal(n)
    return X, y


def kkt_solve(X, y, gamma, sigma):
    """Independent reference: the bordered KKT system of docs/physics.md, LS-SVM by a dense LU solve."""
    n = y.size
    A = np.zeros((n + 1, n + 1))
    A[0, 1:] = A[1:, 0] = 1.0
    D2 = ((X[:, None, :] - X[None, :, :]) ** 2).sum(-1)  # kernel written out, not via rbf_kernel
    A[1:, 1:] = np.exp(-D2 / sigma ** 2) + np.eye(n) / gamma
    sol = np.linalg.solve(A, np.r_[0.0, y])
    return sol[1:], sol[0]


@pytest.mark.parametrize("gamma,sigma", [(10.0, 0.5), (1e4, 1.0), (1e6, 2.0)])
def test_fit_equals_independent_kkt_solve(gamma, sigma):
    X, y = problem(300)
    m = fit(X, y, gamma, sigma)
    alpha, b = kkt_solve(X, y, gamma, sigma)
    scale = np.max(np.abs(alpha))
    assert np.max(np.abs(m.alpha - alpha)) <= 1e-6 * scale
    assert abs(m.b - b) <= 1e-6 * max(1.0, abs(b))
    assert abs(m.alpha.sum()) < 1e-8 * scale  # the bias row: Σα = 0
    # training residual y_i − H(x_i) = α_i/γ (KKT stationarity)
    np.testing.assert_allclose(y - m.predict(X), m.alpha / gamma, atol=1e-8 * max(1, np.abs(y).max()))


def test_rbf_kernel_definition():
    # docs/api.md: k(x, z) = exp(−‖x − z‖²/σ²)
    assert rbf_kernel(np.array([[0.0, 0.0]]), np.array([[3.0, 4.0]]), 5.0)[0, 0] == pytest.approx(np.exp(-1.0))


def test_loo_residuals_equal_refitting():
    X, y = problem(60, seed=2)
    r = loo_residuals(X, y, 100.0, 1.0)
    for i in (0, 17, 59):
        m = fit(np.delete(X, i, 0), np.delete(y, i), 100.0, 1.0)
        assert r[i] == pytest.approx(y[i] - m.predict(X[i:i + 1])[0], abs=1e-9)


def test_loo_grid_matches_brute_force():
    X, y = problem(120, seed=3, noise=0.05)
    gammas, sigmas = np.array([1.0, 100.0, 1e4]), np.array([0.3, 1.0, 3.0])
    res = loo_grid(X, y, gammas, sigmas)
    brute = np.array([[np.sqrt(np.mean(loo_residuals(X, y, g, s) ** 2)) for g in gammas] for s in sigmas])
    np.testing.assert_allclose(res.table, brute, rtol=1e-6)
    i, j = np.unravel_index(np.argmin(brute), brute.shape)
    assert (res.sigma, res.gamma) == (sigmas[i], gammas[j])


def _same(a, b):
    oa, ob = np.argsort(a.support), np.argsort(b.support)
    np.testing.assert_array_equal(a.support[oa], b.support[ob])
    return oa, ob


def test_prune_equals_naive_retraining():
    X, y = problem(500, seed=4)
    fast = prune(X, y, 1e3, 1.0, keep=50, step=0.05)
    slow = prune_naive(X, y, 1e3, 1.0, keep=50, step=0.05)
    oa, ob = _same(fast, slow)
    np.testing.assert_allclose(fast.alpha[oa], slow.alpha[ob], atol=1e-8)
    assert fast.b == pytest.approx(slow.b, abs=1e-8)
    Xt, _ = problem(200, seed=5)
    np.testing.assert_allclose(fast.predict(Xt), slow.predict(Xt), atol=1e-8)
    # and the pruned model is exactly the plain fit on its support set
    ref = fit(X[fast.support], y[fast.support], 1e3, 1.0)
    np.testing.assert_allclose(fast.predict(Xt), ref.predict(Xt), atol=1e-8)


@settings(max_examples=30, deadline=None)
@given(n=st.integers(10, 80), keep_frac=st.floats(0.05, 0.9), step=st.floats(0.01, 0.5),
       seed=st.integers(0, 10_000))
def test_prune_equals_naive_property(n, keep_frac, step, seed):
    X, y = problem(n, d=2, seed=seed, noise=0.1)
    keep = max(1, int(keep_frac * n))
    fast = prune(X, y, 50.0, 0.7, keep=keep, step=step)
    slow = prune_naive(X, y, 50.0, 0.7, keep=keep, step=step)
    _same(fast, slow)
    np.testing.assert_allclose(fast.predict(X), slow.predict(X), atol=1e-8)


def test_round_rule():
    # docs/api.md: r = min(max(1, floor(step·n)), n − keep)
    X, y = problem(100, seed=6)
    path = prune_path(X, y, 100.0, 1.0, keep=37, step=0.1)
    sizes = [100]
    while sizes[-1] > 37:
        n = sizes[-1]
        sizes.append(n - min(max(1, int(np.floor(0.1 * n))), n - 37))
    assert list(path.sizes) == sizes and path.model.n_support == 37


def test_prune_error_threshold_stops_in_time():
    X, y = problem(300, seed=7, noise=0.02)
    full_err = np.sqrt(np.mean((fit(X, y, 1e3, 1.0).predict(X) - y) ** 2))
    thr = 3 * full_err
    path = prune_path(X, y, 1e3, 1.0, keep=5, step=0.1, max_error=thr)
    assert path.stopped_by == "max_error"
    m = path.model
    assert np.sqrt(np.mean((m.predict(X) - y) ** 2)) <= thr
    assert m.n_support > 5 and path.rms_error[-1] > thr  # the next round would have crossed it


@pytest.mark.parametrize("kwargs,msg", [
    (dict(keep=0), "keep must be between 1"),
    (dict(keep=500), "keep must be between 1"),
    (dict(keep=5, step=1.5), "step must be in"),
])
def test_prune_bad_arguments(kwargs, msg):
    X, y = problem(50)
    with pytest.raises(ConfigError, match=msg):
        prune(X, y, 10.0, 1.0, **kwargs)


def test_fit_rejects_nan_and_shapes():
    X, y = problem(20)
    y[3] = np.nan
    with pytest.raises(ConfigError, match="NaN or inf"):
        fit(X, y, 10.0, 1.0)
    with pytest.raises(ConfigError, match="X has 20 rows but y has 19"):
        fit(X, y[:-1], 10.0, 1.0)


@pytest.fixture(scope="module")
def trained():
    m = paper_sim_fsm()
    logs = [load_log(ROOT / "data" / f) for f in ("fsm_sine_1hz_50V.npz", "fsm_sine_10hz_50V.npz",
                                                  "fsm_amsine_2hz_50V.npz")]
    return m, train_inverse(m, logs, n_train=2000, keep=200)


def test_inverse_compensates_below_one_percent(trained):
    # residual hysteresis from about 6-16 % down to under 1 % (1, 5, 10 Hz sines, 2 Hz triangle)
    _, res = trained
    for amp, lo in ((10.0, 5.0), (40.0, 14.0)):
        for case in compensation_check(res.inverse, PAPER_SIM_BOUC_WEN, amplitude_V=amp):
            assert case.before_pct > lo
            assert case.after_pct < 1.0, case


def test_inverse_artefact_round_trip(tmp_path, trained):
    _, res = trained
    p = save_inverse(tmp_path / "inv.json", res.inverse)
    d = json.loads(p.read_text())
    assert d["schema"] == "apt-design/inverse-hysteresis/1" and len(d["alpha"]) == 200
    back = load_inverse(p)
    h = 50 * np.sin(np.linspace(0, 6 * np.pi, 3000))
    np.testing.assert_array_equal(back.run(h), res.inverse.run(h))


def test_identify_inverse_command(tmp_path):
    mf = save_fsm_model(tmp_path / "fsm.json", paper_sim_fsm())
    out = tmp_path / "inv.json"
    r = subprocess.run([str(Path(sys.executable).parent / "apt-identify"), "inverse", str(mf),
                        str(ROOT / "data" / "fsm_sine_1hz_50V.npz"), "-o", str(out), "--n-train", "1000",
                        "--keep", "100", "--nh", "1"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "100 support vectors" in r.stdout and "sine 1 Hz" in r.stdout
    assert load_inverse(out).model.n_support == 100
    r = subprocess.run([str(Path(sys.executable).parent / "apt-identify"), "inverse", str(mf),
                        str(ROOT / "data" / "cubespec-fsm" / "train_100mV_r1.npz"), "-o", str(tmp_path / "x.json")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "give SISO logs" in r.stderr and not (tmp_path / "x.json").exists()


def test_lssvm_regressor_matches_the_functions_and_uses_sklearn_names():
    from apt_design.errors import ConfigError
    from apt_design.lssvm import LSSVMRegressor, fit, prune

    rng = np.random.default_rng(3)
    X = rng.uniform(-1, 1, (300, 2))
    y = np.sin(2 * X[:, 0]) * X[:, 1] + 0.01 * rng.standard_normal(300)
    est = LSSVMRegressor(C=1e3, sigma=0.7).fit(X, y)
    np.testing.assert_allclose(est.predict(X), fit(X, y, 1e3, 0.7).predict(X), rtol=0, atol=1e-12)
    assert LSSVMRegressor(reg=1e3, sigma=0.7).fit(X, y).predict(X[:5]).tolist() == est.predict(X[:5]).tolist()
    small = LSSVMRegressor(C=1e3, sigma=0.7, keep=60).fit(X, y)
    assert small.model_.n_support == 60
    np.testing.assert_allclose(small.predict(X), prune(X, y, 1e3, 0.7, 60).predict(X), atol=1e-12)
    assert est.score(X, y) > 0.99 and small.score(X, y) > 0.95
    assert est.set_params(C=10.0).get_params()["C"] == 10.0
    with pytest.raises(ConfigError, match="unknown parameter 'gamma'"):
        est.set_params(gamma=1.0)  # scikit-learn's gamma is a kernel coefficient: refused, not misread
    with pytest.raises(ConfigError, match="not both"):
        LSSVMRegressor(C=1.0, reg=2.0).fit(X, y)
    with pytest.raises(ConfigError, match="not fitted"):
        LSSVMRegressor().predict(X)
