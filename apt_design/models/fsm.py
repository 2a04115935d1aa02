"""FSM plant (docs/physics.md, FSM): linear dynamics GL and the full model with hysteresis.

GL(s) = K · ωn²/(s² + 2ξn ωn s + ωn²) · 1/(τ s + 1)
          · Π_i (ωi²/ω̄i²)(s² + 2ξ̄i ω̄i s + ω̄i²)/(s² + 2ξi ωi s + ωi²)

Each factor has unit DC gain. The state space is built factor by factor and
then balanced, because the expanded polynomial of the prototype's model has
coefficients from 1 to 1e20 and loses digits in companion form.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Sequence

import control
import numpy as np
import scipy.linalg

from ..errors import ModelError
from ..signals import INTERSAMPLE
from .hysteresis import PAPER_PROTOTYPE_BOUC_WEN, PAPER_SIM_BOUC_WEN, BoucWen

__all__ = ["Mode", "FSMModel", "fsm_linear", "balance_ss", "unstable_poles", "UNSTABLE_TOL", "MAX_DELAY_S", "paper_sim_fsm", "paper_prototype_fsm",
           "PAPER_PROTOTYPE_NUM", "PAPER_PROTOTYPE_DEN"]


@dataclass(frozen=True)
class Mode:
    """One mechanical mode: poles (ω, ξ) and optional zeros (ω̄, ξ̄), in rad/s."""

    w: float
    xi: float
    wz: float | None = None
    xiz: float | None = None


def _second_order_ss(wn: float, xi: float) -> control.StateSpace:
    # ωn²/(s²+2ξωn s+ωn²) with states scaled by ωn so entries are O(ωn)
    A = np.array([[0.0, wn], [-wn, -2 * xi * wn]])
    return control.ss(A, [[0.0], [wn]], [[1.0, 0.0]], [[0.0]])


def _mode_ss(m: Mode) -> control.StateSpace:
    if m.wz is None:
        return _second_order_ss(m.w, m.xi)
    # (w²/wz²)(s²+2ξ̄ w̄ s+w̄²)/(s²+2ξ w s+w²) = w²/wz² + (residual)/(den)
    k = m.w ** 2 / m.wz ** 2
    xiz = 0.0 if m.xiz is None else m.xiz
    # k·num = k·den + k·(num − den): the remainder is first order
    b1 = k * (2 * xiz * m.wz - 2 * m.xi * m.w)
    b0 = k * (m.wz ** 2 - m.w ** 2)
    A = np.array([[0.0, m.w], [-m.w, -2 * m.xi * m.w]])
    B = np.array([[0.0], [m.w]])
    # output = (b1 s + b0)/den · u: with x1' = w x2, x2' = -w x1 - 2ξw x2 + w u, X1 = w²/den U
    C = np.array([[b0 / m.w ** 2, b1 / m.w]])
    return control.ss(A, B, C, [[k]])


def balance_ss(sys: control.StateSpace) -> control.StateSpace:
    """Diagonal similarity scaling that balances the rows/columns of [A B; C 0].

    The transfer function is unchanged; state magnitudes become comparable,
    which is what Riccati solvers and FOH discretisation need.
    """
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    nx = A.shape[0]
    if nx == 0:
        return sys
    m, p = B.shape[1], C.shape[0]
    N = nx + max(m, p)  # [A B; C 0] padded square (matrix_balance needs a square matrix)
    M = np.zeros((N, N))
    M[:nx, :nx], M[:nx, nx:nx + m], M[nx:nx + p, :nx] = A, B, C
    _, (scale, _) = scipy.linalg.matrix_balance(M, permute=False, separate=True)
    # only the state part of the scaling is a similarity; fold the rest out
    s = scale[:nx]
    T, Ti = np.diag(s), np.diag(1 / s)
    return control.ss(Ti @ A @ T, Ti @ B, C @ T, D, sys.dt)


PLANT_PADE_ORDER = 4
"""Padé order of a model's input delay in the plant a controller is designed on."""

