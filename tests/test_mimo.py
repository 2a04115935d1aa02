"""The MIMO robust controller of a multi-level mirror: disk margins, the μ design, its header, the recipe."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest

from apt_design.errors import ConfigError
from apt_design.analysis.mimo_loop import mimo_loop, multiloop_disk_margin
from test_compact_scheduled import _softening_mimo_logs
from test_export import run_header


def test_multiloop_disk_margin_of_one_loop_is_python_controls_disk_margin():
    # independent reference: python-control's disk_margins (skew 0) of the same discrete SISO loop
    dt = 1e-3
    G = control.ss([[0.95, 0.1], [-0.1, 0.95]], [[0.0], [0.1]], [[1.0, 0.0]], [[0.0]], dt)
    K = control.ss([[1.0]], [[1.0]], [[0.05]], [[0.2]], dt)  # PI: disk GM ≈ 6.3 dB
    lp = mimo_loop(G, K, n_freq=4000)
    Z = control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]], dt)  # the loop's computation delay
    L = control.series(K, Z, G)
    w = 2 * np.pi * lp.f
    dm = np.asarray(control.disk_margins(L, w, skew=0.0, returnall=True)[0], float).ravel()
    assert lp.stable
    assert lp.input_alpha == pytest.approx(float(dm.min()), rel=2e-3)
    assert lp.output_alpha == pytest.approx(float(dm.min()), rel=2e-3)


def test_multiloop_margin_is_below_each_loop_at_a_time():
    # two loops perturbed at once cannot tolerate more than either one alone
    rng = np.random.default_rng(3)
    S = 0.5 * np.eye(2)[None] + 0.4 * (rng.standard_normal((50, 2, 2)) + 1j * rng.standard_normal((50, 2, 2)))
    a, _, _ = multiloop_disk_margin(S)
    for i in range(2):
        ai, _, _ = multiloop_disk_margin(S[:, i:i + 1, i:i + 1])
        assert a <= ai * (1 + 1e-6)


@pytest.fixture(scope="module")
def recipe_run(tmp_path_factory):
    """The small MIMO recipe (RECIPE) run once on generated multi-level logs: its outputs feed every test here."""
    from apt_design.io import save_log

    tmp = tmp_path_factory.mktemp("mimo")
    logs, _ = _softening_mimo_logs()
    paths = [save_log(tmp / f"l{int(1000 * lv)}_{k}.npz", lg) for lv, g in logs.items() for k, lg in enumerate(g)]
    (tmp / "r.yaml").write_text(RECIPE.format(logs=", ".join(p.name for p in paths)))
    exe = Path(sys.executable).parent
    r = subprocess.run([str(exe / "apt-run"), str(tmp / "r.yaml"), "--out", str(tmp / "out")],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-2000:]
    return tmp / "out"


@pytest.fixture(scope="module")
def small_model(recipe_run):
    """The recipe's compact scheduled 2×2 model (identified from the generated logs)."""
    from apt_design.identify.scheduled_compact import load_compact_scheduled

    path = recipe_run / "identified.json"
    return path, load_compact_scheduled(path)[0]


@pytest.fixture(scope="module")
def small_controller(recipe_run):
    """The recipe's μ controller file and the figures its design recorded."""
    from types import SimpleNamespace

    from apt_design.synth.controller_file import load_controller

    path = recipe_run / "controller.json"
    return SimpleNamespace(path=path, figures=load_controller(path).figures)


