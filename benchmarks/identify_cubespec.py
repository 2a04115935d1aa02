"""Identification on real measured data: the CubeSpec FSM (3 inputs, 3 outputs, CC BY 4.0).

Data: data/cubespec-fsm (M. Floren, KU Leuven; Floren et al., ISMA-USD 2024).
Two kinds of one-model-for-all-amplitudes fits on realizations 1-5 of all three amplitudes:
- linear: MIMO FRF from the 15 realizations, z-domain vector fitting with common poles,
  simulated with apt-sim predict;
- level-scheduled (apt_design.identify.scheduled): shared mode shapes, each mode's pole moving
  linearly with the input RMS (equivalent linearisation of the softening hysteretic stiffness);
  its order chosen by the simulation error on realization 5 with realizations 1-4 fitted, then
  refitted on 1-5.
- compact level-scheduled (apt_design.identify.scheduled_compact, what `apt-identify scheduled
  --states` and recipes/cubespec.yaml fit): the same pole schedule, each pole's residue of low rank
  within a state budget; structure (poles x states) chosen the same way (fit 1-4, simulate 5),
  then refitted on 1-5; with FRF lines below f_min left out (none, and 10 Hz: below it the
  realizations disagree by 10-20 %, against 2-5 % in the band). Its CPU time includes the choice.
Each is simulated on realization 6 of each amplitude (seen by no fit and no choice); NRMSE over
the second period, averaged over outputs. The published baselines are on the benchmark's separate
test split.
- ``--refined``: only the compact model (40 poles, 60 states) with and without the output-error
  refinement of its pole schedule (``refine=40``, spare modes relocated first) and level-affine input
  factors (``slopes``), each fitted on realizations 1-5 and simulated on 6, CPU time of each fit; then
  the stage as a user runs it on realizations 1-5 (structure chosen on 5, fit on 1-4), at f_min 10
  and 0 Hz, simulated on 6.
- ``--sensitivity``: the pole refinement from the vector fits' poles and from the relocated ones, by two
  rounding-different but equivalent forms of the same MINPACK search (see apt_design.identify.pole_relocate).
- ``--distortion``: whether a hysteresis operator per actuator (play operators, odd powers) passed through the
  model's own dynamics explains what the refined compact model leaves on realization 6.
Run: .venv/bin/python benchmarks/identify_cubespec.py [--orders 28,52] [--refined] [--sensitivity] [--distortion]
"""

from __future__ import annotations

import sys
import tempfile
import time

import numpy as np
from pathlib import Path

from apt_design.identify.frf import estimate_frf
from apt_design.identify.order import continuous_from_vf
from apt_design.identify.scheduled import fit_level_scheduled, select_level_scheduled
from apt_design.identify.scheduled_compact import (fit_compact_scheduled, nrmse_periodic,
                                                   select_compact_scheduled)
from apt_design.io import load_log
from apt_design.models import FSMModel
from apt_design.sim import nrmse, predict

DATA = Path(__file__).resolve().parents[1] / "data" / "cubespec-fsm"  # the shipped copy, with its attribution
AMPS = (100, 200, 300)
BASELINE_ONE_LINEAR = {100: 18.61, 200: 6.61, 300: 16.28}
BASELINE_PER_AMPLITUDE = {100: 8.38, 200: 7.95, 300: 5.63}
BASELINE_NN_LFR = {100: 6.37, 200: 4.84, 300: 4.19}


def per_level_floor(train, test) -> dict:
    """NRMSE on realization 6 of the nonparametric FRF of realizations 1-5 at the same level (G = Y U⁺ per
    line): what a perfect linear model fitted per level could reach with these realizations."""
    from apt_design.identify.frf import frf_periodic

    out = {}
    for a in AMPS:
        fr = frf_periodic([lg for lg in train if lg.meta.get("amplitude_mV") == a], 8192)
        lg = test[a]
        U, Y = np.fft.rfft(lg.u[8192:], axis=0), np.fft.rfft(lg.y[8192:], axis=0)
        f = np.fft.rfftfreq(8192, 1 / lg.fs)
        k = np.searchsorted(f, fr.f)
        Yp = np.zeros_like(Y)
        Yp[k] = np.einsum("kij,kj->ki", fr.G, U[k])
        Yp[0] = Y[0]
        out[a] = 100 * nrmse(lg.y[8192:], np.fft.irfft(Yp, n=8192, axis=0))
    return out


