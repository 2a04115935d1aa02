"""Plant models: FSM factor form, Bouc-Wen, gimbal with LuGre, terminal, model files."""

import json

import control
import numpy as np
import pytest

from apt_design.analysis import closed_loop_step, loop_margins, pi_controller, step_metrics
from apt_design.errors import ModelError
from apt_design.models import (PAPER_GIMBAL, PAPER_SIM_BOUC_WEN, BoucWen, FSMModel, GimbalPlant, Mode,
                               Terminal, fsm_linear, load_fsm_model, load_gimbal_model, paper_prototype_fsm,
                               paper_sim_fsm, save_fsm_model, save_gimbal_model, spot_pixels)
from apt_design.models.modelfile import fsm_model_from_dict, fsm_model_to_dict
from apt_design.sim.generate import generate_gimbal_log


def gl_direct(s, K, wn, xin, tau, modes):
    """The factor form (docs/physics.md) evaluated term by term (independent of the state-space build)."""
    g = K * wn ** 2 / (s ** 2 + 2 * xin * wn * s + wn ** 2) / (tau * s + 1)
    for w, xi, wz, xiz in modes:
        g *= (w ** 2 / wz ** 2) * (s ** 2 + 2 * xiz * wz * s + wz ** 2) / (s ** 2 + 2 * xi * w * s + w ** 2)
    return g


def test_factor_form_matches_spec_formula():
    modes = [(800 * np.pi, 0.2, 950 * np.pi, 0.03), (3000 * np.pi, 0.05, 2500 * np.pi, 0.02)]
    G = fsm_linear(20, 600 * np.pi, 0.4, 1 / 2996, [Mode(*m) for m in modes])
    s = 1j * np.logspace(0, 5, 200)
    got = np.array([complex(G(x)) for x in s])
    np.testing.assert_allclose(got, gl_direct(s, 20, 600 * np.pi, 0.4, 1 / 2996, modes), rtol=1e-10)
    assert complex(G(0)).real == pytest.approx(20.0)  # each factor unit DC gain


def test_prototype_as_printed_has_dc_gain_0939():
    # docs/physics.md: as printed its DC gain is 0.939
    assert complex(paper_prototype_fsm().linear(0)).real == pytest.approx(0.939, abs=5e-4)


def test_pi_baseline_margins_reproduce_spec():
    # docs/physics.md, Bouc-Wen: L = d·GL·KPI gives GM 1.86 dB, PM 55.7°; unit gain GM 4.8 dB, PM 69.5°
    fsm = paper_sim_fsm()
    G = control.tf(fsm.linear)
    K = pi_controller(0.0052, 23)
    m = loop_margins(fsm.hysteresis[0].d * G * K)
    assert m.gain_margin_db == pytest.approx(1.86, abs=0.01)
    assert m.phase_margin_deg == pytest.approx(55.7, abs=0.05)
    mu = loop_margins(G * K)
    assert mu.gain_margin_db == pytest.approx(4.8, abs=0.05)
    assert mu.phase_margin_deg == pytest.approx(69.5, abs=0.05)
    # independent check with python-control's margin routine
    gm, pm, _, _ = control.stability_margins(fsm.hysteresis[0].d * G * K)[:4]
    assert 20 * np.log10(gm) == pytest.approx(m.gain_margin_db, abs=1e-3)
    assert pm == pytest.approx(m.phase_margin_deg, abs=1e-3)


def test_pi_baseline_rise_time():
    # docs/physics.md, Bouc-Wen quotes 1.33 ms (unit gain) and 1.03 ms (with d); those come from python-control's
    # default ~95 µs time grid. On a 1 µs grid with interpolation the 10-90 % rise is 1.377 ms and
    # 1.067 ms: within one 10 kHz sample (0.1 ms) of the quoted values, and of the paper's 1.3 ms.
    fsm = paper_sim_fsm()
    G = control.tf(fsm.linear)
    K = pi_controller(0.0052, 23)
    t = np.linspace(0, 0.05, 50001)
    s1 = step_metrics(*closed_loop_step(G * K, t), final_value=1.0)
    sd = step_metrics(*closed_loop_step(1.408 * G * K, t), final_value=1.0)
    assert s1.rise_time_s == pytest.approx(1.33e-3, abs=1e-4)
    assert sd.rise_time_s == pytest.approx(1.03e-3, abs=1e-4)
    assert sd.overshoot_pct == pytest.approx(43, abs=1.0)
    info = control.step_info(control.feedback(G * K, 1), T=t)
    assert info["RiseTime"] == pytest.approx(s1.rise_time_s, abs=2e-6)


