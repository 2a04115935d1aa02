"""Controller synthesis: PI baselines, relay/SIMC rules, the gimbal cascade."""

from .pi import (PIDesign, design_pi_margin, design_pi_relay_zn, design_pi_simc, fopdt_fit, relay_experiment,
                 verify_pi)

__all__ = ["PIDesign", "design_pi_margin", "design_pi_relay_zn", "design_pi_simc", "fopdt_fit",
           "relay_experiment", "verify_pi"]
