"""The composite FSM law (apt_design.sim.composite, synth.composite): its pieces, its loop, its file and its header.

References: the Bouc-Wen law of docs/physics.md, Bouc-Wen (the inverse is checked against the forward law), the additive
composite against the older loop (precomputed LS-SVM feedforward, apt_design.sim.closed_loop), the C header
against the Python law sample by sample through saturation.
"""

import json
import subprocess
from pathlib import Path

import control
import numpy as np
import pytest
from conftest import FULL
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.errors import ConfigError, ModelError, SynthesisError
from apt_design.export import discretize
from apt_design.stages.export import export_artefact
from apt_design.io import load_log
from apt_design.laws.bouc_wen import bw_inverse_step, bw_law_step, bw_step
from apt_design.lssvm import train_inverse
from apt_design.models import paper_prototype_fsm, paper_sim_fsm
from apt_design.models.fsm import FSMModel
from apt_design.models.hysteresis import BoucWen
from apt_design.sim.closed_loop import simulate_fsm_loop
from apt_design.sim.composite import is_delay_line, law_replay, simulate_composite
from apt_design.sim.excitation import pointing_reference, scanning_reference
from apt_design.stages.composite import step_response
from apt_design.stages.robust import design_fsm_robust
from apt_design.synth.composite import design_composite, feedforward_filter
from apt_design.synth.composite_file import composite_from_dict, load_composite, save_composite
from apt_design.synth.controller_file import load_controller

from test_export import CC, CFLAGS

ROOT = Path(__file__).resolve().parents[1]
FS = 10_000.0


@pytest.fixture(scope="module")
def feedback(tmp_path_factory):
    """An H∞ feedback on the paper plant (the paper's weights of docs/physics.md, the recipe's design scale and delay): 4 s."""
    p = tmp_path_factory.mktemp("k") / "hinf.json"
    design_fsm_robust("paper-fsm", p, weights="paper-sim", design_scale=2e-4, design_delay=True, fs=FS)
    ctrl = load_controller(p)
    return ctrl, discretize(ctrl.K, FS, "tustin", ctrl.figures.get("crossover_hz"))


@pytest.fixture(scope="module")
def lssvm():
    m = paper_sim_fsm()
    return train_inverse(m, [load_log(ROOT / "data" / "fsm_sine_1hz_50V.npz")], n_train=600, keep=60, nh=1).inverse


@settings(max_examples=40, deadline=None)
@given(d=st.floats(0.8, 2.0), a=st.floats(-0.6, 0.4), b=st.floats(0.005, 0.05), gf=st.floats(-0.95, 0.95),
       n=st.sampled_from([1.0, 0.8, 1.5, 2.0]), seed=st.integers(0, 10_000))
def test_bouc_wen_inverse_reaches_its_target_on_random_paths(d, a, b, gf, n, seed):
    # property: the forward law (docs/physics.md, Bouc-Wen; exact per branch for n = 1, the plant's RK4 otherwise) of the
    # inverse's answer is the target, over the bounded (dissipative) class |γ| < β of increasing loops
    g = gf * b
    if d + a <= 0.2 * d:
        return
    rng = np.random.default_rng(seed)
    h, u0 = 0.0, 0.0
    for k in range(300):
        v = (d * u0 + h) + (rng.normal(0, 40) if k % 30 == 0 else rng.normal(0, 1))
        u = bw_inverse_step(h, u0, v, d, a, b, g, n)
        he = bw_law_step(h, u0, u, a, b, g, n)
        assert abs(d * u + he - v) <= 1e-9 * (1 + abs(v))
        if n == 1.0:
            assert he == bw_step(h, u0, u, a, b, g)
        h, u0 = he, u


