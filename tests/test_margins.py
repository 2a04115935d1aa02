"""Loop figures checked by independent computations: margins of continuous and discrete loops against
python-control's ``stability_margins`` and a dense unit-circle grid, the disk margin against its
definition, the lower LFT against the closed-loop formulas written out."""

import control
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.analysis import margins as margins_module
from apt_design.analysis.siso_eval import siso_values
from apt_design.analysis.margins import digital_loop, disk_margin, loop_delay, loop_margins
from apt_design.models import paper_sim_fsm
from apt_design.synth.lft import lft_lower


def _pi_loop(kp, ki, fs=None):
    fsm = paper_sim_fsm()
    G = fsm.hysteresis[0].d * control.ss(fsm.linear)
    K = control.ss(control.tf([kp, ki], [1, 0]))
    if fs is None:
        return control.series(K, G)
    return digital_loop(control.c2d(K, 1 / fs, "tustin"), G, 1)


@pytest.mark.parametrize("kp,ki", [(0.0052, 23.0), (0.01, 60.0), (0.002, 5.0)])
def test_continuous_margins_match_python_control(kp, ki):
    L = _pi_loop(kp, ki)
    m = loop_margins(L)
    gm, pm, _, wpc, wgc, _ = control.stability_margins(L)  # (gm, pm, sm, ω_pc, ω_gc, ω_sm)
    assert m.gain_margin_db == pytest.approx(20 * np.log10(gm), abs=1e-6)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-6)
    assert m.w_gain_crossover == pytest.approx(wgc, rel=1e-8)
    assert m.w_phase_crossover == pytest.approx(wpc, rel=1e-8)


@pytest.mark.parametrize("kp,ki", [(0.0052, 23.0), (0.01, 60.0)])
def test_discrete_margins_match_a_dense_unit_circle_grid(kp, ki):
    # independent: the loop built again (python-control's c2d and z⁻¹) and read off 200 000 points of the
    # unit circle by test_synth_pi.discrete_check
    from test_synth_pi import discrete_check

    fsm = paper_sim_fsm()
    gm, pm, fc = discrete_check(fsm.hysteresis[0].d * control.ss(fsm.linear), kp, ki)
    m = loop_margins(_pi_loop(kp, ki, 10_000.0))
    assert m.crossover_hz == pytest.approx(fc, rel=1e-4)
    assert m.phase_margin_deg == pytest.approx(pm, abs=1e-3)
    assert m.gain_margin_db == pytest.approx(gm, abs=1e-3)
    assert m.figures() == {"gain_margin_db": m.gain_margin_db, "phase_margin_deg": m.phase_margin_deg,
                           "crossover_hz": m.crossover_hz}


def test_discrete_loop_agrees_with_its_continuous_pade_model():
    # the loop as it runs (ZOH + one sample) and its continuous model (1.5-sample Padé delay) agree
    fs = 10_000.0
    md = loop_margins(_pi_loop(0.0052, 23.0, fs))
    mc = loop_margins(control.series(_pi_loop(0.0052, 23.0), loop_delay(fs)))
    assert md.phase_margin_deg == pytest.approx(mc.phase_margin_deg, abs=1.0)
    assert md.gain_margin_db == pytest.approx(mc.gain_margin_db, abs=0.3)


def test_the_margin_closest_to_instability_counts():
    # two gain crossings (a resonance lifts |L| above 1 again): the worse phase margin is reported
    L = control.tf([1.0], [1.0, 0.0]) * control.tf([1.0, 0.02, 4.0], [1.0, 0.02 * 0.05, 4.0]) * 0.5
    m = loop_margins(L)
    w = np.logspace(-2, 3, 200_000)
    g = np.asarray(L(1j * w)).ravel()
    cross = np.flatnonzero(np.sign(np.abs(g[:-1]) - 1) != np.sign(np.abs(g[1:]) - 1))
    assert cross.size >= 2
    lm = np.log(np.abs(g))
    wc = [w[k] - lm[k] * (w[k + 1] - w[k]) / (lm[k + 1] - lm[k]) for k in cross]  # linear in between
    pms = np.degrees(np.angle(np.asarray([complex(L(1j * x)) for x in wc]))) % 360 - 180
    assert m.phase_margin_deg == pytest.approx(pms[np.argmin(np.abs(pms))], abs=1e-3)


