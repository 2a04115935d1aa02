"""Output-error refinement of a scheduled modal model's poles, and level-affine factors.

References: the Jacobian is Kaufman's variable-projection one (Golub & Pereyra, Inverse Problems 19,
2003, section 3), exact where the residual vanishes: checked here against central differences; the
refinement must recover a synthetic schedule from perturbed poles to the noise level.
"""

from __future__ import annotations

import numpy as np
import pytest

from apt_design.identify.modal_mimo import ModalFactors, factors_frf, rank_terms, refine_factors
from apt_design.identify.pole_refine import ScheduleProblem, modal_basis, refine_schedule
from apt_design.identify.scheduled_compact import (CompactScheduledModel, load_compact_scheduled,
                                                   save_compact_scheduled)

FS = 1000.0
LEVELS = (0.1, 0.2, 0.3)


def _synthetic(seed: int, level_residues: bool, noise: float = 0.0):
    """Two complex modes (one moving with the level) and a real one; 2x2 residues, shared or affine in ℓ."""
    rng = np.random.default_rng(seed)
    real = np.array([False, False, True])
    moving = np.array([True, False, True])
    s0 = np.array([-20 + 2j * np.pi * 90, -60 + 2j * np.pi * 260, -150.0])
    c = np.where(moving, np.array([-40 - 2j * np.pi * 30, 0, -100.0]), 0)
    f = np.linspace(5, 450, 120)
    z = np.exp(2j * np.pi * f / FS)
    n_col = 2 + 2 + 1 + 1
    X0, X1 = rng.normal(size=(n_col, 4)), rng.normal(size=(n_col, 4))
    blocks = []
    for lv in LEVELS:
        Phi, _, _ = modal_basis(z, np.exp((s0 + c * lv) / FS), real)
        X = X0 + lv * X1 if level_residues else X0
        G = (Phi @ X).reshape(f.size, 2, 2)
        G = G + noise * (rng.normal(size=G.shape) + 1j * rng.normal(size=G.shape))
        blocks.append((z, G, lv))
    return blocks, s0, c, real, moving


