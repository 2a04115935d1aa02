"""PI baselines and the gimbal cascade, each checked by an independent computation."""

import json
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest

from apt_design.analysis import loop_margins
from apt_design.errors import ConfigError, ModelError
from apt_design.models import PAPER_GIMBAL, paper_sim_fsm, save_fsm_model
from apt_design.synth import design_pi_margin, design_pi_relay_zn, design_pi_simc, fopdt_fit, relay_experiment
from apt_design.synth.cascade import design_cascade, simulate_cascade
from apt_design.synth.cascade_file import load_cascade, save_cascade
from apt_design.synth.controller_file import controller_from_dict, load_controller, save_controller
from apt_design.stages.pi import relay_from_log

FS = 10_000.0
DELAY = 1.5 / FS


@pytest.fixture(scope="module")
def G():
    fsm = paper_sim_fsm()
    return fsm.hysteresis[0].d * control.ss(fsm.linear)  # d·GL (docs/physics.md, Bouc-Wen)


def discrete_check(G, kp, ki):
    """Independent check: ZOH plant at 10 kHz, Tustin PI, one sample of computation delay."""
    Gd = control.c2d(G, 1 / FS, "zoh")
    Kd = control.c2d(control.tf([kp, ki], [1, 0]), 1 / FS, "tustin")
    z1 = control.tf([1], [1, 0], 1 / FS)
    Ld = control.series(Kd, Gd, z1)
    f = np.logspace(-1, np.log10(FS / 2 * 0.999), 200_000)
    L = np.asarray(Ld(np.exp(2j * np.pi * f / FS))).ravel()  # dense grid on the unit circle
    mag, ph = np.abs(L), np.degrees(np.unwrap(np.angle(L)))
    k = np.flatnonzero((mag[:-1] >= 1) & (mag[1:] < 1))[0]
    fc = np.interp(0.0, -np.log(mag[k:k + 2]), f[k:k + 2])
    pm = 180 + np.interp(fc, f[k:k + 2], ph[k:k + 2])
    j = np.flatnonzero((ph[:-1] > -180) & (ph[1:] <= -180))[0]
    gm = -20 * np.log10(mag[j])
    return gm, pm, fc


@pytest.mark.parametrize("pm,hz", [(60.0, 80.0), (45.0, 150.0)])
def test_pi_meets_targets_by_independent_check(G, pm, hz):
    # the design's margins within 2° and 5 % of an independent check
    d = design_pi_margin(G, hz, pm, delay=DELAY)
    assert d.stable
    gm_d, pm_d, fc_d = discrete_check(G, d.kp, d.ki)
    assert pm_d == pytest.approx(pm, abs=2.0)
    assert fc_d == pytest.approx(hz, rel=0.05)


def test_pi_150hz_is_flagged_fragile(G):
    d = design_pi_margin(G, 150.0, 45.0, delay=DELAY)
    assert d.margins.gain_margin_db < 1.0 and any("gain margin only" in w for w in d.details["warnings"])


def test_pi_refuses_with_a_reason(G):
    with pytest.raises(ConfigError, match="no PI can give 60° of phase margin at 80 Hz.*more than 90° of lag"):
        design_pi_margin(G, 80.0, 60.0)  # without the digital delay the plant lags too little for a PI
    with pytest.raises(ConfigError, match="lead"):
        design_pi_margin(G, 400.0, 60.0, delay=DELAY)


def test_relay_experiment_matches_describing_function(G):
    r = relay_experiment(G, relay=1.0, delay=DELAY)
    m = loop_margins(control.series(G, control.tf(*control.pade(DELAY, 6))))
    # describing function: oscillation near the phase crossover, Ku ≈ 1/|G(jω180)| (approximate)
    assert 2 * np.pi / r.period == pytest.approx(m.w_phase_crossover, rel=0.1)
    assert r.Ku == pytest.approx(10 ** (m.gain_margin_db / 20), rel=0.15)


def test_relay_zn_and_simc_are_verified_and_differ_from_paper(G):
    zn = design_pi_relay_zn(G, delay=DELAY)
    simc = design_pi_simc(G, delay=DELAY)
    for d in (zn, simc):
        assert d.stable
        gm_d, pm_d, _ = discrete_check(G, d.kp, d.ki)
        assert pm_d == pytest.approx(d.margins.phase_margin_deg, abs=2.0)
    # Ziegler-Nichols does not reproduce the paper's KPI = 0.0052 + 23/s on the stated plant
    assert zn.ki < 23.0 / 5


