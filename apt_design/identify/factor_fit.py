"""The factor form (docs/physics.md) fitted to the FRF and refined with Bouc-Wen by output error (SISO).

Used when the factor form is asked for (``structured=True``, ``--zeros``/``--modes``): candidate
structures start from the vector fits' poles and zeros and are compared by BIC on the FRF; the
chosen one is refined jointly with the hysteresis on the logs in the time domain.
"""

from __future__ import annotations

from typing import Sequence

import control
import numpy as np
from scipy.optimize import least_squares

from ..errors import ConfigError, ModelError
from ..io.logs import Log
from ..models.fsm import FSMModel
from ..models.hysteresis import BoucWen
from ..sim.hold import common_intersample
from ..sim.predict import predict, trend_basis
from .frf import FRF
from .order import continuous_from_vf
from .oe_weights import log_weights
from .structured import Factors, bounds, factors_from_poles_zeros, factors_to_ss, fit_factors, pack, unpack

__all__ = ["candidate_starts", "n_params", "structured_candidates", "refine_through_gl", "refine_joint", "bic"]


def bic(ssr: float, n_points: int, n_params: int) -> float:
    N = 2 * n_points  # real and imaginary parts
    return N * np.log(max(ssr, 1e-300) / N) + n_params * np.log(N)


def candidate_starts(frf: FRF, n: int, vf_sys):
    """Starting factor forms from the vector fits of order n (``vf_sys``) and n + 1: their in-band poles with and
    without their zeros, and with no, one or two lags near the top of the band added; the lowest measured
    frequency stands in for DC."""
    fmin, fmax = float(frf.f.min()), float(frf.f.max())
    g0 = complex(frf.G[0, 0, 0])
    K0 = abs(g0) * (1.0 if g0.real >= 0 else -1.0)
    lag_sets = ((), (1 / (2 * np.pi * fmax / 2),), (1 / (2 * np.pi * fmax / 4), 1 / (2 * np.pi * fmax)))
    out = []
    for order in (n, n + 1):
        try:
            sys_o = vf_sys if order == n else continuous_from_vf(frf, order)[0]
        except ConfigError:
            continue
        poles = np.linalg.eigvals(sys_o.A)
        in_band = (np.abs(poles) > 2 * np.pi * fmin / 2) & (np.abs(poles) < 2 * np.pi * fmax * 3)
        base = factors_from_poles_zeros(poles[in_band], control.zeros(sys_o), K0, fmax)
        for pairs in (base.pairs, tuple((w, x, None, None) for w, x, _, _ in base.pairs)):
            out += [Factors(K0, taus, pairs) for taus in lag_sets]
    return out


def n_params(fa: Factors) -> int:
    """Free parameters of a factor form: K, the lags, two per pole pair and two per zero pair."""
    return 1 + len(fa.taus) + 2 * len(fa.pairs) + fa.n_zeros


def structured_candidates(frf: FRF, n: int, vf_sys, vf_err: float, n_zeros, n_modes, progress):
    """Factor-form fits started from the vector fits of order n and n + 1, with and without their zeros;
    the best by BIC, with the vector fit's BIC for comparison (both on the same weighted residuals)."""
    W = frf.weight
    scale2 = float(np.sum(np.abs(frf.G * W) ** 2))
    cands = []
    for init in candidate_starts(frf, n, vf_sys):
        if n_zeros is not None and init.n_zeros != int(n_zeros):
            continue
        if n_modes is not None and len(init.pairs) != int(n_modes):
            continue
        try:
            with np.errstate(over="ignore", invalid="ignore"):
                fa, err = fit_factors(frf.f, frf.G, W, frf.fs, init, intersample=frf.intersample)
        except (np.linalg.LinAlgError, ValueError):
            continue
        if not np.isfinite(err):
            continue
        cands.append((fa, err, bic(err ** 2 * scale2, frf.f.size, n_params(fa))))
    if not cands:
        if n_zeros is not None or n_modes is not None:
            raise ConfigError("no factor form with the requested --zeros/--modes fits; change --poles", field="--modes")
        return None
    fa, err, bic_s = min(cands, key=lambda c: c[2])
    bic_vf = bic(vf_err ** 2 * scale2, frf.f.size, 2 * n + 1)
    _say(progress, f"structured factor form: {len(fa.taus)} lag(s), {len(fa.pairs)} pole pair(s), {fa.n_zeros} "
                   f"zeros; FRF error {err:.2e} (vector fit {vf_err:.2e}); BIC {bic_s:.1f} (vector fit {bic_vf:.1f})")
    return fa, err, bic_s, bic_vf


