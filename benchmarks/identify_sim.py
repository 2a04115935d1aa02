"""Identification on the shipped simulated logs against the truth (the paper's simulation FSM).

Run: .venv/bin/python benchmarks/identify_sim.py
Parameters are compared under the identified model's normalisation: the truth is rescaled
by c = K_id/K_true (K·c, (d, α)/c; β, γ unchanged, docs/physics.md, Bouc-Wen), so the comparison is of the
same input-output behaviour. CPU time is given as a ratio to the previous default measured in the
same run: the factor form fitted on the FRF, then refined jointly with Bouc-Wen (``structured=True``).
"""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np

from apt_design.identify.fsm import identify_fsm
from apt_design.io import load_log
from apt_design.models import paper_sim_fsm
from apt_design.sim import nrmse, predict

DATA = Path(__file__).resolve().parents[1] / "data"
TRAIN = ("fsm_chirp_small.npz", "fsm_multisine_small.npz", "fsm_sine_1hz_50V.npz", "fsm_sine_10hz_50V.npz")
HELD = ("fsm_triangle_2hz_30V_holdout.npz", "fsm_random_10hz_30V_holdout.npz", "fsm_amsine_2hz_50V.npz")


def main() -> None:
    truth = paper_sim_fsm()
    logs = [load_log(DATA / f) for f in TRAIN]
    t0 = time.process_time()
    res = identify_fsm(logs)
    t_fit = time.process_time() - t0
    t0 = time.process_time()
    prev = identify_fsm(logs, structured=True)
    t_prev = time.process_time() - t0
    fa = res.factors
    bw = res.model.hysteresis[0]
    c = fa["K"] / 20.0
    tb = truth.hysteresis[0]
    print("## Identified vs true parameters (paper simulation FSM, shipped logs)")
    orders = ", ".join(str(o["n"]) for o in res.model.fit["joint_refinement"]["orders"])
    print(f"form: {res.linear_form}, {res.model.linear.nstates} states (output-error fits of orders {orders}; "
          f"the order, the Bouc-Wen exponent and the form chosen by BIC on the simulation error)\n")
    print("| parameter | true (same normalisation) | identified | relative error |")
    print("|---|---|---|---|")
    pairs = sorted(fa["pairs"], key=lambda p: p["w"])
    rows = [("small-signal DC gain K(d+α)", 20 * (tb.d + tb.alpha), fa["K"] * (bw.d + bw.alpha)),
            ("amplifier ωn (rad/s)", 600 * np.pi, pairs[0]["w"]), ("amplifier ξn", 0.4, pairs[0]["xi"]),
            ("lag 1/τ (rad/s)", 2996.0, 1 / fa["lags_tau_s"][0]),
            ("mode ω1 (rad/s)", 800 * np.pi, pairs[1]["w"]), ("mode ξ1", 0.2, pairs[1]["xi"]),
            ("Bouc-Wen d", tb.d / c, bw.d), ("Bouc-Wen α", tb.alpha / c, bw.alpha),
            ("Bouc-Wen β", tb.beta, bw.beta), ("Bouc-Wen γ", tb.gamma, bw.gamma)]
    for name, t, v in rows:
        print(f"| {name} | {t:.6g} | {v:.6g} | {100 * (v - t) / t:+.2f} % |")
    print("\n| log | role | NRMSE of apt-sim predict |")
    print("|---|---|---|")
    for f in TRAIN + HELD:
        lg = load_log(DATA / f)
        role = "train" if f in TRAIN else "held out"
        print(f"| {f} | {role} | {100 * nrmse(lg.y, predict(res.model, lg.t, lg.u).y):.4f} % |")
    noise = 0.02
    print(f"\n(sensor noise 0.02 µrad RMS: the floor of each NRMSE is 0.02/std(y); "
          f"e.g. {100 * noise / np.std(load_log(DATA / HELD[0]).y):.4f} % for the triangle)")
    held = [load_log(DATA / f) for f in HELD]
    worst = lambda r: max(nrmse(lg.y, predict(r.model, lg.t, lg.u).y) for lg in held)  # noqa: E731
    print(f"CPU time {t_fit:.1f} s = {t_fit / t_prev:.2f} x the previous default's {t_prev:.1f} s in this run "
          f"(its worst held-out NRMSE {100 * worst(prev):.4f} %, this one's {100 * worst(res):.4f} %)")


if __name__ == "__main__":
    main()
