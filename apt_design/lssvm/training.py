"""Training of the LS-SVM inverse hysteresis (docs/physics.md, LS-SVM): h from the logged angle, regressors, LOO search, pruning."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable, Sequence

import numpy as np

from ..errors import ConfigError, check_option
from ..io.limits import MAX_LAG, MAX_NH, MAX_SEED
from ..io.logs import Log
from ..models.fsm import FSMModel
from ..progress import reporter
from ..threads import blas_limited
from .core import LSSVMModel, prune_path
from .hyper import loo_grid
from ..models.linear_inverse import default_cutoff_hz, edge_samples, hysteresis_output_from_angle
from .inverse import InverseHysteresis
from ..laws.path_memory import PathMemory

__all__ = ["InverseFit", "training_set", "train_inverse"]


def training_set(h_list: Sequence[np.ndarray], u_list: Sequence[np.ndarray], nh: int, delta: float,
                 rev: float, mode: str = "path", lag: int = 10) -> tuple[np.ndarray, np.ndarray]:
    """Regressors (unscaled) and increment targets u(t) − u_1 from (h, u) records, teacher-forced."""
    X, Y = [], []
    for h, u in zip(h_list, u_list):
        mem = PathMemory(nh, delta, rev, mode, lag, h0=float(h[0]), u0=float(u[0]))
        for hk, uk in zip(h, u):
            X.append(mem.features(hk))
            Y.append(uk - mem.last_u)
            mem.update(hk, uk)
    return np.asarray(X), np.asarray(Y)


@dataclass(frozen=True)
class InverseFit:
    """Result of :func:`train_inverse`: the inverse and how it was chosen."""

    inverse: InverseHysteresis
    nh: int
    loo_rmse: float
    train_rmse: float
    n_train: int
    sizes: tuple[int, ...]
    search: dict


def _log_records(model: FSMModel | None, logs: Sequence[Log], cutoff_hz: float | None) -> list:
    """(h, u) per log: h from the logged angle through the model's GL inversion, the edges dropped."""
    recs = []
    for lg in logs:
        if model is None:
            raise ConfigError("a model is needed to turn logged angles into hysteresis output", field="model")
        if lg.u.shape[1] != 1 or lg.y.shape[1] != 1:
            raise ConfigError(f"inverse hysteresis is per input: log has {lg.u.shape[1]} inputs, "
                              f"{lg.y.shape[1]} outputs (give SISO logs)", path=lg.path, field="u")
        fc = default_cutoff_hz(model, lg.fs) if cutoff_hz is None else cutoff_hz
        edge = edge_samples(lg.fs, fc)
        if lg.n <= 2 * edge:
            raise ConfigError(f"log of {lg.n} samples is too short for the GL inversion ({edge} edge samples)",
                              path=lg.path)
        h = hysteresis_output_from_angle(model, lg.t, lg.y, cutoff_hz=fc)
        recs.append((h[:-edge], lg.u[:-edge, 0]))
    return recs


def _search_depth(recs, depths, delta, rev, mode, lag, gamma, sigma, n_train, seed, say):
    """Per regressor depth: the training set, its subsample and (by exact LOO unless given) γ and σ; the best."""
    rng = np.random.default_rng(seed)
    best = None
    search = {}
    for depth in depths:
        X, Y = training_set([r[0] for r in recs], [r[1] for r in recs], depth, delta, rev, mode, lag)
        pick = np.sort(rng.choice(Y.size, min(n_train, Y.size), replace=False))
        mean, std = X.mean(axis=0), X.std(axis=0)
        std = np.where(std > 0, std, 1.0)
        Xn = (X - mean) / std
        if gamma is None or sigma is None:
            say(f"nh={depth}: leave-one-out search over gamma, sigma on {min(1000, pick.size)} samples")
            res = loo_grid(Xn[pick], Y[pick], [gamma] if gamma else np.logspace(0, 8, 9),
                           [sigma] if sigma else [0.25, 0.5, 1.0, 2.0, 4.0, 8.0], seed=seed)
            g, s, loo = res.gamma, res.sigma, res.loo_rmse
            search[f"nh={depth}"] = {"gamma": g, "sigma": s, "loo_rmse": loo,
                                     "table": res.table.tolist(), "gammas": res.gammas.tolist(),
                                     "sigmas": res.sigmas.tolist()}
        else:
            g, s, loo = gamma, sigma, float("nan")
        if best is None or loo < best[0] or np.isnan(best[0]):
            best = (loo, depth, g, s, Xn, Y, pick, mean, std)
    return best, search


MAX_TRAIN = 20_000  # training samples: the LS-SVM's dense system is n², 3.2 GB at this size


