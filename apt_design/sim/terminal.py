"""The whole terminal in closed loop: the gimbal carrying N two-axis FSMs on a moving, vibrating base.

Signal flow at the control rate (10 kHz), per axis (az, el):

- the base (aircraft) moves by θ_b = attitude (slow sines) + airborne vibration (band-limited
  random angle), rad;
- the gimbal is commanded to hold the cluster direction in inertial space: its reference relative
  to the base is θ_point − θ̂_b, θ̂_b the IMU's attitude estimate (θ_b low-passed, plus noise), with
  the estimate's rate as feedforward; its cascade (current/rate/position PI, LuGre feedforward)
  drives the nonlinear gimbal (LuGre friction, coupled axes);
- FSM k receives the residual its fine sensor (CCD) measures, r_k = target_k − 10⁶(θ_b + θ_g) + noise,
  and tracks it with its discrete controller and feedforward on its nonlinear plant (Bouc-Wen);
- the line of sight of target k is 10⁶(θ_b + θ_g) + Σ_j C_kj y_j (C: the coupling between the
  mirrors on their shared mount, identity plus ``coupling`` off the diagonal) and its error
  target_k − LOS_k is what is reported, in µrad and in CCD pixels (ε = 2χϑ cos δ / σ).

The FSMs' reaction on the gimbal is negligible (grams against kg·m²), so the gimbal and each FSM
axis are separate loops joined by their signals: the gimbal runs first, then all 2N FSM axes.
Every loop runs in a compiled kernel (:mod:`apt_design.sim.kernels`, :mod:`apt_design.sim.gimbal_kernel`, :mod:`apt_design.laws.path_memory`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy.signal import butter, lfilter, sosfiltfilt

from ..threads import blas_limited
from ..errors import ConfigError
from ..models.terminal import Terminal, spot_pixels
from .composite import CompositeLaw, simulate_composite
from .excitation import POINTING, SCANNING, excitation
from .closed_loop import controller_kernel_arrays, plant_kernel_arrays
from .gimbal_kernel import cascade_gain_array, gimbal_cascade, gimbal_param_array
from .kernels import fsm_loop

__all__ = ["Disturbances", "TerminalRun", "simulate_terminal", "scan_references", "pointing_references"]


@dataclass(frozen=True)
class Disturbances:
    """Base motion and sensor noise of a terminal simulation (the paper gives none: these are ours).

    Attributes
    ----------
    attitude_urad, attitude_hz : (az, el) amplitude (µrad) and frequency (Hz) of the attitude sines.
    vibration_rms_urad : RMS of the airborne vibration (base angle, each axis).
    vibration_band_hz : its band (Hz).
    imu_noise_urad : RMS noise of the IMU's attitude estimate; the estimate is the base angle
        low-passed at ``imu_bandwidth_hz``.
    ccd_noise_urad : RMS noise of each FSM's fine-sensor measurement of its residual.
    seed : random seed of the vibration and the noises.
    """

    attitude_urad: tuple[float, float] = (1000.0, 500.0)
    attitude_hz: tuple[float, float] = (0.2, 0.3)
    vibration_rms_urad: float = 1.0
    vibration_band_hz: tuple[float, float] = (10.0, 50.0)
    imu_noise_urad: float = 2.0
    imu_bandwidth_hz: float = 10.0
    ccd_noise_urad: float = 0.02
    seed: int = 0

    def quiet(self) -> "Disturbances":
        """No base motion and no noise (the FSM-alone conditions)."""
        return Disturbances((0.0, 0.0), self.attitude_hz, 0.0, self.vibration_band_hz, 0.0,
                            self.imu_bandwidth_hz, 0.0, self.seed)


@dataclass(frozen=True)
class TerminalRun:
    """Signals of one terminal run; angles in µrad unless named ``_rad``."""

    t: np.ndarray
    base_urad: np.ndarray  # (n, 2)
    gimbal_rad: np.ndarray  # (n, 2) gimbal angles relative to the base
    targets_urad: np.ndarray  # (n, N, 2)
    fsm_ref_urad: np.ndarray  # (n, N, 2)
    fsm_urad: np.ndarray  # (n, N, 2)
    los_error_urad: np.ndarray  # (n, N, 2)
    pointing_urad: np.ndarray  # (n, 2) where the gimbal was told to point, inertial
    info: dict = field(default_factory=dict)

    def rms(self, start: float = 0.0) -> np.ndarray:
        """Line-of-sight error RMS per target (µrad), both axes together: sqrt(mean(e_az² + e_el²)/2)."""
        m = self.t >= start
        e = self.los_error_urad[m]
        return np.sqrt(np.mean(e ** 2, axis=(0, 2)))

    def spot_px(self) -> np.ndarray:
        """The error as spot displacement on the CCD (pixels), (n, N, 2)."""
        return spot_pixels(self.los_error_urad * 1e-6)

    def gimbal_error_urad(self) -> np.ndarray:
        """The gimbal's pointing error in inertial space, commanded − (θ_b + θ_g), (n, 2): what the FSMs absorb."""
        return self.pointing_urad - (self.base_urad + 1e6 * self.gimbal_rad)


