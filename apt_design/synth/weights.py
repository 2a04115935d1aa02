"""Weights and generalized plants for robust synthesis (docs/physics.md, controllers).

``makeweight`` follows MATLAB's: a first- or second-order weight with gain ``dc`` at
low frequency, ``hf`` at high frequency and magnitude ``mag`` (default 1) at ``wc``.
:func:`fsm_generalized_plant` builds the paper's weighted problem: reference weight wr,
performance weight w1 on e = wr·r − y, control weight w2 on u and a multiplicative input
uncertainty wu with ‖Δu‖∞ < 1 at the plant input.
"""

from __future__ import annotations

from dataclasses import dataclass

import control
import numpy as np

from ..errors import ConfigError

__all__ = ["makeweight", "tf_from_spec", "shift_poles", "FSMWeights", "PAPER_WEIGHTS_SIM", "PAPER_WEIGHTS_PROTO",
           "fsm_generalized_plant"]


def makeweight(dc: float, wc: float, hf: float, order: int = 1, mag: float = 1.0) -> control.TransferFunction:
    """Weight with |W(0)| = dc, |W(j∞)| = hf and |W(jwc)| = mag (MATLAB's makeweight).

    Examples
    --------
    >>> W = makeweight(100.0, 10.0, 0.1)
    >>> [round(abs(complex(W(1j * w))), 4) for w in (0.0, 10.0, 1e9)]
    [100.0, 1.0, 0.1]
    """
    if not (dc > 0 and hf > 0 and wc > 0 and mag > 0) or order not in (1, 2):
        raise ConfigError("makeweight needs positive dc, wc, hf, mag and order 1 or 2", field="weights")
    if not (min(dc, hf) < mag < max(dc, hf)):
        raise ConfigError(f"the gain {mag:g} at wc must lie between dc={dc:g} and hf={hf:g}", field="weights")
    g0, ginf, gc = dc ** (1 / order), hf ** (1 / order), mag ** (1 / order)
    # first-order section (ginf s + g0 a)/(s + a) with |.| = gc at wc: solve for a
    a = wc * np.sqrt((ginf ** 2 - gc ** 2) / (gc ** 2 - g0 ** 2))
    W1 = control.tf([ginf, g0 * a], [1.0, a])
    return W1 if order == 1 else W1 * W1


def tf_from_spec(spec, name: str = "weight") -> control.TransferFunction:
    """A weight from a YAML/JSON value: a number, {num, den}, or {makeweight: {dc, wc, hf, order}}.

    Numbers must be numbers (not text, not true/false) and finite; ``den`` must not be all zeros.

    Examples
    --------
    >>> float(tf_from_spec({"num": [1, 2], "den": [1, 1e-3]}).dcgain().round())
    2000.0
    """
    if _is_number(spec):
        return control.tf([_finite(spec, name)], [1.0])
    if isinstance(spec, dict):
        if "num" in spec and "den" in spec:
            num, den = (_coefficients(spec[k], f"{name}.{k}") for k in ("num", "den"))
            if not any(den):
                raise ConfigError("den is all zeros", field=f"{name}.den")
            return control.tf(num, den)
        if "makeweight" in spec:
            mw = spec["makeweight"]
            if not isinstance(mw, dict):
                raise ConfigError("makeweight is a mapping of dc, wc, hf (and order, mag)", field=name)
            try:
                vals = {k: _finite(mw[k], f"{name}.makeweight.{k}") for k in ("dc", "wc", "hf")}
            except KeyError as exc:
                raise ConfigError(f"makeweight needs {exc.args[0]}", field=name) from None
            order = mw.get("order", 1)
            if isinstance(order, bool) or not isinstance(order, int) or not 1 <= order <= 8:
                raise ConfigError(f"order must be an integer 1..8, got {order!r}", field=f"{name}.makeweight.order")
            return makeweight(vals["dc"], vals["wc"], vals["hf"], order,
                              _finite(mw.get("mag", 1.0), f"{name}.makeweight.mag"))
    raise ConfigError("a weight is a number, {num, den} or {makeweight: {dc, wc, hf}}", field=name)


def _is_number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool)


def _finite(v, field: str) -> float:
    if not _is_number(v) or not np.isfinite(v) or abs(v) > 1e300:
        raise ConfigError(f"must be a finite number, got {v!r}", field=field)
    return float(v)


