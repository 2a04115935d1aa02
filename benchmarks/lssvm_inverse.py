"""Inverse-hysteresis feedforward on the paper's simulation FSM: residual hysteresis before and after.

Trains on the shipped large-amplitude logs through the (true) model's GL inverse, then drives
the true Bouc-Wen with the feedforward. Run: .venv/bin/python benchmarks/lssvm_inverse.py
"""

from __future__ import annotations

import time
from pathlib import Path

from apt_design.io import load_log
from apt_design.lssvm import compensation_check, train_inverse
from apt_design.models import paper_sim_fsm

DATA = Path(__file__).resolve().parents[1] / "data"
LOGS = ("fsm_sine_1hz_50V.npz", "fsm_sine_10hz_50V.npz", "fsm_amsine_2hz_50V.npz")


def main() -> None:
    m = paper_sim_fsm()
    logs = [load_log(DATA / f) for f in LOGS]
    print("## Residual hysteresis (widest branch gap, % of output range) with the LS-SVM feedforward")
    print(f"training logs: {', '.join(LOGS)}; 3000 samples pruned to 300 support vectors\n")
    for mode in ("path", "time"):
        t0 = time.perf_counter()
        res = train_inverse(m, logs, mode=mode)
        t_train = time.perf_counter() - t0
        print(f"### regressor = {mode}: nh={res.nh}, gamma={res.inverse.model.gamma:g}, "
              f"sigma={res.inverse.model.sigma:g}, LOO RMS {res.loo_rmse:.3g} V, train {t_train:.1f} s")
        print("| drive | before | after | max error after |")
        print("|---|---|---|---|")
        for amp in (10.0, 40.0):
            for c in compensation_check(res.inverse, m.hysteresis[0], amplitude_V=amp):
                print(f"| {c.name}, {amp:g} V | {c.before_pct:.2f} % | {c.after_pct:.2f} % | "
                      f"{c.max_error_pct:.2f} % |")
        print()


if __name__ == "__main__":
    main()