def _band_noise(n, fs, band, rms, rng):
    if rms <= 0 or n < 16:
        return np.zeros(n)
    lo, hi = band
    sos = butter(4, [lo, min(hi, 0.45 * fs)], btype="band", fs=fs, output="sos")
    x = sosfiltfilt(sos, rng.standard_normal(n + 2000))[1000:-1000]
    return x * (rms / np.sqrt(np.mean(x ** 2)))


def scan_references(t, n_fsm: int, amplitude: float = SCANNING["amplitude"],
                    freq=(SCANNING["freq"], 0.5)) -> np.ndarray:
    """Micro-scan references (µrad): triangles of ±``amplitude`` in both axes, one phase per FSM."""
    out = np.empty((t.size, n_fsm, 2))
    for k in range(n_fsm):
        shift = k / max(n_fsm, 1) / freq[0]
        out[:, k, 0] = excitation("triangle", t + shift, amplitude, freq=freq[0])
        out[:, k, 1] = excitation("triangle", t + shift, amplitude, freq=freq[1])
    return out


def pointing_references(t, n_fsm: int, amplitude: float = POINTING["amplitude"],
                        freq: float = POINTING["freq"]) -> np.ndarray:
    """Targets moving ``amplitude`` µrad at ``freq`` Hz (sines, one phase per target, quadrature in el)."""
    out = np.empty((t.size, n_fsm, 2))
    for k in range(n_fsm):
        ph = 2 * np.pi * k / max(n_fsm, 1)
        out[:, k, 0] = amplitude * np.sin(2 * np.pi * freq * t + ph)
        out[:, k, 1] = amplitude * np.sin(2 * np.pi * freq * t + ph + np.pi / 2)
    return out


def _gimbal_run(terminal: Terminal, cascade, targets, t, dist: Disturbances, pointing_rad, rng):
    """The base's motion (µrad), the gimbal's angles (rad) holding ``pointing_rad`` from the IMU, and that pointing."""
    n, fs = t.size, float(cascade.fs)
    dt = 1.0 / fs
    att = np.stack([dist.attitude_urad[a] * np.sin(2 * np.pi * dist.attitude_hz[a] * t) for a in (0, 1)], axis=1)
    vib = np.stack([_band_noise(n, fs, dist.vibration_band_hz, dist.vibration_rms_urad, rng) for _ in (0, 1)], axis=1)
    base = att + vib
    b, a = butter(1, dist.imu_bandwidth_hz, fs=fs)
    imu = lfilter(b, a, base, axis=0) + dist.imu_noise_urad * rng.standard_normal((n, 2))
    imu_rate = np.gradient(lfilter(b, a, base, axis=0), dt, axis=0)  # the gyro's (noise-free) rate
    point = (1e-6 * targets.mean(axis=1)) if pointing_rad is None else np.asarray(pointing_rad, float)
    theta_ref = np.ascontiguousarray(point - 1e-6 * imu)
    w_ff = np.ascontiguousarray(np.gradient(point, dt, axis=0) - 1e-6 * imu_rate)
    X, _ = gimbal_cascade(gimbal_param_array(terminal.gimbal), gimbal_param_array(cascade.params),
                          cascade_gain_array(cascade), bool(cascade.friction_ff), theta_ref, w_ff,
                          np.zeros((n, 2)), dt, 4)
    return base, X[:, [2, 6]], point


def _fsm_axes(terminal: Terminal, ctrls, refs, dt: float, inverse, k_dc) -> np.ndarray:
    """Every FSM axis's angle (µrad) tracking its reference in its own loop (the coupling acts on the outputs)."""
    n = refs.shape[0]
    y = np.empty_like(refs)
    plants = {}  # identical axis models are discretised once
    for k in range(terminal.n_fsm):
        if isinstance(ctrls[k], CompositeLaw):  # the whole law: its own shaping, feedforward and limits
            for ax in (0, 1):
                y[:, k, ax] = simulate_composite(terminal.fsm_axes[k][ax], ctrls[k], np.arange(n) * dt,
                                                 refs[:, k, ax]).y
            continue
        Ak, Bk, Ck, Dk = controller_kernel_arrays(ctrls[k])
        for ax in (0, 1):
            model = terminal.fsm_axes[k][ax]
            if id(model) not in plants:
                plants[id(model)] = plant_kernel_arrays(model, dt)
            A, B, C, D, bwa = plants[id(model)]
            r = np.ascontiguousarray(refs[:, k, ax])
            ff = inverse.run(r / k_dc) if inverse is not None else np.zeros(n)
            y[:, k, ax], _ = fsm_loop(A, B, C, D, Ak, Bk, Ck, Dk, bwa, r, np.ascontiguousarray(ff))
    return y


