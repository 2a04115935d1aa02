"""Robust synthesis on problems the project did not write: python-control's and dkpy's examples,
seeded random plants in badly scaled realizations, the paper's problem in other realizations, and
the closed-loop norm checked against 40-digit arithmetic."""

import json
import signal
from pathlib import Path

import control
import mpmath as mp
import numpy as np
import pytest
from conftest import representative

from apt_design.analysis.mu_mixed import mu
from apt_design.analysis.norms import freq_response, hinf_norm_peak
from apt_design.errors import ConfigError, GammaNotAchievable
from apt_design.models import paper_sim_fsm
from apt_design.synth.dk import dk_iteration
from apt_design.synth.conditioning import gramian_balanced
from apt_design.synth.hinf import hinf, lft_lower
from apt_design.synth.weights import PAPER_WEIGHTS_SIM, fsm_generalized_plant

PEER = Path(__file__).parent / "peer"
SUITE = json.loads((PEER / "hinf_suite.json").read_text())["problems"]


def _plant(p):
    return control.ss(*(np.array(p[k], float) for k in "ABCD"))


def _mp_sigma(A, B, C, D, w):
    """σ̄(C (jωI − A)⁻¹ B + D) in 40-digit arithmetic (mpmath LU and SVD)."""
    with mp.workdps(40):
        n = A.shape[0]
        Mx = mp.mpc(0, w) * mp.eye(n) - mp.matrix(A.tolist())
        X = mp.matrix(n, B.shape[1])
        for j in range(B.shape[1]):
            col = mp.lu_solve(Mx, mp.matrix(B[:, j].tolist()))
            for i in range(n):
                X[i, j] = col[i]
        G = mp.matrix(C.tolist()) * X + mp.matrix(D.tolist())
        return max(abs(x) for x in mp.svd_c(G, compute_uv=False))


def _mp_peak(sys, w0, rel=1e-3, iters=14):
    """max σ̄ near ω0 by golden section in 40 digits."""
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    with mp.workdps(40):
        a, b = mp.mpf(w0) * (1 - rel), mp.mpf(w0) * (1 + rel)
        g = (mp.sqrt(5) - 1) / 2
        c, d = b - g * (b - a), a + g * (b - a)
        fc, fd = _mp_sigma(A, B, C, D, c), _mp_sigma(A, B, C, D, d)
        for _ in range(iters):
            if fc > fd:
                b, d, fd = d, c, fc
                c = b - g * (b - a)
                fc = _mp_sigma(A, B, C, D, c)
            else:
                a, c, fc = c, d, fd
                d = a + g * (b - a)
                fd = _mp_sigma(A, B, C, D, d)
        return float(max(fc, fd, _mp_sigma(A, B, C, D, mp.mpf(w0))))


@pytest.mark.parametrize("p", SUITE, ids=[p["name"] for p in SUITE])
def test_riccati_reaches_the_best_verified_norm(p):
    # reference: the smallest 40-digit closed-loop norm any tool's stabilising controller reached
    P = _plant(p)
    ref = p["reference"]["best_verified_norm_40_digits"]
    r = hinf(P, p["nmeas"], p["ncon"])
    CL = lft_lower(P, r.K, p["nmeas"], p["ncon"])
    assert np.all(np.linalg.eigvals(CL.A).real < 0)
    assert r.gamma <= max(ref * 1.005, 1e-8)
    # the verified norm itself, against 40 digits at its peak and at points of a coarse grid
    if r.gamma > 1e-8:
        pk = hinf_norm_peak(CL)
        assert pk.value == pytest.approx(r.gamma, rel=1e-12)
        if np.isfinite(pk.omega_peak):
            assert pk.value == pytest.approx(_mp_peak(CL, pk.omega_peak), rel=1e-6)
        A, B, C, D = (np.asarray(x, float) for x in (CL.A, CL.B, CL.C, CL.D))
        for w in (1e-3, 0.1, 10.0):
            ours = np.linalg.norm(freq_response(CL, [w])[0], 2)
            assert ours == pytest.approx(float(_mp_sigma(A, B, C, D, w)), rel=1e-6, abs=1e-12 * ref)


