"""Foundation benchmarks: prediction accuracy (FOH vs ZOH) and the gimbal integrator's cost.

Run: .venv/bin/python benchmarks/sim_foundation.py
Ratios are measured against references timed in the same run.
"""

from __future__ import annotations

import time

import control
import numpy as np
from scipy.integrate import solve_ivp

from apt_design.models import GimbalPlant, paper_sim_fsm
from apt_design.sim import excitation, nrmse, predict

FS = 10_000.0


def reference_ode(model, t, u):
    """Independent reference: DOP853 in time on the full state [x; h], tight tolerances."""
    bw = model.hysteresis[0]
    G = model.linear
    A, B, C, D = (np.asarray(x) for x in (G.A, G.B, G.C, G.D))
    ud = np.diff(u) * FS

    def f(tt, x):
        k = min(int(tt * FS), ud.size - 1)
        uv = u[k] + (tt * FS - k) * (u[k + 1] - u[k])
        h, du = x[-1], ud[k]
        dh = du * (bw.alpha - bw.beta * np.sign(du) * h - bw.gamma * abs(h))
        return np.concatenate([A @ x[:-1] + B[:, 0] * (bw.d * uv + h), [dh]])

    s = solve_ivp(f, (0, t[-1]), np.zeros(A.shape[0] + 1), t_eval=t, method="DOP853", rtol=1e-10,
                  atol=1e-10, max_step=0.5 / FS)
    x = s.y.T
    return x[:, :-1] @ C.T[:, 0] + (bw.d * u + x[:, -1]) * D[0, 0]


def main() -> None:
    m = paper_sim_fsm()
    t = np.arange(int(0.5 * FS)) / FS
    print("## apt-sim predict accuracy vs an independent ODE solution (paper FSM, 10 kHz, 0.5 s)")
    print("| signal | FOH (default) NRMSE | FOH x4 NRMSE | ZOH NRMSE | predict time / ODE time |")
    print("|---|---|---|---|---|")
    for kind, amp, kw in (("chirp 1-500 Hz, 1 V", 1.0, dict(kind="chirp", f0=1, f1=500)),
                          ("triangle 2 Hz, 10 V", 10.0, dict(kind="triangle", freq=2)),
                          ("sine 1 Hz, 10 V", 10.0, dict(kind="sine", freq=1))):
        u = excitation(t=t, amplitude=amp, **kw)
        t0 = time.perf_counter()
        ref = reference_ode(m, t, u)
        t1 = time.perf_counter()
        y = predict(m, t, u).y[:, 0]
        t2 = time.perf_counter()
        y4 = predict(m, t, u, oversample=4).y[:, 0]
        Gd = control.c2d(m.linear, 1 / FS, "zoh")
        yz = np.asarray(control.forced_response(Gd, T=t, U=m.hysteresis[0].apply(u)).outputs).ravel()
        print(f"| {kind} | {nrmse(ref, y):.2e} | {nrmse(ref, y4):.2e} | {nrmse(ref, yz):.2e} | "
              f"{(t2 - t1) / (t1 - t0):.4f} |")
    print()
    print("## Gimbal integrator: fixed-step exponential scheme vs SciPy Radau (rtol 1e-9), 0.2 s at 10 kHz")
    plant = GimbalPlant()
    tg = np.arange(0, 0.2, 1e-4)
    ug = np.column_stack([1.5 * np.sin(2 * np.pi * 5 * tg), 0.8 * np.sin(2 * np.pi * 3 * tg)])
    t0 = time.perf_counter()
    X = plant.simulate(tg, ug)
    t1 = time.perf_counter()
    R = plant.simulate_reference(tg, ug)
    t2 = time.perf_counter()
    err = max(np.max(np.abs(X[:, j] - R[:, j])) / np.max(np.abs(R[:, j])) for j in (1, 2, 5, 6))
    print(f"speed-up {((t2 - t1) / (t1 - t0)):.0f}x, worst rate/angle error {err:.1e} of range, "
          f"fixed-step runs at {0.2 / (t1 - t0):.1f}x real time")


if __name__ == "__main__":
    main()
