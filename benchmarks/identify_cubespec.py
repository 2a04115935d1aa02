"""Identification on real measured data: the CubeSpec FSM (3 inputs, 3 outputs, CC BY 4.0).

Data: ../shared/data/cubespec-fsm (M. Floren, KU Leuven; Floren et al., ISMA-USD 2024).
One linear model is fitted on realizations 1-5 of all three amplitudes (MIMO FRF from the
15 realizations, z-domain vector fitting with common poles), then simulated with apt-sim
predict on realization 6 of each amplitude; NRMSE over the second period, averaged over
outputs. The published baselines are on the benchmark's separate test split.
Run: .venv/bin/python benchmarks/identify_cubespec.py [--orders 28,52]
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

from apt_design.identify.fsm import _continuous_from_vf, estimate_frf
from apt_design.io import load_log
from apt_design.models import FSMModel
from apt_design.sim import nrmse, predict

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "cubespec-fsm"
AMPS = (100, 200, 300)
BASELINE_ONE_LINEAR = {100: 18.61, 200: 6.61, 300: 16.28}
BASELINE_PER_AMPLITUDE = {100: 8.38, 200: 7.95, 300: 5.63}
BASELINE_NN_LFR = {100: 6.37, 200: 4.84, 300: 4.19}


def main() -> None:
    if not DATA.is_dir():
        sys.exit(f"CubeSpec data not found at {DATA}")
    orders = [28, 52]
    if "--orders" in sys.argv:
        orders = [int(x) for x in sys.argv[sys.argv.index("--orders") + 1].split(",")]
    train = [load_log(DATA / f"train_{a}mV_r{k}.npz") for a in AMPS for k in range(1, 6)]
    test = {a: load_log(DATA / f"train_{a}mV_r6.npz") for a in AMPS}
    print("## CubeSpec FSM (real data): one model for all amplitudes, NRMSE on realization 6, second period")
    print("| model | states | fit time | 100 mV | 200 mV | 300 mV |")
    print("|---|---|---|---|---|---|")
    for weighting in ("uniform", "variance"):
        t0 = time.perf_counter()
        frf = estimate_frf(train, weighting)
        t_frf = time.perf_counter() - t0
        for n in orders:
            t0 = time.perf_counter()
            sys_, _ = _continuous_from_vf(frf, n)
            t_fit = t_frf + time.perf_counter() - t0
            m = FSMModel(sys_, (), ("u1", "u2", "u3"), ("y1", "y2", "y3"), {"t": "s", "u": "V", "y": "um"})
            row = []
            for a in AMPS:
                lg = test[a]
                y = predict(m, lg.t, lg.u).y
                row.append(100 * nrmse(lg.y[8192:], y[8192:]))
            print(f"| apt-design linear, {n} common poles, {weighting} weights | {sys_.nstates} | {t_fit:.1f} s | "
                  + " | ".join(f"{v:.2f} %" for v in row) + " |")
    for name, b in (("published: one linear 28-state model, all amplitudes", BASELINE_ONE_LINEAR),
                    ("published: linear 28-state model per amplitude", BASELINE_PER_AMPLITUDE),
                    ("published: nonlinear LFR (neural network), all amplitudes", BASELINE_NN_LFR)):
        print(f"| {name} | 28 | – | " + " | ".join(f"{b[a]:.2f} %" for a in AMPS) + " |")


if __name__ == "__main__":
    main()
