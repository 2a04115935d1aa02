"""Export for firmware: discretisation, realisations, C99 headers from templates (objects in, text out; the
file-level stage is :mod:`apt_design.stages.export`)."""

from .discretize import DiscreteController, check_sensitivity, discrete_frequency_error, discretize

__all__ = ["DiscreteController", "discretize", "check_sensitivity", "discrete_frequency_error"]