def realization_scatter(train) -> list[str]:
    """Per level and band: the median relative scatter of the FRF between realizations 1-5 (the least-squares
    residual of G = Y U⁺ over five realizations and three inputs): where the data are informative."""
    from apt_design.identify.frf import frf_periodic

    bands = ((0, 5), (5, 10), (10, 50), (50, 600), (600, 3000))
    rows = []
    for a in AMPS:
        fr = frf_periodic([lg for lg in train if lg.meta.get("amplitude_mV") == a], 8192)
        n = fr.f.size
        rel = np.linalg.norm(fr.distortion_std.reshape(n, -1), axis=1) / np.linalg.norm(fr.G.reshape(n, -1), axis=1)
        rows.append(f"{a} mV: " + ", ".join(f"{lo}-{hi} Hz {100 * np.median(rel[(fr.f >= lo) & (fr.f < hi)]):.1f} %"
                                            for lo, hi in bands))
    return rows


def bla_floor() -> dict:
    """Per level: the error a linear model per level could not get below with these data, the residual of
    G = Y U⁺ over all six realizations per line (dof-corrected, n/(n − m)), relative to the output, mean over
    outputs: noise plus the nonlinear distortion a best linear approximation leaves."""
    out = {}
    for a in AMPS:
        lgs = [load_log(DATA / f"train_{a}mV_r{k}.npz") for k in range(1, 7)]
        U = np.stack([np.fft.rfft(lg.u[8192:], axis=0) for lg in lgs])
        Y = np.stack([np.fft.rfft(lg.y[8192:] - lg.y[8192:].mean(axis=0), axis=0) for lg in lgs])
        n, m = U.shape[0], U.shape[2]
        res, tot = 0.0, 0.0
        for k in range(1, U.shape[1]):
            G = np.linalg.lstsq(U[:, k], Y[:, k], rcond=None)[0]
            res = res + np.sum(np.abs(Y[:, k] - U[:, k] @ G) ** 2, axis=0) / (n - m)
            tot = tot + np.sum(np.abs(Y[:, k]) ** 2, axis=0) / n
        out[a] = 100 * float(np.mean(np.sqrt(res / tot)))
    return out