def test_the_law_inverts_a_bouc_wen_of_any_exponent_as_the_plant_runs_it():
    # the inverse's state update is the plant's own kernel for its n: a target path inverted sample by sample and
    # played through the model's Bouc-Wen comes back to within the inverse's tolerance
    for bw in (BoucWen(1.4, -0.24, 2.5e-3, 4e-5, 2.0), BoucWen(1.2, -0.3, 0.05, 0.01, 1.5),
               BoucWen(1.3, -0.3, 0.1, 0.02, 0.7)):
        tg = np.cumsum(np.random.default_rng(1).normal(0, 0.5, 2000))
        h, u0, us = 0.0, 0.0, []
        for v in tg:
            u = bw_inverse_step(h, u0, v, bw.d, bw.alpha, bw.beta, bw.gamma, bw.n)
            h, u0 = bw_law_step(h, u0, u, bw.alpha, bw.beta, bw.gamma, bw.n), u
            us.append(u)
        assert np.max(np.abs(bw.apply(np.r_[0.0, us])[1:] - tg)) <= 1e-9 * np.ptp(tg), bw


def test_feedforward_filter_has_unit_dc_gain_and_moves_only_the_slow_poles():
    m = paper_prototype_fsm()
    F = feedforward_filter(m, FS, speedup=3.0, real_speedup=2.0)
    assert abs(complex(F(0)) - 1) < 1e-9
    # F·GL is GL with its poles and zeros below fs/10 replaced by 3x (pairs, damped to ≥ 0.8) and 2x (real) faster,
    # and its resonances between fs/10 and 0.8 Nyquist damped to 0.8 at their own frequency
    def moved(roots):
        out = []
        for p in roots:
            w, xi = abs(p), -p.real / abs(p)
            if w > 2 * np.pi * FS / 10 and abs(p.imag) > 0 and w <= 0.8 * np.pi * FS:
                xi2 = max(xi, 0.8)
                out.append(complex(-xi2 * w, np.sign(p.imag) * w * np.sqrt(1 - xi2 ** 2)))
            elif w > 2 * np.pi * FS / 10:
                out.append(p)
            elif abs(p.imag) > 0:
                w2, xi2 = 3 * w, max(xi, 0.8)
                out.append(complex(-xi2 * w2, np.sign(p.imag) * w2 * np.sqrt(1 - xi2 ** 2)))
            else:
                out.append(2 * p)
        return out

    P, Z = control.poles(m.linear), control.zeros(m.linear)
    assert len(Z) == 2  # the prototype's zero pair near 324 Hz
    f = np.logspace(0, np.log10(FS / 2), 300)
    s_ = 2j * np.pi * f
    prod = lambda roots: np.prod([1 - s_ / p for p in roots], axis=0)
    want = prod(P) / prod(moved(P)) * prod(moved(Z)) / prod(Z)
    got = np.array([complex(F(x)) for x in s_])
    assert np.max(np.abs(got / want - 1)) < 1e-6
    with pytest.raises(ConfigError, match="speedup"):
        feedforward_filter(m, FS, speedup=0.5)


def test_the_additive_law_is_the_older_loop(feedback, lssvm):
    # the law with structure additive runs the same arithmetic as simulate_fsm_loop with a precomputed feedforward
    ctrl, dc = feedback
    m = paper_sim_fsm()
    law = design_composite(m, dc, lssvm=lssvm, structure="additive", u_limit=1e6).law
    t = np.arange(8000) / FS
    r = 150 * np.sin(2 * np.pi * 2 * t) + np.where(t > 0.3, 40.0, 0.0)
    run = simulate_composite(m, law, t, r)
    k_dc = float(np.real(complex(m.linear(0))))
    old = simulate_fsm_loop(m, dc, t, r, u_ff=lssvm.run(r / k_dc))
    assert np.max(np.abs(run.y - old.y)) <= 1e-9 * np.max(np.abs(old.y))
    assert np.array_equal(law_replay(law, r, run.y)[:-1], run.u[1:])  # the replay is the loop's law


