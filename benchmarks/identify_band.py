"""Is the identification's stated 1σ band on K·d·GL the error it actually makes? Monte Carlo over noise.

Run: .venv/bin/python benchmarks/identify_band.py [--n 4] [--seed 0] [--reps 8] [--jobs CORES]

For each generated FSM (:func:`apt_design.sim.fsm_class.draw_fsm`), ``--reps`` campaigns with fresh
noise and excitation seeds are identified by :func:`apt_design.identify.fsm.identify_fsm`. On 60
frequencies of the band where the first campaign's chirp has coherence above 0.99, the RMS over the
campaigns of the complex relative error of K·d·GL is set against the mean stated 1σ (the
identification's :class:`~apt_design.identify.oe_uncertainty.ResponseBand`, whose σ² is E|e|²). A
calibrated band gives a ratio near 1 and 98 % of the errors within 2σ (for a circular complex Gaussian
error |e|²/σ² is exponential: P(|e| ≤ 2σ) = 1 − e⁻⁴); the band also adds the runner-up order's
difference, so it may be wider than the error.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor

import numpy as np

from apt_design.identify.fsm import identify_fsm
from apt_design.sim.fsm_class import campaign_logs, draw_fsm, kdgl, shape_error


def band_of(seed: int) -> tuple:
    """The band where the first campaign's chirp has coherence above 0.99 (Hz)."""
    d = draw_fsm(seed)
    return shape_error(d.model, d.model, campaign_logs(d.model, seed=seed, noise=d.noise).train[0])[1]


def one(job: tuple) -> tuple:
    """(complex relative error, stated 1σ) of K·d·GL on the band's grid, for one campaign."""
    seed, rep = job
    d = draw_fsm(seed)
    f_lo, f_hi = band_of(seed)
    f = np.logspace(np.log10(f_lo), np.log10(f_hi), 60)
    res = identify_fsm(campaign_logs(d.model, seed=seed + 1000 * rep, noise=d.noise).train)
    return seed, kdgl(res.model, f) / kdgl(d.model, f) - 1, np.interp(np.log(f), np.log(res.band.f), res.band.rel)


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=4)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--reps", type=int, default=8)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    a = ap.parse_args()
    jobs = [(s, r) for s in range(a.seed, a.seed + a.n) for r in range(a.reps)]
    with ProcessPoolExecutor(max_workers=a.jobs, mp_context=mp.get_context("fork")) as ex:
        out = list(ex.map(one, jobs))
    print("| seed | band (Hz) | RMS error / stated 1σ: median over f | worst f | errors within 2σ | within 3σ |")
    print("|---|---|---|---|---|---|")
    ratios, in2, in3 = [], [], []
    for s in range(a.seed, a.seed + a.n):
        f_lo, f_hi = band_of(s)
        e = np.array([o[1] for o in out if o[0] == s])
        sig = np.array([o[2] for o in out if o[0] == s])
        q = np.sqrt(np.mean(np.abs(e) ** 2, axis=0)) / np.mean(sig, axis=0)
        w2, w3 = float(np.mean(np.abs(e) <= 2 * sig)), float(np.mean(np.abs(e) <= 3 * sig))
        ratios.append(q)
        in2.append(w2)
        in3.append(w3)
        print(f"| {s} | {f_lo:.0f}-{f_hi:.0f} | {np.median(q):.2f} | {q.max():.2f} | {100 * w2:.0f} % | {100 * w3:.0f} % |")
    allq = np.concatenate(ratios)
    print(f"\n{a.n} plants x {a.reps} campaigns: RMS error / stated 1σ median {np.median(allq):.2f}, 95th percentile "
          f"{np.percentile(allq, 95):.2f}; within 2σ {100 * np.mean(in2):.0f} %, within 3σ {100 * np.mean(in3):.0f} %")


if __name__ == "__main__":
    main()