def repeatability() -> str:
    """Per level, per realization: the difference between the second halves of the two periods, /√2, relative to
    the output (mean over outputs): the noise, which repeats nothing; the rest of a linear model's residual repeats
    period after period (the excitation's nonlinear distortion)."""
    per = 8192
    rows = []
    for a in AMPS:
        vals = []
        for k in range(1, 7):
            lg = load_log(DATA / f"train_{a}mV_r{k}.npz")
            d = (lg.y[per + per // 2:2 * per] - lg.y[per // 2:per]) / np.sqrt(2)
            y = lg.y[per + per // 2:2 * per] - lg.y[per + per // 2:2 * per].mean(axis=0)
            vals.append(100 * float(np.mean(np.std(d, axis=0) / np.std(y, axis=0))))
        rows.append(f"{a} mV: " + ", ".join(f"{v:.2f}" for v in vals) + " %")
    return "period-to-period noise, realizations 1-6: " + "; ".join(rows)


def refined_rows() -> None:
    """The compact model at the recipe's structure, as fitted before and with the refinement and slopes."""
    train = [load_log(DATA / f"train_{a}mV_r{k}.npz") for a in AMPS for k in range(1, 6)]
    test = {a: load_log(DATA / f"train_{a}mV_r6.npz") for a in AMPS}
    print("## CubeSpec compact model, 40 poles, 60 states: NRMSE on realization 6, second period")
    print("| fit | f_min | states | CPU | 100 mV | 200 mV | 300 mV | FRF error after/before refinement |")
    print("|---|---|---|---|---|---|---|---|")
    rows = (("vector-fit poles, shared factors", 10.0, {}),
            ("refined schedule (spare modes relocated, 40 evaluations), level-affine input factors", 10.0,
             {"refine": 40, "slopes": True}),
            ("the same", 0.0, {"refine": 40, "slopes": True}))
    for name, f_min, kw in rows:
        c0 = time.process_time()
        cm = fit_compact_scheduled(train, 40, 60, f_min=f_min, **kw)
        cpu = time.process_time() - c0
        pr = cm.info.get("pole_refinement") or {}
        fe = f"{100 * pr['rel_error']:.2f} % / {100 * pr['rel_error_start']:.2f} %" if pr else "–"
        print(f"| {name} | {f_min:g} Hz | {cm.n_states} | {cpu:.0f} s | "
              + " | ".join(f"{100 * nrmse_periodic(test[a], cm.simulate(test[a])):.2f} %" for a in AMPS) + f" | {fe} |")
    print("| published: nonlinear LFR (neural network), all amplitudes | – | 28 | – | "
          + " | ".join(f"{BASELINE_NN_LFR[a]:.2f} %" for a in AMPS) + " | – |")
    fl = bla_floor()
    print("| floor of a linear model per level (residual of G = Y U⁺ over realizations 1-6) | – | – | – | "
          + " | ".join(f"{fl[a]:.2f} %" for a in AMPS) + " | – |")
    print(repeatability())
    stage_rows(test)


def stage_rows(test) -> None:
    """What ``apt-identify scheduled`` (and the recipe's stage) gives when handed realizations 1-5: the structure
    chosen on realization 5 with 1-4 fitted, the validated poles kept, the factors refitted on 1-5."""
    from apt_design.stages.scheduled import identify_compact_scheduled

    print("\n## The stage on realizations 1-5 (poles 32/40 x states 40/60, plain or refined, chosen on realization 5)")
    print("| f_min | chosen | CPU incl. choice | 100 mV | 200 mV | 300 mV |")
    print("|---|---|---|---|---|---|")
    paths = [DATA / f"train_{a}mV_r{k}.npz" for a in AMPS for k in range(1, 6)]
    for f_min in (10.0, 0.0):
        c0 = time.process_time()
        with tempfile.TemporaryDirectory() as tmp:
            res = identify_compact_scheduled(paths, Path(tmp) / "m.json", states=[40, 60], f_min=f_min, refine=40,
                                             slopes=True)
        cpu = time.process_time() - c0
        m = res.model
        chosen = f"{m.info['n_poles']} poles, {m.n_states} states" + (", refined" if m.info["pole_refinement"] else "")
        print(f"| {f_min:g} Hz | {chosen} | {cpu:.0f} s | "
              + " | ".join(f"{100 * nrmse_periodic(test[a], m.simulate(test[a])):.2f} %" for a in AMPS) + " |")


def sensitivity_rows() -> None:
    """The refinement of the 40-pole schedule (realizations 1-5, f_min 10 Hz) from the vector fits' poles and from
    the poles with the spare modes relocated, each by MINPACK on the whole Jacobian and on the equivalent
    (n + 1)-row problem: the same steps in exact arithmetic, different rounding."""
    from apt_design.identify.pole_refine import refine_schedule
    from apt_design.identify.pole_relocate import relocate_spare_modes
    from apt_design.identify.scheduled_compact import level_frfs, refined_schedule

    train = [load_log(DATA / f"train_{a}mV_r{k}.npz") for a in AMPS for k in range(1, 6)]
    frfs = level_frfs(train, 10.0)
    fs = float(train[0].fs)
    s0, c, frozen = refined_schedule(frfs, fs, 40)[:3]
    blocks = [(np.exp(2j * np.pi * fr.f / fs), fr.G, lv) for lv, fr in frfs.items()]
    rl = relocate_spare_modes(blocks, s0, c, fs, ~frozen, level_residues=True)
    print("## Pole refinement of the 40-pole schedule: relative FRF error after 40 evaluations")
    print(f"spare modes at {rl.spare_hz} Hz, relocated to {rl.placed_hz} Hz "
          f"(FRF error {100 * rl.rel_error_before:.2f} % -> {100 * rl.rel_error_after:.2f} %)")
    print("| start | whole Jacobian (lm-full) | (n + 1)-row problem (lm) |")
    print("|---|---|---|")
    for name, (s_, c_, mv) in (("vector fits' poles", (s0, c, ~frozen)), ("spare modes relocated", (rl.s0, rl.c, rl.moving))):
        out = []
        for method in ("lm-full", "lm"):
            c0 = time.process_time()
            pf = refine_schedule(blocks, s_, c_, fs, moving=mv, max_nfev=40, level_residues=True, method=method)
            out.append(f"{100 * pf.rel_error:.2f} % ({time.process_time() - c0:.0f} s)")
        print(f"| {name} | " + " | ".join(out) + " |")


def _play(u: np.ndarray, w: float) -> np.ndarray:
    """Play (backlash) operator of width ``w`` on each column, over the period twice (its periodic orbit)."""
    out = np.empty_like(u)
    x = u[0].copy()
    for _ in range(2):
        for i in range(u.shape[0]):
            x = np.minimum(np.maximum(x, u[i] - w), u[i] + w)
            out[i] = x
    return out


def distortion_rows() -> None:
    """Whether a hysteresis operator per actuator explains what the compact model leaves: the residual of the
    refined model (fitted on realizations 1-5) regressed, on 1-5, on features of each input passed through the
    model's own dynamics, y ≈ G(ℓ)(u + K φ(u) + L u) with K, L real; then simulated on realization 6."""
    train = [load_log(DATA / f"train_{a}mV_r{k}.npz") for a in AMPS for k in range(1, 6)]
    test = [load_log(DATA / f"train_{a}mV_r6.npz") for a in AMPS]
    cm = fit_compact_scheduled(train, 40, 60, f_min=10.0, refine=40, slopes=True)
    per = 8192
    f = np.fft.rfftfreq(per, 1 / train[0].fs)
    from apt_design.identify.scheduled import input_level

    def regressors(lg, phi):
        u = lg.u[per:2 * per]
        G = cm.frf(f[1:], input_level(lg))
        F = np.fft.rfft(np.column_stack([phi(u), u]), axis=0)[1:]
        Z = np.stack([G[:, :, l] * F[:, j][:, None] for l in range(3) for j in range(F.shape[1])], axis=-1)
        E = np.fft.rfft(lg.y[per:2 * per] - cm.simulate(lg)[per:2 * per], axis=0)[1:]
        return Z.reshape(-1, Z.shape[-1]), E.ravel()

    feats = (("none", None), ("u³ and u·abs(u)", lambda u: np.column_stack([u ** 3, np.abs(u) * u])),
             ("play operators, widths 5, 10, 20, 40 mV", lambda u: np.column_stack([_play(u, w) for w in
                                                                                  (0.005, 0.01, 0.02, 0.04)])))
    print("## A hysteresis operator per actuator, through the model's dynamics: NRMSE on realization 6")
    print("| features | 100 mV | 200 mV | 300 mV |")
    print("|---|---|---|---|")
    for name, phi in feats:
        row = []
        if phi is not None:
            parts = [regressors(lg, phi) for lg in train]
            A = np.vstack([np.vstack([Z.real, Z.imag]) for Z, _ in parts])
            th = np.linalg.lstsq(A, np.concatenate([np.concatenate([E.real, E.imag]) for _, E in parts]), rcond=None)[0]
        for lg in test:
            y = cm.simulate(lg)[per:2 * per]
            if phi is not None:
                Z, _ = regressors(lg, phi)
                Yc = np.zeros((f.size, 3), complex)
                Yc[1:] = (Z @ th).reshape(-1, 3)
                y = y + np.fft.irfft(Yc, n=per, axis=0)
            row.append(100 * nrmse(lg.y[per:2 * per], y))
        print(f"| {name} | " + " | ".join(f"{v:.2f} %" for v in row) + " |")


def main() -> None:
    if not DATA.is_dir():
        sys.exit(f"CubeSpec data not found at {DATA}")
    if "--refined" in sys.argv:
        refined_rows()
        return
    if "--sensitivity" in sys.argv:
        sensitivity_rows()
        return
    if "--distortion" in sys.argv:
        distortion_rows()
        return
    orders = [28, 52]
    if "--orders" in sys.argv:
        orders = [int(x) for x in sys.argv[sys.argv.index("--orders") + 1].split(",")]
    train = [load_log(DATA / f"train_{a}mV_r{k}.npz") for a in AMPS for k in range(1, 6)]
    test = {a: load_log(DATA / f"train_{a}mV_r6.npz") for a in AMPS}
    print("## CubeSpec FSM (real data): one model for all amplitudes, NRMSE on realization 6, second period")
    print("| model | states | fit time | 100 mV | 200 mV | 300 mV |")
    print("|---|---|---|---|---|---|")
    for weighting in ("uniform", "variance"):
        t0 = time.perf_counter()
        frf = estimate_frf(train, weighting)
        t_frf = time.perf_counter() - t0
        for n in orders:
            t0 = time.perf_counter()
            sys_, _ = continuous_from_vf(frf, n)
            t_fit = t_frf + time.perf_counter() - t0
            m = FSMModel(sys_, (), ("u1", "u2", "u3"), ("y1", "y2", "y3"), {"t": "s", "u": "V", "y": "um"},
                         intersample=frf.intersample)  # the hold its FRF was the response of
            row = []
            for a in AMPS:
                lg = test[a]
                y = predict(m, lg.t, lg.u).y
                row.append(100 * nrmse(lg.y[8192:], y[8192:]))
            print(f"| apt-design linear, {n} common poles, {weighting} weights | {sys_.nstates} | {t_fit:.1f} s | "
                  + " | ".join(f"{v:.2f} %" for v in row) + " |")
    t0 = time.perf_counter()
    fit_part = [load_log(DATA / f"train_{a}mV_r{k}.npz") for a in AMPS for k in range(1, 5)]
    val = [load_log(DATA / f"train_{a}mV_r5.npz") for a in AMPS]
    (n_best, e_val, _), table = select_level_scheduled(fit_part, val)
    t_sel = time.perf_counter() - t0
    t0 = time.perf_counter()
    mdl = fit_level_scheduled(train, n_best)
    t_fit = time.perf_counter() - t0
    row = [100 * nrmse(test[a].y[8192:], mdl.simulate(test[a])[8192:]) for a in AMPS]
    print(f"| apt-design level-scheduled modal, {n_best} poles ({mdl.info['modes']} modes, "
          f"{mdl.info['moving_modes']} moving with the level) | {mdl.at(mdl.levels[0]).nstates} | {t_fit:.1f} s "
          f"(+ {t_sel:.0f} s order selection) | " + " | ".join(f"{v:.2f} %" for v in row) + " |")
    compact_rows = []
    for f_min in (0.0, 10.0):
        c0 = time.process_time()
        (n_p, n_s, _, _), tab = select_compact_scheduled(fit_part, val, f_min=f_min)
        cm = fit_compact_scheduled(train, n_p, n_s, f_min=f_min)
        cpu = time.process_time() - c0
        t0 = time.perf_counter()
        crow = [100 * nrmse_periodic(test[a], cm.simulate(test[a])) for a in AMPS]
        t_pred = (time.perf_counter() - t0) / len(AMPS)
        compact_rows.append((f_min, tab))
        print(f"| apt-design compact level-scheduled, {n_p} poles, f_min {f_min:g} Hz | {cm.n_states} | {cpu:.0f} s CPU "
              f"incl. choice; {1e3 * t_pred:.0f} ms to predict a log | " + " | ".join(f"{v:.2f} %" for v in crow) + " |")
    fl = per_level_floor(train, test)
    print("| nonparametric FRF per level (realizations 1-5 of that level; three FRFs) | – | – | "
          + " | ".join(f"{fl[a]:.2f} %" for a in AMPS) + " |")
    for name, b in (("published: one linear 28-state model, all amplitudes", BASELINE_ONE_LINEAR),
                    ("published: linear 28-state model per amplitude", BASELINE_PER_AMPLITUDE),
                    ("published: nonlinear LFR (neural network), all amplitudes", BASELINE_NN_LFR)):
        print(f"| {name} | 28 | – | " + " | ".join(f"{b[a]:.2f} %" for a in AMPS) + " |")
    print("\norder selection (fit on realizations 1-4, simulate realization 5): "
          + ", ".join(f"{n} poles {100 * e:.2f} %" for n, e, _ in table))
    print("FRF scatter between realizations 1-5 (median relative, per band): "
          + "; ".join(realization_scatter(train)))
    for f_min, tab in compact_rows:
        print(f"compact structure choice (f_min {f_min:g} Hz; fit 1-4, simulate 5): "
              + ", ".join(f"{n}/{ns} {100 * e:.2f} %" for n, ns, e, _ in tab))
    print("beats the one-linear baseline at every amplitude: "
          + str(all(v < BASELINE_ONE_LINEAR[a] for v, a in zip(row, AMPS))))
    k = np.argsort(-np.abs(mdl.c))[:4]
    print("largest pole shifts (level-scheduled): " + "; ".join(
        f"{mdl.s0[i].imag / (2 * np.pi):.0f} Hz: {mdl.c[i].imag / (2 * np.pi) * 0.1:+.2f} Hz per 100 mV RMS"
        for i in k))


if __name__ == "__main__":
    main()