def test_default_series_law_steps_without_overshoot_and_tracks(feedback):
    # the prototype's composite (its own μ feedback) is checked on the prototype recipe's run (tests/test_readme.py)
    _, dc = feedback
    m = paper_sim_fsm()
    des = design_composite(m, dc)
    assert des.law.structure == "series" and des.law.inverse == "bouc-wen"
    assert des.law.info["shaping"] == "optimal" and des.figures["shaping_choice"].startswith("optimal")
    for A in (10.0, 100.0, 1000.0):  # the hold makes the step's shape independent of its size
        _, y, u, sm = step_response(m, des.law, amplitude=A)
        assert sm.overshoot_pct <= 5.0, (A, sm)
        assert sm.rise_time_s <= 0.6e-3 or A >= 1000, (A, sm)  # issue 13: rise ≤ 0.6 ms
        assert sm.settling_time_s <= 3e-3 or A >= 1000, (A, sm)
        assert np.max(np.abs(u)) <= des.law.u_max + 1e-12
    t = np.arange(int(2 * FS)) / FS
    assert simulate_composite(m, des.law, t, scanning_reference(t)).rms_error(0.5) <= 0.15
    assert simulate_composite(m, des.law, t, pointing_reference(t)).rms_error(0.5) <= 0.12
    assert des.figures["gain_margin_db"] > 3 and des.figures["phase_margin_deg"] > 40


def _perturbed(m: FSMModel, rng, bw_err: float, lin_err: float) -> FSMModel:
    bw = m.hysteresis[0]
    s = lambda x, e: x * (1 + rng.uniform(-e, e))
    G = control.ss(m.linear)
    f = 1 + rng.uniform(-lin_err, lin_err)  # every mode and lag shifted by the same factor
    lin = control.ss(np.asarray(G.A) * f, np.asarray(G.B) * f, G.C, np.asarray(G.D)) * s(1.0, lin_err)
    return FSMModel(lin, (BoucWen(s(bw.d, bw_err), s(bw.alpha, bw_err), s(bw.beta, bw_err), s(bw.gamma, bw_err)),))


def test_series_law_holds_on_plants_that_differ_from_its_model(feedback):
    # the class around a model: identification-sized errors (paper plant, Bouc-Wen ±2 %, gain and modes ±1 %;
    # benchmarks/composite_class.py prints the distributions for wider spreads)
    _, dc = feedback
    m = paper_sim_fsm()
    law = design_composite(m, dc).law
    rng = np.random.default_rng(20261216)
    t = np.arange(int(1.5 * FS)) / FS
    over, scan = [], []
    for _ in range(8):
        p = _perturbed(m, rng, 0.02, 0.01)
        over.append(step_response(p, law)[3].overshoot_pct)
        scan.append(simulate_composite(p, law, t, scanning_reference(t)).rms_error(0.5))
    assert np.median(over) <= 5.0 and max(over) <= 8.0, over
    assert max(scan) <= 0.2, scan


def test_a_step_beyond_the_voltage_range_ends_at_the_reachable_angle(feedback):
    _, dc = feedback
    m = paper_sim_fsm()
    law = design_composite(m, dc, u_limit=30.0).law
    reach = 30.0 * float(np.real(complex(m.linear(0)))) * m.hysteresis[0].d  # about, with the loop's slope
    _, y, u, _ = step_response(m, law, amplitude=3 * reach, duration=0.06)
    assert np.max(np.abs(u)) <= 30.0
    tail = y[-200:]
    assert np.ptp(tail) < 1e-3 * abs(tail[-1])  # settled at the limit, no limit cycle
    assert 0.5 * reach < tail[-1] < 1.5 * reach


def test_design_refuses_what_it_cannot_verify(feedback):
    _, dc = feedback
    m = paper_sim_fsm()
    with pytest.raises(ConfigError, match="Bouc-Wen"):
        design_composite(FSMModel(m.linear), dc)
    with pytest.raises(SynthesisError, match="does not settle"):
        design_composite(m, dc, structure="additive", u_limit=5.0, check_step=100.0)
    with pytest.raises(ConfigError, match="structure"):
        design_composite(m, dc, structure="parallel")
    bw = m.hysteresis[0]
    unbounded = FSMModel(m.linear, (BoucWen(bw.d, bw.alpha, 0.005, 0.008),))  # |γ| > β: the loop grows forever
    with pytest.raises(ConfigError, match="not bounded"):
        design_composite(unbounded, dc)


