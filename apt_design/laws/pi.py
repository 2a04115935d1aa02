"""The PI law: its linear form for analysis, and its discrete step with limits and anti-windup.

- :func:`pi_controller`: u = kp·e + ki·∫e as the state space x' = e, u = ki·x + kp·e (every
  margin, synthesis and controller file uses this one form);
- :func:`pi_step`: one sample of the discrete PI with output limits and back-calculation
  anti-windup (tracking time Tt = kp/ki), compiled; :class:`AntiWindupPI` is its plain-Python twin
  and the object the Python cascade runs; the C export of a cascade implements the same arithmetic.
"""

from __future__ import annotations

import control

from .jit import njit

__all__ = ["C_TEMPLATE", "pi_controller", "tracking_gain", "pi_step", "AntiWindupPI"]

C_TEMPLATE = "pi.h.in"
"""The export template that runs :func:`pi_step` in C (:mod:`apt_design.export.templates`); the cascade's loops use it through cascade_axis.in."""


def pi_controller(kp: float, ki: float) -> control.StateSpace:
    """u = kp·e + ki·∫e as the state space x' = e, u = ki·x + kp·e.

    Examples
    --------
    >>> K = pi_controller(0.0052, 23.0)
    >>> round(float(abs(K(1j * 100.0))), 3)   # |kp + ki/(jω)| at 100 rad/s
    0.23
    """
    return control.ss([[0.0]], [[1.0]], [[float(ki)]], [[float(kp)]])


def tracking_gain(kp: float, ki: float, antiwindup: bool = True) -> float:
    """The back-calculation gain 1/Tt = ki/kp (0 without anti-windup, or for a P or I law alone)."""
    return (1.0 / (kp / ki)) if (antiwindup and ki > 0 and kp > 0) else 0.0


@njit(cache=True)
def pi_step(kp, ki, limit, kaw, x, e, ff, dt):
    """One sample: v = kp e + x + ff, u = clamp(v, ±limit), x += dt (ki e + kaw (u − v)); returns (u, x)."""
    v = kp * e + x + ff
    u = min(max(v, -limit), limit)
    return u, x + dt * (ki * e + kaw * (u - v))


class AntiWindupPI:
    """The discrete PI of :func:`pi_step` with its state, in plain Python.

    Examples
    --------
    >>> pi = AntiWindupPI(2.0, 10.0, limit=1.0, dt=1e-3)
    >>> pi.step(1.0)          # kp·e = 2 is clipped to the limit
    1.0
    """

    def __init__(self, kp: float, ki: float, limit: float, dt: float, antiwindup: bool = True):
        self.kp, self.ki, self.limit, self.dt = kp, ki, limit, dt
        self.kt = tracking_gain(kp, ki, antiwindup)
        self.x = 0.0

    def step(self, e: float, ff: float = 0.0) -> float:
        v = self.kp * e + self.x + ff
        u = min(max(v, -self.limit), self.limit)
        self.x += self.dt * (self.ki * e + self.kt * (u - v))
        return u