def test_fopdt_fit_keeps_dc_gain(G):
    f = fopdt_fit(G)
    assert f.K == pytest.approx(1.408 * 20, rel=0.03) and f.tau > 0 and f.theta >= 0


def test_relay_from_logged_test(tmp_path):
    from apt_design.io import make_log, save_log

    t = np.arange(20000) / FS
    y = 3.0 * np.sin(2 * np.pi * t / 0.004)
    p = save_log(tmp_path / "relay.csv", make_log(t, u=-2.0 * np.sign(y), y=y))
    r = relay_from_log(p)
    assert r.relay == 2.0 and r.amplitude == pytest.approx(3.0, rel=1e-3)
    assert r.period == pytest.approx(0.004, rel=1e-3)


def test_controller_file_round_trip_and_hand_written(tmp_path):
    p = save_controller(tmp_path / "pi.json", kind="pi", kp=0.0052, ki=23.0, figures={"pm": np.float64(52.0)})
    c = load_controller(p)
    assert c.is_pi and c.kp == 0.0052 and c.figures["pm"] == 52.0
    np.testing.assert_allclose(complex(c.K(2j)), 0.0052 - 23j / 2)
    hand = {"schema": "apt-design/controller/1", "A": [[-1.0]], "B": [[1.0]], "C": [[2.0]], "D": [[0.5]]}
    assert complex(controller_from_dict(hand).K(0)).real == pytest.approx(2.5)
    with pytest.raises(ModelError, match="a PI needs both kp and ki"):
        controller_from_dict({"schema": "apt-design/controller/1", "kp": 1.0})
    with pytest.raises(ModelError, match=r"inconsistent shapes"):
        controller_from_dict({**hand, "B": [[1.0], [2.0]]})


@pytest.fixture(scope="module")
def cascade():
    return design_cascade(PAPER_GIMBAL)


def test_cascade_meets_crossovers_margins_and_separation(cascade):
    for ax in cascade.axes.values():
        cur, vel, pos = ax.loops
        for ld in ax.loops:
            assert ld.crossover_hz == pytest.approx(ld.target_crossover_hz, rel=0.01)
            assert ld.phase_margin_deg == pytest.approx(ld.target_phase_margin_deg, abs=0.5)
            assert ld.gain_margin_db > 6.0
        # closed-loop bandwidths at least 3x apart (docs/physics.md, controllers)
        assert cur.bandwidth_hz / vel.bandwidth_hz >= 3 and vel.bandwidth_hz / pos.bandwidth_hz >= 3
    assert cascade.axes["az"].J == pytest.approx(0.181 + 0.0447)  # at elevation 0: IAz + IEz


def test_cascade_refuses_tight_separation():
    with pytest.raises(ConfigError, match="separation 2 is below 3"):
        design_cascade(PAPER_GIMBAL, separation=2.0)


def test_antiwindup_recovers_from_saturation_faster(cascade):
    t = np.arange(int(0.6 * FS)) / FS
    w_ref = np.where(t > 0.02, 1.0, 0.0)  # demands far more than the 2 A current limit
    res = {}
    for aw in (False, True):
        r = simulate_cascade(cascade, t, None, axis="el", antiwindup=aw, mode="velocity", omega_ref=w_ref)
        outside = np.flatnonzero(np.abs(r.omega - 1.0) > 0.02)
        res[aw] = ((r.omega.max() - 1.0) * 100, t[outside[-1]] - 0.02)
        assert np.max(np.abs(r.current_ref)) <= 2.0 + 1e-12
    assert res[True][0] < 10 < res[False][0]  # overshoot: measured 4 % vs 87 %
    assert res[True][1] < 0.5 * res[False][1]  # 2 % settling: measured 40 ms vs 137 ms


