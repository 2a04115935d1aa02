"""H∞ synthesis (Riccati and LMI, verified) and μ bounds, against closed forms and each other."""

import control
import numpy as np
import pytest

from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.analysis.mu import mu_lower, mu_upper, mu_upper_sequential
from apt_design.errors import ConfigError
from apt_design.models import paper_sim_fsm
from apt_design.synth.hinf import hinf, hinf_fsm, hinf_norm, lft_lower
from apt_design.synth.weights import PAPER_WEIGHTS_SIM, FSMWeights, fsm_generalized_plant, makeweight


def test_mu_closed_forms():
    rng = np.random.default_rng(3)
    # one full block: μ = σ̄(M)
    M = rng.standard_normal((3, 3)) + 1j * rng.standard_normal((3, 3))
    assert mu_upper(M, [[3, 3]])[0] == pytest.approx(np.linalg.norm(M, 2), rel=1e-12)
    # rank one with scalar blocks: μ(a bᴴ) = Σ |a_i b_i| (Packard & Doyle 1993, sec. 3)
    a = rng.standard_normal(3) + 1j * rng.standard_normal(3)
    b = rng.standard_normal(3) + 1j * rng.standard_normal(3)
    R = np.outer(a, b.conj())
    exact = float(np.sum(np.abs(a * b)))
    blocks = [[1, 1]] * 3
    assert mu_upper(R, blocks)[0] == pytest.approx(exact, rel=1e-5)
    assert mu_lower(R, blocks)[0] == pytest.approx(exact, rel=1e-5)


@pytest.mark.parametrize("blocks", [[[1, 1], [1, 1], [1, 1]], [[1, 1], [2, 2]], [[1, 1], [1, 1], [2, 2]]])
def test_mu_bounds_bracket_and_are_tight(blocks):
    rng = np.random.default_rng(7)
    n = sum(b[0] for b in blocks)
    M = rng.standard_normal((15, n, n)) + 1j * rng.standard_normal((15, n, n))
    lo, up = mu_lower(M, blocks), mu_upper(M, blocks)
    rho = np.array([np.max(np.abs(np.linalg.eigvals(x))) for x in M])
    sv = np.array([np.linalg.norm(x, 2) for x in M])
    assert np.all(rho <= lo * (1 + 1e-12))  # Q = I is structured: ρ(M) ≤ μ
    assert np.all(lo <= up * (1 + 1e-9)) and np.all(up <= sv * (1 + 1e-9))
    assert np.max(up / lo) < 1.02  # ≤ 3 blocks: the D-scaled bound is exact, the lower bound reaches it


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), skew=st.floats(0.0, 4.0),
       blocks=st.sampled_from([[[1, 1], [1, 1]], [[1, 1], [1, 2]], [[1, 1], [1, 1], [2, 2]], [[2, 2], [1, 1], [1, 0]]]))
def test_batched_mu_upper_equals_sequential_reference(seed, skew, blocks):
    # the fast path (all frequencies in one batched BFGS) against one scipy BFGS per frequency
    from apt_design.analysis.mu import block_indices

    rng = np.random.default_rng(seed)
    nr = sum(b[1] if b[1] else b[0] for b in blocks)
    nc = sum(b[0] for b in blocks)
    block_indices(blocks, nr, nc)
    M = rng.standard_normal((12, nr, nc)) + 1j * rng.standard_normal((12, nr, nc))
    M *= np.exp(skew * rng.standard_normal((12, nr, 1)))  # badly scaled rows: the D-scales matter
    fast, ref = mu_upper(M, blocks), mu_upper_sequential(M, blocks)
    # both minimise the same convex function numerically; on badly scaled M they stop within 1e-5
    assert np.all(fast <= ref * (1 + 1e-5))
    assert np.all(fast >= ref * (1 - 1e-5))


def test_residualise_fast_keeps_low_frequency_response():
    from apt_design.synth.dk import residualise_fast

    K = control.ss(control.tf([1.0, 3.0], [1.0, 1.0, 10.0]) * control.tf([1e10], [1.0, 1e10])
                   * control.tf([2e8, 1e16], [1.0, 3e8, 1e16]))
    Kr = residualise_fast(K, 1e5)
    assert Kr.nstates == 2
    w = np.logspace(-2, 3, 50)
    assert np.max(np.abs(K(1j * w) - Kr(1j * w)) / np.abs(K(1j * w))) < 1e-5


