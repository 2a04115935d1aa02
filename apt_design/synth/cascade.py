"""Gimbal cascade (docs/physics.md, controllers): current, velocity and position PI loops, friction feedforward.

Designed inner loop first, each on the linear plant seen through the loops inside it:

- current loop on i/u = (J s + b) / ((Lm s + Rm)(J s + b) + kt ke) with the digital
  loop's delay (one computation sample plus the ZOH's half sample);
- velocity loop on ω/i_ref through the closed current loop;
- position loop on θ/ω_ref = (closed velocity loop)/s;

each with :func:`apt_design.synth.pi.design_pi_margin` at its crossover, the next
crossover ``separation`` times lower (default 5, at least 3). J is the axis inertia
(azimuth: at the given elevation) and b the viscous friction σ2. The simulator runs
the cascade at the control rate on the nonlinear gimbal (LuGre) with actuator limits,
back-calculation anti-windup and a LuGre friction feedforward driven by the reference rate.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import control
import numpy as np

from ..paper import RIG_FS_HZ
from ..analysis.margins import LOOP_DELAY_SAMPLES, closed_loop_bandwidth, pade_delay
from ..errors import ConfigError, check_option
from ..io.limits import check_rate
from ..models.gimbal import GimbalParams, GimbalPlant
from ..laws.lugre import LuGreFeedforward
from ..laws.pi import AntiWindupPI
from .pi import PIDesign, design_pi_margin

__all__ = ["Limits", "LoopDesign", "AxisCascade", "CascadeDesign", "design_cascade", "CascadeRun",
           "CascadeAxisController", "LuGreFeedforward", "simulate_gimbal_python", "simulate_cascade"]


@dataclass(frozen=True)
class Limits:
    """Actuator and command limits: voltage (V), current (A), rate (rad/s)."""

    voltage: float = 24.0
    current: float = 2.0
    rate: float = 2.0

    def __post_init__(self):
        for name, v in (("voltage", self.voltage), ("current", self.current), ("rate", self.rate)):
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not (math.isfinite(v) and v > 0):
                raise ConfigError(f"the {name} limit must be a positive number (a magnitude: the clamp is ±limit), "
                                  f"not {v!r}", field=f"--{name}-limit")


@dataclass(frozen=True)
class LoopDesign:
    """One loop: its PI, the crossover and phase margin asked, and what was verified."""

    name: str
    kp: float
    ki: float
    crossover_hz: float
    phase_margin_deg: float
    gain_margin_db: float
    bandwidth_hz: float
    target_crossover_hz: float
    target_phase_margin_deg: float
    warnings: tuple[str, ...] = ()


@dataclass(frozen=True)
class AxisCascade:
    axis: str
    J: float
    current: LoopDesign
    velocity: LoopDesign
    position: LoopDesign

    @property
    def loops(self) -> tuple[LoopDesign, LoopDesign, LoopDesign]:
        return self.current, self.velocity, self.position


@dataclass(frozen=True)
class CascadeDesign:
    """Both axes' cascades with the settings they were designed for."""

    axes: dict
    params: GimbalParams
    limits: Limits
    fs: float
    delay_s: float
    separation: float
    theta_el: float
    friction_ff: bool = True
    provenance: dict = field(default_factory=dict)


def _loop(name: str, d: PIDesign, target_hz: float, target_pm: float, T) -> LoopDesign:
    return LoopDesign(name, d.kp, d.ki, d.margins.crossover_hz, d.margins.phase_margin_deg,
                      d.margins.gain_margin_db, closed_loop_bandwidth(T) / (2 * math.pi), target_hz, target_pm,
                      tuple(d.details.get("warnings", ())))


def _design_axis(axis: str, params: GimbalParams, theta_el: float, f_current: float, sep: float,
                 pm: tuple[float, float, float], delay: float) -> AxisCascade:
    mot = params.motor_az if axis == "az" else params.motor_el
    fr = params.friction_az if axis == "az" else params.friction_el
    J = params.J_az(theta_el) if axis == "az" else params.IEx
    b = fr.sigma2
    # plant u -> [i, ω] in state space (states i, ω), so no ill-conditioned polynomial algebra
    P2 = control.ss([[-mot.Rm / mot.Lm, -mot.ke / mot.Lm], [mot.kt / J, -b / J]], [[1 / mot.Lm], [0.0]],
                    np.eye(2), np.zeros((2, 1)))
    P_i = P2[0, 0]
    dl = pade_delay(delay)
    f = [f_current, f_current / sep, f_current / sep ** 2]
    d_i = design_pi_margin(P_i, f[0], pm[0], delay=delay)
    Ci = control.ss(control.tf([d_i.kp, d_i.ki], [1, 0]))
    CL_i = control.feedback(control.series(Ci, dl, P2), control.ss([], [], [], [[1.0, 0.0]]))  # i_ref -> [i, ω]
    T_i, T_w_from_iref = CL_i[0, 0], CL_i[1, 0]
    d_w = design_pi_margin(T_w_from_iref, f[1], pm[1])
    Cw = control.ss(control.tf([d_w.kp, d_w.ki], [1, 0]))
    T_w = control.feedback(control.series(Cw, T_w_from_iref), 1)
    P_th = control.series(T_w, control.ss([[0.0]], [[1.0]], [[1.0]], [[0.0]]))
    d_p = design_pi_margin(P_th, f[2], pm[2])
    Cp = control.ss(control.tf([d_p.kp, d_p.ki], [1, 0]))
    T_p = control.feedback(control.series(Cp, P_th), 1)
    return AxisCascade(axis, J, _loop("current", d_i, f[0], pm[0], T_i), _loop("velocity", d_w, f[1], pm[1], T_w),
                       _loop("position", d_p, f[2], pm[2], T_p))


