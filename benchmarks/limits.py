"""Load time and peak memory at the stated limits: logs of 1e5-1e7 rows, models of 10-2000 states.

Run: .venv/bin/python benchmarks/limits.py [--max-rows 1e7]

Each case runs in its own process, so its peak resident memory (ru_maxrss, including the ~280 MB
of the imported scientific stack) is its own; imports are outside the timed region. Logs:
`load_log` of an NPZ (t, u, y) and of a CSV against `numpy.load` / `numpy.loadtxt` of the same file
in the same run (the validation's cost as a ratio). Models: `load_fsm_model` of a model file of n
states (a stable random modal realization) and `predict` of 1000 samples through it, against
reading the same JSON with `json.load`.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
from pathlib import Path

CHILD = r"""
import json, resource, sys, time
import numpy as np
kind, path, n = sys.argv[1], sys.argv[2], int(sys.argv[3])
from apt_design.io import load_log  # imports outside the timed region
from apt_design.models.modelfile import load_fsm_model
from apt_design.sim.predict import predict
t0 = time.perf_counter()
if kind == "npz-raw":
    with np.load(path) as z:
        _ = [z[k] for k in z.files]
elif kind == "csv-raw":
    np.loadtxt(path, delimiter=",", skiprows=1)
elif kind in ("npz", "csv"):
    load_log(path)
elif kind == "model-raw":
    json.load(open(path))
elif kind == "model":
    load_fsm_model(path, max_states=None)
elif kind == "predict":
    m = load_fsm_model(path, max_states=None)
    t = np.arange(1000) / 1e4
    t0 = time.perf_counter()
    predict(m, t, np.sin(2 * np.pi * 50 * t)[:, None])
dt = time.perf_counter() - t0
print(json.dumps({"s": dt, "rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}))
"""


def child(kind, path, n=0):
    r = subprocess.run([sys.executable, "-c", CHILD, kind, str(path), str(n)], capture_output=True, text=True)
    if r.returncode:
        return {"s": float("nan"), "rss_mb": float("nan"), "error": r.stderr.strip().splitlines()[-1]}
    return json.loads(r.stdout)


def write_logs(d: Path, n: int):
    import numpy as np

    t = np.arange(n) / 1e4
    u = np.sin(2 * np.pi * 3 * t)
    npz = d / f"log_{n}.npz"
    np.savez(npz, t=t, u=u, y=20 * u)
    csv = d / f"log_{n}.csv"
    if n <= 1_000_000:
        np.savetxt(csv, np.column_stack([t, u, 20 * u]), delimiter=",", header="t,u,y", comments="", fmt="%.10g")
    return npz, csv if n <= 1_000_000 else None


def write_model(d: Path, n: int) -> Path:
    import control
    import numpy as np

    from apt_design.models.fsm import FSMModel
    from apt_design.models.modelfile import save_fsm_model

    rng = np.random.default_rng(n)
    k = n // 2
    w = 2 * np.pi * np.logspace(2, 3.5, k)
    A = np.zeros((n, n))
    for i, wi in enumerate(w):  # lightly damped modes, block diagonal
        A[2 * i:2 * i + 2, 2 * i:2 * i + 2] = [[-0.05 * wi, wi], [-wi, -0.05 * wi]]
    if n % 2:
        A[-1, -1] = -1000.0
    sys_ = control.ss(A, rng.standard_normal((n, 1)), rng.standard_normal((1, n)) * 1e-2, [[0.0]])
    p = d / f"model_{n}.json"
    save_fsm_model(p, FSMModel(sys_, ()))
    return p


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--max-rows", type=float, default=1e7)
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        d = Path(tmp)
        print("## Logs (t, u, y): load_log against numpy reading the same file\n")
        print("| rows | NPZ load_log | numpy.load | ratio | peak RSS | CSV load_log | numpy.loadtxt | ratio | peak RSS |")
        print("|---|---|---|---|---|---|---|---|---|")
        n = 100_000
        while n <= a.max_rows:
            npz, csv = write_logs(d, n)
            a1, r1 = child("npz", npz), child("npz-raw", npz)
            row = f"| {n:.0e} | {a1['s']:.2f} s | {r1['s']:.2f} s | {a1['s'] / r1['s']:.1f} | {a1['rss_mb']:.0f} MB |"
            if csv is not None:
                a2, r2 = child("csv", csv), child("csv-raw", csv)
                row += f" {a2['s']:.2f} s | {r2['s']:.2f} s | {a2['s'] / r2['s']:.2f} | {a2['rss_mb']:.0f} MB |"
            else:
                row += " – | – | – | – |"
            print(row, flush=True)
            for p in (npz, csv):
                if p is not None:
                    p.unlink()
            n *= 10
        print("\n## Model files: load_fsm_model and a 1000-sample prediction, against json.load of the file\n")
        print("| states | file | json.load | load_fsm_model | ratio | peak RSS | predict 1000 samples |")
        print("|---|---|---|---|---|---|---|")
        for n in (10, 100, 500, 2000):
            p = write_model(d, n)
            raw, m, pr = child("model-raw", p), child("model", p), child("predict", p)
            print(f"| {n} | {p.stat().st_size / 1e6:.1f} MB | {raw['s']:.2f} s | {m['s']:.2f} s | {m['s'] / raw['s']:.1f} | "
                  f"{m['rss_mb']:.0f} MB | {pr['s']:.2f} s |", flush=True)


if __name__ == "__main__":
    main()