def test_mimo_design_is_verified_at_every_level_and_exports_a_matching_header(small_model, small_controller,
                                                                              tmp_path):
    from apt_design.stages.export import export_artefact
    from apt_design.synth.controller_file import load_controller

    _, m = small_model
    r = small_controller
    f = r.figures
    assert f["mu_peak"] < 1.0
    for lv, loop in f["loops"].items():
        assert loop["stable"] and loop["input_disk_gm_db"] >= 3.0 and loop["output_disk_pm_deg"] >= 30.0, (lv, loop)
    # the Tustin map of the file at the control rate is the discrete controller the margins were computed on
    c = load_controller(r.path)
    Kd = control.sample_system(c.K, 1 / m.fs, method="tustin")
    for lv in m.levels:
        assert mimo_loop(m.at(lv), Kd).stable
    js = export_artefact(r.path, fs=m.fs, fmt="json", name="mimo", out=tmp_path / "k_d.json")
    d = json.loads(js.path.read_text())
    Ad, Bd, Cd, Dd = (np.array(d[k]) for k in ("Ad", "Bd", "Cd", "Dd"))
    rng = np.random.default_rng(1)
    e = rng.standard_normal((400, 2))
    x, ref = np.zeros(Ad.shape[0]), []
    for ek in e:
        ref.append(Cd @ x + Dd @ ek)
        x = Ad @ x + Bd @ ek
    ref = np.array(ref)
    # the exported realization is the designed discrete controller (same input-output map)
    y_k = np.asarray(control.forced_response(Kd, U=e.T).outputs).T
    assert np.max(np.abs(ref - y_k)) <= 1e-8 * np.max(np.abs(y_k))
    h = export_artefact(r.path, fs=m.fs, fmt="c", name="mimo", out=tmp_path / "k.h")
    yc = run_header(tmp_path, h.path, "mimo", e, mimo=True, nout=2)
    assert np.max(np.abs(yc - ref)) <= 1e-9 * np.max(np.abs(ref))


def test_a_bandwidth_that_cannot_be_robust_is_refused(small_model, tmp_path):
    from apt_design.errors import SynthesisError
    from apt_design.stages.mimo import design_mimo_controller

    path, _ = small_model
    with pytest.raises(SynthesisError, match="lower bandwidth_hz"):
        design_mimo_controller(path, tmp_path / "k.json", bandwidth_hz=1200.0, order=8, max_iter=1)
    assert not (tmp_path / "k.json").exists()


def test_the_default_bandwidth_is_the_largest_the_search_verified_at_every_level(small_model, tmp_path):
    from apt_design.stages.mimo import MARGIN_FLOOR, design_mimo_controller

    path, m = small_model
    # a band whose top fails μ: two bisections for μ < 1 from its bottom, then steps down to the margin floor
    r = design_mimo_controller(path, tmp_path / "k.json", order=8, max_iter=1, steps=2, min_hz=2.6, max_hz=170.0)
    f = r.figures
    trials = f["bandwidth_trials"]
    passed = [t["bandwidth_hz"] for t in trials if t["passed"]]
    assert f["bandwidth"] == "auto" and len(trials) >= 4 and f["bandwidth_target_hz"] == max(passed)
    assert any(not t["passed"] and t["bandwidth_hz"] > max(passed) for t in trials)  # the next one up failed
    for lp in f["loops"].values():  # the kept design holds the floor on every level, and μ < 1
        assert lp["stable"] and min(lp["input_disk_gm_db"], lp["output_disk_gm_db"]) >= MARGIN_FLOOR[0]
    assert f["mu_peak"] < 1 and any(p.name == "k_bandwidth.png" for p in r.figure_paths)
    with pytest.raises(ConfigError, match="min_hz < max_hz"):
        design_mimo_controller(path, tmp_path / "k2.json", min_hz=100.0, max_hz=50.0)


def test_a_plant_the_controller_does_not_hold_is_refused_unless_allowed(small_model, small_controller, tmp_path):
    from apt_design.errors import SynthesisError
    from apt_design.stages.mimo import simulate_mimo

    _, m = small_model
    lv = m.levels[0]
    plants = {"nominal": m.at(lv), "sign flipped": -m.at(lv)}  # positive feedback: the loop must be unstable
    with pytest.raises(SynthesisError, match="sign flipped is unstable"):
        simulate_mimo(small_controller.path, plants, tmp_path, "loops")
    assert not list(tmp_path.glob("loops_*.png"))
    r = simulate_mimo(small_controller.path, plants, tmp_path, "loops", allow_unstable=True)
    assert "sign flipped is unstable" in r.refusal and not r.figures["sign flipped"]["stable"]
    assert r.figures["nominal"]["stable"] and (tmp_path / "loops_steps.png").exists()


