"""Report figures: their captions by file-name suffix and the Markdown that shows one."""

from __future__ import annotations

__all__ = ["CAPTIONS", "caption_for", "image_lines"]


CAPTIONS = (("_bode.png", "measured FRF (dots) against the identified model (lines), its ±3σ band, and the "
                          "coherence"),
            ("_hysteresis.png", "hysteresis loops: measured (GL⁻¹ applied to y) against the identified Bouc-Wen"),
            ("_residuals.png", "output-error residual of the identified model on each log"),
            ("_loop.png", "loop d·GL·K with the 1.5-sample delay: Bode with the margins, and the closed-loop step"),
            ("_compensation.png", "hysteresis before and after the LS-SVM inverse (1 Hz sine)"),
            ("_dscales.png", "D-scales per D-K iteration (points) and their rational fits (lines)"),
            ("_weighted.png", "closed loop |S|, |KS|, |T| against the bounds the weights set"),
            ("_los.png", "line-of-sight error of each target, scanning and pointing"),
            ("_spots.png", "CCD spot positions of each target"),
            ("mu.png", "μ upper bound per D-K iteration, and with the reduced controller"),
            ("cascade.png", "gimbal cascade: position step and the response to a torque disturbance"),
            (".png", "figure"))
"""Figure captions by artefact suffix (first match): what the figure shows, not its file name."""


def caption_for(name: str) -> str:
    """What a report figure shows, from its file name.

    Examples
    --------
    >>> caption_for("fsm_model_bode.png").startswith("measured FRF")
    True
    """
    return next(c for suffix, c in CAPTIONS if name.endswith(suffix))


def image_lines(lines: list, name: str, caption: str = "") -> None:
    """Append the Markdown of figure ``name`` (its caption, else the one :func:`caption_for` gives)."""
    text = f"{caption or caption_for(name)} (`{name}`)"
    lines += ([] if lines and lines[-1] == "" else [""]) + [f"![{text}]({name})", ""]
