"""Closed-loop simulation of one FSM axis at the control rate with a discrete controller.

The controller's output is held by the DAC (zero-order hold) and applied one sample after the
measurement it was computed from (computation delay). Through the hold the plant is exact in
discrete time: the Bouc-Wen state moves only at the sample instants, and GL is discretised by
ZOH; a model's input delay (``plant.delay``, whole and fractional samples) is exact in it too, the delayed
inputs kept as extra states (:func:`apt_design.sim.delay.zoh_delayed`). An optional feedforward adds to the
controller's output.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from ..models.fsm import FSMModel
from .delay import zoh_delayed

__all__ = ["ClosedLoopRun", "simulate_fsm_loop", "plant_kernel_arrays", "controller_kernel_arrays"]


@dataclass(frozen=True)
class ClosedLoopRun:
    t: np.ndarray
    r: np.ndarray
    y: np.ndarray
    u: np.ndarray
    ref: np.ndarray | None = None  # the feedback's reference, where a law shapes or models it
    shaped: np.ndarray | None = None  # the rate-limited reference

    def rms_error(self, start: float = 0.0) -> float:
        m = self.t >= start
        return float(np.sqrt(np.mean((self.r[m] - self.y[m]) ** 2)))


def plant_kernel_arrays(plant: FSMModel, dt: float):
    """GL discretised by ZOH as (A, B (n,), C (n,), D), with the plant's input delay where it states one, and the
    Bouc-Wen row [has, d, α, β, γ, n], contiguous."""
    if plant.delay:
        G = plant.linear
        A, B, C, D = zoh_delayed(G.A, G.B, G.C, G.D, dt, plant.delay)
    else:
        Gd = control.c2d(control.ss(plant.linear), dt, "zoh")
        A, B, C, D = (np.asarray(x, float) for x in (Gd.A, Gd.B, Gd.C, Gd.D))
    bw = plant.hysteresis[0] if plant.hysteresis else None
    bwa = np.array([0.0, 1.0, 0.0, 0.0, 0.0, 1.0] if bw is None else [1.0, bw.d, bw.alpha, bw.beta, bw.gamma, bw.n])
    return (np.ascontiguousarray(A), np.ascontiguousarray(B[:, 0]), np.ascontiguousarray(C[0]), float(D[0, 0]),
            bwa)


def controller_kernel_arrays(kd):
    """A SISO discrete controller as (Ak, Bk (n,), Ck (n,), Dk), contiguous."""
    return (np.ascontiguousarray(kd.Ad, dtype=float), np.ascontiguousarray(kd.Bd[:, 0], dtype=float),
            np.ascontiguousarray(kd.Cd[0], dtype=float), float(kd.Dd[0, 0]))


def simulate_fsm_loop(plant: FSMModel, kd, t, r, *, u_ff=None, fast: bool = True) -> ClosedLoopRun:
    """Run ``kd`` (a :class:`apt_design.export.DiscreteController`) around ``plant`` on reference ``r``.

    ``fast`` runs the compiled kernel (:func:`apt_design.sim.kernels.fsm_loop`, the same arithmetic);
    ``fast=False`` runs this Python loop.

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> from apt_design.export import discretize
    >>> kd = discretize(control.ss(control.tf([0.0052, 23.0], [1, 0])), 10_000.0)
    >>> t = np.arange(2000) * 1e-4
    >>> run = simulate_fsm_loop(paper_sim_fsm(), kd, t, np.where(t > 0.01, 100.0, 0.0))
    >>> bool(abs(run.y[-1] - 100.0) < 5.0)
    True
    """
    t = np.asarray(t, float)
    r = np.asarray(r, float)
    n = t.size
    A, B, C, D, bwa = plant_kernel_arrays(plant, kd.dt)
    Ak, Bk, Ck, Dk = controller_kernel_arrays(kd)
    bw = plant.hysteresis[0] if plant.hysteresis else None
    ff = np.zeros(n) if u_ff is None else np.asarray(u_ff, float)
    if fast:
        from .kernels import fsm_loop

        y, u = fsm_loop(A, B, C, D, Ak, Bk, Ck, Dk, bwa, np.ascontiguousarray(r), np.ascontiguousarray(ff))
        return ClosedLoopRun(t, r, y, u)
    x = np.zeros(A.shape[0])
    xk = np.zeros(Ak.shape[0])
    h = 0.0
    u_prev = 0.0
    u_apply = 0.0
    y = np.empty(n)
    u = np.empty(n)
    for k in range(n):
        if bw is not None:
            h = bw.step(h, u_prev, u_apply)
            v = bw.d * u_apply + h
        else:
            v = u_apply
        u_prev = u_apply
        y[k] = float(C @ x + D * v)
        e = r[k] - y[k]
        u_new = float(Ck @ xk + Dk * e) + ff[k]
        xk = Ak @ xk + Bk * e
        u[k] = u_apply
        x = A @ x + B * v
        u_apply = u_new
    return ClosedLoopRun(t, r, y, u)