@blas_limited
def simulate_terminal(terminal: Terminal, cascade, fsm_controller, targets_urad, *, t=None,
                      disturbances: Disturbances = Disturbances(), inverse=None, k_dc: float | None = None,
                      pointing_rad=None) -> TerminalRun:
    """Run the whole terminal (module docstring) and return every signal.

    Parameters
    ----------
    terminal : Terminal
        The true plants: gimbal parameters, the FSMs' models (per FSM, per axis) and the coupling.
    cascade : apt_design.synth.cascade.CascadeDesign
        The gimbal's controller (its ``params`` are the controller's model, for the LuGre feedforward).
    fsm_controller : apt_design.export.DiscreteController, CompositeLaw, or a sequence of them
        The FSM feedback at the control rate (one for all axes, or one per FSM), or a whole composite law
        (:class:`apt_design.sim.composite.CompositeLaw`, which brings its own feedforward: no ``inverse``).
    targets_urad : array (n, N, 2)
        Desired line of sight per target (µrad), e.g. :func:`scan_references`.
    t : array (n,), optional
        Sample times; default n samples at the cascade's rate.
    disturbances : Disturbances
    inverse : InverseHysteresis, optional
        LS-SVM feedforward: each FSM axis adds inverse(r/k_dc) to its controller's output.
    k_dc : float
        DC gain of the FSM model the feedforward was trained through (µrad per hysteresis volt).
    pointing_rad : array (n, 2), optional
        Where the gimbal points in inertial space (default: the targets' mean).

    Returns
    -------
    TerminalRun

    Examples
    --------
    >>> import control
    >>> from apt_design.export import discretize
    >>> from apt_design.synth.cascade import design_cascade
    >>> term = Terminal.paper(n_fsm=2, coupling=0.001)
    >>> kd = discretize(control.ss(control.tf([0.0052, 23.0], [1, 0])), 10_000.0)
    >>> t = np.arange(5000) * 1e-4
    >>> run = simulate_terminal(term, design_cascade(term.gimbal), kd, scan_references(t, 2), t=t)
    >>> run.los_error_urad.shape, bool(np.all(run.rms(0.2) < 20.0))
    ((5000, 2, 2), True)
    """
    targets = np.asarray(targets_urad, float)
    if targets.ndim != 3 or targets.shape[1] != terminal.n_fsm or targets.shape[2] != 2:
        raise ConfigError(f"targets must be (n, {terminal.n_fsm}, 2) µrad, got {targets.shape}", field="targets")
    n = targets.shape[0]
    fs = float(cascade.fs)
    dt = 1.0 / fs
    t = np.arange(n) * dt if t is None else np.asarray(t, float)
    if t.size != n:
        raise ConfigError(f"t has {t.size} samples, the targets {n}", field="t")
    ctrls = list(fsm_controller) if isinstance(fsm_controller, (list, tuple)) else [fsm_controller] * terminal.n_fsm
    for c in ctrls:
        if abs(c.dt - dt) > 1e-12 * dt:
            raise ConfigError(f"FSM controller runs at {1 / c.dt:g} Hz, the gimbal at {fs:g} Hz", field="fs")
    if inverse is not None and any(isinstance(c, CompositeLaw) for c in ctrls):
        raise ConfigError("a composite law carries its own feedforward; give no inverse", field="inverse")
    if inverse is not None and not k_dc:
        raise ConfigError("the feedforward needs k_dc, the model's DC gain", field="k_dc")
    dist = disturbances
    rng = np.random.default_rng(dist.seed)
    base, gimbal, point = _gimbal_run(terminal, cascade, targets, t, dist, pointing_rad, rng)
    pointing_urad = base + 1e6 * gimbal
    refs = targets - pointing_urad[:, None, :] + dist.ccd_noise_urad * rng.standard_normal(targets.shape)
    y = _fsm_axes(terminal, ctrls, refs, dt, inverse, k_dc)
    los = pointing_urad[:, None, :] + np.einsum("kj,nja->nka", terminal.coupling_matrix, y)
    return TerminalRun(t, base, gimbal, targets, refs, y, targets - los, 1e6 * point,
                       {"coupling": terminal.coupling_matrix.tolist(), "disturbances": dist.__dict__.copy(),
                        "feedforward": inverse is not None})
