"""Discretisation and realisation of controllers for firmware (state space in, sos/SS out).

Methods: Tustin with prewarping (default; at the loop crossover when the controller
file states one), zero-order hold, matched pole-zero. SISO controllers are realised
as second-order sections (scipy's row layout b0 b1 b2 1 a1 a2); MIMO, or on request,
as a diagonally scaled state space. The coefficient sensitivity is checked at the
target precision: quantise, recompute the poles, and refuse when one leaves the
unit circle or moves by more than ``pole_tol``.
"""

from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import control
import numpy as np
import scipy.linalg
import scipy.signal

from ..analysis.norms import freq_response
from ..errors import ConfigError
from ..models.fsm import balance_ss

__all__ = ["PREWARP_BOUND", "automatic_prewarp", "discretize_as_exported", "DiscreteController", "discretize", "METHODS", "sos_poles", "quantize", "check_sensitivity",
           "SensitivityReport", "discrete_frequency_error", "ops_per_sample"]

METHODS = ("tustin", "zoh", "matched")


@dataclass(frozen=True)
class DiscreteController:
    """A discrete controller: state space at ``dt`` and, for SISO, its second-order sections."""

    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    dt: float
    method: str
    prewarp_hz: float | None
    sos: np.ndarray | None = None
    info: dict = field(default_factory=dict)

    @property
    def siso(self) -> bool:
        return self.Bd.shape[1] == 1 and self.Cd.shape[0] == 1

    @property
    def ss(self) -> control.StateSpace:
        return control.ss(self.Ad, self.Bd, self.Cd, self.Dd, self.dt)

    def simulate(self, e: np.ndarray) -> np.ndarray:
        """Response to the input sequence ``e`` (n,) or (n, m) from zero state, by the state space."""
        e = np.asarray(e, float).reshape(len(e), -1)
        x = np.zeros(self.Ad.shape[0])
        out = np.empty((e.shape[0], self.Cd.shape[0]))
        for k in range(e.shape[0]):
            out[k] = self.Cd @ x + self.Dd @ e[k]
            x = self.Ad @ x + self.Bd @ e[k]
        return out


def _tustin(K: control.StateSpace, dt: float, prewarp_hz: float | None) -> control.StateSpace:
    if prewarp_hz:
        w0 = 2 * math.pi * prewarp_hz
        if not (0 < w0 * dt / 2 < math.pi / 2):
            raise ConfigError(f"prewarp frequency {prewarp_hz:g} Hz must lie below Nyquist", field="--prewarp-hz")
        dt_eff = 2 * math.tan(w0 * dt / 2) / w0  # s = (ω0 / tan(ω0 T/2))·(z − 1)/(z + 1)
    else:
        dt_eff = dt
    A, B, C, D, _ = scipy.signal.cont2discrete((K.A, K.B, K.C, K.D), dt_eff, method="bilinear")
    return control.ss(A, B, C, D, dt)


def _matched(K: control.StateSpace, dt: float, match_hz: float | None) -> control.StateSpace:
    if K.ninputs != 1 or K.noutputs != 1:
        raise ConfigError("matched pole-zero is for SISO controllers; use tustin or zoh", field="--method")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
        z, p, k = scipy.signal.ss2zpk(K.A, K.B, K.C, K.D)
    zd = list(np.exp(z * dt))
    pd = np.exp(p * dt)
    zd += [-1.0] * (len(pd) - len(zd) - 1) if len(pd) > len(zd) else []  # zeros at ∞ to Nyquist, keep one delay-free
    zd = np.array(zd, complex)
    wm = 2 * math.pi * (match_hz if match_hz else 0.01 / dt)
    gc = complex(K(1j * wm))
    zm = np.exp(1j * wm * dt)
    gd = np.prod(zm - zd) / np.prod(zm - pd) if len(pd) else 1.0
    k_zpk = abs(gc) / abs(gd)
    A, B, C, D = scipy.signal.zpk2ss(zd, pd, k_zpk)
    return control.ss(np.real(A), np.real(B), np.real(C), np.real(D), dt)