@pytest.mark.parametrize("p", SUITE, ids=[p["name"] for p in SUITE])
def test_lmi_reaches_the_best_verified_norm(p):
    P = _plant(p)
    ref = p["reference"]["best_verified_norm_40_digits"]
    r = hinf(P, p["nmeas"], p["ncon"], "lmi")
    assert r.info["stable"] and r.gamma <= max(ref * 1.005, 1e-8)


def _paper_problem():
    fsm = paper_sim_fsm()
    return fsm_generalized_plant(fsm.hysteresis[0].d * control.ss(fsm.linear), PAPER_WEIGHTS_SIM)


def _scaled(P, decades, seed):
    s = 10.0 ** np.random.default_rng(seed).uniform(-decades, decades, P.nstates)
    return control.ss(np.diag(s) @ P.A @ np.diag(1 / s), np.diag(s) @ P.B, P.C @ np.diag(1 / s), P.D)


# the paper's optimum: 2.51683 (closed-loop norm of SLICOT's controller, 40 digits)
PAPER_OPT = 2.51683


def _realization(P, which):
    """The paper problem in another realization: the same transfer functions, other states."""
    if which.startswith("scaled"):
        return _scaled(P, 6, int(which.split("seed ")[1]))
    return {"as built": P, "tf-built": control.ss(control.tf(P)), "tf-built, minreal": control.ss(control.tf(P)).minreal(),
            "gramian-balanced": gramian_balanced(P)}[which]


LMI_REALIZATIONS = ["as built", "tf-built", "tf-built, minreal", "gramian-balanced"] + \
    [f"scaled 1e±6, seed {k}" for k in range(4)]


def _dense(P, cond, seed):
    """P in the states x = T x̃, T = U·diag(1 … cond)·Vᵀ with random orthogonal U, V: every state mixed."""
    rng = np.random.default_rng(seed)
    n = P.nstates
    U, _ = np.linalg.qr(rng.standard_normal((n, n)))
    V, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = U @ np.diag(np.logspace(0, np.log10(cond), n)) @ V.T
    Ti = np.linalg.inv(T)
    return control.ss(Ti @ P.A @ T, Ti @ P.B, P.C @ T, P.D)


DENSE = [(c, s) for c in (1.0, 1e3) for s in range(3)]


@pytest.mark.parametrize("method", ["riccati", "lmi"])
@pytest.mark.parametrize("cond,seed", representative(DENSE, [f"cond {c:g}, seed {s}" for c, s in DENSE],
                                                     {"cond 1000, seed 0"}))
def test_paper_problem_in_dense_realizations(method, cond, seed):
    # a similarity with cond(T) ≤ 1e3 perturbs the problem by ~1e-13 relative: the optimum is the paper's.
    # Before the Riccati route's LMI cross-check, SLICOT's coordinates gave up to +78 % here.
    r = hinf(_dense(_paper_problem(), cond, seed), 1, 1, method)
    assert r.info["stable"] and r.gamma <= PAPER_OPT * 1.005


@pytest.mark.parametrize("realization", representative(LMI_REALIZATIONS, LMI_REALIZATIONS, LMI_REALIZATIONS[:4]))
def test_paper_problem_in_any_realization_riccati(realization):
    r = hinf(_realization(_paper_problem(), realization), 1, 1)
    assert r.info["stable"] and r.gamma <= PAPER_OPT * 1.0005


@pytest.mark.parametrize("realization", representative(LMI_REALIZATIONS, LMI_REALIZATIONS,
                                                       {"as built", "tf-built", "scaled 1e±6, seed 0"}))
def test_paper_problem_in_any_realization_lmi(realization):
    r = hinf(_realization(_paper_problem(), realization), 1, 1, "lmi")
    assert r.info["stable"] and r.gamma <= PAPER_OPT * 1.005
    # where the LMI's controller is returned, its own optimum is a lower bound within the solver's accuracy,
    # never a 1 % overstatement (where the solver fails, which depends on the CPU's BLAS kernels: Clarabel
    # claimed 4937 in Gramian-balanced coordinates under OpenBLAS's Nehalem kernels, the Riccati route stands in)
    if r.info["conditioning"].startswith("lmi"):
        assert PAPER_OPT * (1 - 1e-3) <= r.info["gamma_lmi"] <= PAPER_OPT * 1.005