def test_mu_synthesis_on_the_paper_fsm_problem():
    # the paper's weights (docs/physics.md) with the design in units where they give the paper's loop (design_scale 2e-4):
    # μ falls below its H∞ start, is recomputed with the returned K, and the reduced K keeps it.
    from apt_design.synth.dk import closed_loop_frf, dk_iteration
    from apt_design.synth.reduction import reduce_with_mu
    from apt_design.stages.robust import FSM_BLOCKS

    fsm = paper_sim_fsm()
    G = 2e-4 * fsm.hysteresis[0].d * control.ss(fsm.linear)
    P = fsm_generalized_plant(G, PAPER_WEIGHTS_SIM)
    w = np.logspace(-5, 5, 120)
    res = dk_iteration(P, 1, 1, FSM_BLOCKS, omega=w, max_iter=3)
    assert res.info["stable"] and res.mu_peak < 0.75 * res.history[0]
    # the reported μ is the larger of the (peak-refined) iteration grid's and a 4x denser grid's
    assert res.mu_peak >= np.max(mu_upper(closed_loop_frf(P, res.K, 1, 1, w), FSM_BLOCKS)) * (1 - 1e-9)
    assert res.mu_peak == max(res.info["mu_peak_grid"], res.info["mu_peak_dense"])
    red = reduce_with_mu(P, res.K, 1, 1, FSM_BLOCKS, w, mu_full=res.mu_peak)
    assert red.order < red.order_full and red.mu_peak <= 1.02 * res.mu_peak
    assert np.all(np.real(np.linalg.eigvals(lft_lower(P, red.K, 1, 1).A)) < 0)


def test_mu_rejects_wrong_structure():
    with pytest.raises(ConfigError, match="blocks"):
        mu_upper(np.eye(3), [[1, 1], [1, 1]])


def mimo_problem():
    """A well-posed 2x2 mixed-sensitivity problem: G = [[1/(s+1), 0.5/(s+2)], [0.2/(s+3), 1/(s+1)]]."""
    G = control.ss(control.tf([[[1], [0.5]], [[0.2], [1]]], [[[1, 1], [1, 2]], [[1, 3], [1, 1]]]))
    W1 = control.ss(makeweight(100, 2.0, 0.5))
    W2 = control.ss(control.tf([0.1], [1]))
    # P: [w; u] -> [W1 (w − G u); W2 u; w − G u]
    Gm = control.append(G)
    W1m = control.append(W1, W1)
    W2m = control.append(W2, W2)
    P = control.interconnect(
        [control.ss(Gm.A, Gm.B, Gm.C, Gm.D, inputs=["u[0]", "u[1]"], outputs=["g[0]", "g[1]"], name="G"),
         control.summing_junction(inputs=["w", "-g"], output="e", dimension=2, name="sum"),
         control.ss(W1m.A, W1m.B, W1m.C, W1m.D, inputs=["e[0]", "e[1]"], outputs=["z1[0]", "z1[1]"], name="W1"),
         control.ss(W2m.A, W2m.B, W2m.C, W2m.D, inputs=["u[0]", "u[1]"], outputs=["z2[0]", "z2[1]"], name="W2")],
        inplist=["w[0]", "w[1]", "u[0]", "u[1]"], outlist=["z1[0]", "z1[1]", "z2[0]", "z2[1]", "e[0]", "e[1]"])
    return control.ss(P.A, P.B, P.C, P.D)


def test_hinf_riccati_and_lmi_agree_on_mimo():
    P = mimo_problem()
    r = hinf(P, 2, 2, "riccati")
    l = hinf(P, 2, 2, "lmi")
    assert r.info["stable"] and l.info["stable"]
    assert l.info["gamma_lmi"] == pytest.approx(r.gamma_solver, rel=0.005)  # the LMI route within 0.5 % of the Riccati one
    # σ̄(CL(jω)) ≤ γ on a grid (the norm is recomputed, not taken from the solver)
    w = np.logspace(-3, 4, 400)
    fr = np.asarray(r.closed_loop(1j * w)).reshape(4, 2, -1)
    assert max(np.linalg.norm(fr[:, :, k], 2) for k in range(w.size)) <= r.gamma * (1 + 1e-6)
    assert r.gamma == pytest.approx(r.gamma_solver, rel=0.01)


