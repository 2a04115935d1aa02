"""Analysis of loops and responses: margins, disk margins, bandwidth, step metrics."""

from ..laws.pi import pi_controller
from .mu import mu_lower, mu_upper
from .margins import (DiskMargin, Margins, StepMetrics, closed_loop_bandwidth, closed_loop_step, disk_margin,
                      loop_margins, step_metrics)

__all__ = ["Margins", "StepMetrics", "DiskMargin", "loop_margins", "disk_margin", "closed_loop_bandwidth",
           "step_metrics", "closed_loop_step", "pi_controller", "mu_upper", "mu_lower"]
