"""One BLAS thread against the BLAS's default on the package's small dense problems.

Run: .venv/bin/python benchmarks/blas_threads.py [--seeds 104 105]

For each generated FSM (apt_design.sim.fsm_class), `identify_fsm` on its standard logs is timed
with the BLAS as installed (APT_DESIGN_BLAS_THREADS=0: OpenBLAS's default, one thread per core)
and with the package's default of one thread, in the same run; printed: wall and CPU time of
each and their ratios. The two fits must agree (same model, within rounding).
"""

from __future__ import annotations

import argparse
import os
import time

from threadpoolctl import threadpool_info

from apt_design.identify.fsm import identify_fsm
from apt_design.sim.fsm_class import draw_fsm, standard_logs
from apt_design.threads import BLAS_THREADS_ENV


def timed(logs, threads: str):
    os.environ[BLAS_THREADS_ENV] = threads
    t0, c0 = time.perf_counter(), time.process_time()
    res = identify_fsm(logs)
    return time.perf_counter() - t0, time.process_time() - c0, res


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seeds", type=int, nargs="+", default=[104, 105])
    a = ap.parse_args()
    default = max(d["num_threads"] for d in threadpool_info() if d["user_api"] == "blas")
    print(f"BLAS default: {default} thread(s) on {os.cpu_count()} core(s)\n")
    print("| plant | wall, default | wall, 1 thread | ratio | CPU, default | CPU, 1 thread | ratio |")
    print("|---|---|---|---|---|---|---|")
    for s in a.seeds:
        logs = standard_logs(draw_fsm(s)).train
        w0, c0, r0 = timed(logs, "0")
        w1, c1, r1 = timed(logs, "1")
        same = r0.linear_form == r1.linear_form
        print(f"| seed {s}{'' if same else ' (different form chosen)'} | {w0:.1f} s | {w1:.1f} s | {w1 / w0:.2f} | "
              f"{c0:.1f} s | {c1:.1f} s | {c1 / c0:.2f} |", flush=True)


if __name__ == "__main__":
    main()
