"""The likelihood of an output-error fit over several logs: each log's weight and residual level, and the BIC.

Each log has its own unknown noise level; weighting every log by the inverse of its residual level makes
the fit's cost the Gaussian likelihood (docs/identify.md), and the BIC of that likelihood chooses the order
and the structure.
"""

from __future__ import annotations

from typing import Sequence

import numpy as np

from ..io.logs import Log

__all__ = ["log_weights", "residual_levels", "log_likelihood_bic"]


def log_weights(logs: Sequence[Log], sigma=None) -> list:
    """Residual weight of each log: 1/(σᵢ·√N) for residual levels ``sigma`` (one per log, the units of y;
    N all samples), so that the weighted cost is the Gaussian likelihood's; without ``sigma``, 1/(std(yᵢ)·√nᵢ)
    (every log's relative error counts the same), the start before any residual level is known.

    Examples
    --------
    >>> from apt_design.io import make_log
    >>> t = np.arange(400) * 1e-4
    >>> logs = [make_log(t, u=np.sin(50 * t), y=np.sin(50 * t), meta={})] * 2
    >>> [round(float(w * np.sqrt(800) * 0.01), 6) for w in log_weights(logs, [0.01, 0.02])]
    [1.0, 0.5]
    """
    if sigma is None:
        return [1.0 / (max(float(np.std(lg.y[:, 0])), 1e-12) * np.sqrt(lg.n)) for lg in logs]
    sigma = np.asarray(sigma, float)
    if sigma.shape != (len(logs),) or not np.all(np.isfinite(sigma)) or np.any(sigma <= 0):
        raise ValueError(f"sigma must be one positive residual level per log ({len(logs)}), got {sigma!r}")
    n_all = sum(lg.n for lg in logs)
    return [1.0 / (float(s) * np.sqrt(n_all)) for s in sigma]


def residual_levels(fit, rel_floor: float = 1e-7) -> np.ndarray:
    """RMS of each log's raw residual (the units of y), at least ``rel_floor`` times the log's std: the
    per-log noise levels that weight the next fit as the likelihood does (a log the model misses
    weighs less, as its residual says; ``tests/test_oe_weights.py``).
    """
    std = np.array([max(float(np.std(lg.y[:, 0])), 1e-12) for lg in fit.problem.logs])
    return np.maximum(np.asarray(fit.rms_rel, float) * std, rel_floor * std)


def log_likelihood_bic(rms: Sequence[float], n_samples: Sequence[int], n_params: int) -> float:
    """BIC of a fit whose logs each have their own unknown noise variance (estimated by the residual's):
    Σᵢ nᵢ·log(rmsᵢ²) + k·log N. It does not depend on how the fit weighted the logs.

    Examples
    --------
    >>> round(log_likelihood_bic([1.0, 1.0], [500, 500], 2) / float(np.log(1000)), 6)
    2.0
    """
    rms, n_samples = np.asarray(rms, float), np.asarray(n_samples, float)
    return float(np.sum(n_samples * np.log(np.maximum(rms, 1e-300) ** 2)) + n_params * np.log(n_samples.sum()))
