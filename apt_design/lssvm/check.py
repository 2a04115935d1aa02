"""The inverse checked against a hysteresis: the residual loop without and with the feedforward."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..models.hysteresis import BoucWen
from ..paper import RIG_FS_HZ
from ..sim.excitation import excitation
from .inverse import InverseHysteresis

__all__ = ["worsening_problem", "CompensationCase", "compensation_check"]


@dataclass(frozen=True)
class CompensationCase:
    """Residual hysteresis (widest branch gap, % of range) without and with the feedforward."""

    name: str
    before_pct: float
    after_pct: float
    max_error_pct: float


def compensation_check(inv: InverseHysteresis, true_hysteresis: BoucWen, *, amplitude_V: float = 40.0,
                       fs: float = RIG_FS_HZ,
                       cases=(("sine 1 Hz", "sine", 1.0), ("sine 5 Hz", "sine", 5.0),
                              ("sine 10 Hz", "sine", 10.0), ("triangle 2 Hz", "triangle", 2.0))
                       ) -> list[CompensationCase]:
    """Apply the inverse as feedforward to the true hysteresis and measure what is left.

    The desired hysteresis output is d·(amplitude·waveform); "before" drives the
    plant with u = h_desired/d (no compensation), "after" with the inverse's output.
    Measured over the last two of three cycles.
    """
    out = []
    for name, kind, f in cases:
        t = np.arange(int(round(3.0 / f * fs))) / fs
        h_des = inv.d_nominal * excitation(kind, t, amplitude_V, freq=f)
        last = t >= 1.0 / f
        res = []
        for u in (h_des / inv.d_nominal, inv.run(h_des)):
            v = true_hysteresis.apply(u)
            res.append((BoucWen.loop_width(h_des[last], v[last]) / np.ptp(v[last]) * 100,
                        np.max(np.abs(v[last] - h_des[last])) / np.ptp(h_des[last]) * 100))
        out.append(CompensationCase(name, res[0][0], res[1][0], res[1][1]))
    return out


def worsening_problem(cases) -> str | None:
    """Why an inverse must not be written: it leaves more residual hysteresis than no compensation on one of
    its check cases (:func:`compensation_check`); None when it reduces it on every case.

    Examples
    --------
    >>> worsening_problem([CompensationCase("sine 1 Hz", 15.3, 70.2, 80.0)])[:40]
    'the inverse makes the residual hysteresi'
    >>> worsening_problem([CompensationCase("sine 1 Hz", 15.3, 0.4, 1.0)]) is None
    True
    """
    bad = [c for c in cases if not c.after_pct < c.before_pct]
    if not bad:
        return None
    worst = max(bad, key=lambda c: c.after_pct - c.before_pct)
    return (f"the inverse makes the residual hysteresis worse on the model ({worst.name}: {worst.before_pct:.1f} % "
            f"without it, {worst.after_pct:.1f} % with it; {len(bad)} of {len(cases)} checks): train it on "
            "large-amplitude logs that sweep the range (sines at 1 and 10 Hz, 50 V), not small-signal ones; "
            "nothing written")