@pytest.mark.parametrize("amp,width", [(10.0, 0.06), (50.0, 0.16)])
def test_bouc_wen_loop_widths(amp, width):
    # docs/physics.md, Bouc-Wen: 1 Hz sine, 10 V gives a loop about 6 % of the output range wide, 50 V about 16 %
    t = np.arange(0, 10, 1e-4)
    u = amp * np.sin(2 * np.pi * t)
    v = PAPER_SIM_BOUC_WEN.apply(u)
    last = t >= 9
    w = PAPER_SIM_BOUC_WEN.loop_width(u[last], v[last]) / np.ptp(v[last])
    assert w == pytest.approx(width, abs=0.006)


def test_bouc_wen_loop_closes_after_50_cycles():
    t = np.arange(0, 50, 1e-3)
    u = 10 * np.sin(2 * np.pi * t)
    h = PAPER_SIM_BOUC_WEN.h_path(u)
    per = 1000
    drift = np.abs(h[-per:] - h[-2 * per:-per]).max()
    assert drift < 1e-6 * np.ptp(h)
    # and the exact solution agrees with fine RK4 in u (general-n path, n = 1 + 1e-12)
    rk = BoucWen(PAPER_SIM_BOUC_WEN.d, PAPER_SIM_BOUC_WEN.alpha, PAPER_SIM_BOUC_WEN.beta,
                 PAPER_SIM_BOUC_WEN.gamma, n=1 + 1e-12).h_path(u[:5000])
    np.testing.assert_allclose(rk, h[:5000], atol=1e-6 * np.ptp(h))


def test_bouc_wen_rate_independent():
    u_slow = 20 * np.sin(np.linspace(0, 4 * np.pi, 4001))
    u_fast = u_slow[::4]
    bw = PAPER_SIM_BOUC_WEN
    # the same path in u gives the same h whatever the sampling, up to the straight-line chords
    np.testing.assert_allclose(bw.h_path(u_fast), bw.h_path(u_slow)[::4], atol=2e-3)


def test_bouc_wen_zero_crossing_is_exact():
    bw = PAPER_SIM_BOUC_WEN
    h_big = bw.step(2.0, 0.0, 30.0)  # one step crossing h = 0
    u = np.linspace(0.0, 30.0, 30001)
    fine = bw.h_path(u, h0=2.0)[-1]
    assert h_big == pytest.approx(fine, abs=1e-9)


def test_model_file_round_trip(tmp_path):
    m = paper_sim_fsm()
    p = save_fsm_model(tmp_path / "m.json", m)
    d = json.loads(p.read_text())
    assert d["schema"] == "apt-design/fsm-model/1"
    assert d["hysteresis"][0] == {"model": "bouc-wen", "d": 1.408, "alpha": -0.475, "beta": 0.023,
                                  "gamma": -0.0025, "n": 1.0}
    assert len(d["linear"]["den"]) == 6
    back = load_fsm_model(p)
    s = 1j * np.logspace(1, 4, 50)
    np.testing.assert_allclose([complex(back.linear(x)) for x in s], [complex(m.linear(x)) for x in s],
                               rtol=1e-12)
    assert back.hysteresis == m.hysteresis


def test_mimo_model_file_round_trip(tmp_path):
    G = control.ss(np.diag([-10.0, -20.0]), np.eye(2), [[1.0, 0.5], [0.0, 1.0], [1.0, 1.0]], np.zeros((3, 2)))
    m = FSMModel(G, (), ("u1", "u2"), ("y1", "y2", "y3"))
    back = load_fsm_model(save_fsm_model(tmp_path / "mimo.json", m))
    assert back.linear.ninputs == 2 and back.linear.noutputs == 3 and back.hysteresis == ()
    assert "num" not in fsm_model_to_dict(m)["linear"]


