"""PI design: to a phase margin at a crossover, by relay-feedback Ziegler–Nichols, or by SIMC.

All designs take the loop plant as a python-control LTI (for the FSM: d·GL, the
linear part times the hysteresis's nominal slope, SPEC 2.2) plus an optional
pure delay (the sampling and computation delay of a digital loop), and return a
:class:`PIDesign` whose figures are recomputed independently from the closed loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import control
import numpy as np
from scipy.optimize import least_squares

from ..analysis.margins import DiskMargin, Margins, closed_loop_bandwidth, disk_margin, loop_margins, pade_delay
from ..errors import ConfigError
from ..laws.pi import pi_controller

__all__ = ["PIDesign", "design_pi_margin", "relay_experiment", "design_pi_relay_zn", "fopdt_fit",
           "design_pi_simc", "verify_pi", "RelayResult", "FOPDT"]


@dataclass(frozen=True)
class PIDesign:
    """u = kp·e + ki·∫e and the verified figures of the loop it closes.

    ``margins`` come from :func:`apt_design.analysis.loop_margins` on the loop with
    the delay; ``stable`` from the closed-loop poles (delay by a 6th-order Padé).
    """

    kp: float
    ki: float
    method: str
    margins: Margins
    disk_margin: DiskMargin
    bandwidth_hz: float
    stable: bool
    details: dict = field(default_factory=dict)

    @property
    def K(self) -> control.StateSpace:
        return pi_controller(self.kp, self.ki)


def _freq(G, w, delay: float) -> complex:
    return complex(G(1j * w)) * np.exp(-1j * w * delay)


GM_WARN_DB = 3.0


def verify_pi(G, kp: float, ki: float, delay: float = 0.0, method: str = "given",
              details: dict | None = None) -> PIDesign:
    """Recompute margins, disk margin, bandwidth and closed-loop stability of PI on G.

    A gain margin under 3 dB or an unstable loop is recorded in ``details["warnings"]``.
    """
    K = pi_controller(kp, ki)
    Ld = control.series(control.ss(K), control.ss(G), pade_delay(delay))  # state space: no TF algebra
    m = loop_margins(Ld)
    T = control.feedback(Ld, 1)
    stable = bool(np.all(np.real(control.poles(T)) < 0))
    info = dict(details or {})
    warn = []
    if not stable:
        warn.append("closed loop unstable")
    elif m.gain_margin_db < GM_WARN_DB:
        warn.append(f"gain margin only {m.gain_margin_db:.2f} dB at {m.w_phase_crossover / (2 * np.pi):.0f} Hz: "
                    "fragile against gain changes (hysteresis slope, temperature)")
    info["warnings"] = warn
    info["delay_s"] = delay
    return PIDesign(float(kp), float(ki), method, m, disk_margin(Ld), closed_loop_bandwidth(T) / (2 * np.pi),
                    stable, info)


def design_pi_margin(G, crossover_hz: float, phase_margin_deg: float, delay: float = 0.0) -> PIDesign:
    """The PI that puts the gain crossover at ``crossover_hz`` with ``phase_margin_deg``.

    At ωc the PI must supply the phase φ = −180° + PM − ∠G(jωc); a PI's phase lies
    in (−90°, 0°), so outside that interval no PI can, and this raises with the
    reason. Then |PI(jωc)| = 1/|G(jωc)| fixes kp = |PI| cos φ and ki = −ωc |PI| sin φ.

    Raises
    ------
    ConfigError
        When no PI meets the targets, or the resulting loop is unstable or crosses
        over elsewhere (a resonance above 0 dB).

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> fsm = paper_sim_fsm()
    >>> G = fsm.hysteresis[0].d * fsm.linear           # d·GL, SPEC 2.2
    >>> d = design_pi_margin(G, 80.0, 60.0, delay=1.5e-4)  # 10 kHz: 1 sample + ZOH half sample
    >>> round(d.margins.phase_margin_deg, 1), round(d.margins.crossover_hz, 1), d.stable
    (60.0, 80.0, True)
    """
    if crossover_hz <= 0 or not (0 < phase_margin_deg < 180):
        raise ConfigError("crossover must be positive and the phase margin in (0, 180) degrees",
                          field="--phase-margin")
    wc = 2 * np.pi * crossover_hz
    g = _freq(G, wc, delay)
    # phase of G continued from low frequency (unwrapped), so "−180°" means the first crossing
    w = np.logspace(np.log10(wc) - 4, np.log10(wc), 2000)
    ph = np.unwrap(np.angle(np.asarray(G(1j * w)).ravel() * np.exp(-1j * w * delay)))
    phase_g = np.degrees(ph[-1])
    phi = -180.0 + phase_margin_deg - phase_g
    if not (-90.0 < phi < 0.0):
        need = "lead (phase above 0°)" if phi >= 0 else "more than 90° of lag"
        raise ConfigError(
            f"no PI can give {phase_margin_deg:g}° of phase margin at {crossover_hz:g} Hz: the plant's phase "
            f"there is {phase_g:.1f}°, so the controller would need {phi:.1f}° ({need}); "
            f"choose a lower crossover or a smaller margin, or use a lead/H-infinity design",
            field="--crossover-hz")
    mag = 1.0 / abs(g)
    kp = mag * np.cos(np.radians(phi))
    ki = -wc * mag * np.sin(np.radians(phi))
    d = verify_pi(G, kp, ki, delay, "target", {"target_crossover_hz": crossover_hz,
                                               "target_phase_margin_deg": phase_margin_deg})
    if not d.stable:
        raise ConfigError(f"the PI for {phase_margin_deg:g}° at {crossover_hz:g} Hz gives an unstable closed loop "
                          "(another gain crossover, e.g. at a resonance); lower the crossover", field="--crossover-hz")
    if abs(d.margins.crossover_hz - crossover_hz) > 0.01 * crossover_hz:
        raise ConfigError(f"the loop crosses 0 dB again at {d.margins.crossover_hz:.4g} Hz (a resonance), so the "
                          f"requested crossover is not the one that sets the margin; lower the crossover",
                          field="--crossover-hz")
    return d


@dataclass(frozen=True)
class RelayResult:
    """A relay-feedback limit cycle: relay amplitude h, oscillation amplitude a, period Pu; Ku = 4h/(πa)."""

    relay: float
    amplitude: float
    period: float

    @property
    def Ku(self) -> float:
        return 4 * self.relay / (np.pi * self.amplitude)


def relay_experiment(G, relay: float = 1.0, delay: float = 0.0, fs: float = 100_000.0,
                     cycles: int = 30) -> RelayResult:
    """Simulate Åström–Hägglund relay feedback on G and measure the limit cycle.

    The loop is simulated in discrete time at ``fs`` (exact ZOH) with the relay
    switching on the sign of the error; amplitude and period are averaged over the
    last cycles.
    """
    G = control.ss(G)
    # estimate the oscillation frequency from the phase crossover to size the run
    m = loop_margins(control.series(control.ss(G), pade_delay(delay)))
    if not np.isfinite(m.w_phase_crossover):
        raise ConfigError("the plant's phase never reaches −180°: relay feedback does not oscillate; "
                          "use --method simc or target", field="--method")
    T = 2 * np.pi / m.w_phase_crossover
    dt = min(T / 400, 1.0 / fs)
    n = int(cycles * T / dt)
    Gd = control.c2d(G, dt, "zoh")
    A, B, C = np.asarray(Gd.A), np.asarray(Gd.B)[:, 0], np.asarray(Gd.C)[0]
    Dd = float(np.asarray(Gd.D)[0, 0])
    nd = int(round(delay / dt))
    x = np.zeros(A.shape[0])
    ubuf = [relay] * (nd + 1)
    y = np.empty(n)
    for k in range(n):
        u = ubuf[0]
        y[k] = C @ x + Dd * u
        x = A @ x + B * u
        ubuf = ubuf[1:] + [relay if -y[k] >= 0 else -relay]
    tail = y[n // 2:]
    tail = tail - np.mean(tail)
    zc = np.flatnonzero((tail[:-1] < 0) & (tail[1:] >= 0))
    if zc.size < 3:
        raise ConfigError("relay feedback did not settle into a limit cycle", field="--method")
    period = float(np.mean(np.diff(zc))) * dt
    return RelayResult(relay, float((tail.max() - tail.min()) / 2), period)


def design_pi_relay_zn(G, relay: float = 1.0, delay: float = 0.0, relay_result: RelayResult | None = None) -> PIDesign:
    """Ziegler–Nichols PI (kp = 0.45 Ku, Ti = Pu/1.2) from a relay experiment (simulated or logged)."""
    r = relay_result or relay_experiment(G, relay, delay)
    kp = 0.45 * r.Ku
    ki = kp / (r.period / 1.2)
    return verify_pi(G, kp, ki, delay, "relay-zn", {"Ku": r.Ku, "Pu_s": r.period, "relay": r.relay,
                                                   "amplitude": r.amplitude})


@dataclass(frozen=True)
class FOPDT:
    """First-order plus dead time K e^{−θs}/(τs + 1)."""

    K: float
    tau: float
    theta: float


def fopdt_fit(G, delay: float = 0.0) -> FOPDT:
    """Least-squares fit of a FOPDT model to the unit step response of G (with the delay)."""
    G = control.ss(G)
    g_dc = float(np.real(complex(G(0))))
    if not np.isfinite(g_dc) or g_dc == 0:
        raise ConfigError("the plant has no finite non-zero DC gain; a FOPDT fit needs one", field="--method")
    resp = control.step_response(G)
    t = np.asarray(resp.time)
    t = np.linspace(0, t[-1], 4000)
    y = np.asarray(control.step_response(G, T=t).outputs).ravel()
    t_d = t + delay

    def model(p):
        K, tau, th = p
        return np.where(t_d > th, K * (1 - np.exp(-(t_d - th) / tau)), 0.0)

    k63 = np.argmax(y >= 0.632 * g_dc)
    p0 = [g_dc, max(t[k63], t[1]), delay + t[1]]
    sol = least_squares(lambda p: model(p) - y, p0, bounds=([0.5 * g_dc if g_dc > 0 else 2 * g_dc, t[1] / 10, 0],
                                                            [2 * g_dc if g_dc > 0 else 0.5 * g_dc, 10 * t[-1], t[-1]]))
    K, tau, th = sol.x
    return FOPDT(float(K), float(tau), float(th))


def design_pi_simc(G, delay: float = 0.0, tau_c: float | None = None) -> PIDesign:
    """SIMC PI (Skogestad 2003): kp = τ/(K(τc+θ)), Ti = min(τ, 4(τc+θ)), τc = θ by default."""
    f = fopdt_fit(G, delay)
    tc = f.theta if tau_c is None else tau_c
    if tc + f.theta <= 0:
        raise ConfigError("FOPDT fit found no dead time; give --tau-c", field="--tau-c")
    kp = f.tau / (f.K * (tc + f.theta))
    Ti = min(f.tau, 4 * (tc + f.theta))
    return verify_pi(G, kp, kp / Ti, delay, "simc", {"K": f.K, "tau_s": f.tau, "theta_s": f.theta, "tau_c_s": tc})
