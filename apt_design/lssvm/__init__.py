"""LS-SVM regression and the inverse-hysteresis feedforward (SPEC 2.3, 7.5)."""

from .core import LSSVMModel, PruneResult, fit, loo_residuals, prune, prune_naive, prune_path, rbf_kernel
from .estimator import LSSVMRegressor
from .hyper import LOOSearch, loo_grid
from .inverse import CompensationCase, InverseHysteresis, compensation_check, load_inverse, save_inverse
from .training import InverseFit, hysteresis_output_from_angle, train_inverse

__all__ = ["LSSVMRegressor", "LSSVMModel", "PruneResult", "fit", "prune", "prune_path", "prune_naive", "loo_residuals",
           "rbf_kernel", "LOOSearch", "loo_grid", "InverseHysteresis", "InverseFit", "train_inverse",
           "save_inverse", "load_inverse", "compensation_check", "CompensationCase",
           "hysteresis_output_from_angle"]
