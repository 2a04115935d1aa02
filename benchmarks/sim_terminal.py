"""Whole-terminal simulation speed: the gimbal plus 3 two-axis FSMs with their LS-SVM feedforwards at 10 kHz.

Run: .venv/bin/python benchmarks/sim_terminal.py
Prints the real-time factor (simulated seconds per wall-clock second) of the compiled path and the
speed-up of each compiled kernel over its Python twin, timed in the same run on the same signals
(and the largest difference between the two). Target: at least 20x real time.
"""

from __future__ import annotations

import time
from pathlib import Path

import control
import numpy as np

from apt_design.export import discretize
from apt_design.io import load_log
from apt_design.lssvm.training import train_inverse
from apt_design.models import paper_sim_fsm
from apt_design.models.gimbal import PAPER_GIMBAL
from apt_design.laws import path_memory
from apt_design.sim import gimbal_kernel, kernels
from apt_design.sim.closed_loop import simulate_fsm_loop
from apt_design.sim.studies import paper_terminal
from apt_design.synth.cascade import simulate_gimbal_python
from apt_design.sim.terminal import pointing_references, simulate_terminal
from apt_design.synth.cascade import design_cascade

FS = 10_000.0
ROOT = Path(__file__).resolve().parents[1]


def best_of(f, n=3):
    best = np.inf
    out = None
    for _ in range(n):
        t0 = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t0)
    return best, out


def main() -> None:
    fsm = paper_sim_fsm()
    k_dc = float(np.real(complex(fsm.linear(0))))
    logs = [load_log(ROOT / "data" / f) for f in ("fsm_sine_1hz_50V.npz", "fsm_sine_10hz_50V.npz",
                                                  "fsm_amsine_2hz_50V.npz")]
    inv = train_inverse(fsm, logs, n_train=3000, keep=300).inverse
    dc = discretize(control.ss(control.tf([0.0052, 23.0], [1, 0])), FS)
    cascade = design_cascade(PAPER_GIMBAL)
    print(f"compiled kernels: {kernels.COMPILED}; LS-SVM inverse with {inv.model.X_support.shape[0]} support vectors")

    T = 10.0
    t = np.arange(int(T * FS)) / FS
    refs = pointing_references(t, 3)
    term = paper_terminal(3, 4e-4)
    run = lambda: simulate_terminal(term, cascade, dc, refs, t=t, inverse=inv, k_dc=k_dc)  # noqa: E731
    run()  # compile (numba caches to disk; the first call of a fresh install compiles)
    wall, res = best_of(run)
    print(f"\nwhole terminal, gimbal + 3 FSMs x 2 axes + 6 feedforwards, {T:g} s at 10 kHz "
          f"({t.size * 8} loop-samples):")
    print(f"  wall {wall:.3f} s  ->  {T / wall:.1f}x real time (target >= 20x); "
          f"{wall / t.size * 1e6:.2f} us per 100 us sample")
    print("  LOS error RMS per target: " + ", ".join(f"{v:.3f}" for v in res.rms(0.5)) + " urad")

    # kernels against their Python twins, same signals, 1 s
    n = int(FS)
    tt = t[:n]
    r = refs[:n, 0, 0]
    h = r / k_dc
    print("\nkernel vs Python twin (1 s of signal):")
    tk, a = best_of(lambda: inv.run(h))
    tp, b = best_of(lambda: inv.run(h, fast=False), 1)
    m = inv.model
    s = m.sigma
    args = (np.ascontiguousarray(m.X_support, dtype=float), m.alpha.astype(float), float(m.b), 1 / (s * s),
            inv.mean.astype(float), inv.std.astype(float), int(inv.nh), float(inv.delta), float(inv.rev),
            inv.mode == "time", int(inv.lag))
    td_, c = best_of(lambda: path_memory.inverse_run_direct(np.ascontiguousarray(h), *args))
    print(f"  LS-SVM inverse, moment expansion: {tk / n * 1e6:.3f} us/sample; direct sum compiled "
          f"{td_ / n * 1e6:.3f} us ({td_ / tk:.0f}x slower); Python {tp / n * 1e6:.2f} us ({tp / tk:.0f}x slower); "
          f"max |difference| {np.max(np.abs(a - b)):.1e} V of {np.max(np.abs(b)):.1f} V")
    ff = a
    tk, a = best_of(lambda: simulate_fsm_loop(fsm, dc, tt, r, u_ff=ff))
    tp, b = best_of(lambda: simulate_fsm_loop(fsm, dc, tt, r, u_ff=ff, fast=False), 1)
    print(f"  FSM loop (Bouc-Wen + GL + PI): {tk / n * 1e6:.3f} us/sample, Python {tp / n * 1e6:.2f} us "
          f"({tp / tk:.0f}x); max |dy| {np.max(np.abs(a.y - b.y)):.1e} urad")
    ref = np.stack([1e-4 * np.sin(2 * np.pi * 0.5 * tt), 1e-4 * np.cos(2 * np.pi * 0.5 * tt)], axis=1)
    wff = np.gradient(ref, 1 / FS, axis=0)
    td = np.zeros((n, 2))
    gk = lambda: gimbal_kernel.gimbal_cascade(gimbal_kernel.gimbal_param_array(PAPER_GIMBAL),  # noqa: E731
                                        gimbal_kernel.gimbal_param_array(cascade.params), gimbal_kernel.cascade_gain_array(cascade),
                                        True, ref, wff, td, 1 / FS, 4)
    tk, (Xk, _) = best_of(gk)
    tp, (Xp, _) = best_of(lambda: simulate_gimbal_python(cascade, PAPER_GIMBAL, ref, wff), 1)
    print(f"  gimbal, both cascades + LuGre plant: {tk / n * 1e6:.3f} us/sample, Python {tp / n * 1e6:.2f} us "
          f"({tp / tk:.0f}x); max |dtheta| {np.max(np.abs(Xk[:, [2, 6]] - Xp[:, [2, 6]])):.1e} rad")


if __name__ == "__main__":
    main()