def discretize(K: control.StateSpace, fs: float, method: str = "tustin", prewarp_hz: float | None = None,
               realization: str | None = None) -> DiscreteController:
    """Discretise the continuous controller ``K`` at ``fs`` Hz.

    Parameters
    ----------
    K : control.StateSpace
        Continuous controller, u = K e.
    fs : float
        Sample rate (Hz).
    method : {"tustin", "zoh", "matched"}
    prewarp_hz : float, optional
        Tustin prewarping frequency (or, for ``matched``, the frequency whose gain is matched).
    realization : {"sos", "ss"}, optional
        Default: ``sos`` for SISO, ``ss`` otherwise.

    Examples
    --------
    >>> K = control.ss(control.tf([0.0052, 23.0], [1.0, 0.0]))
    >>> kd = discretize(K, 10_000.0)
    >>> kd.sos.shape, round(float(kd.sos[0, 0]), 6)   # b0 = kp + ki·T/2
    ((1, 6), 0.00635)
    """
    if fs <= 0:
        raise ConfigError("fs must be positive", field="--fs")
    if method not in METHODS:
        raise ConfigError(f"unknown method '{method}' (choose from {', '.join(METHODS)})", field="--method")
    K = control.ss(K)
    dt = 1.0 / fs
    if K.nstates == 0:
        Kd = control.ss([], [], [], K.D, dt)
    elif method == "tustin":
        Kd = _tustin(K, dt, prewarp_hz)
    elif method == "zoh":
        Kd = control.c2d(K, dt, "zoh")
    else:
        Kd = _matched(K, dt, prewarp_hz)
    siso = K.ninputs == 1 and K.noutputs == 1
    real = realization or ("sos" if siso else "ss")
    if real not in ("sos", "ss"):
        raise ConfigError(f"unknown realization '{real}' (sos or ss)", field="--realization")
    if real == "sos" and not siso:
        raise ConfigError("second-order sections need a SISO controller; use --realization ss", field="--realization")
    if Kd.nstates:
        Kd = balance_ss(Kd)
    A, B, C, D = (np.asarray(x, float) for x in (Kd.A, Kd.B, Kd.C, Kd.D))
    sos = None
    if real == "sos":
        if A.shape[0] == 0:
            sos = np.array([[float(D[0, 0]), 0.0, 0.0, 1.0, 0.0, 0.0]])
        else:
            with warnings.catch_warnings():  # leading zero numerator coefficients are expected here
                warnings.simplefilter("ignore", scipy.signal.BadCoefficients)
                z, p, k = scipy.signal.ss2zpk(A, B, C, D)
            sos = _sos_with_exact_integrators(z[np.isfinite(z)], p, float(np.real(k)))
    return DiscreteController(A, B, C, D, dt, method, prewarp_hz, sos, {"realization": real})


def _sos_with_exact_integrators(z, p, k) -> np.ndarray:
    """zpk2sos, but poles at z = 1 get first-order sections [b0 b1 0 1 −1 0] of their own.

    Paired in a biquad, an integrator pole becomes the root of a1, a2 rounded to the target
    precision and can leave the unit circle (seen at float: |z| = 1 + 1.9e-7); alone, its
    coefficient −1 is exact at any precision.
    """
    integ = np.abs(p - 1.0) < 1e-8
    if not integ.any():
        return scipy.signal.zpk2sos(z, p, k, pairing="nearest")
    p_rest = p[~integ]
    z_rest = list(z)
    sections = []
    for _ in range(int(integ.sum())):
        n_after = len(p_rest) + (int(integ.sum()) - len(sections) - 1)
        if len(z_rest) <= n_after:
            sections.append([1.0, 0.0, 0.0, 1.0, -1.0, 0.0])  # the zero at the origin sos padding adds anyway
            continue
        real = [zz for zz in z_rest if abs(np.imag(zz)) < 1e-12]
        if not real:
            return scipy.signal.zpk2sos(z, p, k, pairing="nearest")
        z0 = min(real, key=lambda zz: abs(zz - 1.0))
        z_rest.remove(z0)
        sections.append([1.0, -float(np.real(z0)), 0.0, 1.0, -1.0, 0.0])
    sections = np.array(sections)
    if not len(p_rest):  # integrators only (a PI): the gain goes into the first section
        sections[0, :3] *= k
        return sections
    rest = scipy.signal.zpk2sos(np.array(z_rest, complex), p_rest, k, pairing="nearest")
    return np.vstack([rest, sections])