def test_paper_fsm_problem_is_verified_at_the_optimum():
    fsm = paper_sim_fsm()
    G = fsm.hysteresis[0].d * control.ss(fsm.linear)
    P = fsm_generalized_plant(G, PAPER_WEIGHTS_SIM)
    res = hinf(P, 1, 1)
    # the optimum is 2.51683 (the closed-loop norm of SLICOT's controller in 40-digit arithmetic,
    # tests/test_robust_peers.py). Whether that controller itself verifies depends on the machine: the BLAS
    # kernels OpenBLAS picks for the CPU round differently (on AVX-512 it did; on an AMD EPYC with the Haswell
    # kernels its loop is unstable in double precision and the first back-off, +0.01 %, verifies): within 0.05 %
    assert res.info["verified"] and res.info["gamma_backoff"] <= 5e-4
    assert 2.51683 * (1 - 2e-5) <= res.gamma <= 2.51683 * (1 + 5e-4)
    CL = lft_lower(P, res.K, 1, 1)
    assert np.all(np.real(np.linalg.eigvals(CL.A)) < 0)
    assert hinf_norm(CL) == pytest.approx(res.gamma, rel=1e-9)
    lmi = hinf(P, 1, 1, "lmi")
    assert lmi.info["gamma_lmi"] == pytest.approx(res.gamma_solver, rel=0.005)
    assert lmi.gamma <= lmi.info["gamma_level"] * 1.001 and lmi.gamma <= res.gamma * 1.005
    fsm_res = hinf_fsm(G, PAPER_WEIGHTS_SIM)  # no weight shift needed
    assert fsm_res.info["weight_eps"] == 0 and fsm_res.gamma == pytest.approx(res.gamma, rel=1e-6)


@pytest.mark.parametrize("problem", ["mimo", "paper"])
def test_unverified_k_step_is_the_verified_controller_where_the_optimum_verifies(problem):
    # hinf(verify=False) (the D-K K steps, judged by μ) skips only the norm's recomputation: where the first
    # stable level verifies (SLICOT's optimum, or on some machines its first back-off), the controller is the
    # same one, and the claim is flagged as not recomputed
    if problem == "mimo":
        P, n = mimo_problem(), 2
    else:
        fsm = paper_sim_fsm()
        P, n = fsm_generalized_plant(fsm.hysteresis[0].d * control.ss(fsm.linear), PAPER_WEIGHTS_SIM), 1
    ver = hinf(P, n, n, strict=False, thorough=False)
    fast = hinf(P, n, n, strict=False, thorough=False, verify=False)
    assert ver.info["gamma_backoff"] <= 5e-4 and ver.info["verified"]
    assert fast.info["gamma_backoff"] <= ver.info["gamma_backoff"] + 1e-12  # stability alone needs no more
    assert not fast.info["verified"] and "norm not recomputed" in " ".join(fast.info["attempts"])
    assert fast.gamma == pytest.approx(fast.info["gamma_level"], rel=1e-12)  # the level claimed, not recomputed
    assert fast.gamma <= ver.gamma * (1 + 1e-3)
    if (fast.info["conditioning"], fast.info["gamma_backoff"]) == (ver.info["conditioning"], ver.info["gamma_backoff"]):
        # the same coordinates and level (on most BLAS kernels): the same controller, and the claim is what
        # the recomputation found
        assert np.allclose(fast.K.A, ver.K.A) and np.allclose(fast.K.B, ver.K.B) and np.allclose(fast.K.C, ver.K.C)
        assert fast.gamma == pytest.approx(ver.gamma, rel=1e-3)
    with pytest.raises(ConfigError, match="verify=False"):
        hinf(P, n, n, verify=False)  # strict: a claim must be verified


def test_rank_conditions_explained():
    G = control.tf([1.0], [1.0, 1.0])
    W = FSMWeights(makeweight(100, 1.0, 0.5), control.tf([0.0], [1.0]), control.tf([1.0], [1.0]),
                   control.tf([0.0], [1.0]))
    with pytest.raises(ConfigError, match="D12 has not full column rank"):
        hinf(fsm_generalized_plant(G, W), 1, 1)


def test_dk_iteration_on_skogestad_distillation():
    # Skogestad & Postlethwaite (2nd ed.) Sec. 8.12.4: mu about 1.02 after 3 D-K iterations
    from apt_design.synth.dk import closed_loop_frf, dk_iteration
    from apt_design.synth.examples import DISTILLATION_BLOCKS, distillation_rp_plant

    P = distillation_rp_plant()
    res = dk_iteration(P, 2, 2, DISTILLATION_BLOCKS)  # default options: the grid is found from the problem
    assert res.history[0] == pytest.approx(1.18, abs=0.01)  # the book's H∞ start: μ = 1.1818
    assert res.mu_peak <= 1.02 and res.mu_peak <= min(res.history) * (1 + 1e-6)
    w = res.omega
    assert res.info["stable"]
    # independent check at the peak: a brute-force grid over the two free D-scales
    M = closed_loop_frf(P, res.K, 2, 2, w)
    k = int(np.argmax(res.mu_curve))
    best = np.inf
    for a in np.linspace(-4, 4, 81):
        for b in np.linspace(-4, 4, 81):
            D = np.diag(np.exp([a, b, 0.0, 0.0]))
            best = min(best, np.linalg.norm(D @ M[k] @ np.linalg.inv(D), 2))
    assert res.mu_curve[k] <= best * (1 + 1e-6)  # the optimiser is no worse than the grid
    assert res.mu_lower_curve[k] >= 0.98 * res.mu_curve[k]  # and the lower bound closes the gap


