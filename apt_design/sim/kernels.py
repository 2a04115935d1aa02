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
  one sample of computation delay, additive feedforward (:func:`apt_design.sim.closed_loop.simulate_fsm_loop`).
- :func:`inverse_run`: the LS-SVM inverse with its path memory
  (:meth:`apt_design.lssvm.inverse.InverseHysteresis.run`).
- :func:`gimbal_cascade`: both gimbal axes with their current/rate/position PIs, anti-windup,
  LuGre feedforward, on the coupled nonlinear gimbal (:class:`apt_design.models.gimbal.GimbalPlant`).
"""

from __future__ import annotations

import math

import numpy as np

from ..laws.bouc_wen import bw_path, bw_step
from ..laws.jit import COMPILED, njit
from ..laws.lugre import bristle_update, friction_current
from ..laws.pi import pi_step, tracking_gain

__all__ = ["COMPILED", "bw_step", "bw_path", "ss_states", "fsm_loop", "inverse_run", "inverse_run_direct", "lssvm_step", "ss_next", "fsm_plant_output", "gimbal_cascade", "gimbal_param_array",
           "cascade_gain_array", "GIMBAL_AXIS_FIELDS"]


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
    output v and the angle y = C x + D v; returns (y, v, h). ``bw`` = [has_bw, d, alpha, beta, gamma]."""
    if bw[0] != 0.0:
        h = bw_step(h, u_prev, u_apply, bw[2], bw[3], bw[4])
        v = bw[1] * u_apply + h
    else:
        v = u_apply
    y = D * v
    for i in range(x.size):
        y += C[i] * x[i]
    return y, v, h


