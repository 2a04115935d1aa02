"""LuGre friction (docs/physics.md, Gimbal): the Stribeck curve and the bristle deflection's exact update, for every caller.

The plant (:class:`apt_design.models.gimbal.GimbalPlant`), its compiled twin
(:func:`apt_design.sim.gimbal_kernel.gimbal_cascade`) and the cascade's friction feedforward
(:class:`LuGreFeedforward`, and :func:`friction_current` in the kernel) all take the bristle state from
here.
"""

from __future__ import annotations

import math

from .jit import njit

__all__ = ["C_TEMPLATE", "stribeck", "bristle_update", "bristle_state", "friction_current", "LuGreFeedforward"]

C_TEMPLATE = "cascade_axis.in"
"""The export template that runs :func:`friction_current` in C (each gimbal axis of a cascade header)."""


@njit(cache=True)
def stribeck(Tc, Ts, ws, w):
    """The Stribeck curve g(ω) = Tc + (Ts − Tc)·exp(−(ω/ωs)²) (N·m)."""
    return Tc + (Ts - Tc) * math.exp(-(w / ws) ** 2)


@njit(cache=True)
def bristle_update(s0, Tc, Ts, ws, w, z, h):
    """The bristle deflection after ``h`` seconds at the rate ``w`` held: z → z_ss + (z − z_ss)·exp(−a h).

    With a = σ0|ω|/g(ω) and z_ss = ω/a; where a·h is below 1e-9 (no stiffness, or no motion) the
    deflection integrates the rate, z + ω h.

    Examples
    --------
    >>> z = bristle_update(328.0, 0.03, 0.07, 0.05, 0.1, 0.0, 0.05)   # settled: z = g(ω)/σ0 for ω > 0
    >>> round(z * 328.0 / stribeck(0.03, 0.07, 0.05, 0.1), 6)
    1.0
    """
    a = s0 * abs(w) / stribeck(Tc, Ts, ws, w) if s0 != 0.0 else 0.0
    ah = a * h
    if ah < 1e-9:
        return z + w * h
    zss = w / a
    return zss + (z - zss) * math.exp(-ah)


@njit(cache=True)
def bristle_state(s0, Tc, Ts, ws, w, z, h):
    """The plant's bristle state after ``h`` seconds: :func:`bristle_update`, or none (0) without stiffness σ0."""
    return 0.0 if s0 == 0.0 else bristle_update(s0, Tc, Ts, ws, w, z, h)


@njit(cache=True)
def friction_current(s0, s1, s2, Tc, Ts, ws, kt, w, z, dt):
    """The current feedforward i = T̂f/kt for the rate ``w`` over one sample, and the new bristle state.

    T̂f = σ0 z' + σ1 (z' − z)/dt + σ2 ω, z' the exact bristle update; returns (i, z').
    """
    zn = bristle_update(s0, Tc, Ts, ws, w, z, dt)
    return (s0 * zn + s1 * (zn - z) / dt + s2 * w) / kt, zn


class LuGreFeedforward:
    """Current feedforward i_ff = T̂f/kt from a LuGre model driven by a rate, in plain Python (the twin of
    :func:`friction_current`, which the compiled cascade runs).

    ``f`` is any object with LuGre's ``sigma0, sigma1, sigma2, Tc, Ts, ws`` (:class:`apt_design.models.gimbal.LuGre`).
    """

    def __init__(self, f, kt: float, dt: float):
        self.f, self.kt, self.dt, self.z = f, kt, dt, 0.0

    def step(self, w: float) -> float:
        f, dt, z = self.f, self.dt, self.z
        z_new = bristle_update(f.sigma0, f.Tc, f.Ts, f.ws, w, z, dt)
        zd = (z_new - z) / dt
        self.z = z_new
        return (f.sigma0 * z_new + f.sigma1 * zd + f.sigma2 * w) / self.kt