def _random_problem(seed):
    rng = np.random.default_rng(seed)
    n, nw, nz, nu, ny = rng.integers(2, 7), rng.integers(1, 3), rng.integers(1, 3), rng.integers(1, 3), \
        rng.integers(1, 3)
    A = rng.standard_normal((n, n)) - 1.5 * np.eye(n) * rng.uniform(0.0, 1.5)
    B = rng.standard_normal((n, nw + nu))
    C = rng.standard_normal((nz + ny, n))
    D = np.zeros((nz + ny, nw + nu))
    D[:nz, :nw] = 0.1 * rng.standard_normal((nz, nw))
    D[:nz, nw:] = rng.standard_normal((nz, nu)) if nz >= nu else 0.0
    D[nz:, :nw] = rng.standard_normal((ny, nw)) if nw >= ny else 0.0
    if nz < nu or nw < ny:  # add the weights that make the problem regular
        C = np.vstack([C[:nz], np.zeros((nu, n)), C[nz:]])
        D = np.vstack([D[:nz], np.hstack([np.zeros((nu, nw)), 0.3 * np.eye(nu)]), D[nz:]])
        nz += nu
        B = np.hstack([B[:, :nw], np.zeros((n, ny)), B[:, nw:]])
        D = np.hstack([D[:, :nw], np.vstack([np.zeros((nz, ny)), 0.1 * np.eye(ny)]), D[:, nw:]])
    # one performance output that no controller can change (0.5·w₁): γ ≥ 0.5, never trivially 0
    C = np.vstack([np.zeros((1, n)), C])
    D = np.vstack([np.r_[0.5, np.zeros(D.shape[1] - 1)][None], D])
    return control.ss(A, B, C, D), int(ny), int(nu)


@pytest.mark.parametrize("seed", representative(range(30), range(30), range(10)))
def test_random_problems_are_realization_independent(seed):
    P, ny, nu = _random_problem(seed)
    r0 = hinf(P, ny, nu)
    r1 = hinf(_scaled(P, 6, seed), ny, nu)  # states scaled over 1e±6: the same problem
    assert r0.gamma >= 0.5 * (1 - 1e-9) and r1.gamma == pytest.approx(r0.gamma, rel=1e-3)
    # σ̄ ≤ γ on a grid, evaluated independently of the norm routine's own grid
    w = np.logspace(-3, 3, 200)
    sv = np.linalg.svd(freq_response(r0.closed_loop, w), compute_uv=False)[:, 0]
    assert sv.max() <= r0.gamma * (1 + 1e-6)  # the norm's stated accuracy (40-digit tests above)


def test_discrete_time_plant_is_solved_not_hung():
    P = _plant(SUITE[0])
    Pd = control.c2d(P, 1e-3)

    def _timeout(*_):
        raise TimeoutError("hinf on a discrete-time plant did not return within 60 s")

    old = signal.signal(signal.SIGALRM, _timeout)
    signal.alarm(60)
    try:
        r = hinf(Pd, 1, 1)
    finally:
        signal.alarm(0)
        signal.signal(signal.SIGALRM, old)
    assert r.K.dt == pytest.approx(1e-3) and r.info["bilinear_map"]
    assert np.all(np.abs(np.linalg.eigvals(r.closed_loop.A)) < 1)
    # the bilinear map preserves the norm: the discrete closed loop on the unit circle
    w = np.linspace(1e-3, np.pi / 1e-3 * 0.999, 4000)
    z = np.exp(1j * w * 1e-3)
    fr = np.asarray(r.closed_loop(z)).reshape(r.closed_loop.noutputs, r.closed_loop.ninputs, -1)
    assert np.max(np.linalg.svd(np.moveaxis(fr, -1, 0), compute_uv=False)) <= r.gamma * (1 + 1e-4)


