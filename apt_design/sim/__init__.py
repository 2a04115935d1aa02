"""Simulation: open-loop prediction, excitation signals, synthetic rig logs."""

from .excitation import EXCITATIONS, excitation
from .generate import generate_fsm_log, generate_gimbal_log
from .predict import Prediction, discretize_foh, nrmse, predict, predict_log, simulate_linear, trend_basis, with_trend

__all__ = ["Prediction", "predict", "predict_log", "discretize_foh", "simulate_linear", "nrmse", "trend_basis", "with_trend",
           "EXCITATIONS", "excitation", "generate_fsm_log", "generate_gimbal_log"]
