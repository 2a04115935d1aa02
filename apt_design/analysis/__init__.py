"""Analysis of loops and responses: margins, step metrics."""

from .margins import Margins, StepMetrics, closed_loop_step, loop_margins, pi_controller, step_metrics

__all__ = ["Margins", "StepMetrics", "loop_margins", "step_metrics", "closed_loop_step", "pi_controller"]
