"""Controller synthesis: PI baselines, relay/SIMC rules, the gimbal cascade, H∞ and μ (D-K)."""

from .controller_file import ControllerFile, load_controller, save_controller
from .dk import DKResult, dk_iteration
from .reduction import ReductionResult, reduce_controller, reduce_with_mu
from .hinf import HinfResult, hinf, hinf_fsm, hinf_norm, lft_lower
from .pi import (PIDesign, design_pi_margin, design_pi_relay_zn, design_pi_simc, fopdt_fit, relay_experiment,
                 verify_pi)
from .weights import FSMWeights, fsm_generalized_plant, makeweight

__all__ = ["ControllerFile", "load_controller", "save_controller", "PIDesign", "design_pi_margin", "design_pi_relay_zn", "design_pi_simc", "fopdt_fit",
           "relay_experiment", "verify_pi", "HinfResult", "hinf", "hinf_fsm", "hinf_norm", "lft_lower",
           "DKResult", "ReductionResult", "dk_iteration", "reduce_controller", "reduce_with_mu", "FSMWeights", "fsm_generalized_plant", "makeweight"]
