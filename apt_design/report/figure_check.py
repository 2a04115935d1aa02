"""Text that overlaps other text in a drawn figure: the check every written figure can be put through.

Through matplotlib's own renderer: the figure is drawn, every visible non-empty text (titles, axis and
tick labels, legends, annotations) gives its window extent, and two extents that intersect by more
than a pixel in both directions are an overlap. With ``APT_DESIGN_FIGURE_CHECK=FILE`` in the
environment, :func:`apt_design.report.figures.save_figure` appends one JSON line per written figure
to FILE (its path, how many texts, the overlapping pairs), so a whole run's figures can be checked.
"""

from __future__ import annotations

import json
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.text import Text

__all__ = ["Overlap", "text_overlaps", "record_figure_check", "CHECK_ENV"]

CHECK_ENV = "APT_DESIGN_FIGURE_CHECK"
"""The environment variable naming the file that :func:`record_figure_check` appends to."""

TOLERANCE_PX = 1.0
"""Extents may touch: anti-aliasing and padding make adjacent labels share a pixel."""


@dataclass(frozen=True)
class Overlap:
    """Two texts whose drawn extents intersect (``area`` in square pixels at the figure's dpi)."""

    first: str
    second: str
    area: float


def _drawn_texts(fig) -> list:
    """(text, extent) of every non-empty text the renderer draws (a tick outside the view is not drawn)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg

    canvas = fig.canvas if isinstance(fig.canvas, FigureCanvasAgg) else FigureCanvasAgg(fig)
    drawn, plain = [], Text.draw

    def draw(self, renderer):
        plain(self, renderer)
        if self.get_visible() and self.get_text().strip():
            drawn.append(self)

    Text.draw = draw
    try:
        canvas.draw()
    finally:
        Text.draw = plain
    renderer = canvas.get_renderer()
    out = []
    for t in drawn:
        bb = t.get_window_extent(renderer)
        if bb.width > 0 and bb.height > 0 and np.all(np.isfinite(bb.bounds)):
            out.append((t.get_text().strip(), bb))
    return out


def text_overlaps(fig) -> list[Overlap]:
    """Every pair of visible texts of ``fig`` whose drawn extents overlap.

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure, as written (it is drawn here with its own canvas).

    Returns
    -------
    list of Overlap
        Empty when no two texts overlap by more than :data:`TOLERANCE_PX` in both directions.

    Examples
    --------
    >>> from apt_design.report.figures import subplots
    >>> fig, ax = subplots(figsize=(3, 2))
    >>> _ = ax.text(0.5, 0.5, "one"); _ = ax.text(0.5, 0.5, "two")
    >>> [(o.first, o.second) for o in text_overlaps(fig)]
    [('one', 'two')]
    """
    return _overlaps(_drawn_texts(fig))


def _overlaps(texts) -> list[Overlap]:
    out = []
    for i, (a, ba) in enumerate(texts):
        for b, bb in texts[i + 1:]:
            w = min(ba.x1, bb.x1) - max(ba.x0, bb.x0)
            h = min(ba.y1, bb.y1) - max(ba.y0, bb.y0)
            if w > TOLERANCE_PX and h > TOLERANCE_PX:
                out.append(Overlap(a, b, round(w * h, 1)))
    return out


def record_figure_check(fig, path: Path) -> None:
    """Append ``path``'s overlap check to the file :data:`CHECK_ENV` names, when it names one."""
    target = os.environ.get(CHECK_ENV)
    if not target:
        return
    texts = _drawn_texts(fig)  # one draw for both the count and the pairs
    line = {"figure": str(path), "texts": len(texts), "overlaps": [[o.first, o.second, o.area] for o in _overlaps(texts)]}
    with open(target, "a", encoding="utf-8") as f:  # one short line per write: appends from processes interleave whole
        f.write(json.dumps(line) + "\n")
