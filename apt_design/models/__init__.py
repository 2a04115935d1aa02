"""Plant models: FSM (linear + Bouc-Wen), gimbal (motors + LuGre), the multi-target terminal."""

from .fsm import FSMModel, Mode, balance_ss, fsm_linear, paper_prototype_fsm, paper_sim_fsm
from .gimbal import PAPER_GIMBAL, GimbalParams, GimbalPlant, LuGre, Motor
from .hysteresis import PAPER_PROTOTYPE_BOUC_WEN, PAPER_SIM_BOUC_WEN, BoucWen
from .modelfile import load_fsm_model, load_gimbal_model, save_fsm_model, save_gimbal_model
from .terminal import Terminal, spot_pixels

__all__ = ["FSMModel", "Mode", "balance_ss", "fsm_linear", "paper_sim_fsm", "paper_prototype_fsm",
           "BoucWen", "PAPER_SIM_BOUC_WEN", "PAPER_PROTOTYPE_BOUC_WEN", "GimbalParams", "GimbalPlant",
           "LuGre", "Motor", "PAPER_GIMBAL", "Terminal", "spot_pixels", "load_fsm_model",
           "save_fsm_model", "load_gimbal_model", "save_gimbal_model"]
