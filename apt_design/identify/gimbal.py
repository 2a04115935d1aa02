"""``apt-identify gimbal``: motor, inertia and LuGre friction per axis from step and velocity logs.

1. Electrical, from every log: u = Lm di/dt + Rm i + ke ω, linear least squares
   (di/dt from a zero-phase low-passed current).
2. Inertia and static friction, from constant-velocity runs in both directions: in sliding
   kt·i = J ω̇ + g(ω) sign ω + σ2 ω (g of docs/physics.md, Gimbal), linear in (J, Tc, Ts − Tc, σ2) for a
   fixed ωs, which is scanned.
3. The dynamic LuGre part (σ0, σ1), by output error of the simulated axis on pre-sliding
   logs (a drive below break-away: the angle is then about T/σ0).

Without a torque sensor only torque/kt is observable; kt is taken equal to ke (SI units,
ideal motor; the paper's motor has kt = 0.39, ke = 0.3896). The azimuth axis gives
J_az(θ_el) = IAz + IEy sin²θ + IEz cos²θ at the logged elevation only; IEy = IEz = IEx is
assumed (the paper's IEz differs; identify at two elevations to separate them).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Callable, Sequence

import numpy as np
import scipy.signal
from scipy.optimize import least_squares

from ..progress import reporter
from ..threads import blas_limited
from ..errors import ConfigError, LogError
from ..io.logs import Log
from ..models.gimbal import GimbalParams, LuGre, Motor
from ..sim.gimbal_kernel import gimbal_open_loop

__all__ = ["AxisFit", "GimbalIdentification", "identify_gimbal", "fit_electrical", "fit_static_friction"]


@dataclass(frozen=True)
class AxisFit:
    axis: str
    motor: Motor
    friction: LuGre
    J: float
    report: dict = field(default_factory=dict)


@dataclass(frozen=True)
class GimbalIdentification:
    params: GimbalParams
    axes: dict
    warnings: list


def _col(log: Log, base: str, axis: str):
    for name in (f"{base}_{axis}", base):
        if name in log.columns:
            return log.columns[name]
    return None


def _signals(log: Log, axis: str):
    u = _col(log, "u", axis)
    i, w, th = _col(log, "i", axis), _col(log, "omega", axis), _col(log, "theta", axis)
    missing = [n for n, v in (("u", u), ("i", i), ("omega", w), ("theta", th)) if v is None]
    if missing:
        raise LogError("gimbal log lacks " + ", ".join(missing) + f" (or their _{axis} form)", path=log.path,
                       field=missing[0])
    return u, i, w, th


def fit_electrical(logs: Sequence[Log], axis: str) -> tuple[float, float, float]:
    """(Lm, Rm, ke) by least squares on u = Lm di/dt + Rm i + ke ω."""
    rows, rhs = [], []
    for lg in logs:
        u, i, w, _ = _signals(lg, axis)
        sos = scipy.signal.butter(4, min(2000.0, 0.2 * lg.fs), fs=lg.fs, output="sos")
        i_f = scipy.signal.sosfiltfilt(sos, i)
        di = np.gradient(i_f, lg.dt)
        rows.append(np.column_stack([di, i_f, w]))
        rhs.append(u)
    M, b = np.vstack(rows), np.concatenate(rhs)
    (Lm, Rm, ke), *_ = np.linalg.lstsq(M, b, rcond=None)
    if not (Lm > 0 and Rm > 0 and ke > 0):
        raise ConfigError(f"electrical fit gave non-physical Lm={Lm:.3g}, Rm={Rm:.3g}, ke={ke:.3g}: the logs need "
                          "current steps with the motor turning", field="LOG")
    return float(Lm), float(Rm), float(ke)


def fit_static_friction(logs: Sequence[Log], axis: str, kt: float) -> tuple[float, float, float, float, float]:
    """(J, Tc, Ts, ωs, σ2) from constant-velocity runs by the torque balance kt·i = J ω̇ + Tf(ω).

    In sliding the LuGre friction is g(ω) sign ω + σ2 ω, so for a fixed ωs the balance is linear in
    (J, Tc, Ts − Tc, σ2); ωs is scanned on a log grid. Samples near zero rate (sticking) are left out.
    """
    rows_i, rows_w, rows_dw = [], [], []
    for lg in logs:
        _, i, w, _ = _signals(lg, axis)
        sos = scipy.signal.butter(4, min(200.0, 0.1 * lg.fs), fs=lg.fs, output="sos")
        wf = scipy.signal.sosfiltfilt(sos, w)
        i_f = scipy.signal.sosfiltfilt(sos, i)
        dw = np.gradient(wf, lg.dt)
        thr = 5 * max(float(np.std(w - wf)), 1e-6)
        m = np.abs(wf) > thr
        rows_i.append(i_f[m])
        rows_w.append(wf[m])
        rows_dw.append(dw[m])
    i, w, dw = (np.concatenate(r) for r in (rows_i, rows_w, rows_dw))
    if w.size < 100 or not (np.any(w > 0) and np.any(w < 0)):
        raise ConfigError("static friction needs constant-velocity runs in both directions", field="LOG")
    T = kt * i
    best = None
    for ws in np.geomspace(max(np.min(np.abs(w)), 1e-4) / 3, 3 * np.max(np.abs(w)), 120):
        M = np.column_stack([dw, np.sign(w), np.sign(w) * np.exp(-(w / ws) ** 2), w])
        x, *_ = np.linalg.lstsq(M, T, rcond=None)
        r = float(np.sum((M @ x - T) ** 2))
        if best is None or r < best[0]:
            best = (r, ws, x)
    _, ws, (J, Tc, dT, s2) = best
    if J <= 0:
        raise ConfigError(f"inertia fit is not physical (J={J:.3g}); the velocity runs must reach steady rates",
                          field="LOG")
    # the static curve from plateau means (second half of each constant reference), inertia-corrected:
    # transients through zero rate (where LuGre's dynamics act) do not bias it
    pts = []
    for lg in logs:
        _, i, w, _ = _signals(lg, axis)
        ref = lg.columns.get("omega_ref")
        if ref is None:
            continue
        dwl = np.gradient(scipy.signal.sosfiltfilt(scipy.signal.butter(4, min(200.0, 0.1 * lg.fs), fs=lg.fs,
                                                                       output="sos"), w), lg.dt)
        bounds = np.r_[0, np.flatnonzero(np.diff(ref) != 0) + 1, ref.size]
        for a, b in zip(bounds[:-1], bounds[1:]):
            if ref[a] != 0:
                sl = slice((a + b) // 2, b)
                pts.append((float(np.mean(w[sl])), float(np.mean(kt * i[sl] - J * dwl[sl]))))
    if len(pts) >= 4:
        wp = np.array([p[0] for p in pts])
        Tp = np.array([p[1] for p in pts])

        def model(x):
            return np.sign(wp) * (x[0] + (x[1] - x[0]) * np.exp(-(wp / x[2]) ** 2)) + x[3] * wp

        aw = np.abs(wp)
        starts = [[max(Tc, 1e-4), max(Tc + dT, Tc, 2e-4), ws, max(s2, 1e-4)]]
        for w0 in np.geomspace(aw.min(), aw.max(), 5):  # multi-start: the Stribeck scale is not convex
            starts.append([float(np.min(np.abs(Tp))), float(np.max(np.abs(Tp))), float(w0), 1e-3])
        sols = [least_squares(lambda x: model(x) - Tp, x0, bounds=([0, 0, 1e-5, 0], [np.inf, np.inf, 100.0, np.inf]))
                for x0 in starts]
        Tc, Ts, ws, s2 = min(sols, key=lambda r: r.cost).x
        return float(J), float(Tc), float(max(Ts, Tc)), float(ws), float(s2)
    return float(J), float(max(Tc, 0.0)), float(max(Tc + dT, Tc, 0.0)), float(ws), float(max(s2, 0.0))


def _axis_params(base: GimbalParams, axis: str, motor: Motor, fr: LuGre, J: float) -> GimbalParams:
    if axis == "el":
        return GimbalParams(base.motor_az, motor, base.friction_az, fr, J, J, J, base.IAz)
    return GimbalParams(motor, base.motor_el, fr, base.friction_el, base.IEx, base.IEy, base.IEz,
                        max(J - base.IEz, 1e-6))


def _fit_dynamic(logs: Sequence[Log], axis: str, motor: Motor, fr: LuGre, J: float, base: GimbalParams):
    """Output error on rate and angle for the bristle stiffness σ0 and damping σ1 (J and the static part fixed).

    Pre-sliding logs (a drive below break-away) show σ0 directly: the angle then is about T/σ0.
    """
    j = 0 if axis == "az" else 1
    sig = [(_signals(lg, axis), lg) for lg in logs]
    scale_w = max(float(np.std(np.concatenate([s[0][2] for s in sig]))), 1e-9)
    scale_t = max(float(np.std(np.concatenate([s[0][3] for s in sig]))), 1e-9)

    def resid(x):
        s0, s1 = np.exp(x)
        f = LuGre(s0, s1, fr.sigma2, fr.Tc, fr.Ts, fr.ws)
        params = _axis_params(base, axis, motor, f, J)
        out = []
        for (u, _, w, th), lg in sig:
            uu = np.zeros((lg.n, 2))
            uu[:, j] = u
            X = gimbal_open_loop(params, lg.t, uu, substeps=2)  # GimbalPlant(params, substeps=2).simulate
            out += [(X[:, 1 + 4 * j] - w) / scale_w, (X[:, 2 + 4 * j] - th) / scale_t]
        return np.concatenate(out)

    best = None
    for s0 in (30.0, 300.0, 3000.0):  # coarse start: the cost is not convex in σ0
        r = resid(np.log([s0, 1.0]))
        if best is None or r @ r < best[0]:
            best = (r @ r, s0)
    sol = least_squares(resid, np.log([best[1], 1.0]), max_nfev=40)
    s0, s1 = np.exp(sol.x)
    return float(s0), float(s1), float(np.sqrt(np.mean(sol.fun ** 2)))


@blas_limited
def identify_gimbal(logs: Sequence[Log], *, progress: Callable[[str], None] | None = None) -> GimbalIdentification:
    """Identify each logged axis (``meta axis`` or ``_az``/``_el`` columns) of the gimbal.

    Examples
    --------
    See ``tests/test_identify_gimbal.py`` and ``benchmarks/identify_gimbal.py``.
    """
    say = reporter(progress)
    by_axis: dict[str, dict[str, list]] = {}
    for lg in logs:
        axes = [lg.meta["axis"]] if lg.meta.get("axis") in ("az", "el") else [a for a in ("az", "el")
                                                                             if f"omega_{a}" in lg.columns]
        if not axes:
            raise LogError("cannot tell the axis: set meta axis: az|el or use _az/_el columns", path=lg.path,
                           field="axis")
        exc = str(lg.meta.get("excitation", ""))
        kind = "velocity" if "omega_ref" in lg.columns else ("step" if exc == "step" else "presliding")
        for a in axes:
            by_axis.setdefault(a, {"step": [], "velocity": [], "presliding": []})[kind].append(lg)
    params = GimbalParams()
    fits = {}
    warnings = []
    for axis, groups in sorted(by_axis.items()):
        if not groups["velocity"]:
            raise ConfigError(f"axis {axis} needs constant-velocity logs (omega_ref column)", field="LOG")
        el_logs = groups["step"] + groups["velocity"] + groups["presliding"]
        Lm, Rm, ke = fit_electrical(el_logs, axis)
        kt = ke
        motor = Motor(Lm, Rm, kt, ke)
        say(f"{axis}: Lm={Lm:.4g} H, Rm={Rm:.4g} ohm, ke=kt={ke:.4g}")
        J, Tc, Ts, ws, s2 = fit_static_friction(groups["velocity"], axis, kt)
        say(f"{axis}: J={J:.4g} kg m^2, Tc={Tc:.4g} Ts={Ts:.4g} N m, ws={ws:.3g} rad/s, sigma2={s2:.4g}")
        dyn_logs = groups["presliding"] or groups["step"]
        if not groups["presliding"]:
            warnings.append(f"axis {axis}: no pre-sliding log (drive below break-away); sigma0, sigma1 from steps "
                            "are poorly determined")
        s0, s1, rms = _fit_dynamic(dyn_logs, axis, motor, LuGre(300.0, 1.0, s2, Tc, Ts, ws), J, params)
        fr = LuGre(s0, s1, s2, Tc, Ts, ws)
        say(f"{axis}: sigma0={s0:.4g} N m/rad, sigma1={s1:.4g} N m s/rad (output-error RMS {rms:.3g})")
        params = _axis_params(params, axis, motor, fr, J)
        fits[axis] = AxisFit(axis, motor, fr, J, {"dynamic_rms": rms})
    if set(by_axis) != {"az", "el"}:
        warnings.append("only " + ", ".join(sorted(by_axis)) + " identified; the other axis keeps the paper's values")
    return GimbalIdentification(params, fits, warnings)