def refine_through_gl(linear: FSMModel, bw: BoucWen, logs: Sequence[Log]) -> BoucWen:
    """Output error on the measured angle: y − GL·H(u), over the hysteresis logs (``linear``'s delay kept)."""
    scale = max(float(np.std(np.concatenate([lg.y[:, 0] for lg in logs]))), 1e-12)
    hold = common_intersample(logs)

    def resid(x):
        mdl = FSMModel(linear.linear, (BoucWen(*x),), linear.inputs, linear.outputs, linear.units, intersample=hold,
                      delay=linear.delay)
        return np.concatenate([(predict(mdl, lg.t, lg.u).y[:, 0] - lg.y[:, 0]) / scale for lg in logs])

    x0 = np.array([bw.d, bw.alpha, bw.beta, bw.gamma])
    sol = least_squares(resid, x0, x_scale=np.maximum(np.abs(x0), 1e-3), method="trf", max_nfev=60)
    return BoucWen(*map(float, sol.x))


def refine_joint(fa, bw: BoucWen, logs: Sequence[Log], frf: FRF, ftol: float = 1e-8, max_steps: int | None = None,
                 sigma=None, trend: int | None = None, delay: float = 0.0):
    """Output error of the whole model (factors + Bouc-Wen) on every log, weighted by
    :func:`~apt_design.identify.output_error.log_weights` (``sigma``: each log's residual level).

    The separate fits are biased by each other's leftovers (the chirp's small-signal FRF still carries
    a little hysteresis; the hysteresis fit sees GL's errors). The small-signal gain normalisation is
    kept: d + α stays at its value, and so does the exponent n. Returns (factors, Bouc-Wen, report),
    or (None, None, report) when the output error does not fall; the report's costs are the
    weighted sums of squares of :func:`apt_design.identify.output_error.fit_output_error`, and
    ``rms`` the RMS of each log's raw residual at the end. With ``trend``, each log's residual is taken
    orthogonal to its offset and drift (:func:`~apt_design.sim.predict.trend_basis`), as the
    modal fit estimates them. ``delay`` (s) is the logs' input delay, held.
    """
    s_slope = bw.d + bw.alpha
    nf = pack(fa).size
    weights = log_weights(logs, sigma)
    hold = common_intersample(logs)
    bases = [None if trend is None else np.linalg.qr(trend_basis(lg.n, trend))[0] for lg in logs]

    def detrended(r, Q):
        return r if Q is None else r - Q @ (Q.T @ r)

    def model_of(x):
        a, b, g = x[nf:]
        return FSMModel(factors_to_ss(unpack(x[:nf], fa)), (BoucWen(s_slope - a, a, b, g, bw.n),), ("u",), ("y",),
                        {"t": "s", "u": "V", "y": "urad"}, intersample=hold, delay=delay)

    def resid(x):
        m = model_of(x)
        try:
            return np.concatenate([detrended(predict(m, lg.t, lg.u).y[:, 0] - lg.y[:, 0], Q) * w
                                   for lg, w, Q in zip(logs, weights, bases)])
        except ModelError:  # a trial that overflows: as bad as predicting nothing, tenfold (as the modal fit)
            return np.concatenate([-10.0 * lg.y[:, 0] * w for lg, w in zip(logs, weights)])

    x0 = np.r_[pack(fa), bw.alpha, bw.beta, bw.gamma]
    lo, hi = bounds(fa, float(frf.f.min()), float(frf.f.max()))
    lo = np.r_[lo, -np.inf, -np.inf, -np.inf]
    hi = np.r_[hi, np.inf, np.inf, np.inf]
    x0 = np.clip(x0, lo + 1e-9, hi - 1e-9)
    c0 = float(np.sum(resid(x0) ** 2))
    sol = least_squares(resid, x0, bounds=(lo, hi), method="trf", x_scale="jac", ftol=ftol,
                        max_nfev=max_steps or 40 * x0.size)
    c1 = float(np.sum(sol.fun ** 2))
    ends = np.cumsum([0] + [lg.n for lg in logs])
    rms = [float(np.sqrt(np.mean((sol.fun[a:b] / w) ** 2))) for a, b, w in zip(ends[:-1], ends[1:], weights)]
    report = {"cost_before": c0, "cost_after": c1, "evaluations": int(sol.nfev), "rms": rms}
    if not c1 < c0:
        return None, None, report
    a, b, g = map(float, sol.x[nf:])
    return unpack(sol.x[:nf], fa), BoucWen(s_slope - a, a, b, g, bw.n), report


def _say(progress, msg):
    if progress is not None:
        progress(msg)