MAX_DELAY_S = 1.0
"""Largest input delay a model may state (s): a second is far beyond any rig's conversions."""

UNSTABLE_TOL = 1e-9
"""A pole is unstable when its real part exceeds this fraction of its size (of 1 rad/s below that): integrators,
poles at 0 to rounding, belong to the design."""


def unstable_poles(A) -> np.ndarray:
    """The eigenvalues of the continuous ``A`` in the open right half-plane (to :data:`UNSTABLE_TOL`).

    Examples
    --------
    >>> unstable_poles(np.array([[0.0, 1.0], [0.0, 100.0]]))
    array([100.+0.j])
    """
    A = np.atleast_2d(np.asarray(A, float))
    p = np.linalg.eigvals(A).astype(complex) if A.size else np.zeros(0, complex)
    return p[p.real > UNSTABLE_TOL * np.maximum(np.abs(p), 1.0)]


def fsm_linear(K: float, wn: float | None, xi_n: float, tau: float | Sequence[float] | None,
               modes: Sequence[Mode] = ()) -> control.StateSpace:
    """Linear FSM dynamics GL in the factor form (docs/physics.md), as balanced state space.

    Parameters
    ----------
    K : float
        DC gain (output units per volt of hysteresis output).
    wn, xi_n : float
        Amplifier natural frequency (rad/s) and damping; ``wn=None`` drops it.
    tau : float, sequence of float, or None
        Electrical time constant(s) (s), one first-order lag each; ``None`` drops the lag.
    modes : sequence of Mode
        Mechanical modes.

    Examples
    --------
    >>> G = fsm_linear(20, 600 * np.pi, 0.4, 1 / 2996, [Mode(800 * np.pi, 0.2)])
    >>> G.nstates, round(float(np.real(G(0))), 6)
    (5, 20.0)
    """
    parts = []
    if wn is not None:
        parts.append(_second_order_ss(wn, xi_n))
    taus = () if tau is None else (tau,) if np.isscalar(tau) else tuple(tau)
    for ti in taus:
        parts.append(control.ss([[-1 / ti]], [[1 / ti]], [[1.0]], [[0.0]]))
    parts.extend(_mode_ss(m) for m in modes)
    sys = control.ss([], [], [], [[float(K)]])
    for p in parts:
        sys = control.series(sys, p)
    return balance_ss(sys)


PAPER_PROTOTYPE_NUM = [4.1578e20 * c for c in (1.0, 251.1, 4.145e6)]
PAPER_PROTOTYPE_DEN = list(np.polymul(np.polymul(np.polymul([1, 3594], [1, 1222, 4.536e6]),
                                                 [1, 14050, 1.664e8]), [1, 24650, 6.768e8]))


