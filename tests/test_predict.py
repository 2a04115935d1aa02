"""apt-sim predict: inter-sample accuracy against an independent fine-step simulator."""

import control
import numpy as np
import pytest

from apt_design.models import FSMModel, paper_sim_fsm
from apt_design.models.hysteresis import BoucWen
from apt_design.sim import discretize_foh, excitation, generate_fsm_log, nrmse, predict

FS = 10_000.0


def fine_step_reference(model, t, u, r=64):
    """Independent simulator: 64x rate, explicit Euler Bouc-Wen, zero-order-hold linear part."""
    n = t.size
    tf = np.arange((n - 1) * r + 1) / (FS * r)
    uf = np.interp(tf, t, u)
    bw = model.hysteresis[0]
    du = np.diff(uf)
    h = np.zeros(uf.size)
    for k in range(du.size):
        h[k + 1] = h[k] + du[k] * (bw.alpha - bw.beta * np.sign(du[k]) * h[k] - bw.gamma * abs(h[k]))
    v = bw.d * uf + h
    Gd = control.c2d(model.linear, 1 / (FS * r), "zoh")
    y = np.asarray(control.forced_response(Gd, T=tf, U=v).outputs).ravel()
    return y[::r]


@pytest.mark.parametrize("kind,amp,kw", [
    ("chirp", 1.0, dict(f0=1, f1=500)),
    ("triangle", 10.0, dict(freq=2)),
    ("sine", 10.0, dict(freq=1)),
])
def test_predict_matches_fine_step_reference(kind, amp, kw):
    m = paper_sim_fsm()
    t = np.arange(int(0.6 * FS)) / FS
    u = excitation(kind, t, amp, **kw)
    ref = fine_step_reference(m, t, u)
    assert nrmse(ref, predict(m, t, u).y) < 0.005  # required: within 2 %; measured ~1e-4 and below
    if kind == "chirp":
        # plain ZOH at the log rate errs by several % through the 400 Hz mode (the reason for FOH)
        Gd = control.c2d(m.linear, 1 / FS, "zoh")
        yz = np.asarray(control.forced_response(Gd, T=t, U=m.hysteresis[0].apply(u)).outputs).ravel()
        assert nrmse(ref, yz) > 0.02


def test_foh_is_exact_for_ramps():
    # a ramp is piecewise linear: FOH must match the analytic response of 1/(s+1)
    A, B, C, D = [[-1.0]], [[1.0]], [[1.0]], [[0.0]]
    dt = 0.1
    Ad, Bd, Cd, Dd, G2 = discretize_foh(A, B, C, D, dt, return_gamma2=True)
    t = np.arange(50) * dt
    u = t.copy()
    x = -G2 @ u[:1]
    y = []
    for k in range(t.size):
        y.append((Cd @ x + Dd @ u[k:k + 1])[0])
        x = Ad @ x + Bd @ u[k:k + 1]
    np.testing.assert_allclose(y, t - 1 + np.exp(-t), atol=1e-12)


def test_predict_mimo_with_per_input_hysteresis():
    G = control.ss(np.diag([-300.0, -500.0]), np.eye(2) * 400, [[1.0, 0.2], [0.1, 1.0]], np.zeros((2, 2)))
    bws = (BoucWen(1.4, -0.4, 0.02, -0.002), BoucWen(1.2, -0.3, 0.03, 0.0))
    m = FSMModel(G, bws, ("u1", "u2"), ("y1", "y2"))
    log = generate_fsm_log(m, "multisine", duration=0.2, amplitude=5.0, f0=5, f1=200)
    assert log.u.shape == (2000, 2) and log.y.shape == (2000, 2)
    # superposition through each input's own hysteresis
    only1 = predict(m, log.t, np.column_stack([log.u[:, 0], np.zeros(2000)])).y
    only2 = predict(m, log.t, np.column_stack([np.zeros(2000), log.u[:, 1]])).y
    np.testing.assert_allclose(only1 + only2, predict(m, log.t, log.u).y, atol=1e-9)


def test_generated_log_is_reproducible_and_noisy():
    m = paper_sim_fsm()
    a = generate_fsm_log(m, "random", duration=0.1, amplitude=2.0, noise=0.05, seed=3, f1=100)
    b = generate_fsm_log(m, "random", duration=0.1, amplitude=2.0, noise=0.05, seed=3, f1=100)
    c = generate_fsm_log(m, "random", duration=0.1, amplitude=2.0, noise=0.05, seed=4, f1=100)
    np.testing.assert_array_equal(a.y, b.y)
    assert not np.array_equal(a.y, c.y)
    clean = predict(m, a.t, a.u, oversample=8).y
    assert np.std(a.y - clean) == pytest.approx(0.05, rel=0.1)
