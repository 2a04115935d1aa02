"""Gimbal identification on the shipped simulated logs against the paper's gimbal (docs/physics.md, Gimbal).

Run: .venv/bin/python benchmarks/identify_gimbal.py
"""

from __future__ import annotations

import time
from pathlib import Path

from apt_design.identify.gimbal import identify_gimbal
from apt_design.io import load_log
from apt_design.models import PAPER_GIMBAL, GimbalPlant

DATA = Path(__file__).resolve().parents[1] / "data"


def main() -> None:
    logs = [load_log(p) for p in sorted(DATA.glob("gimbal_*.npz"))]
    t0 = time.perf_counter()
    res = identify_gimbal(logs)
    t_fit = time.perf_counter() - t0
    t0 = time.perf_counter()
    for lg in logs:
        GimbalPlant(PAPER_GIMBAL, substeps=2).simulate(lg.t, [[0.0, 0.0]] * lg.n)
    t_sim = time.perf_counter() - t0
    print("## Gimbal identification (paper simulation gimbal, shipped logs)")
    print("| axis | parameter | true | identified | relative error |")
    print("|---|---|---|---|---|")
    for ax, f in res.axes.items():
        mot = PAPER_GIMBAL.motor_az if ax == "az" else PAPER_GIMBAL.motor_el
        fr = PAPER_GIMBAL.friction_az if ax == "az" else PAPER_GIMBAL.friction_el
        J = PAPER_GIMBAL.J_az(0.0) if ax == "az" else PAPER_GIMBAL.IEx
        for name, t, v in (("J (kg m²)", J, f.J), ("Lm (H)", mot.Lm, f.motor.Lm), ("Rm (Ω)", mot.Rm, f.motor.Rm),
                           ("ke = kt (V s/rad)", mot.ke, f.motor.ke), ("σ0", fr.sigma0, f.friction.sigma0),
                           ("σ1", fr.sigma1, f.friction.sigma1), ("σ2", fr.sigma2, f.friction.sigma2),
                           ("Tc (N m)", fr.Tc, f.friction.Tc), ("Ts (N m)", fr.Ts, f.friction.Ts),
                           ("ωs (rad/s)", fr.ws, f.friction.ws)):
            print(f"| {ax} | {name} | {t:.5g} | {v:.5g} | {100 * (v - t) / t:+.2f} % |")
    print(f"\nfit time {t_fit:.1f} s = {t_fit / t_sim:.0f} x one simulation of all logs ({t_sim:.2f} s)")


if __name__ == "__main__":
    main()
