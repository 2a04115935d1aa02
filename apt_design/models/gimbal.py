"""Two-axis gimbal mirror (docs/physics.md, Gimbal): coupled azimuth/elevation axes, DC motors, LuGre friction.

State per axis: current i (A), rate ω (rad/s), angle θ (rad), bristle deflection z (rad);
the full state is ``[i_az, ω_az, θ_az, z_az, i_el, ω_el, θ_el, z_el]``.

    IEx ω̇_el = kt i_el − Tf_el − T_ExA + Td_el
    (IAz + IEy sin²θ_el + IEz cos²θ_el) ω̇_az = kt i_az − Tf_az − T_AzE + Td_az
    T_ExA = ω_az² sinθ cosθ (IEz − IEy),   T_AzE = −2 (IEz − IEy) ω_el ω_az sinθ cosθ
    Lm di/dt = u − Rm i − ke ω
    dz/dt = ω − σ0 |ω| z / g(ω),  g = Tc + (Ts − Tc) exp(−(ω/ωs)²),  Tf = σ0 z + σ1 ż + σ2 ω

The bristle state is stiff (rate σ0|ω|/g reaches 1e5 1/s at 10 rad/s). The
fixed-step integrator :meth:`GimbalPlant.step` advances z and i by their exact
exponential solutions with the rate frozen over a sub-step, so it is stable
at any stiffness and needs no special care at velocity reversals (|ω| enters
only through the decay rate); the rate is advanced semi-implicitly in its
linear damping. :meth:`GimbalPlant.simulate_reference` integrates the same
equations with SciPy's Radau to tight tolerance, as an independent check.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from ..laws.lugre import bristle_state, stribeck

__all__ = ["LuGre", "Motor", "GimbalParams", "GimbalPlant", "PAPER_GIMBAL", "KE_PAPER"]

KE_PAPER = 40.8 / (1000 * 2 * math.pi / 60)  # 40.8 V/kRPM in V·s/rad (= 0.3896)


@dataclass(frozen=True)
class LuGre:
    """LuGre friction parameters (Canudas de Wit et al. 1995), SI units."""

    sigma0: float = 328.0
    sigma1: float = 2.97
    sigma2: float = 0.0135
    Tc: float = 0.03
    Ts: float = 0.0664
    ws: float = 0.05

    def g(self, w: float) -> float:
        """Stribeck curve g(ω) (N·m)."""
        return stribeck(self.Tc, self.Ts, self.ws, w)

    def steady_torque(self, w):
        """Steady-state friction at constant rate ω: g(ω)·sign(ω) + σ2 ω."""
        w = np.asarray(w, float)
        g = self.Tc + (self.Ts - self.Tc) * np.exp(-(w / self.ws) ** 2)
        return g * np.sign(w) + self.sigma2 * w

    @property
    def is_zero(self) -> bool:
        return self.sigma0 == 0 and self.sigma1 == 0 and self.sigma2 == 0


NO_FRICTION = LuGre(0.0, 0.0, 0.0, 0.0, 0.0, 1.0)


@dataclass(frozen=True)
class Motor:
    """Armature-controlled DC motor: Lm (H), Rm (Ω), kt (N·m/A), ke (V·s/rad)."""

    Lm: float = 0.01
    Rm: float = 8.05
    kt: float = 0.39
    ke: float = KE_PAPER


@dataclass(frozen=True)
class GimbalParams:
    """Everything the gimbal model needs (docs/physics.md, Gimbal); defaults are the paper's simulation values."""

    motor_az: Motor = field(default_factory=Motor)
    motor_el: Motor = field(default_factory=Motor)
    friction_az: LuGre = field(default_factory=LuGre)
    friction_el: LuGre = field(default_factory=LuGre)
    IEx: float = 0.0235
    IEy: float = 0.0235
    IEz: float = 0.0447
    IAz: float = 0.181

    def J_az(self, theta_el: float) -> float:
        """Azimuth inertia at elevation ``theta_el`` (rad)."""
        s, c = math.sin(theta_el), math.cos(theta_el)
        return self.IAz + self.IEy * s * s + self.IEz * c * c

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, d: dict) -> "GimbalParams":
        return cls(motor_az=Motor(**d["motor_az"]), motor_el=Motor(**d["motor_el"]),
                   friction_az=LuGre(**d["friction_az"]), friction_el=LuGre(**d["friction_el"]),
                   IEx=float(d["IEx"]), IEy=float(d["IEy"]), IEz=float(d["IEz"]), IAz=float(d["IAz"]))

    def without_friction(self) -> "GimbalParams":
        return GimbalParams(self.motor_az, self.motor_el, NO_FRICTION, NO_FRICTION,
                            self.IEx, self.IEy, self.IEz, self.IAz)


