"""fit_frd across the FSM class: order and response error from noise-free and noisy FRDs.

Run: .venv/bin/python benchmarks/identify_frd.py [--n 30] [--seed 200]

Each generated FSM's linear part (apt_design.sim.fsm_class.draw_fsm) is evaluated at 200
log-spaced frequencies from 1 Hz to 5 kHz, as control.frd; noisy: 0.1 % complex Gaussian noise
on each point. Printed: how often the order is recovered, the distribution (median, 95th
percentile, worst) of the largest relative response error over the band, and the fit time,
against python-control's frequency evaluation of the true system as the time reference.
"""

from __future__ import annotations

import argparse
import time

import control
import numpy as np

from apt_design.identify.frd import fit_frd
from apt_design.sim.fsm_class import draw_fsm

W = 2 * np.pi * np.logspace(0, np.log10(5000), 200)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=30)
    ap.add_argument("--seed", type=int, default=200)
    a = ap.parse_args()
    rng = np.random.default_rng(a.seed)
    rows = {"noise-free": [], "0.1 % noise": []}
    t_fit = t_ref = 0.0
    for s in range(a.seed, a.seed + a.n):
        G = draw_fsm(s).model.linear
        t0 = time.perf_counter()
        H0 = np.asarray(G(1j * W)).ravel()
        t_ref += time.perf_counter() - t0
        for name, H in (("noise-free", H0),
                        ("0.1 % noise", H0 * (1 + 1e-3 * (rng.standard_normal(W.size) + 1j * rng.standard_normal(W.size))))):
            t0 = time.perf_counter()
            fit = fit_frd((W / (2 * np.pi), H))
            t_fit += time.perf_counter() - t0
            err = float(np.max(np.abs(np.asarray(fit.model(1j * W)).ravel() - H0) / np.abs(H0)))
            rows[name].append((fit.model.nstates == G.nstates, err))
    print(f"## fit_frd on {a.n} generated FSMs (seeds {a.seed}-{a.seed + a.n - 1}), 200 points 1 Hz-5 kHz\n")
    print("| FRD | order recovered | median error | 95th percentile | worst |")
    print("|---|---|---|---|---|")
    for name, r in rows.items():
        e = np.array([x for _, x in r])
        print(f"| {name} | {sum(o for o, _ in r)}/{len(r)} | {np.median(e):.2e} | {np.percentile(e, 95):.2e} | "
              f"{e.max():.2e} |")
    print(f"\nfit time per FRD {1e3 * t_fit / (2 * a.n):.0f} ms = {t_fit / (2 * t_ref):.0f}x one python-control "
          f"frequency evaluation of the true system")


if __name__ == "__main__":
    main()