def design_cascade(params: GimbalParams, *, current_hz: float = 500.0, separation: float = 5.0,
                   phase_margins=(70.0, 60.0, 60.0), fs: float = RIG_FS_HZ,
                   delay_samples: float = LOOP_DELAY_SAMPLES,
                   theta_el: float = 0.0, limits: Limits = Limits(), friction_ff: bool = True) -> CascadeDesign:
    """Design the current/velocity/position cascade of both axes.

    Parameters
    ----------
    params : GimbalParams
        Gimbal model (paper's or identified).
    current_hz : float
        Current-loop crossover (Hz); the velocity and position crossovers follow at
        ``separation`` and ``separation²`` below it.
    separation : float
        Crossover ratio between nested loops (at least 3, docs/physics.md, controllers).
    phase_margins : (float, float, float)
        Targets of the current, velocity and position loops (deg).
    fs, delay_samples : float
        Control rate and the digital delay in samples (computation + ZOH half sample).
    theta_el : float
        Elevation (rad) at which the azimuth inertia is taken.

    Examples
    --------
    >>> from apt_design.models import PAPER_GIMBAL
    >>> c = design_cascade(PAPER_GIMBAL)
    >>> [round(l.crossover_hz) for l in c.axes["el"].loops]
    [500, 100, 20]
    """
    check_rate(fs)
    check_option(delay_samples, "--delay-samples", minimum=0, exclusive=False, maximum=100)
    check_option(theta_el, "--theta-el", minimum=-math.pi / 2, maximum=math.pi / 2, exclusive=False)
    check_option(separation, "--separation", maximum=1000)
    check_option(current_hz, "--current-hz", minimum=0)
    if separation < 3:
        raise ConfigError(f"separation {separation:g} is below 3 (docs/physics.md, controllers: each inner loop at least 3x faster)",
                          field="--separation")
    if current_hz <= 0 or current_hz >= fs / 4:
        raise ConfigError(f"current-loop crossover {current_hz:g} Hz must be positive and below fs/4 "
                          f"({fs / 4:g} Hz)", field="--current-hz")
    pm = _phase_margins(phase_margins)
    delay = delay_samples / fs
    axes = {ax: _design_axis(ax, params, theta_el, current_hz, separation, pm, delay)
            for ax in ("az", "el")}
    return CascadeDesign(axes, params, limits, fs, delay, separation, theta_el, friction_ff)


def _phase_margins(pm) -> tuple[float, float, float]:
    """The three loops' phase-margin targets, checked: numbers between 0 and 90°."""
    vals = list(pm) if isinstance(pm, (list, tuple)) else []
    ok = len(vals) == 3 and all(isinstance(x, (int, float)) and not isinstance(x, bool) and 0 < x < 90 for x in vals)
    if not ok:
        bad = next((f" (the {loop} loop's, --pm-{loop}: {x!r})" for loop, x in zip(("current", "velocity", "position"),
                                                                                  vals) if not 0 < x < 90), "")
        raise ConfigError(f"phase_margins must be three numbers between 0 and 90 (current, velocity, position "
                          f"loops, degrees), not {pm!r}{bad}", field="phase_margins")
    return tuple(float(x) for x in vals)


# ----------------------------------------------------------------------------- simulation

@dataclass(frozen=True)
class CascadeRun:
    """A closed-loop run of one axis: every signal at the control rate."""

    t: np.ndarray
    theta: np.ndarray
    omega: np.ndarray
    current: np.ndarray
    voltage: np.ndarray
    theta_ref: np.ndarray
    omega_ref: np.ndarray
    current_ref: np.ndarray

    def rms_error(self, start: float = 0.0) -> float:
        m = self.t >= start
        return float(np.sqrt(np.mean((self.theta_ref[m] - self.theta[m]) ** 2)))


