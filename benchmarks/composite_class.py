"""The composite law across a class of plants, and its cost per sample.

Run: .venv/bin/python benchmarks/composite_class.py [--n 40] [--seed 1]

The recipe's μ feedback (the paper's weights of docs/physics.md, D-K on the paper plant with the loop's delay, as
recipes/paper-simulation.yaml) and LS-SVM inverse (trained on the shipped logs with the recipe's defaults), and around them
the composite laws of every structure, designed on the *nominal* plant (paper simulation FSM, docs/physics.md);
(and the previous recipe's series law: shaping filter, damping 0.7, headroom 0.6) each is then run
on N true plants drawn around it (seeded): Bouc-Wen d, α, β, γ each ±BW %, DC gain and
every mode's frequency ±LIN % (two spreads: identification-sized errors, and three times those). Prints
median / 95th percentile / worst of the 100 µrad step's overshoot, 2 % settling and peak voltage, and of
the scanning and pointing errors. Then the filter's rise time against its peak voltage (feedforward speed-up
and the share of the voltage range a shaped step may use), and the optimal step profile's rise against
headroom with the overshoot on the first spread's plants. Then the cost: the law's closed loop (numba) per sample against the
older loop (feedback plus precomputed feedforward, apt_design.sim.closed_loop.fsm_loop) on the same
plant, as a ratio measured in the same run.
"""

from __future__ import annotations

import argparse
import tempfile
import time
from pathlib import Path

import numpy as np

from apt_design.export import discretize
from apt_design.models import paper_sim_fsm
from apt_design.sim.closed_loop import simulate_fsm_loop
from apt_design.sim.composite import STRUCTURES, simulate_composite
from apt_design.sim.excitation import pointing_reference, scanning_reference
from apt_design.sim.perturb import perturbed_fsm
from apt_design.stages.composite import step_response
from apt_design.stages.robust import design_fsm_robust
from apt_design.synth.composite import design_composite
from apt_design.synth.controller_file import load_controller
from apt_design.threads import limit_blas_threads

FS = 10_000.0


def stats(x) -> str:
    x = np.asarray(x, float)
    bad = int(np.sum(~np.isfinite(x)))
    x = x[np.isfinite(x)]
    s = f"{np.median(x):8.3g} {np.percentile(x, 95):8.3g} {np.max(x):8.3g}" if x.size else "       –        –        –"
    return s + (f"  ({bad} not settled)" if bad else "")