def sos_poles(sos: np.ndarray) -> np.ndarray:
    """All poles of a second-order-section cascade."""
    return np.concatenate([np.roots(row[3:]) if row[5] != 0 or row[4] != 0 else np.array([])
                           for row in np.atleast_2d(sos)])


def quantize(x, precision: str):
    return np.asarray(x, np.float32).astype(float) if precision == "float" else np.asarray(x, float)


@dataclass(frozen=True)
class SensitivityReport:
    """Largest pole displacement after quantising the coefficients, and the largest pole radius."""

    precision: str
    max_pole_shift: float
    max_radius_quantized: float
    ok: bool
    reason: str = ""


def check_sensitivity(kd: DiscreteController, precision: str, pole_tol: float = 1e-3) -> SensitivityReport:
    """Quantise the realised coefficients to ``precision`` and compare the poles.

    A pole that reaches |z| ≥ 1 (when the unquantised one was inside) or moves by more
    than ``pole_tol`` (relative to its distance from the unit circle plus 1e-3) fails.
    Integrator poles at z = 1 stay there exactly in both realisations.
    """
    if kd.sos is not None:
        p0 = sos_poles(kd.sos)
        pq = sos_poles(quantize(kd.sos, precision))
    else:
        p0 = np.linalg.eigvals(kd.Ad) if kd.Ad.size else np.array([])
        pq = np.linalg.eigvals(quantize(kd.Ad, precision)) if kd.Ad.size else np.array([])
    if p0.size == 0:
        return SensitivityReport(precision, 0.0, 0.0, True)
    # match each exact pole to its nearest quantised one
    shifts = np.array([np.min(np.abs(pq - p)) for p in p0])
    rq = float(np.max(np.abs(pq)))
    scale = np.maximum(1.0 - np.abs(p0), 0.0) + 1e-3
    worst = float(np.max(shifts / scale))
    r0 = float(np.max(np.abs(p0)))
    if rq >= 1.0 + 1e-12 and r0 < 1.0 + 1e-12:
        return SensitivityReport(precision, float(shifts.max()), rq, False,
                                 f"a pole moves outside the unit circle (|z| = {rq:.9f}) at {precision} precision")
    if worst > pole_tol:
        return SensitivityReport(precision, float(shifts.max()), rq, False,
                                 f"a pole moves by {shifts.max():.3g} ({worst:.3g} of its distance to the unit "
                                 f"circle) at {precision} precision")
    return SensitivityReport(precision, float(shifts.max()), rq, True)


def _circle_response(sys: control.StateSpace, z: np.ndarray) -> np.ndarray:
    """Kd(z) (nz, p, m) by LU solves on the balanced realization with one refinement step (as
    :class:`~apt_design.analysis.norms.ResponseEvaluator` on the imaginary axis)."""
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    if not A.size:
        return np.broadcast_to(D.astype(complex), (z.size,) + D.shape).copy()
    _, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    A, B, C = A * (1 / sc)[:, None] * sc[None, :], B / sc[:, None], C * sc[None, :]
    M = z[:, None, None] * np.eye(A.shape[0])[None] - A[None]
    Bc = np.broadcast_to(B.astype(complex), (z.size,) + B.shape)
    X = np.linalg.solve(M, Bc)
    X = X + np.linalg.solve(M, Bc - M @ X)
    return C[None] @ X + D[None]


