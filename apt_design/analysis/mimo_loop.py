"""A MIMO digital loop as it runs: stability, multi-loop disk margins, loop shapes, steps and cross-coupling.

The plant is an identified discrete model at the control rate (it holds the converters' hold); the
controller runs at the same rate with one sample of computation delay. Disk margins (balanced, skew 0)
are multi-loop: every channel's gain and phase perturbed at once, independently,

    α = 1 / max_ω μ_Δ(S − I/2),  Δ diagonal complex,   GM = (1 + α/2)/(1 − α/2),  PM = 2 atan(α/2),

at the plant input (S = S_i) and at its output (S = S_o) (Seiler, Packard & Gahinet, "An introduction
to disk margins", IEEE Control Systems 2020).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import control
import numpy as np

from .mu import mu_upper

__all__ = ["MimoLoop", "mimo_loop", "multiloop_disk_margin", "step_matrix"]


@dataclass(frozen=True)
class MimoLoop:
    """Figures of one digital loop; ``f`` and the σ arrays are for the loop-shape figure."""

    stable: bool
    spectral_radius: float
    input_alpha: float
    input_gm_db: float
    input_pm_deg: float
    output_alpha: float
    output_gm_db: float
    output_pm_deg: float
    bandwidth_hz: float
    coupling_peak: float
    f: np.ndarray
    sigma_L: np.ndarray
    sigma_S: np.ndarray
    sigma_T: np.ndarray


def _delay(m: int, dt) -> control.StateSpace:
    return control.ss(np.zeros((m, m)), np.eye(m), np.eye(m), np.zeros((m, m)), dt)


def multiloop_disk_margin(S: np.ndarray) -> tuple[float, float, float]:
    """(α, GM dB, PM °) from the sensitivity's response S (nω, n, n) at one loop-breaking point."""
    n = S.shape[1]
    mu = mu_upper(S - 0.5 * np.eye(n)[None], [[1, 1]] * n)
    alpha = 1.0 / float(np.max(mu))
    gm = math.inf if alpha >= 2.0 - 1e-12 else 20 * math.log10((1 + alpha / 2) / (1 - alpha / 2))
    return alpha, gm, math.degrees(2 * math.atan(alpha / 2))


def mimo_loop(G: control.StateSpace, K: control.StateSpace, n_freq: int = 600) -> MimoLoop:
    """The loop u = K (r − y), y = G z⁻¹ u (discrete, same dt) on a log grid up to Nyquist.

    Examples
    --------
    >>> G = control.ss([[0.9]], [[0.1]], [[1.0]], [[0.0]], 1e-3)
    >>> K = control.ss([[1.0]], [[1.0]], [[0.5]], [[2.0]], 1e-3)
    >>> r = mimo_loop(G, K)
    >>> r.stable, r.input_gm_db > 3
    (True, True)
    """
    dt = float(G.dt)
    p, m = G.noutputs, G.ninputs
    Gd = control.series(_delay(m, dt), G)
    L_o = control.series(K, Gd)  # at the output: G z⁻¹ K
    cl = control.feedback(L_o, np.eye(p))
    rho = float(np.max(np.abs(np.linalg.eigvals(cl.A)))) if cl.nstates else 0.0
    f = np.logspace(np.log10(0.5), np.log10(0.499 / dt), n_freq)
    z = np.exp(2j * np.pi * f * dt)
    Gz = np.moveaxis(Gd(z), -1, 0).reshape(f.size, p, m)
    Kz = np.moveaxis(K(z), -1, 0).reshape(f.size, m, p)
    Lo = Gz @ Kz
    Li = Kz @ Gz
    So = np.linalg.inv(np.eye(p)[None] + Lo)
    Si = np.linalg.inv(np.eye(m)[None] + Li)
    To = np.eye(p)[None] - So
    # an unstable loop has no margin: the disk margin's frequency test assumes a stable nominal loop
    ai, gmi, pmi = multiloop_disk_margin(Si) if rho < 1.0 else (0.0, 0.0, 0.0)
    ao, gmo, pmo = multiloop_disk_margin(So) if rho < 1.0 else (0.0, 0.0, 0.0)
    diag = np.abs(np.einsum("fii->fi", To))
    below = np.flatnonzero(np.min(diag, axis=1) < 1 / math.sqrt(2))
    bw = float(f[below[0]]) if below.size else float("nan")
    off = np.abs(To) * (1 - np.eye(p))[None]
    coupling = float(np.max(off[f <= (bw if math.isfinite(bw) else f[-1])])) if p > 1 else 0.0
    sv = lambda X: np.linalg.svd(X, compute_uv=False)  # noqa: E731
    return MimoLoop(rho < 1.0, rho, ai, gmi, pmi, ao, gmo, pmo, bw, coupling, f, sv(Lo), sv(So), sv(To))


def step_matrix(G: control.StateSpace, K: control.StateSpace, n: int) -> np.ndarray:
    """Outputs (p, n, p) of the loop to a unit step on each reference in turn: [j] is the step on axis j."""
    dt = float(G.dt)
    p = G.noutputs
    cl = control.feedback(control.series(K, control.series(_delay(G.ninputs, dt), G)), np.eye(p))
    out = np.empty((p, n, p))
    for j in range(p):
        r = np.zeros((p, n))
        r[j] = 1.0
        out[j] = np.asarray(control.forced_response(cl, U=r).outputs).reshape(p, n).T
    return out