def test_tolerance_is_honoured_and_gamma_target_refused_with_the_optimum():
    P = _plant(SUITE[2])
    r = hinf(P, 2, 2, tol=1e-6)
    assert r.gamma <= r.info["gamma_level"] * (1 + 1e-6)
    with pytest.raises(GammaNotAchievable, match="not achievable") as e:
        hinf(P, 2, 2, gamma=0.5 * r.gamma)
    assert e.value.optimum == pytest.approx(r.gamma_solver, rel=1e-9)
    with pytest.raises(ConfigError, match="tol"):
        hinf(P, 2, 2, tol=float("nan"))


# make test runs D-K on dk_ex1 in test_realization_family.py (built from its transfer functions) and on the same
# distillation problem in test_robust.py; both cases here run in make test-class
@pytest.mark.parametrize("name,target", representative([("dk_ex1", 1.03), ("dk_ex6", 0.98)], ["dk_ex1", "dk_ex6"], set()))
def test_dk_defaults_on_dkpy_examples(name, target):
    d = json.loads((PEER / f"{name}.json").read_text())
    P = control.ss(*(np.array(d[k], float) for k in "ABCD"))
    r = dk_iteration(P, d["nmeas"], d["ncon"], d["blocks"])  # default options: own grid, own stop rule
    assert r.info["stable"] and r.mu_peak <= target
    # independent check on the example's own grid, 4x denser (as dkpy's figure is measured)
    om = np.array(d["omega"])
    w = np.logspace(np.log10(om.min()), np.log10(om.max()), 4 * len(om))
    M = freq_response(lft_lower(P, r.K, d["nmeas"], d["ncon"]), w)
    # D-K works in its canonical realization: the loop evaluated in the example's own one differs by rounding (1e-6
    # relative with dk_ex6's controller, whose fastest modes are at 1e11 rad/s)
    assert mu(M, blocks=d["blocks"]).peak <= r.mu_peak * (1 + 1e-5)


def _rank_one_real_mu(a, b, kinds):
    # Young (1994): for M = a bᴴ, μ = min over x of Σ_real |Re c + x Im c| + √(1 + x²) Σ_complex |c|, c = b̄ a;
    # the function is convex in x: its minimum is at a kink or found by a bounded scalar search
    from scipy.optimize import minimize_scalar

    c = np.conj(b) * a

    def g(x):
        return sum(abs(ci.real + x * ci.imag) if k == "r" else abs(ci) * np.sqrt(1 + x * x) for ci, k in zip(c, kinds))

    kinks = [-ci.real / ci.imag for ci, k in zip(c, kinds) if k == "r" and ci.imag != 0]
    r = minimize_scalar(g, bounds=(-1e6, 1e6), method="bounded", options={"xatol": 1e-12})
    return float(min([g(x) for x in kinks] + [r.fun]))


@pytest.mark.parametrize("seed", representative(range(4), range(4), {0}))
@pytest.mark.parametrize("kinds", [("r", "r", "r"), ("r", "c", "r"), ("r", "c")])
def test_mixed_mu_rank_one_closed_form(seed, kinds):
    rng = np.random.default_rng(seed)
    n = len(kinds)
    a = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    b = rng.standard_normal(n) + 1j * rng.standard_normal(n)
    exact = _rank_one_real_mu(a, b, kinds)
    res = mu(np.outer(a, b.conj()), blocks=[[-1, 0] if k == "r" else [1, 1] for k in kinds])
    assert res.upper[0] == pytest.approx(exact, rel=0.01) and res.lower[0] == pytest.approx(exact, rel=0.01)
    assert res.lower[0] <= res.upper[0] * (1 + 1e-6)


def test_mu_accepts_systems_frds_and_both_layouts():
    G = control.ss(control.tf([[[1.0], [0.5]], [[0.2], [1.0]]], [[[1, 1], [1, 2]], [[1, 3], [1, 1]]]))
    w = np.logspace(-2, 2, 7)
    blocks = [[1, 1], [1, 1]]
    r_sys = mu(G, w, blocks)
    r_frd = mu(control.frd(G, w), blocks=blocks)
    fr = np.asarray(G(1j * w))  # python-control's (n, m, nω)
    r_arr = mu(fr, w, blocks)
    assert np.allclose(r_sys.upper, r_frd.upper, rtol=1e-8) and np.allclose(r_sys.upper, r_arr.upper, rtol=1e-8)
    with pytest.raises(ConfigError, match=r"block 1 is \[-1, 1\]"):
        mu(np.eye(2), blocks=[[-1, 1], [1, 1]])


