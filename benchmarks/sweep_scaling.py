"""The same 40-trial Monte Carlo on 1 and 2 local processes and on a Dask cluster with 2 workers.

Each trial draws a unit around the paper plant, designs a PI on it and simulates the closed loop
(``tests/data/small_sweep.yaml`` with 20 draws at each of its 2 crossovers). Prints wall times, the
speed-ups against the serial run (goal >= 1.7x on 2 cores; this process and the cluster's workers are
warmed by a 2-trial run first, the local pool's processes start fresh as they do in every run) and the
Dask path's per-trial overhead,
measured on a 40-trial sweep whose trials do almost nothing (one unit drawn): the worker time per
trial beyond the serial run's, (2 * T_dask - T_serial) / 40 (goal <= 50 ms).

    python benchmarks/sweep_scaling.py
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from apt_design.recipe import run_recipe

ROOT = Path(__file__).resolve().parent.parent
DASK = Path(sys.executable).parent / "dask"
TRIVIAL = """name: trivial
fs: 10000
sweep: {seed: 1, trials: 40}
stages:
  unit: {kind: fsm-unit, source: paper-fsm, options: {seed: "${seed}"}}
  summary: {kind: summary, fields: {gain: unit.dc_gain}}
"""


def _cluster(folder: Path):
    sched = folder / "scheduler.json"
    procs = [subprocess.Popen([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                               "--scheduler-file", str(sched)], stdout=subprocess.DEVNULL,
                              stderr=subprocess.DEVNULL, start_new_session=True)]
    while not sched.is_file():
        time.sleep(0.1)
    for i in range(2):
        procs.append(subprocess.Popen([str(DASK), "worker", "--scheduler-file", str(sched), "--nthreads", "1",
                                       "--nworkers", "1", "--no-dashboard"], stdout=subprocess.DEVNULL,
                                      stderr=subprocess.DEVNULL, start_new_session=True))
    from distributed import Client

    address = json.loads(sched.read_text())["address"]
    with Client(address) as c:
        c.wait_for_workers(2, timeout=120)
    return address, procs


def _timed(recipe, out, **kw) -> float:
    t0 = time.perf_counter()
    run_recipe(recipe, out, **kw)
    return time.perf_counter() - t0


def main() -> None:
    tmp = Path(tempfile.mkdtemp(prefix="apt-sweep-"))
    mc = tmp / "mc.yaml"
    mc.write_text((ROOT / "tests" / "data" / "small_sweep.yaml").read_text().replace("trials: 6", "trials: 20"))
    triv = tmp / "trivial.yaml"
    triv.write_text(TRIVIAL)
    address, procs = _cluster(tmp)
    try:
        warm = tmp / "warm.yaml"  # imports and first compilations, outside every timing; a cluster's workers
        warm.write_text(mc.read_text().replace("trials: 20", "trials: 1"))  # stay up, so they are warmed too
        _timed(warm, tmp / "warm_serial", jobs=1)
        _timed(warm, tmp / "warm_dask", scheduler=address)
        t1 = _timed(mc, tmp / "serial", jobs=1)
        t2 = _timed(mc, tmp / "local2", jobs=2)
        td = _timed(mc, tmp / "dask", scheduler=address)
        same = all(json.loads((tmp / d / "summary.json").read_text())["values"] ==
                   json.loads((tmp / "serial" / "summary.json").read_text())["values"] for d in ("local2", "dask"))
        s1 = _timed(triv, tmp / "triv_serial", jobs=1)
        sd = _timed(triv, tmp / "triv_dask", scheduler=address)
    finally:
        for p in procs:
            os.killpg(p.pid, signal.SIGTERM)
        for p in procs:
            p.wait()
        shutil.rmtree(tmp, ignore_errors=True)
    print("40-trial Monte Carlo (unit drawn, PI designed, closed loop simulated per trial):")
    print(f"  1 local process (serial): {t1:6.1f} s wall")
    print(f"  2 local processes:        {t2:6.1f} s wall, speed-up {t1 / t2:.2f}x (goal >= 1.7x)")
    print(f"  Dask, 2 workers:          {td:6.1f} s wall, speed-up {t1 / td:.2f}x (goal >= 1.7x)")
    print(f"  identical summaries on all three: {same}")
    print(f"40 trivial trials: serial {s1:.2f} s, Dask {sd:.2f} s; per-trial overhead of the Dask path "
          f"(2 x {sd:.2f} - {s1:.2f}) / 40 = {1e3 * (2 * sd - s1) / 40:.0f} ms (goal <= 50 ms)")


if __name__ == "__main__":
    main()
