"""The paper's H∞ problem in 14 realizations under each OpenBLAS kernel this machine can run.

Run: .venv/bin/python benchmarks/blas_kernels.py [--kernels Haswell,Sandybridge,Nehalem,Prescott] [--method riccati,lmi]

LAPACK's rounding depends on the BLAS kernels OpenBLAS picks for the CPU (``OPENBLAS_CORETYPE`` forces
one); on this ill-conditioned problem (a weight pole seven decades below the plant) it decides which
coordinates verify near the optimum. Each kernel runs in its own process (the variable is read when
numpy loads); per kernel and method: the median and worst excess of the verified γ over the optimum
2.51683 (the closed-loop norm of SLICOT's controller in 40-digit arithmetic) and the time.
"""

from __future__ import annotations

import argparse
import json
import os
import statistics
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
OPT = 2.51683

CHILD = r"""
import json, sys, time, warnings
sys.path.insert(0, sys.argv[1])
import control
from test_robust_peers import DENSE, LMI_REALIZATIONS, _dense, _paper_problem, _realization
from apt_design.synth.hinf import hinf
P = _paper_problem()
cases = [_realization(P, n) for n in LMI_REALIZATIONS] + [_dense(P, c, k) for c, k in DENSE]
out = []
t0 = time.perf_counter()
with warnings.catch_warnings():
    warnings.simplefilter("ignore")
    for Pr in cases:
        try:
            r = hinf(Pr, 1, 1, sys.argv[2])
            out.append(r.gamma if r.info["stable"] and r.info["verified"] else None)
        except Exception:
            out.append(None)
print(json.dumps({"gammas": out, "time": time.perf_counter() - t0}))
"""


def _run(kernel: str, method: str) -> dict | None:
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel}
    r = subprocess.run([sys.executable, "-c", CHILD, str(ROOT / "tests"), method], env=env, capture_output=True,
                       text=True)
    if r.returncode != 0:  # a kernel this CPU cannot execute (illegal instruction)
        return None
    return json.loads(r.stdout.strip().splitlines()[-1])


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kernels", default="Haswell,Sandybridge,Nehalem,Prescott")
    ap.add_argument("--method", default="riccati,lmi")
    a = ap.parse_args()
    print("| kernel | method | realizations verified | median excess | worst excess | time |")
    print("|---|---|---|---|---|---|")
    for kernel in a.kernels.split(","):
        for method in a.method.split(","):
            t0 = time.perf_counter()
            res = _run(kernel, method)
            if res is None:
                print(f"| {kernel} | {method} | this CPU cannot run the kernel | | | |")
                continue
            g = [x for x in res["gammas"] if x is not None]
            exc = sorted(100 * (x / OPT - 1) for x in g)
            med = statistics.median(exc) if exc else float("nan")
            print(f"| {kernel} | {method} | {len(g)} / {len(res['gammas'])} | {med:+.4f} % | "
                  f"{max(exc) if exc else float('nan'):+.4f} % | {time.perf_counter() - t0:.0f} s |", flush=True)


if __name__ == "__main__":
    main()
