"""The names of the signals the rig tools generate, for the generators and the commands alike.

A module of plain constants at the bottom of the package: the command-line layer reads them to
write its help and checks without loading the numerical stack, so a long command can say its first
line at once (numpy, scipy and python-control take seconds to load on a busy machine).
"""

from __future__ import annotations

__all__ = ["EXCITATIONS", "GIMBAL_EXCITATIONS", "VELOCITY_LEVELS"]

EXCITATIONS = ("chirp", "multisine", "sine", "am-sine", "triangle", "square", "random", "step")
"""FSM excitation and reference kinds (:func:`apt_design.sim.excitation.excitation`)."""
GIMBAL_EXCITATIONS = ("step", "velocity", "chirp", "multisine", "sine", "triangle", "square", "random")
"""Gimbal log kinds (:func:`apt_design.sim.generate.generate_gimbal_log`)."""
VELOCITY_LEVELS = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
"""Default rates (rad/s) of the gimbal's constant-velocity runs (the Stribeck curve's points)."""
