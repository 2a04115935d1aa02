"""LS-SVM regression and the inverse-hysteresis feedforward (docs/physics.md, LS-SVM)."""

from .core import LSSVMModel, PruneResult, fit, loo_residuals, prune, prune_naive, prune_path, rbf_kernel
from .estimator import LSSVMRegressor
from .hyper import LOOSearch, loo_grid
from ..models.linear_inverse import hysteresis_output_from_angle
from .check import CompensationCase, compensation_check
from .inverse import InverseHysteresis
from .inverse_file import INVERSE_SCHEMA, inverse_from_dict, inverse_to_dict, load_inverse, save_inverse
from ..laws.path_memory import PathMemory
from .training import InverseFit, train_inverse

__all__ = ["LSSVMRegressor", "LSSVMModel", "PruneResult", "fit", "prune", "prune_path", "prune_naive", "loo_residuals",
           "rbf_kernel", "LOOSearch", "loo_grid", "InverseHysteresis", "InverseFit", "train_inverse",
           "save_inverse", "load_inverse", "compensation_check", "CompensationCase",
           "hysteresis_output_from_angle", "PathMemory", "INVERSE_SCHEMA", "inverse_to_dict", "inverse_from_dict"]