@settings(max_examples=20, deadline=None)
@given(k=st.floats(0.2, 20.0), a=st.floats(0.1, 10.0))
def test_disk_margin_is_its_definition(k, a):
    # α = 1 / max |S − 1/2| (Seiler, Packard & Gahinet 2020), on a 200 000-point grid
    L = control.tf([k], [1.0, a, 0.0])
    w = np.logspace(-2, 6, 200_000)
    ref = 1.0 / np.max(np.abs(1.0 / (1.0 + np.asarray(L(1j * w)).ravel()) - 0.5))
    assert disk_margin(L).alpha == pytest.approx(ref, rel=1e-5)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), static=st.booleans())
def test_lower_lft_matches_the_closed_loop_formulas(seed, static):
    rng = np.random.default_rng(seed)
    nx, nk, nw, nz, nu, ny = 4, 0 if static else 2, 2, 2, 1, 2
    A = rng.standard_normal((nx, nx))
    B = rng.standard_normal((nx, nw + nu))
    C = rng.standard_normal((nz + ny, nx))
    D = 0.3 * rng.standard_normal((nz + ny, nw + nu))
    Ak, Bk, Ck, Dk = (rng.standard_normal(s) for s in ((nk, nk), (nk, ny), (nu, nk), (nu, ny)))
    P = control.ss(A, B, C, D)
    K = control.ss(Ak, Bk, Ck, 0.2 * Dk) if nk else control.ss([], [], [], 0.2 * Dk)
    Dk = np.asarray(K.D)
    B1, B2, C1, C2 = B[:, :nw], B[:, nw:], C[:nz], C[nz:]
    D11, D12, D21, D22 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:]
    M = np.linalg.inv(np.eye(nu) - Dk @ D22)
    N = np.linalg.inv(np.eye(ny) - D22 @ Dk)
    Acl = np.block([[A + B2 @ M @ Dk @ C2, B2 @ M @ Ck], [Bk @ N @ C2, Ak + Bk @ N @ D22 @ Ck]])
    Bcl = np.vstack([B1 + B2 @ M @ Dk @ D21, Bk @ N @ D21])
    Ccl = np.hstack([C1 + D12 @ M @ Dk @ C2, D12 @ M @ Ck])
    Dcl = D11 + D12 @ M @ Dk @ D21
    CL = lft_lower(P, K, ny, nu)
    for w in (0.3, 2.0, 11.0):
        ref = Ccl @ np.linalg.solve(1j * w * np.eye(nx + nk) - Acl, Bcl) + Dcl
        assert np.allclose(np.asarray(CL(1j * w)), ref, rtol=1e-9, atol=1e-9)


@settings(max_examples=40, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 30), st.booleans())
def test_the_fast_evaluation_is_python_controls(seed, n, discrete):
    # loop_margins' evaluation (batched LU up to 12 states, refined; python-control above) against
    # python-control's SLICOT evaluation
    rng = np.random.default_rng(seed)
    np.random.seed(seed)  # python-control draws from numpy's global generator
    S = control.drss(n, 1, 1) if discrete else control.rss(n, 1, 1)
    S = control.ss(S.A, S.B, S.C, S.D, 1e-4) if discrete else S
    w = np.logspace(-1, np.log10(0.49 * 2 * np.pi / 1e-4), 200) * rng.uniform(0.5, 1.0)
    x = np.exp(1j * w * 1e-4) if discrete else 1j * w
    ref = np.asarray(S(x)).ravel()
    got = siso_values(S, x)
    assert np.all(np.abs(got - ref) <= 1e-8 * np.maximum(np.abs(ref), 1e-12 * np.abs(ref).max()))


@pytest.mark.parametrize("seed", range(6))
def test_margins_do_not_depend_on_the_evaluation_path(seed, monkeypatch):
    rng = np.random.default_rng(seed)
    np.random.seed(seed)
    G = control.ss(control.rss(int(rng.integers(2, 5)), 1, 1))
    L = control.ss(control.series(control.tf([float(rng.uniform(0.5, 5)), 1.0], [1.0, 0.0]), G))
    if seed % 2:  # a Padé delay too: high relative degree, the gain 1e-10 and below at the grid's top
        L = control.series(L, loop_delay(1e4))
    assert L.nstates <= 12  # the batched path
    fast = loop_margins(L)
    monkeypatch.setattr(margins_module, "siso_values", lambda S, x: np.asarray(S(x), complex).ravel())
    slow = loop_margins(L)
    for a, b in ((fast.gain_margin_db, slow.gain_margin_db), (fast.phase_margin_deg, slow.phase_margin_deg)):
        assert (a == b) or abs(a - b) <= 1e-6 * max(1.0, abs(b))
