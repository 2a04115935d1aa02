"""The gimbal-cascade stage: a gimbal model (file or ``paper-gimbal``) in, the cascade file and its figure out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from ..errors import ConfigError
from ..io.files import check_outputs
from ..models.gimbal import PAPER_GIMBAL
from ..models.modelfile import load_gimbal_model
from ..report.figures import cascade_figure
from ..synth.cascade import CascadeDesign, Limits, design_cascade
from ..synth.cascade_file import save_cascade

__all__ = ["CascadeStageResult", "design_gimbal_cascade"]

LIMIT_KEYS = ("voltage", "current", "rate")


@dataclass(frozen=True)
class CascadeStageResult:
    """The design, the cascade file written, and the figure's path (``None`` when not drawn)."""

    design: CascadeDesign
    path: Path
    figure_path: Path | None

    @property
    def figure_paths(self) -> tuple[Path, ...]:
        return (self.figure_path,) if self.figure_path else ()


def design_gimbal_cascade(model, out_path, *, limits=None, figure: bool = True, **options) -> CascadeStageResult:
    """Design the cascade on ``model`` (a gimbal model file or ``"paper-gimbal"``), write it and its figure.

    ``limits`` is a :class:`Limits` or a mapping of some of voltage, current and rate; ``options`` are
    :func:`apt_design.synth.cascade.design_cascade`'s.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> r = design_gimbal_cascade("paper-gimbal", pathlib.Path(tempfile.mkdtemp()) / "c.json", figure=False)
    >>> [round(l.crossover_hz) for l in r.design.axes["el"].loops]
    [500, 100, 20]
    """
    if limits is None:
        limits = Limits()
    elif not isinstance(limits, Limits):
        if not isinstance(limits, dict) or set(limits) - set(LIMIT_KEYS):
            raise ConfigError(f"limits must be a mapping of {', '.join(LIMIT_KEYS)}, not {limits!r}", field="limits")
        limits = Limits(**limits)
    fig_path = Path(out_path).with_suffix(".png")
    check_outputs([out_path, *([(fig_path, "the cascade figure")] if figure else [])],
                  [None if str(model) == "paper-gimbal" else model])
    params = PAPER_GIMBAL if str(model) == "paper-gimbal" else load_gimbal_model(model)
    c = design_cascade(params, limits=limits, **options)
    path = save_cascade(out_path, c)
    fig = None
    if figure:
        fig = fig_path
        cascade_figure(c, fig)
    return CascadeStageResult(c, path, fig)
