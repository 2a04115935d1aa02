"""Compiled simulation kernels against their Python twins, and the whole-terminal studies."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.errors import ConfigError
from apt_design.export import discretize
from apt_design.models import paper_sim_fsm
from apt_design.models.gimbal import PAPER_GIMBAL, GimbalPlant
from apt_design.models.terminal import Terminal, spot_pixels
from apt_design.sim import gimbal_kernel, kernels
from apt_design.sim.closed_loop import simulate_fsm_loop
from apt_design.sim.excitation import excitation
from apt_design.sim.studies import calibrate_coupling, paper_terminal, terminal_study
from apt_design.synth.cascade import simulate_gimbal_python
from apt_design.sim.terminal import (Disturbances, scan_references,
                                     simulate_terminal)
from apt_design.synth.cascade import design_cascade

FS = 10_000.0
PI = discretize(control.ss(control.tf([0.0052, 23.0], [1, 0])), FS)


@pytest.fixture(scope="module")
def cascade():
    return design_cascade(PAPER_GIMBAL)


@pytest.fixture(scope="module")
def inverse():
    from pathlib import Path

    from apt_design.io import load_log
    from apt_design.lssvm.training import train_inverse

    root = Path(__file__).resolve().parents[1] / "data"
    logs = [load_log(root / f) for f in ("fsm_sine_1hz_50V.npz", "fsm_amsine_2hz_50V.npz")]
    return train_inverse(paper_sim_fsm(), logs, n_train=1500, keep=150).inverse


def test_numba_is_in_use():
    assert kernels.COMPILED  # numba is a dependency; the Python fallback is for broken installs only


def test_fsm_loop_kernel_equals_python_loop():
    t = np.arange(6000) / FS
    r = excitation("random", t, 100.0, f1=200.0, seed=2)
    ff = 0.3 * np.sin(2 * np.pi * 7 * t)
    fast = simulate_fsm_loop(paper_sim_fsm(), PI, t, r, u_ff=ff)
    slow = simulate_fsm_loop(paper_sim_fsm(), PI, t, r, u_ff=ff, fast=False)
    assert np.max(np.abs(fast.y - slow.y)) <= 1e-10 * np.max(np.abs(slow.y))
    assert np.max(np.abs(fast.u - slow.u)) <= 1e-10 * np.max(np.abs(slow.u))


@settings(max_examples=20, deadline=None)
@given(h=st.floats(-30, 30), u0=st.floats(-60, 60), u1=st.floats(-60, 60))
def test_bouc_wen_kernel_step_equals_model(h, u0, u1):
    from apt_design.models.hysteresis import PAPER_SIM_BOUC_WEN as bw

    assert kernels.bw_step(h, u0, u1, bw.alpha, bw.beta, bw.gamma) == pytest.approx(bw.step(h, u0, u1),
                                                                                      rel=1e-13, abs=1e-13)


@pytest.mark.parametrize("kind,kw", [("triangle", dict(freq=1.0)), ("sine", dict(freq=0.5)),
                                     ("random", dict(f1=10.0, seed=3)), ("square", dict(freq=2.0))])
def test_inverse_moment_expansion_equals_direct_sum(inverse, kind, kw):
    t = np.arange(15000) / FS
    h = excitation(kind, t, 40.0, **kw)
    fast = inverse.run(h)
    slow = inverse.run(h, fast=False)  # the Python loop: one kernel evaluation per support vector per sample
    assert np.max(np.abs(fast - slow)) <= 1e-9 * np.max(np.abs(slow))


def test_gimbal_kernel_equals_python(cascade):
    n = 3000
    t = np.arange(n) / FS
    ref = np.stack([1e-4 * np.sin(2 * np.pi * 2 * t), -5e-5 * (t > 0.05)], axis=1)
    wff = np.gradient(ref, 1 / FS, axis=0)
    td = np.stack([0.01 * np.sin(2 * np.pi * 30 * t), np.zeros(n)], axis=1)
    Xp, Vp = simulate_gimbal_python(cascade, PAPER_GIMBAL, ref, wff, td)
    gk = gimbal_kernel
    Xk, Vk = gk.gimbal_cascade(gk.gimbal_param_array(PAPER_GIMBAL), gk.gimbal_param_array(cascade.params),
                                    gk.cascade_gain_array(cascade), bool(cascade.friction_ff),
                                    np.ascontiguousarray(ref), np.ascontiguousarray(wff), np.ascontiguousarray(td),
                                    1 / FS, 4)
    assert np.max(np.abs(Xk - Xp), axis=0) == pytest.approx(np.zeros(8), abs=1e-10)
    assert np.max(np.abs(Vk - Vp)) < 1e-9


@pytest.mark.parametrize("substeps", [2, 4])
def test_gimbal_open_loop_kernel_equals_the_python_plant(substeps):
    # both axes driven through break-away and reversal, a coupling torque and a non-uniform sample grid
    rng = np.random.default_rng(substeps)
    t = np.cumsum(np.r_[0.0, rng.uniform(0.5e-4, 1.5e-4, 2999)])
    u = np.stack([3.0 * np.sin(2 * np.pi * 5 * t), 2.0 * np.sign(np.sin(2 * np.pi * 3 * t))], axis=1)
    td = np.stack([np.zeros(t.size), 0.005 * np.sin(2 * np.pi * 40 * t)], axis=1)
    x0 = GimbalPlant.initial_state(0.01, 0.3)
    Xp = GimbalPlant(PAPER_GIMBAL, substeps=substeps).simulate(t, u, x0=x0, torque_dist=td)
    Xk = gimbal_kernel.gimbal_open_loop(PAPER_GIMBAL, t, u, x0=x0, torque_dist=td, substeps=substeps)
    scale = np.maximum(np.max(np.abs(Xp), axis=0), 1e-12)
    assert np.all(np.max(np.abs(Xk - Xp), axis=0) <= 1e-10 * scale)


def test_terminal_without_disturbance_or_coupling_is_each_fsm_alone(cascade):
    # quiet base, no coupling, gimbal holding still: every target's LOS error is its FSM's tracking error
    t = np.arange(4000) / FS
    refs = scan_references(t, 2)
    run = simulate_terminal(Terminal.paper(2, 0.0), cascade, PI, refs, t=t, disturbances=Disturbances().quiet(),
                            pointing_rad=np.zeros((t.size, 2)))
    assert np.max(np.abs(run.gimbal_rad)) < 1e-12
    alone = simulate_fsm_loop(paper_sim_fsm(), PI, t, refs[:, 1, 0])
    assert np.max(np.abs(run.los_error_urad[:, 1, 0] - (alone.r - alone.y))) < 1e-9
    assert run.spot_px()[100, 1, 0] == pytest.approx(float(spot_pixels(run.los_error_urad[100, 1, 0] * 1e-6)))


def test_gimbal_rejects_base_attitude(cascade):
    t = np.arange(15000) / FS
    dist = Disturbances(vibration_rms_urad=0.0, imu_noise_urad=0.0, ccd_noise_urad=0.0)
    run = simulate_terminal(Terminal.paper(1, 0.0), cascade, PI, np.zeros((t.size, 1, 2)), t=t,
                            disturbances=dist, pointing_rad=np.zeros((t.size, 2)))
    m = t > 0.5
    base_rms = np.sqrt(np.mean(run.base_urad[m] ** 2))
    gimbal_rms = np.sqrt(np.mean(run.gimbal_error_urad()[m] ** 2))
    assert gimbal_rms < 0.1 * base_rms  # the gimbal takes out most of the 1 mrad attitude motion
    assert run.rms(0.5)[0] < 0.05 * gimbal_rms  # and the FSM most of what is left


def test_coupling_loss_grows_with_coupling_and_calibrates(cascade):
    kw = dict(n_fsm=(2,), duration=0.8, settle=0.3, scenarios=("scanning",), keep_runs=False)
    losses = [terminal_study(paper_terminal, cascade, PI, coupling=c, **kw).coupling_loss[2] for c in (0.0, 1e-3, 3e-3)]
    assert losses[0] == 0.0 and 0 < losses[1] < losses[2]
    cal = calibrate_coupling(paper_terminal, cascade, PI, target_loss=0.02, duration=0.8, settle=0.3)
    assert cal["loss"] == pytest.approx(0.02, rel=0.05)


def test_terminal_input_errors(cascade):
    t = np.arange(100) / FS
    with pytest.raises(ConfigError, match="targets must be"):
        simulate_terminal(Terminal.paper(2, 0.0), cascade, PI, np.zeros((100, 3, 2)), t=t)
    slow = discretize(control.ss(control.tf([0.0052, 23.0], [1, 0])), 5000.0)
    with pytest.raises(ConfigError, match="runs at 5000 Hz"):
        simulate_terminal(Terminal.paper(1, 0.0), cascade, slow, np.zeros((100, 1, 2)), t=t)
    with pytest.raises(ConfigError, match="duration"):
        terminal_study(paper_terminal, cascade, PI, duration=0.2, settle=0.5)


def test_prediction_kernels_equal_python_loops():
    from apt_design.models.hysteresis import PAPER_SIM_BOUC_WEN as bw
    from apt_design.sim.predict import discretize_foh, simulate_linear

    t = np.arange(20000) / FS
    u = excitation("am-sine", t, 50.0, freq=3.0) + excitation("random", t, 5.0, f1=500.0, seed=4)
    assert np.array_equal(bw.h_path(u), bw.h_path(u, fast=False))  # same operations, same order
    G = paper_sim_fsm().linear
    Ad, Bd, Cd, Dd = discretize_foh(G.A, G.B, G.C, G.D, 1 / FS)
    v = bw.apply(u)[:, None]
    a, b = simulate_linear(Ad, Bd, Cd, Dd, v), simulate_linear(Ad, Bd, Cd, Dd, v, fast=False)
    assert np.max(np.abs(a - b)) <= 1e-12 * np.max(np.abs(b))
