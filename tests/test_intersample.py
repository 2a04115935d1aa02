"""How the input moved between samples (apt_design.sim.hold): the discrete models, their inverses, the
generator, the model file, the identification on logs of each hold and the refusals."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.signal
from hypothesis import given, settings, strategies as st

from apt_design.errors import LogError, ModelError
from apt_design.identify.fsm import identify_fsm
from apt_design.identify.vectfit import hold_to_continuous
from apt_design.io.logs import load_log, make_log, save_log
from apt_design.models import paper_sim_fsm
from apt_design.models.modelfile import fsm_model_from_dict, fsm_model_to_dict
from apt_design.sim.fsm_class import campaign_logs, draw_fsm, kdgl, shape_error
from apt_design.sim.generate import generate_fsm_log
from apt_design.sim.hold import common_intersample, discretize_hold, fine_grid
from apt_design.sim.predict import nrmse, predict


EXE = Path(sys.executable).parent


def _plant(seed):
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, 5))
    A = rng.standard_normal((n, n)) * 300.0
    A -= (np.max(np.linalg.eigvals(A).real) + rng.uniform(50.0, 2000.0)) * np.eye(n)  # stable, poles < fs/2
    return A, rng.standard_normal((n, 1)), rng.standard_normal((1, n)), np.zeros((1, 1))


@pytest.mark.parametrize("hold,method", [("zoh", "zoh"), ("foh", "foh")])
def test_the_discrete_models_are_scipys(hold, method):
    # reference: scipy.signal.cont2discrete (zoh: step invariance; foh: Franklin, Powell & Workman's triangle hold)
    A, B, C, D = _plant(3)
    d = discretize_hold(A, B, C, D, 1e-4, hold)
    Ad, Bd, Cd, Dd, _ = scipy.signal.cont2discrete((A, B, C, D), 1e-4, method=method)
    f = np.logspace(0, 3.6, 30)
    z = np.exp(2j * np.pi * f * 1e-4)
    ours = [(d.Cd @ np.linalg.solve(zi * np.eye(len(A)) - d.Ad, d.Bd) + d.Dd)[0, 0] for zi in z]
    ref = [(Cd @ np.linalg.solve(zi * np.eye(len(A)) - Ad, Bd) + Dd)[0, 0] for zi in z]
    assert np.allclose(ours, ref, rtol=1e-9, atol=0)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), hold=st.sampled_from(["zoh", "foh"]))
def test_the_continuous_model_of_a_discretisation_is_the_model(seed, hold):
    A, B, C, D = _plant(seed)
    d = discretize_hold(A, B, C, D, 1e-4, hold)
    A2, B2, C2, D2 = hold_to_continuous(d.Ad, d.Bd, d.Cd, d.Dd, 1e-4, hold)
    f = np.logspace(0, 3.6, 20)
    G = control.ss(A, B, C, D)(2j * np.pi * f)
    G2 = control.ss(A2, B2, C2, D2)(2j * np.pi * f)
    assert np.max(np.abs(G2 - G) / np.abs(G)) < 1e-7


def test_a_staircase_is_simulated_exactly():
    # the verifier checked by another route: the staircase drawn 200 times finer and joined by straight lines
    m = paper_sim_fsm()
    t = np.arange(400) * 1e-4
    u = 40 * np.sin(2 * np.pi * 30 * t) + 5 * np.sign(np.sin(2 * np.pi * 700 * t))
    y = predict(m, t, u, intersample="zoh").y[:, 0]
    r = 200
    uu = np.repeat(u, r)
    uu = np.r_[uu[0], uu[:-1]]  # each sample is held from its own instant: the step lies just before it
    tt = np.arange(uu.size) * 1e-4 / r
    y_fine = predict(m, tt, uu, intersample="foh").y[::r, 0]
    assert np.max(np.abs(y - y_fine)) < 2e-3 * np.max(np.abs(y))
    assert nrmse(y, predict(m, t, u, intersample="foh").y) > 0.005  # and the hold matters at all (1 % here)


def test_band_limited_interpolation_keeps_the_samples_and_a_smooth_signal():
    t = np.arange(2000) * 1e-4
    u = np.sin(2 * np.pi * 800 * t)[:, None]
    uu, r = fine_grid(u, "bl")
    assert r == 4 and uu.shape == ((2000 - 1) * 4 + 1, 1)
    tt = np.arange(uu.shape[0]) * 1e-4 / r
    inner = slice(400, -400)
    assert np.max(np.abs(uu[inner, 0] - np.sin(2 * np.pi * 800 * tt[inner]))) < 2e-3
    assert np.allclose(uu[::r][200:-200], u[200:-200], atol=2e-3)


def test_the_generator_states_its_hold_and_the_prediction_honours_it():
    m = paper_sim_fsm()
    for hold in ("zoh", "foh", "bl"):
        lg = generate_fsm_log(m, "chirp", duration=0.2, amplitude=0.5, f0=10, f1=2000, intersample=hold)
        assert lg.meta["intersample"] == hold
        err = {h: nrmse(lg.y, predict(m, lg.t, lg.u, intersample=h).y) for h in ("zoh", "foh", "bl")}
        assert min(err, key=err.get) == hold, err
        assert err[hold] < 2e-3


def test_the_model_file_records_the_hold():
    m = paper_sim_fsm()
    d = fsm_model_to_dict(m)
    assert d["intersample"] == "foh"
    d["intersample"] = "zoh"
    assert fsm_model_from_dict(d).intersample == "zoh"
    del d["intersample"]  # a file written before the key: fitted and simulated with straight lines
    assert fsm_model_from_dict(d).intersample == "foh"
    d["intersample"] = "staircase"
    with pytest.raises(ModelError, match="intersample 'staircase' is not one of zoh, foh, bl"):
        fsm_model_from_dict(d, path="m.json")


def test_logs_of_different_holds_are_refused_in_one_line(tmp_path):
    t = np.arange(512) * 1e-4
    a = make_log(t, u=np.sin(t), y=np.sin(t), meta={"intersample": "foh"})
    b = make_log(t, u=np.sin(t), y=np.sin(t), meta={})
    assert common_intersample([a, a]) == "foh"
    with pytest.raises(LogError, match="intersample zoh differs from the first log's foh"):
        common_intersample([a, b])
    p = save_log(tmp_path / "bad.npz", make_log(t, u=np.sin(t), y=np.sin(t), meta={"intersample": "ramp"}))
    with pytest.raises(LogError, match="bad.npz.*intersample 'ramp' is not one of"):
        common_intersample([load_log(p)])


def _campaign(seed, hold):
    d = draw_fsm(seed)
    return d, campaign_logs(d.model, seed=d.seed, noise=d.noise, intersample=hold)


@pytest.fixture(scope="module")
def zoh_identified():
    """Class seed 1 (two lags, modes at 1.2 and 3.3 kHz) logged through a DAC, identified with defaults."""
    d, logs = _campaign(1, "zoh")
    return d, logs, identify_fsm(logs.train)


def _checked(d, logs, res, hold):
    assert res.model.intersample == hold
    right = shape_error(res.model, d.model, logs.train[0])[0]
    assert right < 0.01
    # identified as straight lines, K·d·GL is off by 17 % (zoh logs) and 0.95 % (smooth logs), against 0.3 %
    wrong = identify_fsm(logs.train, intersample="foh")
    assert shape_error(wrong.model, d.model, logs.train[0])[0] > 2 * right


def test_identification_under_a_dacs_hold_gives_the_mirror(zoh_identified):
    _checked(*zoh_identified, "zoh")


@pytest.mark.sweep
def test_identification_of_smooth_logs_gives_the_mirror():
    d, logs = _campaign(1, "bl")
    _checked(d, logs, identify_fsm(logs.train), "bl")


def test_identification_does_not_depend_on_log_order_or_output_unit(zoh_identified, tmp_path):
    # the same logs in another order, their angle written in arcseconds: the same model (metamorphic)
    d, logs, base = zoh_identified
    arcsec = 1e-6 * 180 / np.pi * 3600  # arcsec per µrad
    moved = [load_log(save_log(tmp_path / f"l{i}.npz", make_log(lg.t, u=lg.u[:, 0], y=lg.y[:, 0] * arcsec, meta=lg.meta,
                                                                 units={"t": "s", "u": "V", "y": "arcsec"})))
             for i, lg in enumerate(logs.train)]
    other = identify_fsm([moved[i] for i in (2, 0, 3, 1)])
    f = np.logspace(0, 3.3, 60)
    assert np.max(np.abs(kdgl(other.model, f) / kdgl(base.model, f) - 1)) < 1e-5


def test_commands_state_and_refuse_the_hold(tmp_path):
    out = tmp_path / "c.npz"
    r = subprocess.run([str(EXE / "apt-sim"), "generate", "paper-fsm", "-e", "chirp", "--f1", "1000", "--duration",
                        "0.1", "--intersample", "zoh", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(str(np.load(out)["meta"]))["intersample"] == "zoh"
    r = subprocess.run([str(EXE / "apt-identify"), "fsm", str(out), "--intersample", "ramp", "-o",
                        str(tmp_path / "m.json")], capture_output=True, text=True)
    assert r.returncode != 0 and "Traceback" not in r.stderr and "ramp" in r.stderr
    assert not (tmp_path / "m.json").exists()



def test_the_output_error_fit_takes_each_logs_offset_and_drift():
    # from the true poles: with the trend columns the fit stays at the mirror, without them the offsets bend it
    from apt_design.identify.output_error import fit_output_error
    from apt_design.models import FSMModel
    from apt_design.sim.fsm_class import standard_logs

    d = draw_fsm(1)
    logs = standard_logs(d, intersample="zoh", offset_y=2.5, drift_y=0.3)
    err = {}
    for trend in (None, 2):
        fit = fit_output_error(logs.train, np.linalg.eigvals(d.model.linear.A), d.model.hysteresis[0], fit_n=False,
                               trend=trend, max_nfev=20, sigma=[d.noise] * 4)
        err[trend] = shape_error(FSMModel(fit.linear, (fit.hysteresis,), intersample="zoh"), d.model, logs.train[0])[0]
        if trend is not None:
            assert all(abs(c[0] - 2.5) < 0.35 for c in fit.trends) and all(len(c) == 3 for c in fit.trends)
    assert err[2] < 0.01 < 0.05 < err[None], err


@pytest.mark.sweep
def test_offsets_and_drift_are_fitted_with_the_dynamics():
    # a 2.5 µrad sensor offset and a 0.3 µrad drift at 0.05 Hz on every DAC-logged log (issue 38's rig): fitted as
    # each log's Legendre trend, K·d·GL stays the mirror's (without them it is off by 92 % on this plant,
    # benchmarks/identify_class.py --variant offset) and the held-out logs are at their noise floor
    from apt_design.sim.fsm_class import held_out_scores, standard_logs

    d = draw_fsm(1)
    logs = standard_logs(d, intersample="zoh", offset_y=2.5, drift_y=0.3)
    res = identify_fsm(logs.train, trend=2)
    assert shape_error(res.model, d.model, logs.train[0])[0] < 0.01
    offsets = [c[0] for c in res.model.fit["joint_refinement"]["trend"]["coefficients_per_log"]]
    assert all(abs(o - 2.5) < 0.35 for o in offsets), offsets  # the offset, plus the drift's mean over the log
    assert all(a <= max(0.002, 2 * b) for a, b in held_out_scores(res.model, logs, trend=2))
    assert all(r["nrmse_pct"] < 0.05 for r in res.per_log if r["role"] == "hysteresis")  # the offsets removed


@pytest.mark.sweep
def test_logs_whose_residual_is_an_offset_are_refused_with_the_remedy():
    from apt_design.sim.fsm_class import standard_logs

    logs = standard_logs(draw_fsm(400), intersample="zoh", offset_y=2.5, drift_y=0.3)
    with pytest.raises(LogError, match=r"mostly an offset \(2\.\d+ urad\): fit each log's offset with --trend 0"):
        identify_fsm(logs.train)


@pytest.mark.parametrize("hold", ["zoh", "foh", "bl"])
@pytest.mark.parametrize("kind,kw", [("chirp", dict(f0=1, f1=1000, amplitude=0.5)), ("sine", dict(freq=2, amplitude=50))])
def test_an_input_offset_is_an_output_offset(hold, kind, kw):
    # Bouc-Wen's loop moves with the input's increments only and GL is linear, so a mirror settled on an input
    # offset u0 answers the same input u0 higher by K·d·u0 (metamorphic; inputs that start at 0, whose memory is
    # the same from rest)
    m = paper_sim_fsm()
    a = generate_fsm_log(m, kind, duration=0.5, intersample=hold, seed=3, **kw)
    b = generate_fsm_log(m, kind, duration=0.5, intersample=hold, seed=3, offset_u=0.02, **kw)
    step = float(np.real(m.linear(0))) * m.hysteresis[0].d * 0.02
    assert np.max(np.abs(b.u - a.u)) < 1e-9
    assert np.max(np.abs(b.y - a.y - step)) < 1e-4 * step
    assert b.meta["input_offset_V"] == 0.02 and "input_offset_V" not in a.meta


def test_a_log_that_starts_away_from_zero_starts_with_a_jump_from_the_offset():
    # the mirror settled on the offset sees the random log's first value as a jump, which its loop remembers;
    # from rest the simulation takes that value as the start of the loop (docs/identify.md)
    m = paper_sim_fsm()
    kw = dict(duration=0.5, amplitude=30, f1=10, intersample="zoh", seed=3)
    a, b = generate_fsm_log(m, "random", **kw), generate_fsm_log(m, "random", offset_u=0.02, **kw)
    step = float(np.real(m.linear(0))) * m.hysteresis[0].d * 0.02
    assert abs(a.u[0, 0]) > 1 and np.max(np.abs(b.y - a.y - step)) > 10 * step


def test_the_generator_command_takes_the_offsets(tmp_path):
    out = tmp_path / "s.npz"
    r = subprocess.run([str(EXE / "apt-sim"), "generate", "paper-fsm", "-e", "sine",
                        "--freq", "5", "--duration", "0.2", "--offset-y", "2.5", "--drift-y", "0.3", "--offset-u",
                        "0.02", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    meta = json.loads(str(np.load(out)["meta"]))
    assert (meta["offset_urad"], meta["drift_urad"], meta["input_offset_V"]) == (2.5, 0.3, 0.02)