@dataclass(frozen=True)
class FSMModel:
    """An FSM model: linear part GL (continuous state space) and per-input hysteresis.

    ``y = GL · v`` with ``v_j = H_j(u_j)``; ``hysteresis`` is empty for a
    purely linear model. ``intersample`` is how the input of the logs it came from moved between
    samples (``zoh``, ``foh`` or ``bl``), what a prediction assumes where a log does not say; GL
    is the mirror's alone, without that hold. ``delay`` (s, ≥ 0) is the input-to-output latency the
    logs showed (a DAC's and an ADC's conversion, a transport delay), stated apart from GL. This is the
    in-memory form of the model file (docs/formats.md, model file).

    Examples
    --------
    >>> m = paper_sim_fsm()
    >>> m.ninputs, m.noutputs, m.hysteresis[0].d
    (1, 1, 1.408)
    """

    linear: control.StateSpace
    hysteresis: tuple[BoucWen, ...] = ()
    inputs: tuple[str, ...] = ("u",)
    outputs: tuple[str, ...] = ("y",)
    units: dict = field(default_factory=lambda: {"t": "s", "u": "V", "y": "urad"})
    normalisation: str = "K is the DC gain of GL; d, alpha are the Bouc-Wen input scaling"
    fit: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    intersample: str = "foh"
    delay: float = 0.0

    def __post_init__(self):
        if self.linear.isdtime(strict=True):
            raise ModelError("the linear part must be continuous time", field="linear")
        if len(self.inputs) != self.linear.ninputs or len(self.outputs) != self.linear.noutputs:
            raise ModelError(f"names ({len(self.inputs)} inputs, {len(self.outputs)} outputs) do not "
                             f"match the linear part ({self.linear.ninputs}x{self.linear.noutputs})",
                             field="inputs")
        if self.intersample not in INTERSAMPLE:
            raise ModelError(f"intersample {self.intersample!r} is not one of {', '.join(INTERSAMPLE)}",
                             field="intersample")
        if isinstance(self.delay, bool) or not (np.isfinite(self.delay) and 0.0 <= self.delay <= MAX_DELAY_S):
            raise ModelError(f"delay {self.delay!r} s is not a number from 0 to {MAX_DELAY_S:g} s",
                             field="input_delay_s")
        if self.hysteresis and len(self.hysteresis) != self.linear.ninputs:
            raise ModelError(f"{len(self.hysteresis)} hysteresis entries for {self.linear.ninputs} inputs "
                             "(one per input, or none)", field="hysteresis")

    @property
    def ninputs(self) -> int:
        return self.linear.ninputs

    @property
    def noutputs(self) -> int:
        return self.linear.noutputs

    @property
    def nominal_slope(self) -> np.ndarray:
        """Per-input nominal hysteresis slope d (1 without hysteresis)."""
        if not self.hysteresis:
            return np.ones(self.ninputs)
        return np.array([h.d for h in self.hysteresis])

    def plant(self, output: int = 0, input: int = 0, pade_order: int = PLANT_PADE_ORDER) -> control.StateSpace:
        """The small-signal plant d·GL of one channel that a controller is designed on, with the model's input
        delay in series as a Padé approximant of ``pade_order`` (d·GL alone without a delay).

        Examples
        --------
        >>> m = paper_sim_fsm()
        >>> round(float(np.real(m.plant()(0))), 3)   # d·K = 1.408 · 20
        28.16
        """
        G = self.nominal_slope[input] * control.ss(self.linear[output, input])
        if not self.delay:
            return G
        return control.series(control.ss(control.tf(*control.pade(self.delay, pade_order))), G)

    def hysteresis_output(self, u: np.ndarray) -> np.ndarray:
        """v = H(u) per input column; u of shape (n, m)."""
        u = np.asarray(u, float).reshape(len(u), -1)
        if not self.hysteresis:
            return u.copy()
        return np.column_stack([h.apply(u[:, j]) for j, h in enumerate(self.hysteresis)])


def paper_sim_fsm() -> FSMModel:
    """The paper's simulation FSM (Sec. V-A): GL in the factor form (docs/physics.md) with its Bouc-Wen."""
    G = fsm_linear(20.0, 600 * np.pi, 0.4, 1 / 2996, [Mode(800 * np.pi, 0.2)])
    return FSMModel(G, (PAPER_SIM_BOUC_WEN,), provenance={"source": "Li et al. 2018, Sec. V-A"})


def paper_prototype_fsm(gain_factor: float = 1.0) -> FSMModel:
    """The prototype's identified FSM (Sec. VI-B) as printed, times ``gain_factor``.

    The printed gain is ambiguous (docs/physics.md, FSM): its DC gain is 0.939, which with
    the prototype PI gives a crossover inconsistent with the reported rise time;
    a factor of about 20 restores consistency. The shape is kept as printed.
    """
    tf = control.tf(np.array(PAPER_PROTOTYPE_NUM) * gain_factor, PAPER_PROTOTYPE_DEN)
    G = balance_ss(control.ss(tf))
    return FSMModel(G, (PAPER_PROTOTYPE_BOUC_WEN,),
                    provenance={"source": "Li et al. 2018, Sec. VI-B", "gain_factor": gain_factor})