def _check_training_options(**o) -> None:
    """Every option of :func:`train_inverse` a number of the right kind and range, named in the error."""
    ints = {"nh": (1, MAX_NH), "lag": (1, MAX_LAG), "n_train": (10, MAX_TRAIN), "keep": (1, MAX_TRAIN),
            "seed": (0, MAX_SEED)}
    for k, (lo, hi) in ints.items():
        if o[k] is not None:
            check_option(o[k], f"--{k.replace('_', '-')}", minimum=lo, exclusive=False, integer=True, maximum=hi)
    for k in ("delta", "gamma", "sigma", "max_error", "cutoff_hz"):
        if o[k] is not None:
            check_option(o[k], f"--{k.replace('_', '-')}", minimum=0)
    check_option(o["step"], "--step", minimum=0, maximum=1)


@blas_limited
def train_inverse(model: FSMModel | None, logs: Sequence[Log] | None = None, *,
                  records: Sequence[tuple[np.ndarray, np.ndarray]] | None = None, nh: int | None = None,
                  delta: float | None = None, mode: str = "path", lag: int = 10, gamma: float | None = None,
                  sigma: float | None = None, n_train: int = 3000, keep: int = 300, step: float = 0.05,
                  max_error: float | None = None, seed: int = 0, cutoff_hz: float | None = None,
                  progress: Callable[[str], None] | None = None) -> InverseFit:
    """Train and prune the inverse hysteresis from FSM logs and an identified model.

    Parameters
    ----------
    model : FSMModel
        Identified model; its linear part turns the logged angle into h, and its
        hysteresis gives the nominal slope d.
    logs : sequence of Log
        Large-amplitude FSM logs (SISO).
    records : sequence of (h, u), optional
        Use these (h, u) records instead of logs (h already known).
    nh : int, optional
        Regressor depth; chosen among 1 and 2 by LOO error when not given.
    delta : float, optional
        Path step between memory points (V of h); default 2 % of the training range of h.
    mode : {"path", "time"}
        Lags along the path (default) or every ``lag`` samples in time (the paper's literal form).
    gamma, sigma : float, optional
        LS-SVM hyperparameters; chosen by exact LOO on a grid when not given.
    n_train, keep, step, max_error
        Training subsample size and the pruning rule (docs/api.md).
    seed : int
        Seed of the subsample.
    progress : callable, optional
        Receives one-line progress messages.

    Returns
    -------
    InverseFit
    """
    say = reporter(progress)
    if mode not in ("path", "time"):
        raise ConfigError(f"regressor mode '{mode}' is not 'path' or 'time'", field="regressor")
    _check_training_options(nh=nh, delta=delta, lag=lag, gamma=gamma, sigma=sigma, n_train=n_train, keep=keep,
                            step=step, max_error=max_error, seed=seed, cutoff_hz=cutoff_hz)
    recs = list(records or []) + _log_records(model, logs or [], cutoff_hz)
    if not recs:
        raise ConfigError("no training data: give logs or records", field="logs")
    h_all = np.concatenate([r[0] for r in recs])
    span = float(np.ptp(h_all))
    if span <= 0:
        raise ConfigError("the logs carry no hysteresis excitation (h is constant)", field="logs")
    delta = 0.02 * span if delta is None else float(delta)
    rev = 0.1 * delta
    d_nom = model.hysteresis[0].d if (model is not None and model.hysteresis) else 1.0
    best, search = _search_depth(recs, [nh] if nh else [1, 2], delta, rev, mode, lag, gamma, sigma, n_train, seed, say)
    loo, depth, g, s, Xn, Y, pick, mean, std = best
    say(f"pruning {pick.size} -> {min(keep, pick.size)} support vectors (nh={depth}, gamma={g:g}, sigma={s:g})")
    path = prune_path(Xn[pick], Y[pick], g, s, min(keep, pick.size), step, max_error=max_error,
                      progress=(lambda n, n0: say(f"  {n}/{n0} support vectors")) if progress else None)
    m = path.model
    m = LSSVMModel(m.alpha, m.b, pick[m.support], m.X_support, m.gamma, m.sigma)
    train_rmse = float(np.sqrt(np.mean((m.predict(Xn) - Y) ** 2)))
    fit_info = {"loo_rmse_V": loo, "train_rmse_V": train_rmse, "n_train": int(pick.size),
                "n_support": m.n_support, "nh": depth, "delta_V": delta, "search": search,
                "pruning_sizes": list(path.sizes), "stopped_by": path.stopped_by}
    inv = InverseHysteresis(m, depth, delta, rev, mode, lag, mean, std, d_nom, {"fit": fit_info})
    return InverseFit(inv, depth, loo, train_rmse, int(pick.size), path.sizes, search)