PAPER_GIMBAL = GimbalParams()
"""The paper's simulation gimbal (Sec. V-A)."""


def _z_update(f: LuGre, w: float, z: float, h: float) -> float:
    """Exact bristle update over h with ω frozen (:func:`apt_design.laws.lugre.bristle_state`)."""
    return bristle_state(f.sigma0, f.Tc, f.Ts, f.ws, w, z, h)


class GimbalPlant:
    """Simulator of the two-axis gimbal (state layout in the module docstring).

    Parameters
    ----------
    params : GimbalParams
        Physical parameters.
    substeps : int, optional
        Internal sub-steps per call of :meth:`step` (default 4; 10 kHz calls then
        integrate at 40 kHz).

    Examples
    --------
    >>> plant = GimbalPlant()
    >>> x = plant.initial_state()
    >>> for _ in range(1000):
    ...     x = plant.step(x, (2.0, 0.0), 1e-4)
    >>> bool(x[1] > 0)   # azimuth has broken away and turns
    True
    """

    nstates = 8

    def __init__(self, params: GimbalParams = PAPER_GIMBAL, substeps: int = 4):
        self.params = params
        self.substeps = int(substeps)

    @staticmethod
    def initial_state(theta_az: float = 0.0, theta_el: float = 0.0) -> np.ndarray:
        x = np.zeros(8)
        x[2], x[6] = theta_az, theta_el
        return x

    def _torques(self, wa: float, we: float, th: float) -> tuple[float, float, float]:
        p = self.params
        s, c = math.sin(th), math.cos(th)
        dI = p.IEz - p.IEy
        t_exa = wa * wa * s * c * dI
        t_aze = -2.0 * dI * we * wa * s * c
        return t_exa, t_aze, p.J_az(th)

    def step(self, x, u, dt: float, torque_dist=(0.0, 0.0)) -> np.ndarray:
        """Advance the state by ``dt`` with voltages ``u = (u_az, u_el)`` held constant.

        ``torque_dist`` adds external torques (N·m) per axis, e.g. base vibration.
        """
        p = self.params
        ia, wa, tha, za, ie, we, the, ze = (float(v) for v in x)
        ua, ue = float(u[0]), float(u[1])
        da, de = float(torque_dist[0]), float(torque_dist[1])
        h = dt / self.substeps
        ma, me, fa, fe = p.motor_az, p.motor_el, p.friction_az, p.friction_el
        ea, ee = math.exp(-ma.Rm * h / ma.Lm), math.exp(-me.Rm * h / me.Lm)
        for _ in range(self.substeps):
            t_exa, t_aze, Ja = self._torques(wa, we, the)
            # azimuth
            za1 = _z_update(fa, wa, za, h)
            zda = (za1 - za) / h
            iss = (ua - ma.ke * wa) / ma.Rm
            ia1 = iss + (ia - iss) * ea
            rhs = ma.kt * 0.5 * (ia + ia1) - fa.sigma0 * 0.5 * (za + za1) - fa.sigma1 * zda - t_aze + da
            wa1 = (Ja * wa + h * rhs) / (Ja + h * fa.sigma2)
            # elevation
            ze1 = _z_update(fe, we, ze, h)
            zde = (ze1 - ze) / h
            iss = (ue - me.ke * we) / me.Rm
            ie1 = iss + (ie - iss) * ee
            rhs = me.kt * 0.5 * (ie + ie1) - fe.sigma0 * 0.5 * (ze + ze1) - fe.sigma1 * zde - t_exa + de
            we1 = (p.IEx * we + h * rhs) / (p.IEx + h * fe.sigma2)
            tha += 0.5 * h * (wa + wa1)
            the += 0.5 * h * (we + we1)
            ia, wa, za, ie, we, ze = ia1, wa1, za1, ie1, we1, ze1
        return np.array([ia, wa, tha, za, ie, we, the, ze])

    def friction_torque(self, x) -> tuple[float, float]:
        """Friction torque (N·m) per axis at state ``x``."""
        out = []
        for f, w, z in ((self.params.friction_az, x[1], x[3]), (self.params.friction_el, x[5], x[7])):
            if f.sigma0 == 0:
                out.append(f.sigma2 * w)
                continue
            zd = w - f.sigma0 * abs(w) * z / f.g(w)
            out.append(f.sigma0 * z + f.sigma1 * zd + f.sigma2 * w)
        return out[0], out[1]

    def simulate(self, t, u, x0=None, torque_dist=None) -> np.ndarray:
        """Open-loop run on sampled voltages ``u`` (n, 2), held over each sample.

        Returns the state at each sample time, shape (n, 8).
        """
        t = np.asarray(t, float)
        u = np.asarray(u, float).reshape(t.size, 2)
        X = np.empty((t.size, 8))
        X[0] = self.initial_state() if x0 is None else x0
        td = np.zeros((t.size, 2)) if torque_dist is None else np.asarray(torque_dist, float)
        for k in range(t.size - 1):
            X[k + 1] = self.step(X[k], u[k], t[k + 1] - t[k], td[k])
        return X

    # independent reference ---------------------------------------------------------
    def rhs(self, x, u, torque_dist=(0.0, 0.0)) -> np.ndarray:
        """Continuous-time state derivative (for the reference integrator)."""
        p = self.params
        ia, wa, tha, za, ie, we, the, ze = x
        t_exa, t_aze, Ja = self._torques(wa, we, the)
        dx = np.empty(8)
        for k, (i, w, z, m, f, uu, Jx, tc, td) in enumerate(
                ((ia, wa, za, p.motor_az, p.friction_az, u[0], Ja, t_aze, torque_dist[0]),
                 (ie, we, ze, p.motor_el, p.friction_el, u[1], p.IEx, t_exa, torque_dist[1]))):
            zd = (w - f.sigma0 * abs(w) * z / f.g(w)) if f.sigma0 else 0.0
            tf = f.sigma0 * z + f.sigma1 * zd + f.sigma2 * w
            j = 4 * k
            dx[j] = (uu - m.Rm * i - m.ke * w) / m.Lm
            dx[j + 1] = (m.kt * i - tf - tc + td) / Jx
            dx[j + 2] = w
            dx[j + 3] = zd
        return dx

    def simulate_reference(self, t, u, x0=None, rtol: float = 1e-9, atol: float = 1e-12) -> np.ndarray:
        """Same as :meth:`simulate` by SciPy Radau per sample interval (slow; for checks)."""
        t = np.asarray(t, float)
        u = np.asarray(u, float).reshape(t.size, 2)
        X = np.empty((t.size, 8))
        X[0] = self.initial_state() if x0 is None else x0
        for k in range(t.size - 1):
            sol = solve_ivp(lambda _t, x: self.rhs(x, u[k]), (t[k], t[k + 1]), X[k], method="Radau",
                            rtol=rtol, atol=atol)
            X[k + 1] = sol.y[:, -1]
        return X