def test_dk_k_step_recomputes_the_norm_when_the_claimed_optimum_makes_mu_worse(monkeypatch):
    # the K step trusts SLICOT's claim only while μ on the original plant says it is no worse: a claimed
    # controller that degrades μ (here: the claim replaced by a detuned controller) is redone verified
    import dataclasses

    import apt_design.synth.dk as dk
    from apt_design.synth.examples import DISTILLATION_BLOCKS, distillation_rp_plant

    P = distillation_rp_plant()
    calls, real = [], dk.hinf

    def claimed_badly(Pd, *a, verify=True, **kw):
        calls.append(verify)
        r = real(Pd, *a, verify=verify, **kw)
        if verify:
            return r
        K = 0.3 * r.K
        return dataclasses.replace(r, K=K, info={**r.info, "candidates": [("detuned", K, r.gamma)]})

    monkeypatch.setattr(dk, "hinf", claimed_badly)
    res = dk.dk_iteration(P, 2, 2, DISTILLATION_BLOCKS, max_iter=1)
    monkeypatch.setattr(dk, "hinf", real)
    ref = dk.dk_iteration(P, 2, 2, DISTILLATION_BLOCKS, max_iter=1)
    assert True in calls[1:]  # the K step was redone with the norm recomputed
    assert res.history[-1] == pytest.approx(ref.history[-1], rel=1e-9)  # and reached what the trusted claim does


@pytest.mark.parametrize("seed", [0, 4])
def test_dk_default_k_steps_match_verified_ones_across_a_class(seed):
    # the default K step (SLICOT's claim, μ judging it) against every K step's norm recomputed, on seeded
    # problems of the distillation problem's structure (benchmarks/dk_class.py: equal on 11 of 12, better on 1)
    from apt_design.synth.dk import dk_iteration
    from apt_design.synth.examples import DISTILLATION_BLOCKS, random_rp_plant

    P = random_rp_plant(seed)
    a = dk_iteration(P, 2, 2, DISTILLATION_BLOCKS, max_iter=3)
    b = dk_iteration(P, 2, 2, DISTILLATION_BLOCKS, max_iter=3, verified_k=True)
    assert a.info["stable"] and b.info["stable"]
    assert a.mu_peak <= b.mu_peak * 1.005 and a.mu_peak < a.history[0]


def test_dk_backs_off_when_the_optimal_controller_cannot_be_judged():
    # random_rp_plant(105): SLICOT's K-step controller carries a 1.4e8 rad/s mode; double-precision eigenvalues
    # call its loop unstable (50 digits: stable) and D-K used to stop at its H∞ start (μ 1.3138). The central
    # controller 0.1 % above the optimum is well conditioned and the iteration proceeds
    from apt_design.synth.dk import dk_iteration
    from apt_design.synth.examples import DISTILLATION_BLOCKS, random_rp_plant

    r = dk_iteration(random_rp_plant(105), 2, 2, DISTILLATION_BLOCKS, max_iter=1)
    assert r.history[0] == pytest.approx(1.3138, abs=1e-3)
    assert len(r.history) == 2 and r.mu_peak <= 0.98 and r.info["stable"]