def test_friction_feedforward_reduces_low_velocity_error(cascade):
    t = np.arange(int(1.5 * FS)) / FS
    ref = 5e-4 * np.sin(2 * np.pi * 0.5 * t)  # peak rate 1.6 mrad/s, well inside the Stribeck region
    err = {ff: simulate_cascade(cascade, t, ref, axis="el", friction_ff=ff).rms_error(0.5) for ff in (False, True)}
    assert err[True] < err[False] / 5  # measured 0.069 µrad -> 0.001 µrad


def test_cascade_file_round_trip(tmp_path, cascade):
    p = save_cascade(tmp_path / "c.json", cascade)
    assert json.loads(p.read_text())["schema"] == "apt-design/cascade/1"
    back = load_cascade(p)
    assert back.axes["el"].velocity.kp == cascade.axes["el"].velocity.kp
    assert back.limits == cascade.limits and back.params == cascade.params


def test_synth_commands(tmp_path):
    mf = save_fsm_model(tmp_path / "fsm.json", paper_sim_fsm())
    bin_ = Path(sys.executable).parent
    r = subprocess.run([str(bin_ / "apt-synth"), "pi", str(mf), "--phase-margin", "60", "--crossover-hz", "80",
                        "-o", str(tmp_path / "pi.json")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    c = load_controller(tmp_path / "pi.json")
    assert c.is_pi and c.figures["phase_margin_deg"] == pytest.approx(60.0, abs=0.01)
    assert (tmp_path / "pi.png").stat().st_size > 1000
    r = subprocess.run([str(bin_ / "apt-synth"), "pi", str(mf), "--crossover-hz", "400", "-o",
                        str(tmp_path / "bad.json")], capture_output=True, text=True)
    assert r.returncode == 2 and "no PI can give" in r.stderr and not (tmp_path / "bad.json").exists()
    r = subprocess.run([str(bin_ / "apt-synth"), "cascade", "paper-gimbal", "-o", str(tmp_path / "c.json")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "velocity" in r.stdout and load_cascade(tmp_path / "c.json").separation == 5.0


def test_synthesis_refuses_what_it_cannot_do_well(tmp_path):
    # hostile models: SIMC on a static plant must not write kp = 8.6e19 with exit 0; 300 states must not run for minutes
    import subprocess
    import sys
    from pathlib import Path

    import control

    from apt_design.models.fsm import FSMModel
    from apt_design.models.modelfile import save_fsm_model

    exe = Path(sys.executable).parent / "apt-synth"
    static = save_fsm_model(tmp_path / "static.json", FSMModel(control.ss([], [], [], [[20.0]]), ()))
    r = subprocess.run([str(exe), "pi", str(static), "--method", "simc", "-o", str(tmp_path / "k.json")],
                       capture_output=True, text=True)
    assert r.returncode == 1 and "does not stabilise" in r.stderr and r.stderr.count("\n") == 1
    n = 201
    big = save_fsm_model(tmp_path / "big.json", FSMModel(control.ss(-np.diag(np.linspace(1e2, 5e3, n)), np.ones((n, 1)),
                                                                    np.ones((1, n)), [[0.0]]), ()))
    for cmd in ("pi", "hinf", "mu"):
        r = subprocess.run([str(exe), cmd, str(big), "-o", str(tmp_path / "k.json")], capture_output=True, text=True)
        assert r.returncode == 2 and "201 states is over the limit of 200" in r.stderr and "--force" in r.stderr
    assert not (tmp_path / "k.json").exists()


@pytest.mark.parametrize("kw,msg", [({"limits": 5}, "limits must be a mapping"),
                                    ({"limits": {"volts": 3}}, "limits must be a mapping"),
                                    ({"limits": {"voltage": "abc"}}, "voltage limit must be a positive number"),
                                    ({"phase_margins": "abc"}, "phase_margins must be three numbers"),
                                    ({"phase_margins": [70, 60]}, "phase_margins must be three numbers"),
                                    ({"phase_margins": [70, 60, 95]}, "phase_margins must be three numbers")])
def test_cascade_stage_refuses_malformed_limits_and_margins(tmp_path, kw, msg):
    from apt_design.stages.cascade import design_gimbal_cascade

    with pytest.raises(ConfigError, match=msg):
        design_gimbal_cascade("paper-gimbal", tmp_path / "c.json", figure=False, **kw)
    assert not (tmp_path / "c.json").exists()
