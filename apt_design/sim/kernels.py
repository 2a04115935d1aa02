"""Compiled inner loops of the closed-loop simulations (numba), each the exact twin of a Python path.

A 10 kHz terminal simulation is a per-sample loop through nonlinear plants (Bouc-Wen, LuGre) and
discrete controllers; in Python each sample of each loop costs 10–20 µs, so the gimbal plus three
two-axis FSMs would run at about real time. These kernels run the same arithmetic, in the same
order, compiled by numba (the standard JIT for numerical Python loops): the tests check them
against the Python implementations to 1e-12. Without numba importable they run as plain Python
(``COMPILED`` tells which) and give the same numbers, slowly.

Kernels
-------
- :func:`fsm_loop`: one FSM axis, ZOH plant, Bouc-Wen (n = 1) at its input, discrete controller,
  one sample of computation delay, additive feedforward (:func:`apt_design.sim.closed_loop.simulate_fsm_loop`);
- :func:`ss_states`, :func:`ss_next`, :func:`fsm_plant_output`: the state-space and plant steps the
  loops share.

The LS-SVM inverse's kernels are in :mod:`apt_design.laws.path_memory`, the gimbal's loop in
:mod:`apt_design.sim.gimbal_kernel`.
"""

from __future__ import annotations

import numpy as np

from ..laws.bouc_wen import bw_path, bw_step, bw_step_n
from ..laws.jit import COMPILED, njit

__all__ = ["COMPILED", "bw_step", "bw_path", "ss_states", "fsm_loop", "ss_next", "fsm_plant_output"]


@njit(cache=True)
def ss_states(Ad, Bu, x0):
    """States x_k of x_{k+1} = Ad x_k + Bu_k from x_0 (as predict.simulate_linear's loop)."""
    n, nx = Bu.shape[0], Ad.shape[0]
    X = np.empty((n, nx))
    x = x0.copy()
    xn = np.empty(nx)
    for k in range(n):
        for i in range(nx):
            X[k, i] = x[i]
        for i in range(nx):
            acc = Bu[k, i]
            for j in range(nx):
                acc += Ad[i, j] * x[j]
            xn[i] = acc
        x, xn = xn, x
    return X


@njit(cache=True)
def ss_next(A, B, x, u, xn):
    """xn ← A x + B u (x, xn of one size, B a vector): the state update every loop here shares."""
    for i in range(x.size):
        acc = B[i] * u
        for j in range(x.size):
            acc += A[i, j] * x[j]
        xn[i] = acc


@njit(cache=True)
def fsm_plant_output(C, D, bw, x, h, u_prev, u_apply):
    """One ZOH sample of the FSM: the Bouc-Wen state after the voltage step u_prev → u_apply, the hysteresis
    output v and the angle y = C x + D v; returns (y, v, h). ``bw`` = [has_bw, d, alpha, beta, gamma, n]."""
    if bw[0] != 0.0:
        if bw[5] == 1.0:
            h = bw_step(h, u_prev, u_apply, bw[2], bw[3], bw[4])
        else:
            h = bw_step_n(h, u_prev, u_apply, bw[2], bw[3], bw[4], bw[5])
        v = bw[1] * u_apply + h
    else:
        v = u_apply
    y = D * v
    for i in range(x.size):
        y += C[i] * x[i]
    return y, v, h


@njit(cache=True)
def fsm_loop(A, B, C, D, Ak, Bk, Ck, Dk, bw, r, ff):
    """One FSM axis in closed loop. ``bw`` = [has_bw, d, alpha, beta, gamma, n]; returns (y, u).

    A, B, C, D: the plant GL discretised by ZOH (SISO; B (n,), C (n,)); Ak, Bk, Ck, Dk: the
    controller (Bk, Ck vectors). u is the voltage applied at each sample.
    """
    n = r.size
    nx, nk = A.shape[0], Ak.shape[0]
    x = np.zeros(nx)
    xk = np.zeros(nk)
    xn = np.zeros(nx)
    xkn = np.zeros(nk)
    y = np.empty(n)
    u = np.empty(n)
    h = 0.0
    u_prev = 0.0
    u_apply = 0.0
    for k in range(n):
        yk, v, h = fsm_plant_output(C, D, bw, x, h, u_prev, u_apply)
        u_prev = u_apply
        y[k] = yk
        e = r[k] - yk
        un = Dk * e
        for i in range(nk):
            un += Ck[i] * xk[i]
        un += ff[k]
        ss_next(Ak, Bk, xk, e, xkn)
        ss_next(A, B, x, v, xn)
        xk, xkn = xkn, xk
        x, xn = xn, x
        u[k] = u_apply
        u_apply = un
    return y, u