def headroom_trade(m, dc, plants) -> None:
    """The optimal step profile (the default's shaping) against headroom: rise and peak voltage on the nominal
    plant, overshoot on the first spread's plants; and the previous recipe's filter law (damping 0.7)."""
    print("\nstep profile against headroom, 100 µrad step: nominal plant, and overshoot on the "
          f"{len(plants)} plants of the first spread (median / 95th / worst)")
    print(f"{'shaping':>8s} {'headroom':>8s} {'rise ms':>8s} {'overshoot %':>11s} {'peak V':>7s}   spread overshoot %")
    for shaping, hr in (("optimal", 0.4), ("optimal", 0.5), ("optimal", 0.6), ("filter", 0.6), ("filter", 0.65)):
        law = design_composite(m, dc, shaping=shaping, damping=0.7, headroom=hr).law
        _, _, u, sm = step_response(m, law)
        spread = [step_response(p, law)[3].overshoot_pct for p in plants]
        print(f"{shaping:>8s} {hr:8.3f} {1e3 * sm.rise_time_s:8.3f} {sm.overshoot_pct:11.2f} {np.max(np.abs(u)):7.1f}   "
              f"{stats(spread)}")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=40)
    ap.add_argument("--seed", type=int, default=1)
    a = ap.parse_args()
    limit_blas_threads()
    m = paper_sim_fsm()
    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "k.json"
        design_fsm_robust("paper-fsm", p, weights="paper-sim", design_scale=2e-4, design_delay=True, fs=FS, mu=True,
                          max_iter=6)
        ctrl = load_controller(p)
    dc = discretize(ctrl.K, FS, "tustin", ctrl.figures.get("crossover_hz"))
    from apt_design.lssvm import train_inverse
    from apt_design.io import load_log

    root = Path(__file__).resolve().parents[1]
    inv = train_inverse(m, [load_log(root / "data" / f) for f in
                            ("fsm_sine_1hz_50V.npz", "fsm_sine_10hz_50V.npz", "fsm_amsine_2hz_50V.npz")]).inverse
    laws = {s: design_composite(m, dc, lssvm=inv, structure=s).law for s in STRUCTURES}
    laws["series, filter"] = design_composite(m, dc, structure="series", shaping="filter", damping=0.7,
                                              headroom=0.6).law  # the previous recipe's law
    t = np.arange(int(2.0 * FS)) / FS
    scan_r, point_r = scanning_reference(t), pointing_reference(t)
    print(f"{a.n} plants per spread (seed {a.seed}); median / 95th / worst")
    first_spread = None
    for bw_err, lin_err in ((0.05, 0.01), (0.15, 0.03)):
        rng = np.random.default_rng(a.seed)
        plants = [perturbed_fsm(m, rng, bw_err, lin_err) for _ in range(a.n)]
        first_spread = plants if first_spread is None else first_spread
        print(f"\nspread: Bouc-Wen ±{100 * bw_err:.0f} %, gain and modes ±{100 * lin_err:.0f} %")
        print(f"{'structure':14s} {'figure':22s} {'median':>8s} {'95th':>8s} {'worst':>8s}")
        for s, law in laws.items():
            res = {"overshoot %": [], "settling (2 %) ms": [], "peak voltage V": [], "scanning µrad": [],
                   "pointing µrad": []}
            for pl in plants:
                try:
                    _, _, u, sm = step_response(pl, law)
                    res["overshoot %"].append(sm.overshoot_pct)
                    res["settling (2 %) ms"].append(1e3 * sm.settling_time_s)
                    res["peak voltage V"].append(float(np.max(np.abs(u))))
                    res["scanning µrad"].append(simulate_composite(pl, law, t, scan_r).rms_error(0.5))
                    res["pointing µrad"].append(simulate_composite(pl, law, t, point_r).rms_error(0.5))
                except Exception:  # a diverged loop counts as not settled
                    for k in res:
                        res[k].append(np.nan)
            for k, v in res.items():
                print(f"{s:14s} {k:22s} {stats(v)}")
    print("\nrise against voltage, series law on the nominal plant, 100 µrad step (limits ±"
          f"{laws['series'].u_max:.0f} V):")
    print(f"{'speedup':>8s} {'real':>5s} {'headroom':>8s} {'rise ms':>8s} {'overshoot %':>11s} {'settling ms':>11s} "
          f"{'peak V':>7s}")
    for sp, kr in ((3.0, 2.0), (3.0, 3.0), (4.0, 2.0)):
        for hr in (0.5, 0.7, 0.9):
            law = design_composite(m, dc, shaping="filter", speedup=sp, real_speedup=kr, headroom=hr).law
            _, _, u, sm = step_response(m, law)
            print(f"{sp:8.1f} {kr:5.1f} {hr:8.1f} {1e3 * sm.rise_time_s:8.3f} {sm.overshoot_pct:11.2f} "
                  f"{1e3 * sm.settling_time_s:11.2f} {np.max(np.abs(u)):7.1f}")
    headroom_trade(m, dc, first_spread)
    law = laws["series"]
    k_dc = float(np.real(complex(m.linear(0))))
    r = scan_r
    simulate_composite(m, law, t, r)
    simulate_fsm_loop(m, dc, t, r, u_ff=inv.run(r / k_dc))  # compiled before timing
    reps = 5
    t0 = time.perf_counter()
    for _ in range(reps):
        simulate_composite(m, law, t, r)
    t_law = (time.perf_counter() - t0) / reps
    ff = inv.run(r / k_dc)
    t0 = time.perf_counter()
    for _ in range(reps):
        simulate_fsm_loop(m, dc, t, r, u_ff=ff)
    t_ref = (time.perf_counter() - t0) / reps
    print(f"\ncost: series law loop {1e9 * t_law / t.size:.0f} ns/sample, feedback-only loop "
          f"{1e9 * t_ref / t.size:.0f} ns/sample (ratio {t_law / t_ref:.2f}); {t.size} samples")


if __name__ == "__main__":
    main()
