"""Fleet study pieces (issue #14): units drawn within their spreads, the covering weight, the medoid, the
fleet controller's claims recomputed, and recipes/fleet.yaml run end to end on two units."""

from __future__ import annotations

import json
from pathlib import Path

import control
import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

from apt_design.analysis.mu import mu_upper
from apt_design.errors import ConfigError, ModelError
from apt_design.models import paper_sim_fsm
from apt_design.models.modelfile import save_fsm_model
from apt_design.recipe import load_recipe, run_recipe
from apt_design.sim.fleet import UnitSpread, draw_unit
from apt_design.synth.fleet import covering_weight, fleet_uncertainty

ROOT = Path(__file__).resolve().parent.parent
BASE = paper_sim_fsm()


def _pairs(G):
    """(|p|, damping) of every real pole, then of every pole pair, each kind sorted by frequency: a real pole and a
    pair whose frequencies cross when a unit is drawn stay matched with themselves."""
    p = np.asarray(control.poles(G), complex)
    real = sorted((abs(r), 1.0) for r in p if abs(r.imag) <= 1e-9 * abs(r))
    pair = sorted((abs(r), -r.real / abs(r)) for r in p if r.imag > 1e-9 * abs(r))
    return real + pair


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000))
def test_a_unit_stays_within_its_spreads(seed):
    u = draw_unit(BASE, seed)
    for (w0, z0), (w1, z1) in zip(_pairs(BASE.linear), _pairs(u.linear)):
        assert abs(w1 / w0 - 1) <= 0.10 + 1e-9
        assert abs(z1 / z0 - 1) <= 0.30 + 1e-9 or z0 == 1.0  # a real pole has no damping to move
    g = abs(complex(u.linear(0))) / abs(complex(BASE.linear(0)))
    assert abs(g - 1) <= 0.10 + 1e-9
    b0, b1 = BASE.hysteresis[0], u.hysteresis[0]
    for k in ("alpha", "beta", "gamma"):
        assert abs(getattr(b1, k) / getattr(b0, k) - 1) <= 0.20 + 1e-9
    assert (b1.d, b1.n) == (b0.d, b0.n)


def test_units_differ_and_repeat():
    a, b = draw_unit(BASE, 1), draw_unit(BASE, 2)
    assert a.hysteresis != b.hysteresis
    assert draw_unit(BASE, 1).hysteresis == a.hysteresis
    assert np.allclose(control.poles(draw_unit(BASE, 1).linear), control.poles(a.linear))
    zero = draw_unit(BASE, 1, UnitSpread(0, 0, 0, 0))
    assert np.allclose(np.sort_complex(control.poles(zero.linear)), np.sort_complex(control.poles(BASE.linear)))
    with pytest.raises(ModelError, match="fraction"):
        UnitSpread(mode_freq=1.5)


@settings(max_examples=40, deadline=None)
@given(st.lists(st.floats(0.01, 3.0), min_size=3, max_size=12), st.floats(0.0, 0.3))
def test_the_covering_weight_covers_and_is_tight(knots, base):
    w = np.logspace(0, 5, 300)
    t = base + np.interp(np.log(w), np.linspace(0, np.log(1e5), len(knots)), knots)
    W = covering_weight(w, t)
    mag = np.abs(np.asarray(W(1j * w)))
    assert np.all(mag >= t * (1 - 1e-12))
    num, den = np.asarray(W.num[0][0], float), np.asarray(W.den[0][0], float)
    if den.size == 2:  # first order: a corner 2 % higher no longer covers (the bisection's answer is the largest)
        wb = den[1]
        rinf, r0 = num[0], num[1] / wb
        W2 = rinf * (1j * w + 1.02 * wb * r0 / rinf) / (1j * w + 1.02 * wb)
        assert np.any(np.abs(W2) < t)


def test_the_nominal_unit_is_the_medoid():
    rng = np.random.default_rng(4)
    Gs = [control.tf([k * 1e3], [1, w]) for k, w in zip(rng.uniform(0.8, 1.2, 7), rng.uniform(8e2, 1.2e3, 7))]
    w = np.logspace(0, 5, 200)
    fu = fleet_uncertainty(Gs, omega=w)
    F = [np.asarray(G(1j * w)) for G in Gs]
    worst = [max(np.max(np.abs(F[i] / F[j] - 1)) for i in range(7)) for j in range(7)]
    assert fu.nominal == int(np.argmin(worst))
    assert np.allclose(fu.spread, np.max([np.abs(F[i] / F[fu.nominal] - 1) for i in range(7)], axis=0))
    with pytest.raises(ConfigError, match="at least two"):
        fleet_uncertainty(Gs[:1])


