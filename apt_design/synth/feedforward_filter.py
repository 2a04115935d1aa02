"""The composite law's recursive feedforward filter (``shaping="filter"``): GL's slow poles and zeros moved, and
its discretisation by the matched pole-zero map (:func:`apt_design.synth.composite.design_composite` uses it)."""

from __future__ import annotations

import math

import control
import numpy as np

from ..errors import ConfigError
from ..models.fsm import FSMModel, balance_ss

__all__ = ["feedforward_filter", "matched_filter"]


def _factor(num, den) -> control.StateSpace:
    return control.ss(control.tf(num, den))


def _moved(p, band: float, speedup: float, real_speedup: float, damping: float, zero: bool, nyquist: float):
    """The unit-DC factor that replaces the pole (or zero) ``p``: below ``band`` by a faster, damped one; a
    resonance above it (below 0.8 Nyquist) by one as fast, damped (it would ring in F·GL); else 1."""
    w = abs(p)
    if p.imag < 0 or (w > band and (p.imag == 0 or w > 0.8 * nyquist)):
        return control.ss([], [], [], [[1.0]])
    if p.imag > 0:
        xi = -p.real / w
        w2, xi2 = (speedup * w if w <= band else w), max(xi, damping)
        if w2 == w and xi2 == xi:
            return control.ss([], [], [], [[1.0]])
        old, new = [1.0, 2 * xi * w, w * w], [1.0, 2 * xi2 * w2, w2 * w2]
        k = w2 * w2 / (w * w)
    else:
        old, new, k = [1.0, w], [1.0, real_speedup * w], real_speedup
    return _factor([c * (1 / k if zero else k) for c in (new if zero else old)], old if zero else new)


def feedforward_filter(model: FSMModel, fs: float, *, speedup: float = 3.0, real_speedup: float = 2.0,
                       damping: float = 0.8, band_hz: float | None = None) -> control.StateSpace:
    """F(s), unit DC gain: GL's poles and minimum-phase zeros below ``band_hz`` (default fs/10) replaced by faster,
    damped ones (``speedup`` for pairs, ``real_speedup`` for real ones, damping at least ``damping``); resonances
    above the band and below 0.8 Nyquist keep their frequency and are damped to ``damping``.

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> F = feedforward_filter(paper_sim_fsm(), 10_000.0)
    >>> round(float(np.real(complex(F(0)))), 9)
    1.0
    """
    if model.ninputs != 1 or model.noutputs != 1:
        raise ConfigError(f"the composite law is SISO; the model is {model.noutputs}x{model.ninputs}", field="model")
    if not (speedup >= 1.0 and real_speedup >= 1.0 and 0.0 < damping <= 2.0):
        raise ConfigError(f"speedup {speedup}, real_speedup {real_speedup} must be ≥ 1 and damping {damping} in (0, 2]",
                          field="speedup")
    band = 2 * math.pi * (fs / 10.0 if band_hz is None else float(band_hz))
    F = control.ss([], [], [], [[1.0]])
    for p in control.poles(model.linear):
        if p.real >= 0:
            raise ConfigError(f"GL has a pole at {p:.4g} rad/s (not stable): no feedforward can invert it",
                              field="model")
        F = control.series(F, _moved(p, band, speedup, real_speedup, damping, zero=False, nyquist=math.pi * fs))
    for z in control.zeros(model.linear):  # slow minimum-phase zeros too: a slow, lightly damped zero pair rings
        if z.real < 0:
            F = control.series(F, _moved(z, band, speedup, real_speedup, damping, zero=True, nyquist=math.pi * fs))
    return balance_ss(F) if F.nstates else F


def matched_filter(F: control.StateSpace, dt: float) -> control.StateSpace:
    """F discretised by the matched pole-zero map z = exp(s·dt), unit DC gain kept, built section by section.

    GL_zoh's poles are exactly exp(p·dt), so F's zeros cancel them in F·M exactly (Tustin would warp the
    modes near fs/10 and above, and the uncancelled remainder rings).

    Examples
    --------
    >>> F = control.ss(control.tf([1.0, 2e3], [1.0, 6e3])) * 3.0
    >>> Fd = matched_filter(F, 1e-4)
    >>> round(float(np.real(complex(Fd(1)))), 9), bool(np.isclose(Fd.poles()[0].real, np.exp(-6e3 * 1e-4)))
    (1.0, True)
    """
    def pairs(roots):
        roots = sorted(np.asarray(roots, complex), key=lambda r: (abs(r.imag) > 0, r.real, abs(r.imag)))
        real = [r.real for r in roots if abs(r.imag) <= 1e-9 * max(1.0, abs(r))]
        cplx = [r for r in roots if r.imag > 1e-9 * max(1.0, abs(r))]
        return [np.real(np.poly([np.exp(r * dt), np.exp(np.conj(r) * dt)])) for r in cplx] + \
               [np.array([1.0, -np.exp(r * dt)]) for r in real]
    num, den = pairs(control.zeros(F)), pairs(control.poles(F))
    if len(num) != len(den) or sum(len(q) for q in num) != sum(len(q) for q in den):
        raise SynthesisError("the feedforward filter is not biproper with paired roots; lower speedup")
    Fd = control.ss([], [], [], [[1.0]], dt)
    for a in sorted(num, key=len):
        b = next(q for q in sorted(den, key=len) if len(q) == len(a))
        den = [q for q in den if q is not b]
        k = np.polyval(b, 1.0) / np.polyval(a, 1.0)
        Fd = control.series(Fd, control.ss(control.tf(k * a, b, dt)))
    return Fd
