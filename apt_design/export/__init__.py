"""Export for firmware: discretisation, realisations, C99 headers from templates, JSON."""

from .discretize import DiscreteController, check_sensitivity, discrete_frequency_error, discretize
from .stage import ExportResult, discrete_loop_margins, export_artefact

__all__ = ["DiscreteController", "discretize", "check_sensitivity", "discrete_frequency_error", "ExportResult",
           "export_artefact", "discrete_loop_margins"]
