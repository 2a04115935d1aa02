"""What a wrongly stated latency does: class plants logged with a latency, identified with each stated delay.

Run: .venv/bin/python benchmarks/delay_profile.py [--seeds 400,401,402,403] [--step 0.5] [--jobs CORES]

Each plant (:func:`apt_design.sim.fsm_class.draw_fsm`) is logged through a DAC with the latency of
``identify_class.py --variant latency`` (0-3 samples, seeded) and identified with ``delay_samples`` stated on a
grid from 0 to 3.5 samples and at the truth. Printed per stated delay: the form the identification ends in, its
states, the K·d·GL error from 1 Hz to 1 kHz against the truth and the zeros of GL in the right half-plane below
5 kHz. The output-error fit cannot find the delay itself (its zeros take it up, docs/identify.md); this shows
which signs of the right delay the pipeline's own choices give.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor

import control
import numpy as np

from apt_design.identify.fsm import identify_fsm
from apt_design.sim.fsm_class import draw_fsm, kdgl, standard_logs
from identify_class import latency_of

FS = 1e4


def one(job) -> str:
    seed, tau = job
    d = draw_fsm(seed)
    logs = standard_logs(d, intersample="zoh", delay=latency_of(seed) / FS)
    res = identify_fsm(logs.train, delay_samples=float(tau))
    z = np.atleast_1d(control.zeros(res.model.linear))
    rhp = z[(z.real > 0) & (np.abs(z) < 2 * np.pi * 5000)]
    f = np.logspace(0, 3, 100)
    err = float(np.max(np.abs(kdgl(res.model, f) / kdgl(d.model, f) - 1)))
    hz = ", ".join(f"{abs(v) / 2 / np.pi:.0f}" for v in rhp if v.imag >= 0) or "none"
    return (f"seed {seed} (latency {latency_of(seed):g}): stated {tau:.4g} -> {res.linear_form}, "
            f"{res.model.linear.nstates} states, K·d·GL error {100 * err:.2f} %, RHP zeros below 5 kHz: {hz} Hz")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", default="400,401,402,403")
    ap.add_argument("--step", type=float, default=0.5)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    a = ap.parse_args()
    seeds = [int(s) for s in a.seeds.split(",")]
    jobs = [(s, float(t)) for s in seeds for t in [*np.arange(0.0, 3.5 + 1e-9, a.step), latency_of(s)]]
    with ProcessPoolExecutor(max_workers=a.jobs, mp_context=mp.get_context("fork")) as ex:
        for line in ex.map(one, jobs):
            print(line, flush=True)


if __name__ == "__main__":
    main()
