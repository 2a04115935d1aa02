"""Logs as a rig writes them: an input delay (apt_design.sim.delay) simulated exactly, whole and fractional samples,
under every hold and in the closed loop; recorded by the model file; stated to the identification and the designs;
and an output measured as a displacement at a lever arm."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from apt_design.errors import ConfigError, ModelError
from apt_design.identify.output_error import fit_output_error
from apt_design.models import FSMModel, paper_sim_fsm
from apt_design.models.modelfile import fsm_model_from_dict, fsm_model_to_dict
from apt_design.sim.delay import delay_states, split_delay
from apt_design.sim.generate import generate_fsm_log
from apt_design.sim.predict import predict, predict_log

EXE = Path(sys.executable).parent
FS = 1e4


def _linear(m: FSMModel) -> FSMModel:
    return replace(m, hysteresis=())


def _input(n, seed):
    u = np.cumsum(np.random.default_rng(seed).standard_normal(n)) * 0.5
    return u - u[0]  # from rest: the first sample is zero


def test_a_whole_delay_is_a_shift():
    A, B = np.array([[-3.0, 1.0], [0.0, -50.0]]), np.array([[0.0], [50.0]])
    X = np.random.default_rng(1).standard_normal((20, 2))
    v = np.random.default_rng(2).standard_normal((20, 1))
    for hold in ("zoh", "foh"):
        Xd, vd = delay_states(X, v, A, B, 1e-4, hold, 3.0)
        assert np.array_equal(Xd[3:], X[:-3]) and not Xd[:3].any() and np.array_equal(vd[3:], v[:-3])
    assert split_delay(2.0000000001) == (2, 0.0) and split_delay(0.5) == (0, 0.5)


@pytest.mark.parametrize("hold,delay", [("zoh", 1.375), ("foh", 0.5), ("foh", 2.75)])
def test_a_fractional_delay_matches_the_generator_on_its_finer_grid(hold, delay):
    # reference: the generator runs the undelayed plant on a grid that makes the delay whole steps and shifts it there
    # (an independent path); a linear plant, so the straight lines are exact on either grid
    m = _linear(paper_sim_fsm())
    lg = generate_fsm_log(m, "multisine", duration=0.2, amplitude=1.0, f0=5, f1=3000, intersample=hold,
                          delay=delay / FS, oversample=1)
    y = predict_log(replace(m, delay=delay / FS), lg).y
    assert np.max(np.abs(y - lg.y)) < 1e-9 * np.max(np.abs(lg.y))
    assert np.max(np.abs(predict_log(m, lg).y - lg.y)) > 1e-2 * np.max(np.abs(lg.y))  # the delay matters
    assert lg.meta["truth_delay_s"] == pytest.approx(delay / FS)


def test_a_whole_delay_of_a_smooth_input_shifts_its_prediction():
    m = paper_sim_fsm()
    t = np.arange(3000) / FS
    u = 30 * np.sin(2 * np.pi * 7 * t) * np.sin(2 * np.pi * 0.5 * t)
    y0 = predict(m, t, u, intersample="bl").y
    y2 = predict(replace(m, delay=2 / FS), t, u, intersample="bl").y
    assert np.allclose(y2[2:], y0[:-2], rtol=0, atol=1e-9 * np.abs(y0).max()) and not y2[:2].any()


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 1000), hold=st.sampled_from(["zoh", "foh"]), steps=st.integers(1, 40))
def test_a_delay_is_the_same_as_an_input_that_starts_later(seed, hold, steps):
    # metamorphic: the delay d on u is the delay d - 1 on u one sample later (u from rest), hysteresis included
    d = 1.0 + steps / 16
    m = paper_sim_fsm()
    t = np.arange(600) / FS
    u = 20 * _input(600, seed)
    y = predict(replace(m, delay=d / FS), t, u, intersample=hold).y
    later = predict(replace(m, delay=(d - 1) / FS), t, np.r_[0.0, u[:-1]], intersample=hold).y
    assert np.allclose(y, later, rtol=0, atol=1e-9 * max(np.abs(y).max(), 1.0))


def test_the_model_file_records_the_delay():
    m = replace(paper_sim_fsm(), delay=1.25e-4)
    d = fsm_model_to_dict(m)
    assert d["input_delay_s"] == 1.25e-4 and fsm_model_from_dict(d).delay == 1.25e-4
    assert "input_delay_s" not in fsm_model_to_dict(paper_sim_fsm())  # none: the key is left out, read as 0
    assert fsm_model_from_dict(fsm_model_to_dict(paper_sim_fsm())).delay == 0.0
    for bad in (-1e-4, "1e-4", float("nan"), 5.0):
        with pytest.raises(ModelError, match="input_delay_s|delay"):
            fsm_model_from_dict({**d, "input_delay_s": bad}, path="m.json")


def test_the_output_error_fit_holds_the_stated_delay_and_why_it_is_stated():
    # held at the truth, noise-free logs are fitted exactly and GL is the truth's; held 0.3 samples off they are
    # fitted almost as well (every residue is free, so the zeros take up the delay) and GL is not the mirror's
    m = paper_sim_fsm()
    md = replace(m, delay=1.375 / FS)
    logs = [generate_fsm_log(md, "chirp", duration=0.5, amplitude=0.5, f0=5, f1=2000, intersample="zoh", seed=1),
            generate_fsm_log(md, "sine", duration=0.5, amplitude=50, freq=4, intersample="zoh", seed=2)]
    poles = np.linalg.eigvals(m.linear.A)
    f = np.logspace(1, 3, 30)
    G0 = m.hysteresis[0].d * np.array([complex(m.linear(2j * np.pi * x)) for x in f])  # K·d·GL: the scale-free product
    fits = [fit_output_error(logs, poles, m.hysteresis[0], fit_n=False, delay=d) for d in (1.375, 1.075)]
    err = [np.max(np.abs(ft.hysteresis.d * np.array([complex(ft.linear(2j * np.pi * x)) for x in f]) / G0 - 1))
           for ft in fits]
    assert fits[0].delay == 1.375 and max(fits[0].rms_rel) < 1e-9 and err[0] < 1e-6
    assert max(fits[1].rms_rel) < 1e-7 and err[1] > 0.1  # 4e-9 and 19 % here


def test_a_generated_delay_must_fit_the_finest_grid_and_commands_take_it(tmp_path):
    with pytest.raises(ConfigError, match="1/64"):
        generate_fsm_log(paper_sim_fsm(), "sine", duration=0.01, amplitude=1, freq=100, delay=0.3 / 64 / FS)
    out = tmp_path / "c.npz"
    r = subprocess.run([str(EXE / "apt-sim"), "generate", "paper-fsm", "-e", "chirp", "--f1", "1000", "--duration",
                        "0.1", "--intersample", "zoh", "--delay", "1.5", "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert json.loads(str(np.load(out)["meta"]))["truth_delay_s"] == pytest.approx(1.5e-4)
    r = subprocess.run([str(EXE / "apt-identify"), "fsm", str(out), "--delay", "99", "-o", str(tmp_path / "m.json")],
                       capture_output=True, text=True)
    assert r.returncode != 0 and "Traceback" not in r.stderr and "--delay" in r.stderr
    assert not (tmp_path / "m.json").exists()


@pytest.mark.sweep
def test_a_stated_delay_gives_the_mirror_and_an_unstated_one_does_not():
    from apt_design.identify.fsm import identify_fsm
    from apt_design.sim.fsm_class import draw_fsm, kdgl, standard_logs

    d = draw_fsm(400)
    logs = standard_logs(replace(d, model=replace(d.model, delay=1.5 / FS)), intersample="zoh")
    f = np.logspace(0, 3, 100)
    stated = identify_fsm(logs.train, delay_samples=1.5)
    assert stated.model.delay == pytest.approx(1.5 / FS)
    err = np.max(np.abs(kdgl(stated.model, f) / kdgl(d.model, f) - 1))
    assert err < 0.01
    unstated = identify_fsm(logs.train)
    assert np.max(np.abs(kdgl(unstated.model, f) / kdgl(d.model, f) - 1)) > 10 * max(err, 1e-3)


def test_a_controller_is_designed_and_checked_with_the_models_delay(tmp_path):
    # the plant d·GL carries the model's delay (Padé) on top of the loop's 1.5 samples: the same PI loses the phase
    # the delay takes at the crossover
    from apt_design.models.modelfile import save_fsm_model
    from apt_design.stages.pi import design_fsm_pi

    pm = {}
    for d in (0.0, 2.0):
        path = save_fsm_model(tmp_path / f"m{d:g}.json", replace(paper_sim_fsm(), delay=d / FS))
        res = design_fsm_pi(path, tmp_path / f"pi{d:g}.json", method="given", kp=0.0052, ki=23.0, figure=False)
        pm[d] = (res.design.margins.phase_margin_deg, res.design.margins.crossover_hz)
    drop = 360.0 * pm[0.0][1] * 2.0 / FS
    assert pm[0.0][0] - pm[2.0][0] == pytest.approx(drop, rel=0.05)
    assert paper_sim_fsm().plant().nstates == paper_sim_fsm().linear.nstates
    assert replace(paper_sim_fsm(), delay=1e-4).plant().nstates == paper_sim_fsm().linear.nstates + 4


@pytest.mark.parametrize("delay", [0.0, 1.0, 1.7])
def test_the_closed_loop_runs_the_plant_with_its_delay(delay):
    # the loop's applied input, replayed open loop through the delayed model under the DAC's hold, gives the loop's
    # output: the augmented discrete plant is the exact delayed one (compiled and Python loops alike)
    import control

    from apt_design.export import discretize
    from apt_design.sim.closed_loop import simulate_fsm_loop

    m = replace(paper_sim_fsm(), delay=delay / FS)
    kd = discretize(control.ss(control.tf([0.0052, 23.0], [1, 0])), FS)
    t = np.arange(3000) / FS
    r = np.where(t > 0.01, 100.0, 0.0)
    run = simulate_fsm_loop(m, kd, t, r)
    slow = simulate_fsm_loop(m, kd, t, r, fast=False)
    assert np.allclose(run.y, slow.y, rtol=0, atol=1e-9 * np.abs(run.y).max())
    replay = predict(m, t, run.u, intersample="zoh").y[:, 0]
    assert np.allclose(replay, run.y, rtol=0, atol=1e-9 * np.abs(run.y).max())
    assert abs(run.y[-1] - 100.0) < 5.0


def test_an_output_in_metres_with_a_lever_arm_is_the_same_angle(tmp_path):
    # the same log written in µrad, in mrad, and as a displacement in mm at a 0.2 m lever arm loads as one angle
    from apt_design.errors import LogError
    from apt_design.io.logs import load_log, make_log, save_log

    lg = generate_fsm_log(paper_sim_fsm(), "sine", duration=0.05, amplitude=20, freq=50)
    ref = load_log(save_log(tmp_path / "a.npz", lg))
    ways = {"mrad.csv": (1e-3, {}, "mrad"), "mm.npz": (0.2 * 1e-3, {"lever_arm_m": 0.2}, "mm"),
            "um.csv": (0.5, {"lever_arm_m": "0.5"}, "um")}
    for name, (scale, meta, unit) in ways.items():
        p = save_log(tmp_path / name, make_log(lg.t, u=lg.u[:, 0], y=lg.y[:, 0] * scale, meta={**lg.meta, **meta},
                                                 units={"t": "s", "u": "V", "y": unit}))
        got = load_log(p)
        assert got.units["y"] == "urad" and np.allclose(got.y, ref.y, rtol=1e-12, atol=0), name
    for meta, unit, msg in (({"lever_arm_m": -1.0}, "mm", "positive"), ({"lever_arm_m": 0.2}, "urad", "length")):
        p = save_log(tmp_path / "bad.npz", make_log(lg.t, u=lg.u[:, 0], y=lg.y[:, 0], meta={**lg.meta, **meta},
                                                    units={"t": "s", "u": "V", "y": unit}))
        with pytest.raises(LogError, match=msg):
            load_log(p)
