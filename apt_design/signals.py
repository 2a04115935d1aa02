"""The names the tools take: the signals the rig tools generate and the choices of the design options, for the
library, the commands and the recipe checks alike.

A module of plain constants at the bottom of the package: the command-line layer and the recipe checks read
them to write help and check options without loading the numerical stack, so a long command can say its first
line at once (numpy, scipy and python-control take seconds to load on a busy machine).
"""

from __future__ import annotations

__all__ = ["EXCITATIONS", "GIMBAL_EXCITATIONS", "VELOCITY_LEVELS", "PI_METHODS", "STRUCTURES", "INVERSES", "SHAPINGS", "INTERSAMPLE"]

EXCITATIONS = ("chirp", "multisine", "sine", "am-sine", "triangle", "square", "random", "step")
"""FSM excitation and reference kinds (:func:`apt_design.sim.excitation.excitation`)."""
GIMBAL_EXCITATIONS = ("step", "velocity", "chirp", "multisine", "sine", "triangle", "square", "random")
"""Gimbal log kinds (:func:`apt_design.sim.generate.generate_gimbal_log`)."""
VELOCITY_LEVELS = (0.005, 0.01, 0.02, 0.05, 0.1, 0.2, 0.5, 1.0)
"""Default rates (rad/s) of the gimbal's constant-velocity runs (the Stribeck curve's points)."""
PI_METHODS = ("target", "relay-zn", "simc", "given")
"""How ``apt-synth pi`` designs (:func:`apt_design.stages.pi.design_fsm_pi`)."""
STRUCTURES = ("series", "two-dof", "additive")
"""Composite-law structures (:class:`apt_design.sim.composite.CompositeLaw`)."""
INVERSES = ("bouc-wen", "lssvm")
"""Composite-law inverses of the hysteresis."""
SHAPINGS = ("auto", "optimal", "filter")
"""Composite-law reference shapings (:func:`apt_design.synth.composite.design_composite`)."""

INTERSAMPLE = ("zoh", "foh", "bl")
"""How a log's input moved between samples: a DAC's hold, straight lines, a smooth band-limited input
(:mod:`apt_design.sim.hold`)."""