class CascadeAxisController:
    """One axis's controller at the control rate: position → rate → current → voltage.

    ``step`` takes the position reference, the reference rate (feedforward and, with
    friction feedforward on, the LuGre model's input) and the measured angle, rate and
    current; it returns the voltage. ``velocity_mode`` skips the position loop and uses
    ``omega_ff`` as the rate reference. This is the law the C export of a cascade implements.
    """

    def __init__(self, design: "CascadeDesign", axis: str, *, antiwindup: bool = True,
                 friction_ff: bool | None = None, velocity_mode: bool = False):
        ax = design.axes[axis]
        lim = design.limits
        dt = 1.0 / design.fs
        mot = design.params.motor_az if axis == "az" else design.params.motor_el
        fr = design.params.friction_az if axis == "az" else design.params.friction_el
        self.p = AntiWindupPI(ax.position.kp, ax.position.ki, lim.rate, dt, antiwindup)
        self.w = AntiWindupPI(ax.velocity.kp, ax.velocity.ki, lim.current, dt, antiwindup)
        self.i = AntiWindupPI(ax.current.kp, ax.current.ki, lim.voltage, dt, antiwindup)
        use_ff = design.friction_ff if friction_ff is None else friction_ff
        self.ff = LuGreFeedforward(fr, mot.kt, dt) if use_ff else None
        self.velocity_mode = velocity_mode
        self.last = (0.0, 0.0)  # rate and current references of the last step

    def step(self, theta_ref: float, omega_ff: float, theta: float, omega: float, current: float) -> float:
        wr = omega_ff if self.velocity_mode else self.p.step(theta_ref - theta, ff=omega_ff)
        i_ff = self.ff.step(omega_ff) if self.ff is not None else 0.0
        ir = self.w.step(wr - omega, ff=i_ff)
        self.last = (wr, ir)
        return self.i.step(ir - current)


def simulate_cascade(design: CascadeDesign, t, theta_ref, *, axis: str = "el", friction_ff: bool | None = None,
                     antiwindup: bool = True, plant_params: GimbalParams | None = None,
                     torque_dist=None, mode: str = "position", omega_ref=None) -> CascadeRun:
    """Run one axis's cascade at the control rate on the nonlinear gimbal (the other axis at rest).

    ``mode="velocity"`` closes only the current and velocity loops on ``omega_ref``.
    Controller outputs computed at sample k are applied at k+1 (computation delay).
    """
    t = np.asarray(t, float)
    n = t.size
    dt = 1.0 / design.fs
    if n > 1 and abs((t[1] - t[0]) - dt) > 1e-9 * dt:
        raise ConfigError(f"time grid step {t[1] - t[0]:g} s is not the design's 1/fs = {dt:g} s", field="t")
    if mode not in ("position", "velocity"):
        raise ConfigError(f"mode '{mode}' is not position or velocity", field="mode")
    plant = GimbalPlant(plant_params or design.params, substeps=4)
    j = 0 if axis == "az" else 1
    ctrl = CascadeAxisController(design, axis, antiwindup=antiwindup, friction_ff=friction_ff,
                                 velocity_mode=mode == "velocity")
    theta_ref = np.zeros(n) if theta_ref is None else np.asarray(theta_ref, float)
    w_ff = np.asarray(omega_ref, float) if mode == "velocity" else np.gradient(theta_ref, dt)
    td = np.zeros((n, 2)) if torque_dist is None else np.asarray(torque_dist, float).reshape(n, 2)
    x = plant.initial_state()
    rec = {k: np.empty(n) for k in ("theta", "omega", "current", "voltage", "omega_ref", "current_ref")}
    u_apply = 0.0
    for k in range(n):
        th, w, i = x[2 + 4 * j], x[1 + 4 * j], x[4 * j]
        u_next = ctrl.step(theta_ref[k], w_ff[k], th, w, i)
        rec["theta"][k], rec["omega"][k], rec["current"][k] = th, w, i
        rec["voltage"][k] = u_apply
        rec["omega_ref"][k], rec["current_ref"][k] = ctrl.last
        uu = (u_apply, 0.0) if j == 0 else (0.0, u_apply)
        x = plant.step(x, uu, dt, td[k])
        u_apply = u_next
    return CascadeRun(t, rec["theta"], rec["omega"], rec["current"], rec["voltage"], theta_ref, rec["omega_ref"],
                      rec["current_ref"])


def simulate_gimbal_python(design, plant_params, theta_ref, w_ff, td=None, antiwindup: bool = True):
    """Both axes under their cascades, in Python (the reference the compiled kernel is tested against)."""
    n = theta_ref.shape[0]
    dt = 1.0 / design.fs
    plant = GimbalPlant(plant_params, substeps=4)
    ctrls = [CascadeAxisController(design, ax, antiwindup=antiwindup) for ax in ("az", "el")]
    td = np.zeros((n, 2)) if td is None else td
    x = plant.initial_state()
    X, V = np.empty((n, 8)), np.empty((n, 2))
    u_apply = np.zeros(2)
    for k in range(n):
        X[k], V[k] = x, u_apply
        u_next = np.array([c.step(theta_ref[k, a], w_ff[k, a], x[2 + 4 * a], x[1 + 4 * a], x[4 * a])
                           for a, c in enumerate(ctrls)])
        x = plant.step(x, u_apply, dt, td[k])
        u_apply = u_next
    return X, V
