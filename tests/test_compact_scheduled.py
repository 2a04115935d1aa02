"""The compact MIMO modal form and the compact level-scheduled model (apt_design.identify.modal_mimo,
apt_design.identify.scheduled_compact)."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.identify.modal_mimo import factors_frf, factors_ss, rank_terms, refine_factors


def _random_modal(seed: int, p: int = 3, m: int = 3, n_modes: int = 5, repeated: bool = False, fs: float = 6400.0):
    """A p×m discrete modal system: rank-one residues (a repeated pole with a rank-two one when asked)."""
    rng = np.random.default_rng(seed)
    f = np.sort(rng.uniform(50, 2500, n_modes))
    zeta = rng.uniform(0.005, 0.1, n_modes)
    s = 2 * np.pi * f * (-zeta + 1j * np.sqrt(1 - zeta ** 2))
    pc = np.exp(s / fs)
    mode = np.arange(n_modes)
    if repeated:  # mode 0 twice: a symmetric mirror's tip/tilt pair
        mode = np.concatenate([[0], mode])
    K = mode.size
    cc = rng.standard_normal((p, K)) + 1j * rng.standard_normal((p, K))
    bc = (rng.standard_normal((K, m)) + 1j * rng.standard_normal((K, m))) * (1 - np.abs(pc[mode]))[:, None]
    D = 0.1 * rng.standard_normal((p, m))
    from apt_design.identify.modal_mimo import ModalFactors

    return ModalFactors(mode, cc, bc, np.zeros(0, int), np.zeros((p, 0)), np.zeros((0, m)), D), pc, fs


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 10_000), repeated=st.booleans())
def test_exact_frf_is_recovered_within_the_true_state_budget(seed, repeated):
    # property: noise-free data of a modal system with low-rank residues is fitted to rounding in exactly
    # its own number of states (a repeated pole keeps its rank-two residue)
    true, pc, fs = _random_modal(seed, repeated=repeated)
    f = np.linspace(1.0, 3100.0, 600)
    z = np.exp(2j * np.pi * f / fs)
    G = factors_frf(z, true, pc, np.zeros(0))
    fac = refine_factors([(z, G, pc, np.zeros(0))], rank_terms(z, G, pc, np.zeros(0), true.n_states), 4)
    assert fac.n_states == true.n_states
    err = np.linalg.norm(factors_frf(z, fac, pc, np.zeros(0)) - G) / np.linalg.norm(G)
    assert err < 1e-8
    sys_ = factors_ss(fac, pc, np.zeros(0), 1 / fs)
    assert sys_.nstates == true.n_states
    k = 123
    assert np.allclose(sys_(z[k]), G[k], rtol=1e-8, atol=1e-10 * np.abs(G).max())


def test_a_smaller_budget_drops_the_least_significant_terms():
    true, pc, fs = _random_modal(7, n_modes=6)
    f = np.linspace(1.0, 3100.0, 600)
    z = np.exp(2j * np.pi * f / fs)
    G = factors_frf(z, true, pc, np.zeros(0))
    fac = rank_terms(z, G, pc, np.zeros(0), 8)
    assert fac.n_states == 8
    score = np.linalg.norm(true.cc, axis=0) * np.linalg.norm(true.bc, axis=1) / (1 - np.abs(pc))
    assert sorted(fac.mode.tolist()) == sorted(np.argsort(-score)[:4].tolist())


def _softening_mimo_logs(fs=6400.0, per=2048, levels=(0.1, 0.2, 0.3), reals=4):
    """2×2 plant, a 400 Hz mode softening 1 % per 0.1 V RMS and a fixed 1100 Hz mode; multisine logs."""
    import control

    from apt_design.io import make_log
    from apt_design.sim import excitation

    t = np.arange(2 * per) / fs
    phi1, phi2 = np.array([[1.0], [0.6]]), np.array([[0.4], [-1.0]])

    def plant(level):
        out = 0
        for (f0, zeta, phi) in ((400.0 * (1 - 0.1 * level), 0.02, phi1), (1100.0, 0.03, phi2)):
            wn = 2 * np.pi * f0
            mode = control.ss(control.tf([wn ** 2], [1, 2 * zeta * wn, wn ** 2]))
            out = out + control.series(control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)), phi.T), mode,
                                       control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((2, 0)), phi))
        return control.c2d(out, 1 / fs, "zoh")

    logs = {}
    for lv in levels:
        logs[lv] = []
        for r in range(reals):
            u = np.stack([excitation("multisine", t, 1.0, f0=5, f1=2500, periods=2, seed=100 * r + k)
                          for k in range(2)], axis=1)
            u *= lv / np.sqrt(np.mean(u[:per] ** 2))
            y = np.asarray(control.forced_response(plant(lv), U=u.T).outputs).T
            logs[lv].append(make_log(t, u, y, meta={"fs": fs, "period_samples": per}))
    return logs, per


def test_compact_scheduled_model_follows_a_softening_mode_in_few_states():
    from apt_design.identify.scheduled_compact import fit_compact_scheduled, nrmse_periodic

    logs, per = _softening_mimo_logs()
    train = [lg for lv in logs for lg in logs[lv][:3]]
    m = fit_compact_scheduled(train, 4, states=4)
    assert m.n_states == 4  # two modes, one state pair each (the per-input form needs 8)
    k = int(np.argmin(np.abs(m.s0.imag / (2 * np.pi) - 400.0)))
    # d f/d level = −0.1·400 Hz per V RMS: the fitted shift within 10 %
    assert m.c[k].imag / (2 * np.pi) == pytest.approx(-40.0, rel=0.1)
    for lv in logs:  # the held-out realization at every level
        assert nrmse_periodic(logs[lv][3], m.simulate(logs[lv][3])) < 0.02
    # the fast simulation is the state space at that level
    import control

    lg = logs[0.3][3]
    from apt_design.identify.scheduled import input_level

    y_ss = np.asarray(control.forced_response(m.at(input_level(lg)), U=lg.u.T).outputs).T
    assert np.allclose(m.simulate(lg), y_ss, atol=1e-9 * np.abs(y_ss).max())


def test_compact_command_round_trip_and_predict(tmp_path):
    from apt_design.identify.scheduled_compact import load_compact_scheduled
    from apt_design.io import save_log

    logs, per = _softening_mimo_logs()
    paths = [save_log(tmp_path / f"l{lv}_{k}.npz", lg) for lv, g in logs.items() for k, lg in enumerate(g)]
    exe = Path(sys.executable).parent
    r = subprocess.run([str(exe / "apt-identify"), "scheduled", *map(str, paths), "-o", str(tmp_path / "m.json"),
                        "--states", "4,6", "--candidates", "4"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "structure chosen on held-out logs" in r.stdout and "4 poles/4 states" in r.stdout
    assert "refined schedule" in r.stdout and "lines from" in r.stdout  # the defaults: refined, the cut chosen
    m, d = load_compact_scheduled(tmp_path / "m.json")
    assert d["schema"] == "apt-design/compact-scheduled-model/1" and m.n_states in (4, 6) and len(m.levels) == 3
    r = subprocess.run([str(exe / "apt-sim"), "predict", str(tmp_path / "m.json"), str(paths[-1]), "-o",
                        str(tmp_path / "p.npz")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    with np.load(tmp_path / "p.npz") as z:
        assert np.allclose(np.column_stack([z["y1"], z["y2"]]), m.simulate(logs[0.3][3]))
    r = subprocess.run([str(exe / "apt-identify"), "scheduled", *map(str, paths), "-o", str(tmp_path / "x.json"),
                        "--states", "sixty"], capture_output=True, text=True)
    assert r.returncode == 2 and "--states" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert not (tmp_path / "x.json").exists()
    for opts, field in ((["--f-min", "nan"], "--f-min"), (["--f-min", "-3"], "--f-min"), (["--f-min", "soon"], "--f-min"),
                        (["--form", "modal"], "--form")):
        r = subprocess.run([str(exe / "apt-identify"), "scheduled", *map(str, paths), "-o", str(tmp_path / "x.json"),
                            *opts], capture_output=True, text=True)
        assert r.returncode == 2 and field in r.stderr and len(r.stderr.strip().splitlines()) == 1, (opts, r.stderr)
        assert not (tmp_path / "x.json").exists()


def test_the_stage_records_the_cut_it_chose_and_takes_a_fixed_one():
    import json

    from apt_design.stages.scheduled import identify_compact_scheduled

    logs, _ = _softening_mimo_logs()
    flat = [lg for g in logs.values() for lg in g]
    import tempfile

    with tempfile.TemporaryDirectory() as tmp:
        auto = identify_compact_scheduled(flat, Path(tmp) / "a.json", poles=4, states=4, refine=0)
        fixed = identify_compact_scheduled(flat, Path(tmp) / "f.json", poles=4, states=4, refine=0, f_min=100.0)
        prov = json.loads((Path(tmp) / "a.json").read_text())["provenance"]
        assert prov["f_min_hz"] == auto.f_min and prov["f_min_reason"] == auto.f_min_choice.reason
        assert fixed.f_min == 100.0 and fixed.f_min_choice is None
        assert json.loads((Path(tmp) / "f.json").read_text())["provenance"]["f_min_reason"] == "given"


def test_a_malformed_compact_model_file_is_one_line(tmp_path):
    import json

    from apt_design.errors import ModelError
    from apt_design.identify.scheduled_compact import load_compact_scheduled

    (tmp_path / "m.json").write_text(json.dumps({"schema": "apt-design/compact-scheduled-model/1", "fs": 1.0}))
    with pytest.raises(ModelError, match="malformed compact scheduled model"):
        load_compact_scheduled(tmp_path / "m.json")


def test_the_command_defaults_fit_a_mirror_that_is_not_cubespec():
    # the defaults (poles 32/40 x states 40/60, refined, level slopes, the cut from the logs) on the generated
    # two-mode 2x2 softening mirror: held-out realizations within 1 % at every level, no cut where the
    # realizations agree
    import tempfile

    from apt_design.identify.scheduled_compact import nrmse_periodic
    from apt_design.stages.scheduled import identify_compact_scheduled

    logs, _ = _softening_mimo_logs()
    with tempfile.TemporaryDirectory() as tmp:
        r = identify_compact_scheduled([lg for g in logs.values() for lg in g[:3]], Path(tmp) / "m.json")
    assert r.f_min == 0.0 and r.f_min_choice is not None
    for g in logs.values():
        assert nrmse_periodic(g[3], r.model.simulate(g[3])) < 0.01