@pytest.mark.parametrize("level_residues", [False, True])
def test_jacobian_matches_central_differences_at_zero_residual(level_residues):
    blocks, s0, c, real, moving = _synthetic(1, level_residues)
    pb = ScheduleProblem(blocks, real, moving, FS, [np.ones(b[0].size) for b in blocks], level_residues)
    s_lo, s_hi = s0 + c * LEVELS[0], s0 + c * LEVELS[-1]
    th = np.concatenate([s_lo.real, s_lo.imag, s_hi.real, s_hi.imag])
    J = pb.jacobian(th)
    assert np.linalg.norm(pb.residual(th)) < 1e-9
    for i in range(th.size):
        if (i % 3 == 2 and i // 3 in (1, 3)) or (i >= 6 and not moving[i % 3]):
            continue  # a real mode's frequency, a frozen mode's high-level pole: not parameters
        h = 1e-6 * max(1.0, abs(th[i]))
        a, b = th.copy(), th.copy()
        a[i] += h
        b[i] -= h
        Jn = (pb.residual(a) - pb.residual(b)) / (2 * h)
        assert np.linalg.norm(J[:, i] - Jn) <= 1e-6 * np.linalg.norm(Jn) + 1e-12, i


@pytest.mark.parametrize("level_residues", [False, True])
def test_refinement_recovers_the_schedule(level_residues):
    blocks, s0, c, real, moving = _synthetic(2, level_residues)
    start = s0 * (1 + 0.01 * np.array([1, -1, 1])) + 0.5j * np.abs(s0.imag) * 0.01
    fit = refine_schedule(blocks, start, c * 0.8, FS, moving=moving, max_nfev=60, level_residues=level_residues)
    assert fit.rel_error_start > 1e-3
    assert fit.rel_error < 1e-8
    for lv in LEVELS:
        assert np.allclose(fit.s0 + fit.c * lv, s0 + c * lv, rtol=1e-7, atol=1e-6)


def test_refinement_on_noisy_data_lowers_the_error_to_the_noise():
    blocks, s0, c, real, moving = _synthetic(3, True, noise=1e-3)
    fit = refine_schedule(blocks, s0 * 1.02, c, FS, moving=moving, max_nfev=60, level_residues=True)
    tot = np.sqrt(sum(np.sum(np.abs(G) ** 2) for _, G, _ in blocks))
    floor = 1e-3 * np.sqrt(2 * sum(G.size for _, G, _ in blocks)) / tot
    assert fit.rel_error < 1.2 * floor < fit.rel_error_start


def test_level_affine_factors_fit_an_affine_system_exactly_and_round_trip(tmp_path):
    """Rank-one terms whose input factors and D are affine in the level: ALS with levels fits them to
    rounding; without levels it cannot; the model file keeps the slopes."""
    rng = np.random.default_rng(4)
    pc = np.exp(np.array([-20 + 2j * np.pi * 90, -60 + 2j * np.pi * 260]) / FS)
    pr = np.zeros(0)
    cc = rng.normal(size=(3, 2)) + 1j * rng.normal(size=(3, 2))
    b0, b1 = rng.normal(size=(2, 3)) + 1j * rng.normal(size=(2, 3)), rng.normal(size=(2, 3)) + 1j * rng.normal(size=(2, 3))
    D0, D1 = rng.normal(size=(3, 3)), rng.normal(size=(3, 3))
    truth = ModalFactors(np.arange(2), cc, b0, np.zeros(0, int), np.zeros((3, 0)), np.zeros((0, 3)), D0,
                         b1, np.zeros((0, 3)), D1)
    z = np.exp(2j * np.pi * np.linspace(5, 450, 150) / FS)
    blocks = [(z, factors_frf(z, truth.at_level(lv), pc, pr), pc, pr) for lv in LEVELS]
    start = rank_terms(z, blocks[1][1], pc, pr, 4)
    fit = refine_factors(blocks, start, 30, levels=list(LEVELS))
    shared = refine_factors(blocks, start, 30)
    for lv, (_, G, _, _) in zip(LEVELS, blocks):
        assert np.linalg.norm(factors_frf(z, fit.at_level(lv), pc, pr) - G) < 1e-8 * np.linalg.norm(G)
        if lv != LEVELS[1]:  # shared factors fit the middle level, the mean of an affine system
            assert np.linalg.norm(factors_frf(z, shared.at_level(lv), pc, pr) - G) > 1e-3 * np.linalg.norm(G)
    s = np.log(pc) * FS
    model = CompactScheduledModel(s, np.zeros(2, complex), fit, FS, LEVELS)
    path = save_compact_scheduled(tmp_path / "m.json", model)
    back, _ = load_compact_scheduled(path)
    u = rng.normal(size=(200, 3))
    from apt_design.identify.scheduled_compact import simulate_terms

    for lv in LEVELS:
        assert np.allclose(simulate_terms(back, u, lv), simulate_terms(model, u, lv), rtol=0, atol=1e-12)
        assert np.allclose(back.at(lv)(z[7]), factors_frf(z[7:8], fit.at_level(lv), pc, pr)[0], atol=1e-9)


def _stiffening_class_logs(seed: int, fs=6400.0, per=2048, levels=(0.1, 0.2, 0.3), reals=4):
    """A seeded 2×2 two-mode plant whose first mode softens and whose actuator gain grows with the level
    (as a piezo stack's under broadband drive), measured with noise; multisine logs per level."""
    import control

    from apt_design.io import make_log
    from apt_design.sim import excitation

    rng = np.random.default_rng(seed)
    f1, f2 = rng.uniform(200, 900), rng.uniform(1000, 2500)
    # softening ≤ 2.4 % over the levels (CubeSpec: 2.2 %), within the schedule's max_shift of 3 %
    soften, gain, zetas = rng.uniform(0.02, 0.12), rng.uniform(0.1, 0.5), rng.uniform(0.01, 0.05, 2)
    phis = [rng.normal(size=(2, 1)) for _ in range(2)]
    t = np.arange(2 * per) / fs

    def plant(level):
        out = 0
        for f0, zeta, phi in ((f1 * (1 - soften * level), zetas[0], phis[0]), (f2, zetas[1], phis[1])):
            wn = 2 * np.pi * f0
            mode = control.ss(control.tf([wn ** 2], [1, 2 * zeta * wn, wn ** 2]))
            out = out + control.series(control.ss(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((1, 0)),
                                                  phi.T * (1 + gain * level)), mode,
                                       control.ss(np.zeros((0, 0)), np.zeros((0, 1)), np.zeros((2, 0)), phi))
        return control.c2d(out, 1 / fs, "zoh")

    logs, clean = {}, {}
    for lv in levels:
        logs[lv], clean[lv] = [], []
        for r in range(reals):
            u = np.stack([excitation("multisine", t, 1.0, f0=5, f1=2500, periods=2, seed=1000 * seed + 100 * r + k)
                          for k in range(2)], axis=1)
            u *= lv / np.sqrt(np.mean(u[:per] ** 2))
            y = np.asarray(control.forced_response(plant(lv), U=u.T).outputs).T
            noisy = y + 0.003 * np.std(y) * rng.normal(size=y.shape)
            logs[lv].append(make_log(t, u, noisy, meta={"fs": fs, "period_samples": per}))
            clean[lv].append(y)
    return logs, clean, per


@pytest.mark.parametrize("seed", range(6))
def test_refined_schedule_with_slopes_predicts_held_out_logs_at_the_noise_floor(seed):
    """Across seeded plants whose gain grows with the level: the refined schedule with level-affine factors
    predicts held-out logs within 2x the noise floor, and never worse than shared factors (which cannot
    follow the gain: up to 4.3 % on these seeds)."""
    from apt_design.identify.scheduled_compact import fit_compact_scheduled, nrmse_periodic
    from apt_design.sim import nrmse

    logs, clean, per = _stiffening_class_logs(seed)
    train = [lg for lv in logs for lg in logs[lv][:3]]
    held = [(logs[lv][3], clean[lv][3]) for lv in logs]
    floor = max(nrmse(lg.y[per:], y[per:]) for lg, y in held)
    plain = fit_compact_scheduled(train, 4, states=4)
    best = fit_compact_scheduled(train, 4, states=4, refine=40, slopes=True)
    e_plain = max(nrmse_periodic(lg, plain.simulate(lg)) for lg, _ in held)
    e_best = max(nrmse_periodic(lg, best.simulate(lg)) for lg, _ in held)
    assert best.info["pole_refinement"]["rel_error"] <= best.info["pole_refinement"]["rel_error_start"]
    assert e_best <= 2.0 * floor
    assert e_best <= 1.001 * e_plain


def test_held_out_logs_choose_between_the_plain_and_the_refined_schedule(tmp_path):
    """The stage with ``refine``: both schedules are candidates, the table says which is which, the model
    written is the one the held-out logs preferred, and its file keeps the slopes."""
    from apt_design.identify.scheduled_compact import load_compact_scheduled
    from apt_design.stages.scheduled import identify_compact_scheduled

    logs, _, per = _stiffening_class_logs(1)
    flat = [lg for lv in logs for lg in logs[lv]]
    res = identify_compact_scheduled(flat, tmp_path / "m.json", poles=(4,), states=(4, 6), refine=20, slopes=True)
    notes = [t for *_, t in res.table]
    assert sorted(notes) == ["", "", "refined schedule", "refined schedule"]
    best = min(res.table, key=lambda r: r[2])
    assert bool(res.model.info.get("pole_refinement")) == (best[3] == "refined schedule")
    back, _ = load_compact_scheduled(res.path)
    assert back.factors.has_slopes
    for lg in flat[:2]:
        assert np.allclose(back.simulate(lg), res.model.simulate(lg), rtol=0, atol=1e-9 * np.abs(lg.y).max())


def test_every_pole_count_is_refined_once_and_tried_at_every_budget(tmp_path, monkeypatch):
    """The structure choice refines each pole count's schedule once (the refinement changes which pole count
    predicts best) and tries it at every state budget beside the plain fits."""
    import apt_design.identify.scheduled_compact as sc
    from apt_design.stages.scheduled import identify_compact_scheduled

    calls = []
    orig = sc.refine_existing
    monkeypatch.setattr(sc, "refine_existing", lambda *a, **k: calls.append(a[2][0].size) or orig(*a, **k))
    logs, _, _ = _stiffening_class_logs(2)
    flat = [lg for lv in logs for lg in logs[lv]]
    res = identify_compact_scheduled(flat, tmp_path / "m.json", poles=(4, 6), states=(4, 6), refine=10, slopes=True)
    plain = [r for r in res.table if r[3] == ""]
    refined = [r for r in res.table if r[3] == "refined schedule"]
    assert len(plain) == 4 and len(calls) == 2
    assert len(refined) == 4 and sorted(r[0] for r in refined) == [4, 4, 6, 6]


def test_sigma_min_keeps_every_pole_damped_at_every_level_between():
    """With ``sigma_min`` the damping is searched as σ = −σ_min − e^ρ: from a start with a pole past the bound,
    every pole ends at σ ≤ −σ_min at the lowest, the highest and every level between."""
    blocks, s0, c, real, moving = _synthetic(5, True, noise=1e-3)
    start = s0.copy()
    start[0] = 0.5 + 1j * s0[0].imag  # unstable at level 0 and beyond
    fit = refine_schedule(blocks, start, c, FS, moving=moving, max_nfev=40, level_residues=True, sigma_min=5.0)
    for lv in np.linspace(LEVELS[0], LEVELS[-1], 11):
        assert np.all((fit.s0 + fit.c * lv).real <= -5.0 * (1 - 1e-9))
    assert fit.rel_error < fit.rel_error_start


def _misplaced_start(seed: int):
    """A seeded SISO-per-element 2×2 FRF of three modes, noisy, and a start schedule with the last mode
    misplaced at a low, lightly damped frequency (as a vector fit leaves spare poles on the first lines)."""
    rng = np.random.default_rng(seed)
    fr = np.sort(rng.uniform(60, 420, 3))
    while np.min(np.diff(fr)) < 40:
        fr = np.sort(rng.uniform(60, 420, 3))
    s = 2 * np.pi * fr * (-rng.uniform(0.01, 0.05, 3) + 1j)
    f = np.linspace(2, 480, 600)
    z = np.exp(2j * np.pi * f / FS)
    Phi, _, _ = modal_basis(z, np.exp(s / FS), np.zeros(3, bool))
    X = rng.normal(size=(Phi.shape[1], 4))
    G = (Phi @ X).reshape(f.size, 2, 2)
    G = G + 1e-3 * np.abs(G).mean() * (rng.normal(size=G.shape) + 1j * rng.normal(size=G.shape))
    miss = int(rng.integers(3))
    start = s * (1 + 0.003 * rng.normal(size=3))
    start[miss] = -1.0 + 2j * np.pi * rng.uniform(3, 8)
    return [(z, G, 0.0)], s, start, miss


@pytest.mark.parametrize("seed", range(6))
def test_a_misplaced_mode_is_found_spare_and_put_where_the_error_is(seed):
    """Relocation finds the misplaced mode spare and puts it within 5 % of the missing one; refinement
    from there reaches the noise (against a start error of tens of percent)."""
    from apt_design.identify.pole_relocate import relocate_spare_modes

    blocks, s, start, miss = _misplaced_start(seed)
    rl = relocate_spare_modes(blocks, start, np.zeros(3), FS, np.zeros(3, bool))
    assert len(rl.spare_hz) >= 1 and abs(rl.spare_hz[0] - abs(start[miss].imag) / (2 * np.pi)) < 0.2
    assert abs(rl.placed_hz[0] - abs(s[miss].imag) / (2 * np.pi)) < 0.05 * abs(s[miss].imag) / (2 * np.pi)
    assert rl.rel_error_after < 0.5 * rl.rel_error_before
    fit = refine_schedule(blocks, rl.s0, rl.c, FS, moving=np.zeros(3, bool), max_nfev=40)
    G = blocks[0][1]
    floor = 1e-3 * np.abs(G).mean() * np.sqrt(2 * G.size) / np.linalg.norm(G)
    assert fit.rel_error < 1.5 * floor < 0.1 * rl.rel_error_before


@pytest.mark.parametrize("level_residues", [False, True])
def test_errors_without_each_mode_from_one_qr_equal_the_refits(level_residues):
    """The fast path (Frisch-Waugh on one QR) against refitting without each mode, the naive way."""
    from apt_design.identify.pole_relocate import _errors_without_each, _problem

    blocks, s0, c, real, moving = _synthetic(6, level_residues, noise=1e-2)
    modes = np.flatnonzero(~real)
    whole, _, fast = _errors_without_each(blocks, s0, c, FS, moving, level_residues, modes)
    everything = np.ones(s0.size, bool)
    assert np.isclose(whole, np.linalg.norm(_problem(blocks, s0, c, FS, moving, level_residues, everything)[0]))
    for k, e in zip(modes, fast):
        keep = np.ones(s0.size, bool)
        keep[k] = False
        assert np.isclose(e, np.linalg.norm(_problem(blocks, s0, c, FS, moving, level_residues, keep)[0]), rtol=1e-9)


def test_an_unknown_search_method_is_refused():
    from apt_design.errors import ConfigError

    blocks, s0, c, real, moving = _synthetic(1, False)
    with pytest.raises(ConfigError, match="unknown method"):
        refine_schedule(blocks, s0, c, FS, moving=moving, method="newton")
