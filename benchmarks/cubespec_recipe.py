"""recipes/cubespec.yaml end to end on the real CubeSpec logs: its time, the header against the JSON, the loops.

Runs `apt-run recipes/cubespec.yaml --out DIR` in a fresh folder (wall and CPU time of the run),
compiles the exported MIMO header with cc -std=c99 -Wall -Wextra -Werror -pedantic around an
independent harness, drives it and the exported JSON system (the discrete Ad, Bd, Cd, Dd,
simulated here in Python) with the same 2000 random error vectors, and prints the largest
difference relative to the largest output; then the report's loop table.
Data: data/cubespec-fsm (M. Floren, KU Leuven; Floren et al., ISMA-USD 2024; CC BY 4.0).
Run: .venv/bin/python benchmarks/cubespec_recipe.py [--bandwidth HZ]   (--bandwidth: the recipe with
bandwidth_hz set, a single design instead of the search)
"""

from __future__ import annotations

import json
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
FLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
HARNESS = r"""
#include <stdio.h>
#include "header.h"
int main(void)
{
    static cubespec_state_t s;
    int n, k, j;
    cubespec_init(&s);
    if (scanf("%d", &n) != 1) return 1;
    for (k = 0; k < n; ++k) {
        cubespec_real_t e[NIN], u[NOUT];
        for (j = 0; j < NIN; ++j) { double v; if (scanf("%lf", &v) != 1) return 2; e[j] = (cubespec_real_t)v; }
        cubespec_step_vec(&s, e, u);
        for (j = 0; j < NOUT; ++j) printf("%.17g%c", (double)u[j], j + 1 == NOUT ? '\n' : ' ');
    }
    return 0;
}
"""


def main() -> None:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        sys.exit("no C compiler")
    out = Path(tempfile.mkdtemp(prefix="cubespec_"))
    t0 = time.perf_counter()
    c0 = resource.getrusage(resource.RUSAGE_CHILDREN)
    recipe = ROOT / "recipes" / "cubespec.yaml"
    if "--bandwidth" in sys.argv[1:]:  # the recipe with a bandwidth: one design instead of the search
        bw = float(sys.argv[sys.argv.index("--bandwidth") + 1])
        text = recipe.read_text().replace("options: {peak_sensitivity", f"options: {{bandwidth_hz: {bw}, peak_sensitivity")
        recipe = ROOT / "recipes" / f".cubespec_search_{out.name}.yaml"  # beside it: its log paths are relative
        recipe.write_text(text)
    try:
        r = subprocess.run([str(Path(sys.executable).parent / "apt-run"), str(recipe), "--out", str(out)],
                           capture_output=True, text=True)
    finally:
        if recipe.name.startswith(".cubespec_search_"):
            recipe.unlink()
    wall = time.perf_counter() - t0
    c1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    if r.returncode:
        sys.exit(r.stderr[-2000:])
    cpu = (c1.ru_utime - c0.ru_utime) + (c1.ru_stime - c0.ru_stime)
    print("## recipes/cubespec.yaml on the 18 real CubeSpec logs")
    print(f"apt-run: {wall:.0f} s wall, {cpu:.0f} s CPU ({wall / 60:.1f} min)")
    d = json.loads((out / "header_json.json").read_text())
    Ad, Bd, Cd, Dd = (np.array(d[k], float) for k in ("Ad", "Bd", "Cd", "Dd"))
    nin, nout = Bd.shape[1], Cd.shape[0]
    rng = np.random.default_rng(0)
    e = rng.standard_normal((2000, nin))
    x, ref = np.zeros(Ad.shape[0]), []
    for ek in e:
        ref.append(Cd @ x + Dd @ ek)
        x = Ad @ x + Bd @ ek
    ref = np.array(ref)
    (out / "harness.c").write_text(HARNESS.replace("NIN", str(nin)).replace("NOUT", str(nout)))
    cr = subprocess.run([cc, *FLAGS, "-I", str(out), str(out / "harness.c"), "-o", str(out / "harness"), "-lm"],
                        capture_output=True, text=True)
    if cr.returncode:
        sys.exit(cr.stderr)
    data = f"{len(e)}\n" + "\n".join(" ".join(repr(float(v)) for v in row) for row in e)
    got = subprocess.run([str(out / "harness")], input=data, capture_output=True, text=True, check=True).stdout
    yc = np.array([[float(v) for v in ln.split()] for ln in got.strip().splitlines()])
    rel = float(np.max(np.abs(yc - ref)) / np.max(np.abs(ref)))
    print(f"header ({Ad.shape[0]} states, {nin} in, {nout} out) compiled with {' '.join(FLAGS)}: largest difference "
          f"to the JSON system over 2000 steps {rel:.2e} of the largest output (bound 1e-9: "
          f"{'met' if rel <= 1e-9 else 'MISSED'})")
    rep = (out / "report.md").read_text().splitlines()
    i = next(k for k, ln in enumerate(rep) if ln.startswith("## MIMO controller"))
    j = next(k for k, ln in enumerate(rep) if ln.startswith("## Stages"))
    print()
    print("\n".join(ln for ln in rep[i:j] if ln and not ln.startswith(("![", "*"))))
    shutil.rmtree(out)


if __name__ == "__main__":
    main()