HARNESS = r"""
#include <stdio.h>
#include "%(hdr)s"
int main(void)
{
    static %(name)s_state_t s;
    int n, k;
    %(name)s_init(&s);
    if (scanf("%%d", &n) != 1) return 1;
    for (k = 0; k < n; ++k) {
        double r, y;
        if (scanf("%%lf %%lf", &r, &y) != 2) return 2;
        printf("%%.17g\n", (double)%(name)s_step(&s, (%(name)s_real_t)r, (%(name)s_real_t)y));
    }
    return 0;
}
"""


def _run_c(tmp_path, header: Path, name: str, r, y) -> np.ndarray:
    src = tmp_path / f"h_{name}.c"
    src.write_text(HARNESS % {"hdr": header.name, "name": name})
    exe = tmp_path / f"h_{name}"
    c = subprocess.run([CC, *CFLAGS, "-I", str(header.parent), str(src), "-o", str(exe), "-lm"], capture_output=True,
                       text=True)
    assert c.returncode == 0, c.stderr  # warning-free under -Wall -Wextra -Werror -pedantic
    data = f"{len(r)}\n" + "\n".join(f"{float(a)!r} {float(b)!r}" for a, b in zip(r, y))
    return np.array(subprocess.run([str(exe)], input=data, capture_output=True, text=True, check=True).stdout.split(),
                    float)


@pytest.mark.parametrize("structure, shaping", [("series", "optimal"), ("series", "filter"), ("two-dof", "auto")])
def test_composite_header_matches_the_python_law_through_saturation(tmp_path, feedback, lssvm, structure, shaping):
    # the optimal profile's F is a delay line (a shift in the kernel and the header), the filter's a dense update
    ctrl, dc = feedback
    m = paper_sim_fsm()
    law = design_composite(m, dc, lssvm=lssvm, structure=structure, shaping=shaping, u_limit=40.0).law
    assert is_delay_line(law.F) == (law.info["shaping"] == "optimal")
    src = save_composite(tmp_path / "law.json", law, feedback_continuous=ctrl.K)
    t = np.arange(5000) / FS
    r = np.where(t > 0.01, 600.0, 0.0) + np.where(t > 0.25, -1500.0, 0.0) + 200 * np.sin(2 * np.pi * 3 * t)
    run = simulate_composite(m, law, t, r)
    u = law_replay(load_composite(src)[0], r, run.y)  # through the file
    assert np.array_equal(u[:-1], run.u[1:])
    assert np.sum(np.abs(u) >= 40.0 - 1e-12) > 100  # the limits are exercised
    h = export_artefact(src, fs=FS, fmt="c", name="law", out=tmp_path / "law.h")
    assert ("law_shift_(s->xf" in h.path.read_text()) == is_delay_line(law.F)
    uc = _run_c(tmp_path, h.path, "law", r, run.y)
    assert np.max(np.abs(uc - u)) <= 1e-9 * np.max(np.abs(u))
    hf = export_artefact(src, fs=FS, fmt="c", name="lawf", out=tmp_path / "lawf.h", precision="float")
    uf = _run_c(tmp_path, hf.path, "lawf", r, run.y)
    assert np.sqrt(np.mean((uf - u) ** 2)) <= 1e-3 * np.sqrt(np.mean(u ** 2))


