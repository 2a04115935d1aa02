"""A robust MIMO pointing controller for an identified p×p mirror: μ-synthesis at the control rate.

The plant is the identified discrete model at its reference level, one sample of computation delay
in series with each input (the identified model already holds the converters' hold). Its bilinear
image is the continuous problem (the map is exact for norms and μ, and the delay's image is a
first-order all-pass), reduced by balanced singular perturbation (the static gain kept) for the
synthesis, with a first-order roll-off far above the bandwidth so that it is strictly proper. The generalized plant is
the standard robust-performance one:

    z_Δ = W_I u,   e = r − G_red (u + w_Δ),   z_p = W_p e,   z_u = W_u u,   measurement e,

with one scalar complex uncertainty per actuator (the stacks' hysteresis acts actuator by actuator)
of weight W_I covering the relative difference between the reduced model and the identified model
at every level (``σ̄(G_red⁻¹(G_ℓ − G_red))``), and the performance block [p, 2p]. The controller
maps back to the control rate by the inverse bilinear map.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import control
import numpy as np

from ..errors import SynthesisError
from ..models.bilinear import to_continuous, to_discrete
from ..progress import reporter
from .dk import dk_iteration
from .fleet import covering_weight

__all__ = ["MimoWeights", "MimoDesign", "input_uncertainty", "with_computation_delay", "mimo_generalized_plant", "design_mimo_mu"]


@dataclass(frozen=True)
class MimoWeights:
    """Diagonal weights: W_p = (s/M + ω_b)/(s + ω_b A)·ω_h²/(s + ω_h)², ω_b = 2π·bandwidth_hz, ω_h = 2π·rolloff_hz;
    W_u = effort; W_I.

    W_p's double roll-off above the band keeps the robust-performance problem from asking for disturbance
    rejection at the lightly damped, badly conditioned resonances (where input uncertainty is amplified
    by the plant's condition number); the loop's margins there are checked separately.
    """

    bandwidth_hz: float
    peak_sensitivity: float
    low_frequency_error: float
    effort: float
    W_I: control.TransferFunction
    rolloff_hz: float


@dataclass(frozen=True)
class MimoDesign:
    """The controller at the control rate (``K``, discrete) and its continuous image, μ and the weights."""

    K: control.StateSpace
    K_continuous: control.StateSpace
    mu: float
    weights: MimoWeights
    design_states: int
    info: dict = field(default_factory=dict)
    omega: np.ndarray = field(default_factory=lambda: np.zeros(0))
    uncertainty: np.ndarray = field(default_factory=lambda: np.zeros(0))
    """The grid (rad/s, bilinear domain) and the relative spread W_I was fitted to cover."""


def with_computation_delay(Gd: control.StateSpace) -> control.StateSpace:
    """G_d in series with one sample of delay on each input."""
    m = Gd.ninputs
    Z = control.ss(np.zeros((m, m)), np.eye(m), np.eye(m), np.zeros((m, m)), Gd.dt)
    return control.series(Z, Gd)


def input_uncertainty(G_red: control.StateSpace, plants: Sequence[control.StateSpace], omega, cap: float = 1.5):
    """max over ``plants`` of σ̄(G_red⁻¹(G − G_red)) at each ω (continuous systems), capped at ``cap``."""
    Gr = np.moveaxis(G_red(1j * omega), -1, 0)
    out = np.zeros(omega.size)
    for P in plants:
        Gp = np.moveaxis(P(1j * omega), -1, 0)
        rel = np.linalg.solve(Gr, Gp - Gr)
        out = np.maximum(out, np.linalg.norm(rel, 2, axis=(1, 2)))
    return np.minimum(out, cap)


def _diag_tf(tf: control.TransferFunction, n: int) -> control.StateSpace:
    s = control.ss(tf)
    return control.append(*([s] * n))


def mimo_generalized_plant(G: control.StateSpace, W: MimoWeights) -> control.StateSpace:
    """Inputs [w_Δ (m), r (p), u (m)], outputs [z_Δ (m), z_p (p), z_u (m), e (p)] (module docstring)."""
    p, m = G.noutputs, G.ninputs
    wb = 2 * np.pi * W.bandwidth_hz
    wh = 2 * np.pi * W.rolloff_hz
    Wp_tf = (control.tf([1 / W.peak_sensitivity, wb], [1.0, wb * W.low_frequency_error])
             * control.tf([wh ** 2], [1.0, 2 * wh, wh ** 2]))
    Wp = _diag_tf(Wp_tf, p)
    WI = _diag_tf(W.W_I, m)
    A, B, C, D = (np.asarray(x, float) for x in (G.A, G.B, G.C, G.D))
    n, npw, ni = A.shape[0], Wp.nstates, WI.nstates
    N = n + npw + ni
    Z = np.zeros
    # states [x_G, x_p, x_I]; e = r − C x_G − D (w + u)
    Ae = np.block([[A, Z((n, npw)), Z((n, ni))],
                   [-Wp.B @ C, Wp.A, Z((npw, ni))],
                   [Z((ni, n)), Z((ni, npw)), WI.A]])
    Be = np.block([[B, Z((n, p)), B],
                   [-Wp.B @ D, Wp.B, -Wp.B @ D],
                   [Z((ni, m)), Z((ni, p)), WI.B]])
    Ce = np.block([[Z((m, n)), Z((m, npw)), WI.C],
                   [-Wp.D @ C, Wp.C, Z((p, ni))],
                   [Z((m, N))],
                   [-C, Z((p, npw)), Z((p, ni))]])
    De = np.block([[Z((m, m)), Z((m, p)), WI.D],
                   [-Wp.D @ D, Wp.D, -Wp.D @ D],
                   [Z((m, m)), Z((m, p)), W.effort * np.eye(m)],
                   [-D, np.eye(p), -D]])
    return control.ss(Ae, Be, Ce, De)


def design_mimo_mu(G_nominal: control.StateSpace, G_levels: Sequence[control.StateSpace], *, bandwidth_hz: float,
                   peak_sensitivity: float = 2.0, low_frequency_error: float = 1e-4, effort: float = 0.05,
                   rolloff: float = 5.0, order: int = 30, max_iter: int = 4, max_d_order: int = 4,
                   progress: Callable[[str], None] | None = None) -> MimoDesign:
    """μ-synthesis of a p×p controller for the discrete identified plant ``G_nominal`` (module docstring).

    ``G_levels`` are the identified models at the other levels (discrete, same rate): the uncertainty
    weight covers them and the reduction error. ``order`` is the design model's order.

    Examples
    --------
    See ``recipes/cubespec.yaml`` (the CubeSpec FSM, 3×3).
    """
    say = reporter(progress)
    if not G_nominal.isdtime(strict=True):
        raise SynthesisError("design_mimo_mu takes the identified discrete-time model")
    dt = float(G_nominal.dt)
    Gc = to_continuous(with_computation_delay(G_nominal))
    order = min(order, Gc.nstates)
    G_red = control.balred(Gc, order, method="matchdc") if order < Gc.nstates else Gc
    # a strictly proper design model (the Riccati route needs D22 = 0 to be well posed here): a first-order
    # roll-off at 5·(2/dt), whose image is 2.8 kHz at 6.4 kHz and which costs 0.6° at 100 Hz
    roll = _diag_tf(control.tf([1.0], [dt / 10, 1.0]), G_red.ninputs)
    G_red = control.series(roll, G_red)
    nyq = np.pi / dt
    omega = np.logspace(np.log10(2 * np.pi * 1.0), np.log10(2 / dt * np.tan(0.49 * np.pi)), 400)
    target = input_uncertainty(G_red, [Gc] + [to_continuous(with_computation_delay(G)) for G in G_levels], omega)
    W_I = covering_weight(omega, np.maximum(target, 0.02))
    W = MimoWeights(bandwidth_hz, peak_sensitivity, low_frequency_error, effort, W_I, rolloff * bandwidth_hz)
    P = mimo_generalized_plant(G_red, W)
    p, m = G_nominal.noutputs, G_nominal.ninputs
    blocks = [[1, 1]] * m + [[p, p + m]]
    say(f"μ-synthesis on a {G_red.nstates}-state design model ({P.nstates}-state generalized plant), "
        f"bandwidth {bandwidth_hz:g} Hz")
    dk = dk_iteration(P, p, m, blocks, max_iter=max_iter, max_d_order=max_d_order, progress=progress,
                      coarse_k=True)
    Kc = dk.K
    Kd = to_discrete(Kc, dt)
    info = {"mu_history": list(dk.history), "uncertainty_peak": float(target.max()),
            "uncertainty_at_bandwidth": float(np.interp(2 * np.pi * bandwidth_hz, omega, target)),
            "nyquist_rad_s": nyq,
            "W_I": {"num": np.ravel(W_I.num[0][0]).tolist(), "den": np.ravel(W_I.den[0][0]).tolist()}}
    return MimoDesign(Kd, Kc, float(dk.mu_peak), W, int(G_red.nstates), info, omega, target)