def test_synth_hinf_command(tmp_path):
    import subprocess
    import sys
    from pathlib import Path

    from apt_design.models import save_fsm_model
    from apt_design.synth.controller_file import load_controller

    mf = save_fsm_model(tmp_path / "fsm.json", paper_sim_fsm())
    exe = str(Path(sys.executable).parent / "apt-synth")
    # the paper's weights as printed give a loop that the 10 kHz sampling delay destabilises: refused,
    # with the numbers, exit 1 (a numerical outcome, not a usage error) and nothing written
    paper = ["--weights", "paper-sim"]
    r = subprocess.run([exe, "hinf", str(mf), *paper, "-o", str(tmp_path / "k.json")], capture_output=True, text=True)
    assert r.returncode == 1 and "is unstable (GM -20" in r.stderr and "--allow-unstable-digital" in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["fsm.json"]
    r = subprocess.run([exe, "hinf", str(mf), *paper, "-o", str(tmp_path / "k.json"), "--allow-unstable-digital"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    # (a loaded machine may put a progress heartbeat line before it)
    assert any(ln.startswith("warning: the controller's loop at 10000 Hz") for ln in r.stderr.splitlines())
    assert "warning" not in r.stdout
    c = load_controller(tmp_path / "k.json")
    assert c.kind == "hinf" and c.figures["closed_loop_stable"] and c.figures["weight_eps"] == 0
    # the default weights come from the model and the loop: the same command without options is verified
    r = subprocess.run([exe, "hinf", str(mf), "-o", str(tmp_path / "auto.json")], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    c = load_controller(tmp_path / "auto.json")
    assert c.figures["weights"] == "auto" and c.figures["gain_margin_db_with_delay"] >= 6.0 - 1e-6
    assert abs(c.figures["phase_margin_deg_with_delay"]) >= 45.0 - 1e-6 and c.figures["design_bandwidth_hz"] > 20.0
    bad = tmp_path / "w.yaml"
    bad.write_text("w1: 1.0\nw9: 2.0\n")
    r = subprocess.run([exe, "hinf", str(mf), "--weights", str(bad), "-o", str(tmp_path / "x.json")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "w.yaml: w9: unknown weight keys" in r.stderr


def test_weight_pole_shift_fallback_reports_the_original_weights_norm():
    # ε continuation: the weights' poles above −ε moved to −ε; the returned γ is for the shifted weights and
    # the closed loop's norm with the weights as given is recomputed independently here
    m = paper_sim_fsm()
    G = m.hysteresis[0].d * control.ss(m.linear)
    r = hinf_fsm(G, PAPER_WEIGHTS_SIM, eps=1e-2)
    assert r.info["weight_eps"] == 1e-2 and r.info["weight_poles_moved"] >= 1
    W, moved = PAPER_WEIGHTS_SIM.shifted(1e-2)
    assert moved == r.info["weight_poles_moved"]
    assert hinf_norm(lft_lower(fsm_generalized_plant(G, W), r.K, 1, 1)) == pytest.approx(r.gamma, rel=1e-3)
    orig = hinf_norm(lft_lower(fsm_generalized_plant(G, PAPER_WEIGHTS_SIM), r.K, 1, 1))
    assert orig == pytest.approx(r.info["gamma_original_weights"], rel=1e-3)
    assert orig > r.gamma  # the near-integrator weight is larger at low frequency than its shifted copy


def test_a_plant_with_direct_feedthrough_to_the_measurement_is_solved_by_the_loop_shift():
    # D22 ≠ 0 (a biproper plant seen by the measurement): K is designed for ỹ = y − D22 u and mapped
    # back; the closed loop with the given P must be stable and its norm the returned γ
    import control

    from apt_design.analysis.norms import hinf_norm
    from apt_design.synth.hinf import hinf
    from apt_design.synth.lft import lft_lower
    from apt_design.synth.mimo import MimoWeights, mimo_generalized_plant

    G = control.ss(control.tf([0.5, 1.0, 20.0], [1.0, 2.0, 40.0]))  # D = 0.5
    P = mimo_generalized_plant(G, MimoWeights(1.0, 2.0, 1e-3, 0.05, control.tf([0.2, 2.0], [1.0, 20.0]), 10.0))
    assert np.any(np.asarray(P.D)[-1:, -1:])
    res = hinf(P, 1, 1)
    assert res.info["loop_shift_d22"]
    CL = lft_lower(P, res.K, 1, 1)
    assert np.all(np.real(control.poles(CL)) < 0)
    assert hinf_norm(CL) == pytest.approx(res.gamma, rel=1e-6)


def test_sb10ad_memo_returns_the_solve_it_stands_for():
    # the memo (a D-K step redone with verification repeats SLICOT's questions) gives what a fresh solve gives,
    # as a new system each time: a caller that changes it cannot change the next answer
    from apt_design.synth import hinf_routes as hr

    P = mimo_problem()
    hr._SB10AD_MEMO.clear()
    K1, g1 = hr._sb10ad(P, 2, 2, None)
    K1.A[:] = 0.0
    K2, g2 = hr._sb10ad(P, 2, 2, None)
    hr._SB10AD_MEMO.clear()
    K3, g3 = hr._sb10ad(P, 2, 2, None)
    assert g1 == g2 == g3 and np.array_equal(K2.A, K3.A) and np.array_equal(K2.C, K3.C) and np.any(K3.A)
