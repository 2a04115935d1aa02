"""PI design: to a phase margin at a crossover, by relay-feedback Ziegler–Nichols, or by SIMC.

All designs take the loop plant as a python-control LTI (for the FSM: d·GL, the
linear part times the hysteresis's nominal slope, docs/physics.md, Bouc-Wen) plus an optional
pure delay (the sampling and computation delay of a digital loop), and return a
:class:`PIDesign` whose figures are recomputed independently from the closed loop.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import control
import numpy as np
from scipy.optimize import least_squares

from ..analysis.margins import DiskMargin, Margins, closed_loop_bandwidth, disk_margin, loop_margins, pade_delay
from ..errors import ConfigError
from ..laws.pi import pi_controller

__all__ = ["PIDesign", "design_pi_margin", "design_pi_fastest", "PI_MIN_GM_DB", "relay_experiment", "design_pi_relay_zn", "fopdt_fit",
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
    >>> G = fsm.hysteresis[0].d * fsm.linear           # d·GL, docs/physics.md, Bouc-Wen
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


PI_MIN_GM_DB = 6.0
"""The gain margin the automatic crossover keeps (and the phase margin asked for)."""


def _pi_at(w, Gw, fc: float, phase_margin_deg: float):
    """The PI (kp, ki) crossing over at ``fc`` with at least ``phase_margin_deg``, or None.

    ``Gw`` is the plant with the delay on the grid ``w``. The PI's phase is what the margin leaves, at most
    −89° (nearly pure integral action where the plant lags so little that any PI keeps the margin); None
    when the margin leaves less lag than −11.3° (integral action below ωc/5)."""
    wc = 2 * np.pi * fc
    k = min(int(np.searchsorted(w, wc)), w.size - 1)
    ph = np.unwrap(np.angle(np.append(Gw[:k], np.interp(wc, w, Gw.real) + 1j * np.interp(wc, w, Gw.imag))))
    phi = -180.0 + phase_margin_deg - np.degrees(ph[-1])
    if phi > -np.degrees(np.arctan(1 / 5)):
        return None
    phi = max(phi, -89.0)
    mag = 1.0 / abs(np.interp(wc, w, Gw.real) + 1j * np.interp(wc, w, Gw.imag))
    return mag * np.cos(np.radians(phi)), -wc * mag * np.sin(np.radians(phi))


def _screen(w, Gw, fc, kp, ki, phase_margin_deg, min_gm_db) -> bool:
    """Whether the loop on the grid crosses 0 dB once, near ``fc``, with both margins (a fast pre-check)."""
    L = (kp + ki / (1j * w)) * Gw
    mag, ph = np.abs(L), np.unwrap(np.angle(L))
    cross = np.flatnonzero(np.diff(np.sign(mag - 1.0)))
    if cross.size != 1 or abs(w[cross[0]] / (2 * np.pi) - fc) > 0.05 * fc:
        return False
    if 180.0 + np.degrees(ph[cross[0]]) < phase_margin_deg - 1.0:
        return False
    pc = np.flatnonzero(np.diff(np.floor((ph + np.pi) / (2 * np.pi))))  # phase through −180° (mod 360°)
    return bool(pc.size == 0 or -20 * np.log10(mag[pc].max()) >= min_gm_db)


def design_pi_fastest(G, phase_margin_deg: float = 60.0, delay: float = 0.0, *, min_gm_db: float = PI_MIN_GM_DB,
                      f_min: float = 0.1, f_max: float = 1e4) -> PIDesign:
    """The PI with the fastest crossover that keeps ``phase_margin_deg`` and ``min_gm_db`` with the delay.

    Crossovers are tried from ``f_min`` up on a log grid (six per decade) and the last that passes is
    refined by bisection; a crossover passes when its PI (:func:`design_pi_margin`'s formula, the PI's
    phase limited so that integral action reaches ωc/5) gives a loop crossing 0 dB there only, with
    both margins. The chosen PI is verified (:func:`verify_pi`: stability, margins); if it misses, the
    next slower crossover that passed is verified instead.

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> fsm = paper_sim_fsm()
    >>> d = design_pi_fastest(fsm.hysteresis[0].d * fsm.linear, 60.0, delay=1.5e-4)
    >>> d.stable, bool(d.margins.gain_margin_db >= 6.0), bool(d.margins.phase_margin_deg >= 59.9)
    (True, True, True)
    """
    if not (0 < phase_margin_deg < 90 and min_gm_db > 0 and 0 < f_min < f_max):
        raise ConfigError("the automatic crossover needs a phase margin in (0, 90) degrees, a positive gain margin "
                          "and f_min < f_max", field="--phase-margin")
    w = 2 * np.pi * np.geomspace(f_min / 10, f_max * 10, 6000)
    Gw = np.asarray(control.ss(G)(1j * w)).ravel() * np.exp(-1j * w * delay)

    def gains(fc):
        g = _pi_at(w, Gw, fc, phase_margin_deg)
        return g if g is not None and _screen(w, Gw, fc, *g, phase_margin_deg, min_gm_db) else None

    passed, fail = [], None
    for fc in np.geomspace(f_min, f_max, int(np.ceil(6 * np.log10(f_max / f_min))) + 1):
        if gains(float(fc)) is not None:
            passed.append(float(fc))
        elif passed:
            fail = float(fc)
            break
    for _ in range(8 if passed and fail else 0):
        mid = float(np.sqrt(passed[-1] * fail))
        if gains(mid) is not None:
            passed.append(mid)
        else:
            fail = mid
    for fc in sorted(passed, reverse=True):
        d = verify_pi(G, *gains(fc), delay, "target")
        if d.stable and d.margins.gain_margin_db >= min_gm_db - 0.05 and \
                d.margins.phase_margin_deg >= phase_margin_deg - 0.5:
            return replace(d, details=dict(d.details, target_crossover_hz="auto", chosen_crossover_hz=fc,
                                           target_phase_margin_deg=phase_margin_deg, target_gain_margin_db=min_gm_db))
    raise ConfigError(f"no PI crossover from {f_min:g} to {f_max:g} Hz keeps {phase_margin_deg:g}° and "
                      f"{min_gm_db:g} dB with the delay: lower the phase margin or --min-gm, or use an H-infinity "
                      "design", field="--phase-margin")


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