def test_composite_header_of_an_n_2_model_matches_the_python_law(tmp_path, feedback):
    # the inverse of a Bouc-Wen with n != 1 runs RK4 sub-steps in C as in Python (the plant's own kernel)
    ctrl, dc = feedback
    p = paper_sim_fsm()
    m = FSMModel(p.linear, (BoucWen(1.4, -0.4, 6e-3, 1e-3, 2.0),))
    des = design_composite(m, dc, u_limit=40.0)
    assert des.law.bouc_wen[4] == 2.0 and des.figures["check_overshoot_pct"] <= 5.0
    src = save_composite(tmp_path / "law.json", des.law, feedback_continuous=ctrl.K)
    assert load_composite(src)[0].bouc_wen == des.law.bouc_wen
    t = np.arange(4000) / FS
    r = np.where(t > 0.01, 600.0, 0.0) + np.where(t > 0.2, -1500.0, 0.0) + 200 * np.sin(2 * np.pi * 3 * t)
    run = simulate_composite(m, des.law, t, r)
    u = law_replay(des.law, r, run.y)
    h = export_artefact(src, fs=FS, fmt="c", name="lawn", out=tmp_path / "lawn.h")
    assert "LAWN_BW_N (2.0" in h.path.read_text()
    uc = _run_c(tmp_path, h.path, "lawn", r, run.y)
    assert np.max(np.abs(uc - u)) <= 1e-9 * np.max(np.abs(u))


def test_composite_file_round_trip_and_refusals(tmp_path, feedback):
    ctrl, dc = feedback
    law = design_composite(paper_sim_fsm(), dc).law
    p = save_composite(tmp_path / "law.json", law, feedback_continuous=ctrl.K, figures={"x": 1.0})
    law2, extra = load_composite(p)
    assert (law2.structure, law2.rate, law2.hold, law2.u_max) == (law.structure, law.rate, law.hold, law.u_max)
    r = np.where(np.arange(500) > 50, 100.0, 0.0)
    y = np.linspace(0, 100, 500)
    assert np.array_equal(law_replay(law, r, y), law_replay(law2, r, y))
    assert extra["feedback_continuous"].nstates == ctrl.K.nstates
    d = json.loads(p.read_text())
    for key, val, field in (("structure", "parallel", "structure"), ("k_dc", "x", "k_dc"),
                            ("feedback", {"A": [[1]], "B": [1, 2], "C": [1], "D": 0}, "feedback")):
        bad = dict(d, **{key: val})
        with pytest.raises(ModelError) as exc:
            composite_from_dict(bad, "law.json")
        assert exc.value.field == field and "law.json" in str(exc.value)
    with pytest.raises(ConfigError, match="MAT"):
        export_artefact(p, fs=FS, fmt="mat", name="law", out=tmp_path / "law.mat")
    with pytest.raises(ConfigError, match="10000 Hz"):
        export_artefact(p, fs=5000.0, fmt="c", name="law", out=tmp_path / "law.h")
    assert not (tmp_path / "law.h").exists()


def test_the_terminal_runs_the_law_on_every_fsm_axis(feedback):
    # the whole terminal with a composite law: each axis is the law's own loop on that axis's reference
    from apt_design.models.gimbal import PAPER_GIMBAL
    from apt_design.models.terminal import Terminal
    from apt_design.synth.cascade import design_cascade
    from apt_design.sim.terminal import scan_references, simulate_terminal

    _, dc = feedback
    law = design_composite(paper_sim_fsm(), dc).law
    t = np.arange(4000) / FS
    term = Terminal.paper(2, 0.0)
    run = simulate_terminal(term, design_cascade(PAPER_GIMBAL), law, scan_references(t, 2), t=t)
    for k, ax in ((0, 0), (1, 1)):
        alone = simulate_composite(term.fsm_axes[k][ax], law, t, run.fsm_ref_urad[:, k, ax]).y
        assert np.array_equal(run.fsm_urad[:, k, ax], alone)
    with pytest.raises(ConfigError, match="own feedforward"):
        simulate_terminal(term, design_cascade(PAPER_GIMBAL), law, scan_references(t, 2), t=t, inverse=object(),
                          k_dc=1.0)