@njit(cache=True)
def fsm_loop(A, B, C, D, Ak, Bk, Ck, Dk, bw, r, ff):
    """One FSM axis in closed loop. ``bw`` = [has_bw, d, alpha, beta, gamma]; returns (y, u).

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


@njit(cache=True)
def _memory_update(hk, uk, hs, us, mem, delta, rev, time_mode, lag):
    """PathMemory.update(hk, uk) in place on (hs, us, mem); True when a memory point was pushed."""
    push = False
    ph = 0.0
    pu = 0.0
    direction, ext_h, ext_u = mem[0], mem[1], mem[2]
    if time_mode:
        mem[3] += 1
        if mem[3] >= lag:
            mem[3] = 0
            push, ph, pu = True, hk, uk
    else:
        if direction == 0 or (hk - ext_h) * direction > 0:
            ext_h, ext_u = hk, uk
        if direction != 0 and (ext_h - hk) * direction >= rev:
            push, ph, pu = True, ext_h, ext_u
            direction = -direction
            ext_h, ext_u = hk, uk
        elif abs(hk - hs[0]) >= delta:
            direction = 1.0 if hk > hs[0] else -1.0
            push, ph, pu = True, hk, uk
            ext_h, ext_u = hk, uk
    mem[0], mem[1], mem[2] = direction, ext_h, ext_u
    if push:
        for i in range(hs.size - 1, 0, -1):
            hs[i] = hs[i - 1]
            us[i] = us[i - 1]
        hs[0] = ph
        us[0] = pu
    return push


@njit(cache=True)
def lssvm_step(hk, hs, us, mem, x, Xs, alpha, b, inv_s2, mean, std, nh, delta, rev, time_mode, lag):
    """One sample of the LS-SVM inverse: the voltage for the desired output ``hk``; updates the memory.

    ``hs``, ``us`` (nh,) and ``mem`` (4,: direction, extreme h, u at the extreme, samples since the last
    push) are the path memory, ``x`` (1 + 2 nh,) a work buffer. Every kernel is evaluated.
    """
    x[0] = (hk - hs[0] - mean[0]) / std[0]
    for i in range(nh):
        x[1 + i] = (hs[i] - mean[1 + i]) / std[1 + i]
        x[1 + nh + i] = (us[i] - mean[1 + nh + i]) / std[1 + nh + i]
    acc = 0.0
    for s in range(Xs.shape[0]):
        d2 = 0.0
        for j in range(x.size):
            t = Xs[s, j] - x[j]
            d2 += t * t
        acc += math.exp(-d2 * inv_s2) * alpha[s]
    uk = us[0] + acc + b
    _memory_update(hk, uk, hs, us, mem, delta, rev, time_mode, lag)
    return uk


@njit(cache=True)
def inverse_run_direct(h_des, Xs, alpha, b, inv_s2, mean, std, nh, delta, rev, time_mode, lag):
    """The LS-SVM inverse from rest (as InverseHysteresis.run): every kernel evaluated at every sample."""
    n = h_des.size
    hs = np.zeros(nh)
    us = np.zeros(nh)
    mem = np.zeros(4)  # direction, extreme h, u at the extreme, samples since the last push
    u = np.empty(n)
    x = np.empty(1 + 2 * nh)
    for k in range(n):
        u[k] = lssvm_step(h_des[k], hs, us, mem, x, Xs, alpha, b, inv_s2, mean, std, nh, delta, rev, time_mode, lag)
    return u


_N_MOM = 27  # series terms: (2^m / m!) < 1e-18 beyond, for |z q| ≤ _Z_MAX
_Z_MAX = 2.0


@njit(cache=True)
def inverse_run(h_des, Xs, alpha, b, inv_s2, mean, std, nh, delta, rev, time_mode, lag):
    """The LS-SVM inverse from rest (as InverseHysteresis.run, path memory included), fast.

    Between two pushes of the path memory only the first feature, x0 = h − h_mem, moves. At each
    push the kernel sum is re-expanded around the current x0 = x_ref: with q_i = x_ref − s_i0 and
    Δ = x0 − x_ref,

        Σ α_i k(s_i, x) = exp(−Δ²/σ²) Σ_m (−2Δ/σ²)^m / m! · M_m,   M_m = Σ_i α_i e^{−(c_i + q_i²)/σ²} q_i^m

    (c_i the frozen features' squared distance), so a sample costs a short polynomial instead of one
    exponential per support vector. Where |2Δ q|/σ² could exceed 2 the direct sum is used.
    Agrees with :func:`inverse_run_direct` to rounding (tested).
    """
    n = h_des.size
    nf = 1 + 2 * nh
    ns = Xs.shape[0]
    hs = np.zeros(nh)
    us = np.zeros(nh)
    mem = np.zeros(4)  # direction, extreme h, u at the extreme, samples since the last push
    u = np.empty(n)
    xf = np.empty(nf)
    cfz = np.empty(ns)
    mom = np.zeros(_N_MOM)
    inv_fact = np.empty(_N_MOM)
    f = 1.0
    for m in range(_N_MOM):
        inv_fact[m] = 1.0 / f
        f *= m + 1
    refresh = True
    x_ref = 0.0
    qmax = 0.0
    for k in range(n):
        hk = h_des[k]
        x0 = (hk - hs[0] - mean[0]) / std[0]
        if refresh:
            for i in range(nh):
                xf[1 + i] = (hs[i] - mean[1 + i]) / std[1 + i]
                xf[1 + nh + i] = (us[i] - mean[1 + nh + i]) / std[1 + nh + i]
            x_ref = x0
            qmax = 0.0
            for m in range(_N_MOM):
                mom[m] = 0.0
            for s in range(ns):
                c = 0.0
                for j in range(1, nf):
                    t = Xs[s, j] - xf[j]
                    c += t * t
                cfz[s] = c
                q = x_ref - Xs[s, 0]
                if abs(q) > qmax:
                    qmax = abs(q)
                p = alpha[s] * math.exp(-(c + q * q) * inv_s2)
                for m in range(_N_MOM):
                    mom[m] += p
                    p *= q
            refresh = False
        dlt = x0 - x_ref
        z = -2.0 * dlt * inv_s2
        if abs(z) * qmax <= _Z_MAX:
            acc = 0.0
            for m in range(_N_MOM - 1, -1, -1):
                acc = acc * z + mom[m] * inv_fact[m]
            acc *= math.exp(-dlt * dlt * inv_s2)
        else:
            acc = 0.0
            for s in range(ns):
                t = x0 - Xs[s, 0]
                acc += math.exp(-(cfz[s] + t * t) * inv_s2) * alpha[s]
        uk = us[0] + acc + b
        u[k] = uk
        if _memory_update(hk, uk, hs, us, mem, delta, rev, time_mode, lag):
            refresh = True
    return u


GIMBAL_AXIS_FIELDS = ("Lm", "Rm", "kt", "ke", "sigma0", "sigma1", "sigma2", "Tc", "Ts", "ws")
"""One axis's block of :func:`gimbal_param_array`: motor (Lm, Rm, kt, ke), then LuGre friction."""
_LM, _RM, _KT, _KE, _S0, _S1, _S2, _TC, _TS, _WS = range(len(GIMBAL_AXIS_FIELDS))
_AXIS = len(GIMBAL_AXIS_FIELDS)  # azimuth's block at 0, elevation's at _AXIS
_IEX, _IEY, _IEZ, _IAZ = 2 * _AXIS, 2 * _AXIS + 1, 2 * _AXIS + 2, 2 * _AXIS + 3


def gimbal_param_array(params) -> np.ndarray:
    """GimbalParams as the kernel's array: per axis :data:`GIMBAL_AXIS_FIELDS`, then IEx, IEy, IEz, IAz."""
    out = []
    for m, f in ((params.motor_az, params.friction_az), (params.motor_el, params.friction_el)):
        out += [m.Lm, m.Rm, m.kt, m.ke, f.sigma0, f.sigma1, f.sigma2, f.Tc, f.Ts, f.ws]
    return np.array(out + [params.IEx, params.IEy, params.IEz, params.IAz], float)


def cascade_gain_array(design, antiwindup: bool = True) -> np.ndarray:
    """Per axis (az, el) and loop (position, velocity, current): [kp, ki, limit, k_aw]; shape (2, 3, 4)."""
    lim = design.limits
    G = np.zeros((2, 3, 4))
    for a, axis in enumerate(("az", "el")):
        ax = design.axes[axis]
        for j, (ld, limit) in enumerate(((ax.position, lim.rate), (ax.velocity, lim.current),
                                         (ax.current, lim.voltage))):
            kp, ki = ld.kp, ld.ki
            G[a, j] = (kp, ki, limit, tracking_gain(kp, ki, antiwindup))
    return G


@njit(cache=True)
def _z_update(s0, Tc, Ts, ws, w, z, h):
    return 0.0 if s0 == 0.0 else bristle_update(s0, Tc, Ts, ws, w, z, h)


@njit(cache=True)
def _pi(G, a, j, xi, e, ff, dt):
    u, xi[a, j] = pi_step(G[a, j, 0], G[a, j, 1], G[a, j, 2], G[a, j, 3], xi[a, j], e, ff, dt)
    return u


@njit(cache=True)
def gimbal_cascade(pp, pm, G, use_ff, theta_ref, w_ff, td, dt, substeps):
    """Both gimbal axes under their cascades on the nonlinear gimbal.

    ``pp``: the plant's :func:`gimbal_param_array`; ``pm``: the controller's model of it (for the
    LuGre feedforward); ``G``: :func:`cascade_gain_array`; ``theta_ref``, ``w_ff``, ``td``: (n, 2)
    angle references, rate feedforwards and external torques. Returns the states (n, 8) at each
    sample (before the step) and the voltages applied (n, 2).
    """
    n = theta_ref.shape[0]
    X = np.empty((n, 8))
    V = np.empty((n, 2))
    x = np.zeros(8)
    xi = np.zeros((2, 3))
    zff = np.zeros(2)
    u_apply = np.zeros(2)
    u_next = np.zeros(2)
    h = dt / substeps
    IEx, IEy, IEz, IAz = pp[_IEX], pp[_IEY], pp[_IEZ], pp[_IAZ]
    dI = IEz - IEy
    for k in range(n):
        for i in range(8):
            X[k, i] = x[i]
        V[k, 0], V[k, 1] = u_apply[0], u_apply[1]
        # controllers (CascadeAxisController.step per axis)
        for a in range(2):
            o = _AXIS * a
            th, w, cur = x[2 + 4 * a], x[1 + 4 * a], x[4 * a]
            wr = _pi(G, a, 0, xi, theta_ref[k, a] - th, w_ff[k, a], dt)
            i_ff = 0.0
            if use_ff:
                wf = w_ff[k, a]
                i_ff, zff[a] = friction_current(pm[o + _S0], pm[o + _S1], pm[o + _S2], pm[o + _TC], pm[o + _TS],
                                                pm[o + _WS], pm[o + _KT], wf, zff[a], dt)
            ir = _pi(G, a, 1, xi, wr - w, i_ff, dt)
            u_next[a] = _pi(G, a, 2, xi, ir - cur, 0.0, dt)
        # plant (GimbalPlant.step)
        ia, wa, tha, za, ie, we, the, ze = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
        ua, ue = u_apply[0], u_apply[1]
        da, de = td[k, 0], td[k, 1]
        Lma, Rma, kta, kea = pp[_LM], pp[_RM], pp[_KT], pp[_KE]
        s0a, s1a, s2a, Tca, Tsa, wsa = pp[_S0], pp[_S1], pp[_S2], pp[_TC], pp[_TS], pp[_WS]
        e = _AXIS
        Lme, Rme, kte, kee = pp[e + _LM], pp[e + _RM], pp[e + _KT], pp[e + _KE]
        s0e, s1e, s2e, Tce, Tse, wse = pp[e + _S0], pp[e + _S1], pp[e + _S2], pp[e + _TC], pp[e + _TS], pp[e + _WS]
        ea, ee = math.exp(-Rma * h / Lma), math.exp(-Rme * h / Lme)
        for _ in range(substeps):
            sn, cs = math.sin(the), math.cos(the)
            t_exa = wa * wa * sn * cs * dI
            t_aze = -2.0 * dI * we * wa * sn * cs
            Ja = IAz + IEy * sn * sn + IEz * cs * cs
            za1 = _z_update(s0a, Tca, Tsa, wsa, wa, za, h)
            zda = (za1 - za) / h
            iss = (ua - kea * wa) / Rma
            ia1 = iss + (ia - iss) * ea
            rhs = kta * 0.5 * (ia + ia1) - s0a * 0.5 * (za + za1) - s1a * zda - t_aze + da
            wa1 = (Ja * wa + h * rhs) / (Ja + h * s2a)
            ze1 = _z_update(s0e, Tce, Tse, wse, we, ze, h)
            zde = (ze1 - ze) / h
            iss = (ue - kee * we) / Rme
            ie1 = iss + (ie - iss) * ee
            rhs = kte * 0.5 * (ie + ie1) - s0e * 0.5 * (ze + ze1) - s1e * zde - t_exa + de
            we1 = (IEx * we + h * rhs) / (IEx + h * s2e)
            tha += 0.5 * h * (wa + wa1)
            the += 0.5 * h * (we + we1)
            ia, wa, za, ie, we, ze = ia1, wa1, za1, ie1, we1, ze1
        x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7] = ia, wa, tha, za, ie, we, the, ze
        u_apply[0], u_apply[1] = u_next[0], u_next[1]
    return X, V
