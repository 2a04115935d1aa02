"""CubeSpec: leave-one-realization-out cross-validation of `apt-identify scheduled` as a user runs it.

Data: data/cubespec-fsm (M. Floren, KU Leuven; Floren et al., ISMA-USD 2024; CC BY 4.0): 3 piezo
inputs, 3 outputs, multisines at 100, 200 and 300 mV, six realizations each.

Fold r: the stage (``apt_design.stages.scheduled.identify_compact_scheduled``, the command's defaults unless
``--f-min`` is given) is handed the other five realizations of every level. It does everything inside the
fold: the low-frequency cut from those logs' scatter, the structure chosen on the last of them per level, the
fit on all five. The model is then simulated on realization r of each level (NRMSE over the second period,
mean over outputs). Per level: the mean over the six folds, the spread (sample standard deviation, min-max),
and realization 6 alone, against the published nonlinear LFR (Floren et al.) and 0.9x it. Then the default
command on all 18 logs, its CPU time.

Run: .venv/bin/python benchmarks/identify_cubespec_cv.py [--f-min HZ] [--folds 1,2,...] [--workers N]
"""

from __future__ import annotations

import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from apt_design.identify.scheduled_compact import nrmse_periodic
from apt_design.io import load_log
from apt_design.stages.scheduled import identify_compact_scheduled

DATA = Path(__file__).resolve().parents[1] / "data" / "cubespec-fsm"  # the shipped copy, with its attribution
AMPS = (100, 200, 300)
LFR = {100: 6.37, 200: 4.84, 300: 4.19}


def _arg(name: str, default: str | None) -> str | None:
    return sys.argv[sys.argv.index(name) + 1] if name in sys.argv else default


def fold(held: int, f_min) -> dict:
    """The stage on the five other realizations; NRMSE (%) on realization ``held`` per level, CPU time."""
    paths = [DATA / f"train_{a}mV_r{k}.npz" for a in AMPS for k in range(1, 7) if k != held]
    c0 = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        res = identify_compact_scheduled(paths, Path(tmp) / "m.json", f_min=f_min)
    cpu = time.process_time() - c0
    m = res.model
    test = {a: load_log(DATA / f"train_{a}mV_r{held}.npz") for a in AMPS}
    return {"held": held, "cpu": cpu, "f_min": res.f_min,
            "chosen": f"{m.info['n_poles']}/{m.n_states}" + (" refined" if m.info.get("pole_refinement") else ""),
            "nrmse": {a: 100 * nrmse_periodic(test[a], m.simulate(test[a])) for a in AMPS}}


def full_run(f_min) -> tuple[float, float, str]:
    """The stage on all 18 logs: CPU time, the cut, the structure."""
    paths = [DATA / f"train_{a}mV_r{k}.npz" for a in AMPS for k in range(1, 7)]
    c0 = time.process_time()
    with tempfile.TemporaryDirectory() as tmp:
        res = identify_compact_scheduled(paths, Path(tmp) / "m.json", f_min=f_min)
    m = res.model
    return time.process_time() - c0, res.f_min, f"{m.info['n_poles']} poles, {m.n_states} states" + (
        ", refined" if m.info.get("pole_refinement") else "")


def main() -> None:
    if not DATA.is_dir():
        sys.exit(f"CubeSpec data not found at {DATA}")
    f_min = _arg("--f-min", "auto")
    f_min = f_min if f_min == "auto" else float(f_min)
    folds = [int(x) for x in _arg("--folds", "1,2,3,4,5,6").split(",")]
    workers = int(_arg("--workers", "1"))
    with ProcessPoolExecutor(max_workers=workers) as pool:
        rows = sorted(pool.map(fold, folds, [f_min] * len(folds)), key=lambda r: r["held"])
    print(f"## CubeSpec, leave one realization out: `apt-identify scheduled` defaults"
          + ("" if f_min == "auto" else f" but --f-min {f_min:g}") + ", NRMSE on the left-out realization")
    print("| left out | f_min | chosen (poles/states) | CPU | 100 mV | 200 mV | 300 mV |")
    print("|---|---|---|---|---|---|---|")
    for r in rows:
        print(f"| r{r['held']} | {r['f_min']:.3g} Hz | {r['chosen']} | {r['cpu']:.0f} s | "
              + " | ".join(f"{r['nrmse'][a]:.2f} %" for a in AMPS) + " |")
    e = np.array([[r["nrmse"][a] for a in AMPS] for r in rows])
    sd = e.std(axis=0, ddof=1) if len(rows) > 1 else np.zeros(len(AMPS))
    print(f"| mean over {len(rows)} folds | | | | " + " | ".join(f"**{v:.2f} %**" for v in e.mean(axis=0)) + " |")
    print("| standard deviation | | | | " + " | ".join(f"{v:.2f} %" for v in sd) + " |")
    print("| min-max | | | | " + " | ".join(f"{lo:.2f}-{hi:.2f} %" for lo, hi in zip(e.min(axis=0), e.max(axis=0)))
          + " |")
    print("| published nonlinear LFR (its test split) | | 28 states | | " + " | ".join(f"{LFR[a]:.2f} %" for a in AMPS)
          + " |")
    print("| 0.9 x the LFR | | | | " + " | ".join(f"{0.9 * LFR[a]:.2f} %" for a in AMPS) + " |")
    ahead = [bool(m <= 0.9 * LFR[a]) for m, a in zip(e.mean(axis=0), AMPS)]
    print("mean within 0.9 x the LFR: " + ", ".join(f"{a} mV {'yes' if ok else 'no'}" for a, ok in zip(AMPS, ahead)))
    if "--no-full" not in sys.argv:
        cpu, cut, chosen = full_run(f_min)
        print(f"all 18 logs: {chosen}, f_min {cut:.3g} Hz, {cpu:.0f} s CPU")


if __name__ == "__main__":
    main()