@pytest.mark.parametrize("seed", range(4))
def test_frequency_response_matches_40_digit_evaluation_on_graded_systems(seed):
    # states graded over 1e±5 and poles from 1e-4 to 1e3 rad/s: the LU solve with its extended-precision
    # refinement (real long-double residuals) against mpmath, entry by entry
    rng = np.random.default_rng(seed)
    n = 8
    lam = -np.logspace(-4, 3, n) * rng.uniform(0.5, 2.0, n)
    V = rng.standard_normal((n, n))
    T = np.diag(np.logspace(-5, 5, n))
    A = T @ V @ np.diag(lam) @ np.linalg.inv(V) @ np.linalg.inv(T)
    B, C = T @ rng.standard_normal((n, 2)), rng.standard_normal((2, n)) @ np.linalg.inv(T)
    D = 0.1 * rng.standard_normal((2, 2))
    w = np.array([1e-5, 3e-4, 0.02, 1.0, 50.0, 2e3])
    G = freq_response(control.ss(A, B, C, D), w)
    with mp.workdps(40):
        for k, wk in enumerate(w):
            Mx = mp.mpc(0, wk) * mp.eye(n) - mp.matrix(A.tolist())
            X = mp.matrix(n, 2)
            for j in range(2):
                col = mp.lu_solve(Mx, mp.matrix(B[:, j].tolist()))
                for i in range(n):
                    X[i, j] = col[i]
            ref = mp.matrix(C.tolist()) * X + mp.matrix(D.tolist())
            for i in range(2):
                for j in range(2):
                    assert abs(complex(ref[i, j]) - G[k, i, j]) <= 1e-10 * max(abs(complex(ref[i, j])), 1e-12)


def test_lmi_route_stands_in_with_riccati_where_no_lmi_solves():
    # robust_siso design 2 (a double weight pole at 1e-3) with every state mixed: Clarabel solves no LMI in
    # any coordinates; the route says so and returns the Riccati route's verified controller
    p = next(q for q in SUITE if q["name"] == "robust_siso d2")
    r = hinf(_dense(_plant(p), 1.0, 0), p["nmeas"], p["ncon"], "lmi")
    assert r.info["stable"] and r.info["conditioning"].startswith("riccati")
    assert r.gamma <= p["reference"]["best_verified_norm_40_digits"] * 1.005
    assert any("the Riccati route stood in" in a for a in r.info["attempts"])


def test_a_numerical_breakdown_in_a_k_step_keeps_the_best_controller(monkeypatch):
    # a K step whose solvers break down (numpy's "Eigenvalues did not converge" on an overflowing loop) is no
    # progress: the best controller so far is returned, verified; a breakdown before any is a SynthesisError
    import apt_design.synth.dk as dk
    from apt_design.errors import SynthesisError

    p = json.loads((PEER / "dk_ex1.json").read_text())
    P = _plant(p)

    def broken(*a, **k):
        raise np.linalg.LinAlgError("Eigenvalues did not converge")

    monkeypatch.setattr(dk, "_k_step", broken)
    r = dk.dk_iteration(P, p["nmeas"], p["ncon"], p["blocks"])
    assert len(r.history) == 1 and r.info["stable"] and r.mu_peak >= r.history[0] * (1 - 0.01)
    monkeypatch.setattr(dk, "mu_upper", broken)
    with pytest.raises(SynthesisError, match="could not be evaluated"):
        dk.dk_iteration(P, p["nmeas"], p["ncon"], p["blocks"])


