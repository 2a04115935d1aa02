"""LS-SVM regression as a scikit-learn-style estimator: ``fit``, ``predict``, ``score``, ``get_params``.

The functions of :mod:`apt_design.lssvm.core` follow the LS-SVM literature (Suykens), where γ is
the *regularisation*; scikit-learn's kernel estimators use ``gamma`` for the *kernel
coefficient* (k = exp(−gamma·‖x − z‖²)) and ``C`` for the regularisation. This class takes the
scikit-learn spelling, so ``SVR(C=..., gamma=...)`` users read it right:

- ``C`` (alias ``reg``): regularisation, the LS-SVM γ (larger fits the data more closely);
- ``sigma``: RBF width, k = exp(−‖x − z‖² / (2σ²)) (there is no ``gamma`` parameter, on purpose);
- ``keep``: prune to this many support vectors after fitting (None keeps all).

It does not import scikit-learn; it follows its estimator conventions (parameters stored
unchanged by ``__init__``, fitted attributes ending in ``_``, ``fit`` returning ``self``).
"""

from __future__ import annotations

import numpy as np

from ..errors import ConfigError
from .core import LSSVMModel, fit, prune

__all__ = ["LSSVMRegressor"]


class LSSVMRegressor:
    """Least-squares SVM regression with an RBF kernel.

    Parameters
    ----------
    C : float or None
        Regularisation (the LS-SVM γ of :func:`apt_design.lssvm.fit`); 1e3 when neither it nor ``reg``
        is given.
    sigma : float
        RBF kernel width.
    keep : int or None
        Support vectors kept by pruning after the fit (None: every training sample).
    reg : float or None
        Alias of ``C`` (give one of them).

    Attributes
    ----------
    model_ : LSSVMModel
        The fitted model (support vectors, α, b).
    n_features_in_ : int

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> X = rng.uniform(-1, 1, (200, 1))
    >>> y = np.sin(3 * X[:, 0])
    >>> est = LSSVMRegressor(C=1e4, sigma=0.5).fit(X, y)
    >>> round(est.score(X, y), 4)
    1.0
    >>> est.get_params()
    {'C': 10000.0, 'keep': None, 'reg': None, 'sigma': 0.5}
    """

    def __init__(self, C: float | None = None, sigma: float = 1.0, keep: int | None = None, reg: float | None = None):
        self.C = C
        self.sigma = sigma
        self.keep = keep
        self.reg = reg

    def get_params(self, deep: bool = True) -> dict:
        """The constructor's parameters, by name."""
        return {"C": self.C, "keep": self.keep, "reg": self.reg, "sigma": self.sigma}

    def set_params(self, **params) -> "LSSVMRegressor":
        """Set constructor parameters (unknown names are refused)."""
        for k, v in params.items():
            if k not in self.get_params():
                raise ConfigError(f"unknown parameter '{k}' (choose from {', '.join(self.get_params())})", field=k)
            setattr(self, k, v)
        return self

    def _regularisation(self) -> float:
        if self.reg is not None and self.C is not None and self.reg != self.C:
            raise ConfigError("give C or reg (they are the same regularisation), not both", field="reg")
        value = self.reg if self.reg is not None else (self.C if self.C is not None else 1e3)
        return float(value)

    def fit(self, X, y) -> "LSSVMRegressor":
        """Fit on samples ``X`` (n, d) or (n,) and targets ``y`` (n,); returns ``self``."""
        X = np.asarray(X, float)
        X = X[:, None] if X.ndim == 1 else X
        y = np.asarray(y, float).ravel()
        reg = self._regularisation()
        if self.keep is not None and self.keep < y.size:
            self.model_: LSSVMModel = prune(X, y, reg, float(self.sigma), int(self.keep))
        else:
            self.model_ = fit(X, y, reg, float(self.sigma))
        self.n_features_in_ = X.shape[1]
        return self

    def predict(self, X) -> np.ndarray:
        """Predictions at the rows of ``X``."""
        if not hasattr(self, "model_"):
            raise ConfigError("this LSSVMRegressor is not fitted yet; call fit(X, y) first", field="model_")
        X = np.asarray(X, float)
        X = X[:, None] if X.ndim == 1 else X
        if X.shape[1] != self.n_features_in_:
            raise ConfigError(f"X has {X.shape[1]} features, the model was fitted on {self.n_features_in_}",
                              field="X")
        return self.model_.predict(X)

    def score(self, X, y) -> float:
        """Coefficient of determination R² of the predictions (as scikit-learn's regressors)."""
        y = np.asarray(y, float).ravel()
        res = y - self.predict(X)
        tot = y - y.mean()
        return float(1.0 - (res @ res) / (tot @ tot)) if tot @ tot > 0 else float(res @ res == 0)

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.get_params().items() if v is not None)
        return f"LSSVMRegressor({args})"
