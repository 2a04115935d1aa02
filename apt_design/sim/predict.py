"""Open-loop prediction of an FSM model on logged inputs (``apt-sim predict``, docs/overview.md).

The logged inputs are samples of a continuous signal; what it did between samples is the
log's ``intersample`` (:mod:`apt_design.sim.hold`: a DAC's hold, straight lines, or a smooth
band-limited input). The hysteresis is evaluated exactly along that path (it is rate
independent) and the linear part is discretised exactly for it. With straight lines,
``oversample`` > 1 evaluates the hysteresis at intermediate points too, which matters only when
H bends strongly within one sample. A model's input delay (``model.delay``) is simulated exactly, whole
and fractional samples (:mod:`apt_design.sim.delay`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import ConfigError, LogError, ModelError
from ..io.limits import check_samples
from ..io.logs import Log
from ..models.fsm import FSMModel, unstable_poles
from .delay import delay_states, delayed_input
from .hold import check_intersample, discretize_hold, fine_grid, log_intersample

__all__ = ["prediction_warnings", "Prediction", "predict", "discretize_foh", "simulate_linear", "nrmse", "trend_basis",
           "with_trend"]


@dataclass(frozen=True)
class Prediction:
    """Output of :func:`predict`: ``t`` (n,), ``y`` (n, p) and the hysteresis output ``v`` (n, m)."""

    t: np.ndarray
    y: np.ndarray
    v: np.ndarray


def discretize_foh(A, B, C, D, dt: float, *, return_gamma2: bool = False):
    """Triangle-hold (FOH) discretisation, exact for inputs linear between samples.

    Returns ``(Ad, Bd, Cd, Dd)`` of the system ``ξ[k+1] = Ad ξ[k] + Bd u[k]``,
    ``y[k] = Cd ξ[k] + Dd u[k]`` (Franklin, Powell & Workman, Sec. 6.3.2), whose
    state is ξ = x − Γ2 u; with ``return_gamma2`` also Γ2, so that a physical
    state x0 maps to ξ0 = x0 − Γ2 u[0].

    Examples
    --------
    >>> Ad, Bd, Cd, Dd = discretize_foh([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 0.1)
    >>> round(float(Ad[0, 0]), 6)
    0.904837
    """
    d = discretize_hold(A, B, C, D, dt, "foh")
    return (d.Ad, d.Bd, d.Cd, d.Dd, d.G2) if return_gamma2 else (d.Ad, d.Bd, d.Cd, d.Dd)


def simulate_linear(Ad, Bd, Cd, Dd, u: np.ndarray, x0=None, fast: bool = True) -> np.ndarray:
    """Run a discrete state space on ``u`` (n, m); returns (n, p). Zero initial state by default.

    ``fast`` runs the state recursion compiled (:func:`apt_design.sim.kernels.ss_states`)."""
    u = np.asarray(u, float)
    n = u.shape[0]
    nx = Ad.shape[0]
    x = np.zeros(nx) if x0 is None else np.asarray(x0, float)
    Bu = u @ Bd.T
    if fast:
        from .kernels import ss_states

        X = ss_states(np.ascontiguousarray(Ad, dtype=float), np.ascontiguousarray(Bu), np.ascontiguousarray(x))
        return X @ Cd.T + u @ Dd.T
    X = np.empty((n, nx))
    for k in range(n):
        X[k] = x
        x = Ad @ x + Bu[k]
    return X @ Cd.T + u @ Dd.T


def predict(model: FSMModel, t, u, *, oversample: int = 1, intersample: str | None = None) -> Prediction:
    """Simulate ``model`` from rest on sampled inputs.

    Parameters
    ----------
    model : FSMModel
    t : array (n,)
        Uniform sample times (s).
    u : array (n,) or (n, m)
        Inputs in V, one column per model input.
    oversample : int, optional
        Internal rate multiple for the hysteresis path between straight-line samples (default 1).
    intersample : {"zoh", "foh", "bl"}, optional
        How the input moved between samples (:mod:`apt_design.sim.hold`); default the model's
        (``model.intersample``, what its logs did).

    Returns
    -------
    Prediction

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> t = np.arange(2000) * 1e-4
    >>> p = predict(paper_sim_fsm(), t, np.ones(2000))
    >>> round(float(p.y[-1, 0]), 2)   # DC gain 20 times d = 1.408 (u never moved, so h = 0)
    28.16
    """
    t = np.asarray(t, float)
    u = np.asarray(u, float).reshape(t.size, -1)
    if u.shape[1] != model.ninputs:
        raise LogError(f"log has {u.shape[1]} inputs but the model has {model.ninputs}", field="u")
    dt = float((t[-1] - t[0]) / (t.size - 1))
    if isinstance(oversample, bool) or not isinstance(oversample, (int, np.integer)) or oversample < 1:
        raise ConfigError(f"oversample must be an integer >= 1, not {oversample!r}", field="--oversample")
    check_samples(float(t.size) * float(oversample), field="--oversample", what="the oversampled input",
                  remedy="lower --oversample")
    hold = check_intersample(model.intersample if intersample is None else intersample, field="intersample")
    if hold == "bl":  # H along the samples (a smooth input turns only near them), its output interpolated
        vv, r = fine_grid(model.hysteresis_output(u), hold)
    else:
        uu, r = fine_grid(u, hold, int(oversample))
        vv = model.hysteresis_output(uu)
    y = _linear_response(model, vv, dt / r, hold)
    bad = np.flatnonzero(~np.all(np.isfinite(y), axis=1))
    if bad.size:
        raise ModelError(f"the simulation overflows (non-finite output from sample {bad[0] // r + 1}): the model is "
                         "too ill-scaled or too unstable to simulate; balance its realization and check its units",
                         field="linear")
    return Prediction(t=t, y=y[::r], v=vv[::r])


def _linear_response(model: FSMModel, vv: np.ndarray, h: float, hold: str) -> np.ndarray:
    """GL's response on the grid of step ``h`` to its input ``vv``, from rest, ``model.delay`` late."""
    G = model.linear
    D = np.asarray(G.D, float)
    if G.nstates == 0:
        return delayed_input(vv, model.delay / h, hold) @ D.T
    d = discretize_hold(G.A, G.B, G.C, G.D, h, hold)
    if not model.delay:
        return simulate_linear(d.Ad, d.Bd, d.Cd, d.Dd, vv, x0=-d.G2 @ vv[0])  # at rest: x(0) = 0
    xi = simulate_linear(d.Ad, d.Bd, np.eye(d.Ad.shape[0]), np.zeros_like(d.Bd), vv, x0=-d.G2 @ vv[0])
    X, v = delay_states(xi + vv @ d.G2.T, vv, G.A, G.B, h, hold, model.delay / h)
    return X @ np.asarray(G.C, float).T + v @ D.T


def prediction_warnings(model: FSMModel) -> list[str]:
    """What makes a model's prediction grow without bound: unstable linear poles, unbounded Bouc-Wen parameters.

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> prediction_warnings(paper_sim_fsm())
    []
    """
    out = []
    p = unstable_poles(model.linear.A)
    if p.size:
        out.append(f"the model is unstable (pole at {p.real.max():.4g} rad/s): its prediction grows without bound")
    for k, h in enumerate(model.hysteresis):
        if not h.bounded:
            out.append(f"Bouc-Wen of input {k + 1} is unbounded (beta {h.beta:.4g}, gamma {h.gamma:.4g}: needs "
                       "beta + gamma > 0 and beta >= gamma): its prediction grows without bound")
    return out


def predict_log(model: FSMModel, log: Log, *, oversample: int = 1, intersample: str | None = None) -> Prediction:
    """:func:`predict` on a loaded log's inputs, with the log named in any error; ``intersample``
    where given, else the log's where it states one, else the model's."""
    hold = intersample or (log_intersample(log) if log.meta.get("intersample") else None)
    try:
        return predict(model, log.t, log.u, oversample=oversample, intersample=hold)
    except LogError as exc:
        raise LogError(exc.message, path=log.path, field=exc.field) from None


def nrmse(y_true, y_pred) -> float:
    """Normalised RMS error, ‖y − ŷ‖₂ / ‖y − mean(y)‖₂, averaged over columns (a fraction)."""
    y_true = np.asarray(y_true, float).reshape(len(y_true), -1)
    y_pred = np.asarray(y_pred, float).reshape(len(y_pred), -1)
    num = np.sqrt(np.mean((y_true - y_pred) ** 2, axis=0))
    den = np.std(y_true, axis=0)
    return float(np.mean(num / np.where(den > 0, den, 1.0)))


def trend_basis(n: int, order: int) -> np.ndarray:
    """(n, order + 1) Legendre polynomials P0..P_order over a log of ``n`` samples (the span mapped to [-1, 1]):
    a sensor's offset (P0) and slow drift.

    Examples
    --------
    >>> trend_basis(3, 1).tolist()
    [[1.0, -1.0], [1.0, 0.0], [1.0, 1.0]]
    """
    return np.polynomial.legendre.legvander(np.linspace(-1.0, 1.0, n), order)


def with_trend(y, yhat, order: int | None) -> np.ndarray:
    """``yhat`` (n, p) plus the offset and drift (Legendre degree ``order``) that best explain ``y − yhat``:
    a prediction with the log's own offsets (``order`` None: ``yhat``).

    Examples
    --------
    >>> y = np.arange(4.0)[:, None] + 2.0
    >>> with_trend(y, np.arange(4.0)[:, None], 0)[:, 0].tolist()
    [2.0, 3.0, 4.0, 5.0]
    """
    yhat = np.asarray(yhat, float)
    if order is None:
        return yhat
    T = trend_basis(yhat.shape[0], order)
    return yhat + T @ np.linalg.lstsq(T, np.asarray(y, float).reshape(yhat.shape) - yhat, rcond=None)[0]
