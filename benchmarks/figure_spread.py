"""How far the docs' demo and prototype figures move with the OpenBLAS kernel: the spread the tests allow.

Run: .venv/bin/python benchmarks/figure_spread.py [--kernels Haswell,Sandybridge,Nehalem,Prescott]

Runs ``recipes/paper-simulation.yaml`` and ``recipes/prototype.yaml`` once under each kernel this machine
can execute (``OPENBLAS_CORETYPE``, read when numpy loads, so one process tree per kernel) and prints, per
figure kind, the largest spread between kernels: relative for margins, times and RMS errors, absolute (in
percentage points) for overshoots and coupling losses, whose relative spread is unbounded near zero.
``tests/test_readme.py`` compares the docs' tables with a run within these spreads.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent
RECIPES = {"demo": "recipes/paper-simulation.yaml", "prototype": "recipes/prototype.yaml"}
RELATIVE = ("gain_margin_db", "phase_margin_deg", "rise_time_s", "settling_time_s", "peak_u_V", "scanning_rms_urad",
            "pointing_rms_urad")
ABSOLUTE = ("overshoot_pct",)


def _run(kernel: str, recipe: str, out: Path) -> dict | None:
    env = {**os.environ, "OPENBLAS_CORETYPE": kernel, "MPLBACKEND": "Agg"}
    r = subprocess.run([str(BIN / "apt-run"), recipe, "--out", str(out), "-q"], cwd=ROOT, env=env,
                       capture_output=True, text=True)
    if r.returncode != 0:  # a kernel this CPU cannot execute (illegal instruction), or a failed run
        print(f"{kernel} {recipe}: exit {r.returncode}: {r.stderr.strip().splitlines()[-1:]}")
        return None
    return json.loads((out / "results.json").read_text())


def _figures(res: dict) -> dict:
    """(controller, figure) -> value for every figure the docs' tables quote."""
    out = {}
    for k, r in res.items():
        for f in RELATIVE + ABSOLUTE:
            if r.get(f) is not None:
                out[(k, f)] = r[f]
        for sig, v in r.get("table2_rms_urad", {}).items():
            out[(k, f"table2 {sig}")] = v
        for n, v in ((r.get("terminal") or {}).get("coupling_loss") or {}).items():
            out[(k, f"coupling_loss_{n}")] = 100 * v
        for scen, per_n in ((r.get("terminal") or {}).get("rms_urad") or {}).items():
            for n, vals in per_n.items():
                for i, v in enumerate(vals):
                    out[(k, f"terminal {scen} {n}/{i + 1}")] = v
    return out


def spreads(runs: dict) -> dict:
    """Per figure kind: the largest relative (or absolute) spread over the kernels, and where it is."""
    figs = {kern: _figures(r) for kern, r in runs.items() if r is not None}
    keys = set.intersection(*(set(f) for f in figs.values())) if figs else set()
    worst: dict = {}
    for key in sorted(keys):
        vals = [f[key] for f in figs.values()]
        kind = key[1].split(" ")[0]
        absolute = kind in ABSOLUTE or kind.startswith("coupling_loss")
        lo, hi = min(vals), max(vals)
        s = hi - lo if absolute else (hi - lo) / max(abs(lo), abs(hi), 1e-300)
        if s >= worst.get(kind, (-1.0,))[0]:
            worst[kind] = (s, key[0], absolute)
    return worst


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--kernels", default="Haswell,Sandybridge,Nehalem,Prescott")
    kernels = ap.parse_args().kernels.split(",")
    with tempfile.TemporaryDirectory() as tmp, ThreadPoolExecutor(2) as ex:
        jobs = {(k, name): ex.submit(_run, k, rec, Path(tmp) / f"{name}-{k}") for k in kernels
                for name, rec in RECIPES.items()}
        runs = {key: j.result() for key, j in jobs.items()}
    for name in RECIPES:
        per = {k: runs[(k, name)] for k in kernels}
        ran = [k for k, r in per.items() if r is not None]
        print(f"\n## {name} ({RECIPES[name]}) under {', '.join(ran)}\n")
        print("| figure | largest spread between kernels | where |\n|---|---|---|")
        for kind, (s, where, absolute) in sorted(spreads(per).items()):
            print(f"| {kind} | {s:.3g} points | {where} |" if absolute else f"| {kind} | {100 * s:.3g} % | {where} |")


if __name__ == "__main__":
    main()