def discrete_frequency_error(K: control.StateSpace, kd: DiscreteController, f_max_hz: float, n: int = 400) -> float:
    """Largest relative error |Kd(e^{jωT}) − K(jω)| / |K(jω)| for f up to ``f_max_hz`` (from 0.1 Hz).

    Both responses are evaluated on balanced realizations by refined LU solves
    (:func:`~apt_design.analysis.norms.freq_response`): the continuous image of a controller designed in
    discrete time has poles up to 10¹¹ rad/s (the bilinear pre-images of poles near z = −1), where an
    orthogonal-reduction evaluation (python-control's) errs by percents.
    """
    f = np.logspace(-1, np.log10(f_max_hz), n)
    w = 2 * np.pi * f
    gc = freq_response(K, w)
    gd = _circle_response(kd.ss, np.exp(1j * w * kd.dt))
    num = np.linalg.norm(gd - gc, 2, axis=(1, 2))
    return float(np.max(num / np.maximum(np.linalg.norm(gc, 2, axis=(1, 2)), 1e-300)))


def ops_per_sample(kd: DiscreteController) -> dict:
    """Multiplies and adds per call of the exported step function."""
    if kd.sos is not None:
        ns = kd.sos.shape[0]
        return {"mul": 5 * ns, "add": 4 * ns, "form": f"{ns} biquads, transposed direct form II"}
    n, m, p = kd.Ad.shape[0], kd.Bd.shape[1], kd.Cd.shape[0]
    mul = n * n + n * m + p * n + p * m
    return {"mul": mul, "add": mul - n - p, "form": f"state space n={n}, {m} in, {p} out"}


PREWARP_BOUND = 0.02
"""The discrete controller's largest relative error against the continuous one below fs/50."""


def automatic_prewarp(K, fs: float, start_hz: float | None = None, realization=None) -> float:
    """The Tustin prewarp every command uses (``apt-export``, ``apt-synth``'s digital loop, the composite law).

    The design's crossover ``start_hz`` when its discrete response stays within :data:`PREWARP_BOUND` below
    fs/50; else, among 12 frequencies from 10 Hz to fs/4, of those within the bound the one closest to the
    continuous response up to fs/10, and if none is, the one closest below fs/50.

    Examples
    --------
    >>> K = control.ss(control.tf([1.0, 300.0], [1.0, 3000.0]))
    >>> automatic_prewarp(K, 10_000.0, 150.0)
    150.0
    """
    if start_hz and 0 < start_hz < 0.5 * fs:
        kd = discretize(K, fs, "tustin", start_hz, realization)
        if discrete_frequency_error(K, kd, 0.02 * fs) <= PREWARP_BOUND:
            return float(start_hz)
    cands = ([start_hz] if start_hz and 0 < start_hz < 0.5 * fs else []) + list(np.geomspace(10.0, 0.25 * fs, 12))
    scored = []
    for f in cands:
        kd = discretize(K, fs, "tustin", f, realization)
        scored.append((discrete_frequency_error(K, kd, 0.02 * fs), discrete_frequency_error(K, kd, 0.1 * fs), f))
    ok = [c for c in scored if c[0] <= PREWARP_BOUND]
    return float(min(ok, key=lambda c: c[1])[2] if ok else min(scored)[2])


def discretize_as_exported(K, fs: float, is_pi: bool, crossover_hz: float | None = None) -> DiscreteController:
    """``K`` by Tustin at ``fs`` as ``apt-export`` writes it: no prewarp for a PI (its form is the Tustin integral),
    else :func:`automatic_prewarp` from the design's crossover. Every simulation of an exported controller uses it.

    Examples
    --------
    >>> K = control.ss(control.tf([1.0, 300.0], [1.0, 3000.0]))
    >>> round(discretize_as_exported(K, 10_000.0, False, 150.0).dt, 6)
    0.0001
    """
    return discretize(K, fs, "tustin", None if is_pi else automatic_prewarp(K, fs, crossover_hz))