@pytest.mark.parametrize("mutate,msg", [
    (lambda d: d.pop("linear"), "linear: missing required key"),
    (lambda d: d["linear"].pop("B"), "linear.B: missing required key"),
    (lambda d: d.update(schema="other/1"), "schema: schema 'other/1' is not"),
    (lambda d: d["linear"].update(D=[[0.0, 0.0]]), r"linear.D: shape \(1, 2\) does not match"),
    (lambda d: d["hysteresis"][0].update(model="preisach"), "unknown hysteresis model 'preisach'"),
    (lambda d: d["hysteresis"][0].pop("beta"), r"hysteresis\[0\].beta: missing required key"),
    (lambda d: d["linear"]["A"][0].__setitem__(0, "x"), "linear.A: is not a numeric array"),
])
def test_bad_model_file(tmp_path, mutate, msg):
    d = fsm_model_to_dict(paper_sim_fsm())
    mutate(d)
    with pytest.raises(ModelError, match=msg):
        fsm_model_from_dict(d, path="m.json")


def test_gimbal_model_file_round_trip(tmp_path):
    p = save_gimbal_model(tmp_path / "g.json", PAPER_GIMBAL)
    assert load_gimbal_model(p) == PAPER_GIMBAL


def test_gimbal_stepper_matches_radau_reference():
    plant = GimbalPlant()
    t = np.arange(0, 0.15, 1e-4)
    u = np.column_stack([1.5 * np.sin(2 * np.pi * 5 * t), 0.8 * np.sin(2 * np.pi * 3 * t)])
    fast, ref = plant.simulate(t, u), plant.simulate_reference(t, u)
    for j in (1, 2, 5, 6):  # rates and angles through reversals and stiff bristle dynamics
        assert np.max(np.abs(fast[:, j] - ref[:, j])) < 2e-3 * np.max(np.abs(ref[:, j]))


def test_gimbal_stick_slip_at_low_velocity_reference():
    # a soft velocity PI at 0.02 rad/s: with LuGre the axis sticks and slips; without friction it is smooth
    kw = dict(axis="el", duration=4.0, levels=(0.02,), noise_i=0, noise_omega=0, noise_theta=0,
              vel_kp=0.2, vel_ki=200.0)
    out = {}
    for name, params in (("lugre", PAPER_GIMBAL), ("none", PAPER_GIMBAL.without_friction())):
        log = generate_gimbal_log(params, "velocity", **kw)
        w, r = log.columns["omega"], log.columns["omega_ref"]
        m = (r > 0) & (log.t > 0.5)  # after the start-up transient of the soft loop
        out[name] = (np.mean(np.abs(w[m]) < 1e-3), w[m].max() / 0.02, w[m].mean() / 0.02)
    stuck, peak, _ = out["lugre"]
    assert stuck > 0.1 and peak > 2.0  # sticks, then slips well past the reference
    stuck0, _, mean0 = out["none"]
    assert stuck0 == 0.0 and mean0 == pytest.approx(1.0, abs=0.2)  # lightly damped, never stuck


def test_gimbal_coupling_torques():
    # a spinning azimuth produces the elevation torque T_ExA = ω_az² sinθ cosθ (IEz − IEy)
    plant = GimbalPlant(PAPER_GIMBAL.without_friction())
    x = plant.initial_state(theta_el=np.pi / 4)
    x[1] = 2.0
    dx = plant.rhs(x, (0.0, 0.0))
    expected = -(4.0 * 0.5 * (0.0447 - 0.0235)) / PAPER_GIMBAL.IEx
    assert dx[5] == pytest.approx(expected, rel=1e-12)


def test_terminal_line_of_sight_and_coupling():
    term = Terminal.paper(n_fsm=3, coupling=0.01)
    th = np.array([[1e-6, -2e-6]])
    y = np.zeros((1, 3, 2))
    y[0, 1, 0] = 100.0
    los = term.line_of_sight(th, y)
    assert los.shape == (1, 3, 2)
    assert los[0, 1, 0] == pytest.approx(101.0)  # 1 µrad gimbal + its own mirror
    assert los[0, 0, 0] == pytest.approx(2.0)  # 1 µrad gimbal + 1 % of FSM 1's mirror
    assert los[0, 2, 1] == pytest.approx(-2.0)
    with pytest.raises(ValueError):
        Terminal(fsm_axes=term.fsm_axes, coupling=np.eye(2))


def test_spot_pixels():
    # docs/physics.md: ε = 2χϑ cos δ / σ with χ = 0.5 m and σ = 3.45 µm
    assert spot_pixels(3.45e-6) == pytest.approx(1.0)
    assert spot_pixels(3.45e-6, delta=np.pi / 3) == pytest.approx(0.5)
