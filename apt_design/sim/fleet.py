"""Units off the line: seeded FSMs drawn around a model, each with its own modes, damping, gain and hysteresis.

A terminal maker's fleet is one design built many times: every unit's poles and zeros sit a little
elsewhere, its piezo stack's hysteresis differs. :func:`draw_unit` moves each pole and zero of the
model's GL by its own draw (frequency within ±``mode_freq``, damping within ±``damping``), scales
the DC gain within ±``gain`` and the Bouc-Wen α, β, γ each within ±``hysteresis`` (uniform, seeded).
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from ..errors import ModelError
from ..models.fsm import FSMModel, balance_ss
from ..models.hysteresis import BoucWen

__all__ = ["UnitSpread", "draw_unit", "PAPER_FLEET_SPREAD"]


@dataclass(frozen=True)
class UnitSpread:
    """Relative half-widths of the uniform draws (0.1 is ±10 %)."""

    mode_freq: float = 0.10
    damping: float = 0.30
    hysteresis: float = 0.20
    gain: float = 0.10

    def __post_init__(self):
        for k in ("mode_freq", "damping", "hysteresis", "gain"):
            v = getattr(self, k)
            if not (isinstance(v, (int, float)) and 0 <= v < 1):
                raise ModelError(f"the spread of {k} is a fraction in [0, 1), got {v!r}", field=k)


PAPER_FLEET_SPREAD = UnitSpread()
"""The spread of issue #14's fleet study: modes ±10 %, damping ±30 %, Bouc-Wen ±20 %, gain ±10 %."""


def _move(roots: np.ndarray, rng, f: float, z: float) -> list:
    """Each real root and each complex pair moved: |root| by 1 ± f, damping by 1 ± z (kept below 1)."""
    out, rest = [], sorted(roots, key=lambda r: (abs(r), r.imag))
    for r in rest:
        if abs(r.imag) <= 1e-9 * max(1.0, abs(r)):
            out.append(r.real * (1 + rng.uniform(-f, f)))
        elif r.imag > 0:
            w, xi = abs(r), -r.real / abs(r)
            w2 = w * (1 + rng.uniform(-f, f))
            xi2 = float(np.clip(xi * (1 + rng.uniform(-z, z)), -0.99, 0.99))
            p = complex(-xi2 * w2, w2 * np.sqrt(1 - xi2 ** 2))
            out += [p, p.conjugate()]
    return out


def draw_unit(model: FSMModel, seed: int, spread: UnitSpread = PAPER_FLEET_SPREAD) -> FSMModel:
    """One unit of the fleet around ``model`` (SISO), seeded.

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> base = paper_sim_fsm()
    >>> u = draw_unit(base, 3)
    >>> g = float(np.real(complex(u.linear(0)))) / float(np.real(complex(base.linear(0))))
    >>> bool(0.9 <= g <= 1.1), u.linear.nstates == base.linear.nstates
    (True, True)
    >>> draw_unit(base, 3).hysteresis == u.hysteresis  # the same seed, the same unit
    True
    """
    if model.ninputs != 1 or model.noutputs != 1:
        raise ModelError("a fleet unit is drawn around a one-axis (SISO) model", field="inputs")
    rng = np.random.default_rng([int(seed), 14])
    G = control.ss(model.linear)
    p = _move(np.asarray(control.poles(G), complex), rng, spread.mode_freq, spread.damping)
    z = _move(np.asarray(control.zeros(G), complex), rng, spread.mode_freq, spread.damping)
    dc = complex(G(0))
    if not np.isfinite(dc) or abs(dc) == 0:
        raise ModelError("the model's GL has no finite, non-zero DC gain to scale", field="linear")
    num, den = np.atleast_1d(np.real(np.poly(z))), np.atleast_1d(np.real(np.poly(p)))
    k = dc.real * (1 + rng.uniform(-spread.gain, spread.gain)) * den[-1] / num[-1]
    lin = balance_ss(control.ss(control.tf(k * num, den)))
    hyst = ()
    if model.hysteresis:
        h = spread.hysteresis
        s = lambda x: float(x * (1 + rng.uniform(-h, h)))  # noqa: E731
        hyst = tuple(BoucWen(b.d, s(b.alpha), s(b.beta), s(b.gamma), b.n) for b in model.hysteresis)
    return FSMModel(lin, hyst, model.inputs, model.outputs, dict(model.units),
                    provenance={"source": "apt_design.sim.fleet.draw_unit", "seed": int(seed),
                                "around": str(model.provenance.get("source", "")),
                                "spread": ", ".join(f"{k} {getattr(spread, k):g}" for k in
                                                    ("mode_freq", "damping", "hysteresis", "gain"))})