def _coefficients(v, field: str) -> list:
    if not isinstance(v, list) or not v:
        raise ConfigError(f"must be a list of numbers, got {v!r}", field=field)
    return [_finite(x, f"{field}[{i}]") for i, x in enumerate(v)]


def shift_poles(W, eps: float) -> tuple[control.TransferFunction, int]:
    """The weight with every pole of real part above −ε moved to real part −ε (numerator unchanged)."""
    W = control.tf(W)
    num = np.atleast_1d(np.squeeze(W.num[0][0]))
    den = np.atleast_1d(np.squeeze(W.den[0][0]))
    p = np.roots(den)
    moved = p.real > -eps
    if not moved.any():
        return W, 0
    p = np.where(moved, -eps + 1j * p.imag, p)
    return control.tf(num, np.real(np.poly(p)) * den[0]), int(moved.sum())


@dataclass(frozen=True)
class FSMWeights:
    """The weights of docs/physics.md, controllers."""

    w1: control.TransferFunction
    w2: control.TransferFunction
    wr: control.TransferFunction
    wu: control.TransferFunction

    def shifted(self, eps: float) -> tuple["FSMWeights", int]:
        """These weights with near-jω-axis poles moved to −ε, and how many moved."""
        out, n = {}, 0
        for k in ("w1", "w2", "wr", "wu"):
            out[k], m = shift_poles(getattr(self, k), eps)
            n += m
        return FSMWeights(**out), n


def _paper(eps: float, p2: float, z2: float) -> FSMWeights:
    w2 = 1e-4 * control.tf([1.0, z2], [1.0, p2]) ** 2
    return FSMWeights(control.tf([1000.0], [1.0, eps]), w2, control.tf([1.0], [1.0]), control.tf([0.05], [1.0]))


PAPER_WEIGHTS_SIM = _paper(1e-4, 500 * np.pi, 50 * np.pi)
"""w1 = 1000/(s + 1e-4), w2 = 1e-4·((s + 50π)/(s + 500π))², wr = 1, wu = 0.05 (docs/physics.md, controllers)."""
PAPER_WEIGHTS_PROTO = _paper(1e-3, 1000 * np.pi, 100 * np.pi)
"""The prototype's set (docs/physics.md, controllers)."""


def fsm_generalized_plant(G, weights: FSMWeights) -> control.StateSpace:
    """The paper's weighted interconnection as one state space P.

    Inputs [d_u, r, u] and outputs [z_u, z1, z2, e], with the plant input u + d_u,
    z_u = wu·u (Δu closes d_u = Δu z_u), e = wr·r − G(u + d_u), z1 = w1·e, z2 = w2·u;
    the controller measures e and drives u (nmeas = ncon = 1 for a SISO G).

    Examples
    --------
    >>> P = fsm_generalized_plant(control.tf([100.0], [1.0, 10.0]), PAPER_WEIGHTS_SIM)
    >>> P.ninputs, P.noutputs
    (3, 4)
    """
    G = control.ss(G)
    if G.ninputs != 1 or G.noutputs != 1:
        raise ConfigError("the paper's structure is for one FSM axis (SISO G); build MIMO problems as a state space",
                          field="model")
    w = {k: control.ss(getattr(weights, k)) for k in ("w1", "w2", "wr", "wu")}
    # static maps from [d_u, r, u] through blocks, assembled with interconnect by signal names
    Gs = control.ss(G.A, G.B, G.C, G.D, inputs="up", outputs="yp", name="G")
    sums = control.summing_junction(inputs=["u", "d_u"], output="up", name="in_sum")
    err = control.summing_junction(inputs=["rw", "-yp"], output="e", name="err")
    W1 = control.ss(w["w1"].A, w["w1"].B, w["w1"].C, w["w1"].D, inputs="e", outputs="z1", name="W1")
    W2 = control.ss(w["w2"].A, w["w2"].B, w["w2"].C, w["w2"].D, inputs="u", outputs="z2", name="W2")
    Wr = control.ss(w["wr"].A, w["wr"].B, w["wr"].C, w["wr"].D, inputs="r", outputs="rw", name="Wr")
    Wu = control.ss(w["wu"].A, w["wu"].B, w["wu"].C, w["wu"].D, inputs="u", outputs="z_u", name="Wu")
    P = control.interconnect([Gs, sums, err, W1, W2, Wr, Wu], inplist=["d_u", "r", "u"],
                             outlist=["z_u", "z1", "z2", "e"])
    return control.ss(P.A, P.B, P.C, P.D)