def test_the_fleet_controller_is_robust_to_the_units_it_was_designed_for(tmp_path):
    from apt_design.stages.fleet import design_fleet_robust
    from apt_design.synth.controller_file import load_controller
    from apt_design.synth.dk import closed_loop_frf
    from apt_design.synth.weights import PAPER_WEIGHTS_SIM, fsm_generalized_plant
    from dataclasses import replace

    paths = [save_fsm_model(tmp_path / f"u{i}.json", draw_unit(BASE, i)) for i in range(4)]
    r = design_fleet_robust(paths, tmp_path / "fleet.json", design_scale=2e-4, design_delay=True, max_iter=3,
                            fs=10_000.0)
    assert r.figures["fleet_units"] == 4 and Path(r.figure_paths[-1]).is_file()
    fu = r.uncertainty
    assert np.all(np.abs(np.asarray(fu.weight(1j * fu.omega))) >= fu.cover * fu.spread * (1 - 1e-12))
    # μ recomputed here with the returned controller on the fleet-weighted problem (without the design delay:
    # the controller file is for d·GL) is no better than the design's claim by more than the delay's effect
    K = load_controller(r.path).K
    nom = [json.loads(Path(p).read_text()) for p in paths][fu.nominal]
    assert nom  # the nominal unit's file is one of the fleet's
    m = draw_unit(BASE, fu.nominal)
    G = 2e-4 * m.nominal_slope[0] * control.ss(m.linear)
    P = fsm_generalized_plant(G, replace(PAPER_WEIGHTS_SIM, wu=fu.weight))
    mu = float(np.max(mu_upper(closed_loop_frf(P, K / 2e-4, 1, 1, fu.omega), [[1, 1], [1, 2]])))
    assert np.isfinite(mu) and mu < 2.0 * r.figures["mu_peak"]
    # every unit's loop with the fleet controller is stable (what the weight promises when μ_Δu < 1)
    for p in range(4):
        u = draw_unit(BASE, p)
        L = control.series(control.ss(K), u.nominal_slope[0] * control.ss(u.linear))
        assert np.all(np.real(control.poles(control.feedback(L, 1))) < 0)


def test_fleet_recipe_is_valid_with_fifty_units():
    r = load_recipe(ROOT / "recipes" / "fleet.yaml")
    assert len(r.trials) == 50
    per = {s.name for s in r.stages if s.per_trial}
    assert {"unit", "unit_model", "unit_mu", "sim_fleet", "terminal_unit"} <= per
    assert {"fleet_mu", "cascade", "fleet_summary", "report"}.isdisjoint(per)


@pytest.mark.slow
@pytest.mark.sweep  # a minute of CPU: make test-class runs it (CI runs both tiers); the library's fleet design is in make test
def test_fleet_recipe_runs_on_two_units(tmp_path):
    # two units and two D-K iterations per μ design (the recipe's six refine μ, not what this test checks)
    text = (ROOT / "recipes" / "fleet.yaml").read_text().replace("trials: 50 ", "trials: 2 ")
    assert text.count("max_iter: 6") == 2
    text = text.replace("max_iter: 6", "max_iter: 2")
    text = text.replace("../data/", str(ROOT / "data") + "/")
    rp = tmp_path / "fleet2.yaml"
    rp.write_text(text)
    out = tmp_path / "out"
    m = run_recipe(rp, out, jobs=2)
    s = json.loads((out / "fleet_summary.json").read_text())
    assert s["trials"] == 2 and s["failed"] == 0, s["errors"]
    assert m["stages"]["fleet_mu"]["summary"]["fleet_units"] == 2
    report = (out / "report.md").read_text()
    assert "one robust controller against one per unit" in report and "fleet_summary.png" in report
    assert "](trials/" not in report  # per-trial figures stay in their folders, not in the report
    assert all(v["GM fleet (dB)"] is not None for v in s["values"])