@pytest.mark.class_plants
def test_the_default_law_steps_cleanly_on_fsms_of_other_shapes():
    # the class users bring (sim.fsm_class: lags, modes with and without zero pairs from 100 Hz to 5 kHz), each
    # law designed on its own plant around a slow PI: the feedforward filter must not leave a resonance ringing;
    # make test: seeds 300-310 (four plants of the kind, two steps optimal), make test-class: 300-315 (seven)
    from apt_design.sim.fsm_class import draw_fsm
    from apt_design.synth.pi import design_pi_margin

    done, chosen = 0, []
    for seed in range(300, 316 if FULL else 311):
        m = draw_fsm(seed).model
        if m.hysteresis[0].n != 1:
            continue
        try:
            pi = design_pi_margin(m.nominal_slope[0] * control.ss(m.linear), 30.0, 85.0, delay=1.5e-4)
        except ConfigError:  # no PI of that shape for this plant: not the law's business
            continue
        dc = discretize(control.ss(control.tf([pi.kp, pi.ki], [1, 0])), FS)
        des = design_composite(m, dc)
        _, _, _, sm = step_response(m, des.law)
        assert sm.overshoot_pct <= 5.0 and sm.settling_time_s <= 3e-3, (seed, sm)
        # shaping auto never rises slower than the moved-pole filter alone
        filt = design_composite(m, dc, shaping="filter").figures["check_rise_s"]
        assert des.figures["check_rise_s"] <= filt, (seed, des.figures["shaping_choice"])
        chosen.append(des.law.info["shaping"])
        done += 1
    assert done >= (6 if FULL else 4) and "optimal" in chosen, chosen


def test_the_design_reports_its_step_on_plants_around_the_model(feedback):
    # the figure is the worst overshoot of the check's step on SPREAD_CHECK's seeded plants, recomputed here;
    # a law that drives the hysteresis harder (more of the voltage range for a step) shows it
    from apt_design.sim.perturb import perturbed_fsm
    from apt_design.synth.composite import SPREAD_CHECK

    m = paper_sim_fsm()
    mild = design_composite(m, feedback[1])
    hard = design_composite(m, feedback[1], damping=0.7, headroom=0.7)
    t = np.arange(int(0.05 * FS)) / FS
    r = np.where(t >= 0.005, 100.0, 0.0)
    rng = np.random.default_rng(SPREAD_CHECK["seed"])
    worst = 0.0
    for _ in range(SPREAD_CHECK["n"]):
        p = perturbed_fsm(m, rng, SPREAD_CHECK["bw_err"], SPREAD_CHECK["lin_err"])
        y = simulate_composite(p, mild.law, t, r).y
        worst = max(worst, 100 * (np.max(y[t >= 0.005]) / 100.0 - 1))
    assert mild.figures["check_spread_overshoot_pct"] == pytest.approx(max(worst, 0.0), abs=1e-9)
    assert hard.figures["check_spread_overshoot_pct"] > mild.figures["check_spread_overshoot_pct"]


def test_the_delay_line_shift_is_the_dense_update(feedback):
    # F scaled by a power of two inside (B·2, C/2: exact) is no longer a delay line and runs the dense update;
    # the two loops must agree to the last bit
    from dataclasses import replace

    law = design_composite(paper_sim_fsm(), feedback[1], shaping="optimal").law
    A, B, C, D = law.F
    dense = replace(law, F=(A, 2.0 * np.asarray(B), 0.5 * np.asarray(C), D))
    assert is_delay_line(law.F) and not is_delay_line(dense.F)
    t = np.arange(3000) / FS
    r = np.where(t > 0.01, 100.0, 0.0) + 50 * np.sin(2 * np.pi * 5 * t)
    a, b = simulate_composite(paper_sim_fsm(), law, t, r), simulate_composite(paper_sim_fsm(), dense, t, r)
    assert np.array_equal(a.y, b.y) and np.array_equal(a.u, b.u)
