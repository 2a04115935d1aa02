"""The gimbal's compiled loop: both axes with their current/rate/position PIs, anti-windup and LuGre
feedforward on the coupled nonlinear gimbal (twin of :class:`apt_design.models.gimbal.GimbalPlant`
under :class:`apt_design.synth.cascade.CascadeAxisController`, tested equal).
"""

from __future__ import annotations

import math

import numpy as np

from ..laws.jit import njit
from ..laws.lugre import bristle_state, friction_current
from ..laws.pi import pi_step, tracking_gain

__all__ = ["gimbal_cascade", "gimbal_open_loop", "gimbal_param_array", "cascade_gain_array", "GIMBAL_AXIS_FIELDS"]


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
def _pi(G, a, j, xi, e, ff, dt):
    u, xi[a, j] = pi_step(G[a, j, 0], G[a, j, 1], G[a, j, 2], G[a, j, 3], xi[a, j], e, ff, dt)
    return u


@njit(cache=True)
def _axis_substep(pp, o, decay, J, i, w, z, u, torque, h):
    """One motor axis over ``h`` (GimbalPlant's step): the current's exact lag, the bristle state's exact
    update and the rate by the trapezoid in the motor torque; ``torque`` is the external minus the coupling
    torque, ``o`` the axis's block in ``pp``. Returns (i, ω, z) after the step."""
    s0, s1, s2 = pp[o + _S0], pp[o + _S1], pp[o + _S2]
    z1 = bristle_state(s0, pp[o + _TC], pp[o + _TS], pp[o + _WS], w, z, h)
    zd = (z1 - z) / h
    iss = (u - pp[o + _KE] * w) / pp[o + _RM]
    i1 = iss + (i - iss) * decay
    rhs = pp[o + _KT] * 0.5 * (i + i1) - s0 * 0.5 * (z + z1) - s1 * zd + torque
    return i1, (J * w + h * rhs) / (J + h * s2), z1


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
        _plant_step(pp, x, u_apply[0], u_apply[1], td[k, 0], td[k, 1], dt, substeps)
        u_apply[0], u_apply[1] = u_next[0], u_next[1]
    return X, V


@njit(cache=True)
def _plant_step(pp, x, ua, ue, da, de, dt, substeps):
    """GimbalPlant.step in place on ``x``: voltages (ua, ue) and torques (da, de) held over ``dt``."""
    h = dt / substeps
    IEx, IEy, IEz, IAz = pp[_IEX], pp[_IEY], pp[_IEZ], pp[_IAZ]
    dI = IEz - IEy
    ia, wa, tha, za, ie, we, the, ze = x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7]
    ea = math.exp(-pp[_RM] * h / pp[_LM])
    ee = math.exp(-pp[_AXIS + _RM] * h / pp[_AXIS + _LM])
    for _ in range(substeps):
        sn, cs = math.sin(the), math.cos(the)
        t_exa = wa * wa * sn * cs * dI
        t_aze = -2.0 * dI * we * wa * sn * cs
        Ja = IAz + IEy * sn * sn + IEz * cs * cs
        ia1, wa1, za1 = _axis_substep(pp, 0, ea, Ja, ia, wa, za, ua, da - t_aze, h)
        ie1, we1, ze1 = _axis_substep(pp, _AXIS, ee, IEx, ie, we, ze, ue, de - t_exa, h)
        tha += 0.5 * h * (wa + wa1)
        the += 0.5 * h * (we + we1)
        ia, wa, za, ie, we, ze = ia1, wa1, za1, ie1, we1, ze1
    x[0], x[1], x[2], x[3], x[4], x[5], x[6], x[7] = ia, wa, tha, za, ie, we, the, ze


@njit(cache=True)
def _open_loop(pp, t, u, td, x0, substeps):
    n = t.shape[0]
    X = np.empty((n, 8))
    x = x0.copy()
    for k in range(n):
        for i in range(8):
            X[k, i] = x[i]
        if k < n - 1:
            _plant_step(pp, x, u[k, 0], u[k, 1], td[k, 0], td[k, 1], t[k + 1] - t[k], substeps)
    return X


def gimbal_open_loop(params, t, u, x0=None, torque_dist=None, substeps: int = 4) -> np.ndarray:
    """:meth:`apt_design.models.gimbal.GimbalPlant.simulate` compiled: the states (n, 8) at the sample times
    ``t`` for voltages ``u`` (n, 2) held over each sample (tested equal to the Python step).

    Examples
    --------
    >>> from apt_design.models.gimbal import PAPER_GIMBAL
    >>> t = np.arange(1000) * 1e-4
    >>> X = gimbal_open_loop(PAPER_GIMBAL, t, np.tile([2.0, 0.0], (1000, 1)))
    >>> bool(X[-1, 1] > 0)   # azimuth has broken away and turns
    True
    """
    t = np.ascontiguousarray(np.asarray(t, float))
    u = np.ascontiguousarray(np.asarray(u, float).reshape(t.size, 2))
    td = np.zeros((t.size, 2)) if torque_dist is None else np.ascontiguousarray(np.asarray(torque_dist, float))
    x = np.zeros(8) if x0 is None else np.asarray(x0, float).copy()
    return _open_loop(gimbal_param_array(params), t, u, td, x, int(substeps))