RECIPE = """
name: small-mimo
fs: 6400
stages:
  identified:
    kind: identify-scheduled
    logs: [{logs}]
    options: {{form: compact, poles: 4, states: [4, 6]}}
  independent:
    kind: identify-scheduled
    logs: [{logs}]
    options: {{form: per-input, poles: 4}}
  controller:
    kind: synth-mimo
    model: identified
    options: {{bandwidth_hz: 40.0, peak_sensitivity: 1.5, order: 8, max_iter: 1}}
  header:
    kind: export
    artefact: controller
    options: {{format: c, name: small, method: tustin}}
  loops:
    kind: simulate-mimo
    controller: controller
    models: [identified, independent]
    options: {{duration: 0.02}}
  report:
    kind: report
"""


def test_the_mimo_recipe_runs_end_to_end(recipe_run):
    rep = (recipe_run / "report.md").read_text()
    for head in ("## Identification: one model for every excitation level", "## MIMO controller `controller`",
                 "## Closed loops `loops`", "compact 300 mV", "per-input 100 mV"):
        assert head in rep
    res = json.loads((recipe_run / "manifest.json").read_text())
    assert res
    assert (recipe_run / "header.h").exists() and (recipe_run / "loops_steps.png").exists()


def test_the_search_bisects_for_mu_then_steps_down_past_near_misses_of_the_margins(monkeypatch):
    """The search's logic on a stand-in design: μ = bandwidth / 60 Hz (μ < 1 below 60 Hz) and margins below the
    floor from 30 to 55 Hz (the shape of the CubeSpec trade curve). A top-down scan of the margins would stop at
    the first near miss; the search finds the largest bandwidth with μ < 1, then steps down by WALK_FACTOR to the
    largest bandwidth of its walk that keeps the floor, and never keeps a design that missed it."""
    import apt_design.stages.mimo as sm

    def stand_in(m, G0, others, bw, floor, design, progress):
        mu, margins_ok = bw / 60.0, not 30.0 < bw < 55.0
        passed = mu < 1 and margins_ok
        gm, pm = (5.0, 40.0) if margins_ok else (2.0, 20.0)
        return sm._Trial(bw, passed, mu, gm, pm, "" if passed else "missed"), ("design", bw), ("loops", bw)

    monkeypatch.setattr(sm, "_design_at", stand_in)
    d, loops, trials = sm._search(None, None, None, (12.8, 800.0, 0.32), 5, sm.MARGIN_FLOOR, {}, None)
    kept = d[1]
    assert loops == ("loops", kept) and kept <= 30.0
    assert kept == max(t.bandwidth_hz for t in trials if t.passed)
    top_mu = max(t.bandwidth_hz for t in trials if t.mu < 1)
    assert 50.0 < top_mu < 60.0  # five bisections from 12.8-800 Hz close in on μ = 1
    assert kept == pytest.approx(top_mu * sm.WALK_FACTOR ** round(np.log(kept / top_mu) / np.log(sm.WALK_FACTOR)))
    # nothing with μ < 1 in the band: refused with the remedy
    monkeypatch.setattr(sm, "_design_at", lambda m, G0, o, bw, f, d, p: (sm._Trial(bw, False, 2.0, 0, 0, "μ"), None,
                                                                          None))
    from apt_design.errors import SynthesisError

    with pytest.raises(SynthesisError, match="lower min_hz"):
        sm._search(None, None, None, (12.8, 800.0, 12.8), 5, sm.MARGIN_FLOOR, {}, None)