@pytest.mark.parametrize("method", ["riccati", "lmi"])
@pytest.mark.parametrize("p", representative(SUITE, [q["name"] for q in SUITE], {q["name"] for q in SUITE[::3]}))
def test_suite_in_mixed_coordinates(p, method):
    # every peer problem with its states mixed by T = U·diag(1 … 1e3)·Vᵀ (benchmarks/robust_peers.py
    # --only-dense): the transfer functions are the same to ~1e-13, so the optimum is the problem's own
    P = _dense(_plant(p), 1e3, 0)
    ref = p["reference"]["best_verified_norm_40_digits"]
    r = hinf(P, p["nmeas"], p["ncon"], method)
    assert r.info["stable"] and r.gamma <= max(ref * 1.005, 1e-8)


def test_lmi_result_checked_against_the_riccati_route(monkeypatch):
    # robust_siso design 2 with its states mixed (cond 1e3): whatever the LMI reaches (its claim here depends on
    # the CPU: γ ≈ 1.3e4, 0.72, 2.24 or 2.97 for an optimum of 2.208 on four BLAS kernels), the result is within
    # 0.05 % of the optimum, and a Riccati controller stands in exactly when the LMI's was worse
    import dataclasses
    import importlib

    hinf_module = importlib.import_module("apt_design.synth.hinf")  # the module (the package exports the function)

    p = next(q for q in SUITE if q["name"] == "robust_siso d2")
    P = _dense(_plant(p), 1e3, 0)
    ref = p["reference"]["best_verified_norm_40_digits"]
    r = hinf(P, p["nmeas"], p["ncon"], "lmi")
    stood_in = any("the Riccati controller stood in" in a for a in r.info["attempts"])
    assert r.gamma <= ref * 1.0005 and stood_in == r.info["conditioning"].startswith("riccati")
    # the mechanism on every machine: LMI controllers that verify 30 % above what they did are replaced
    real = hinf_module.lmi_routes

    def overstated(Pu, conds, nmeas, ncon, gamma, tol, attempts, errors):
        out = real(Pu, conds, nmeas, ncon, gamma, tol, attempts, errors)
        attempts[:] = [dataclasses.replace(a, gamma_level=max(a.gamma_level, 1.3 * a.gamma_verified),
                                           gamma_verified=1.3 * a.gamma_verified) if a.stable else a for a in attempts]
        return out

    monkeypatch.setattr(hinf_module, "lmi_routes", overstated)
    r = hinf(P, p["nmeas"], p["ncon"], "lmi")
    assert r.info["conditioning"].startswith("riccati") and r.gamma <= ref * 1.0005
    assert r.info["gamma_riccati_check"] == pytest.approx(r.gamma)
    assert any("the Riccati controller stood in" in a for a in r.info["attempts"])


def _spinning_satellite_mixed_sensitivity(a=10.0):
    """Doyle's spinning satellite (poles at ±10j) with [W1·S; W2·KS; W3·T] per channel, W1 = (s/2 + 1)/(s + 1e-3),
    W2 = 0.1, W3 = (s + 5)/(0.01s + 50) (python-control's augw)."""
    s = control.tf("s")
    G = control.tf([[[1, -a * a], [a, a]], [[-a, -a], [1, -a * a]]], [[[1, 0, a * a]] * 2] * 2)
    W1 = control.append(*[control.ss((s / 2 + 1) / (s + 1e-3))] * 2)
    W2 = control.append(*[control.ss(0.1 + 0 * s)] * 2)
    W3 = control.append(*[control.ss((s + 5) / (0.01 * s + 50))] * 2)
    return control.augw(control.ss(G), W1, W2, W3)


def test_the_default_route_answers_where_riccati_finds_no_stabilising_controller():
    # SLICOT finds no stabilising controller on the satellite in any conditioning: the LMI route stands in, said
    P = _spinning_satellite_mixed_sensitivity()
    r = hinf(P, 2, 2)
    assert r.info["stable"] and r.info["verified"] and r.info["stood_in"] == "lmi"
    assert any("the LMI route stood in" in a for a in r.info["attempts"])
    assert r.gamma <= 0.50242 * (1 + 1e-3)  # the LMI route's verified figure when it was called by name
    CL = lft_lower(P, r.K, 2, 2)
    assert np.all(np.linalg.eigvals(CL.A).real < 0)
    assert hinf_norm_peak(CL).value == pytest.approx(r.gamma, rel=1e-9)
