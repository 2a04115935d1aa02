"""What every stage runner reads from its recipe entry: the artefacts of earlier stages."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError

__all__ = ["artefact_path", "stage_law", "gathered"]


def artefact_path(done: dict, ref: str, out: Path) -> Path:
    """The main artefact of the finished stage ``ref``."""
    return out / done[ref]["main"]


def gathered(rec: dict) -> list:
    """The per-trial entries of a gathered record (``done[name]`` of a sweep's per-trial stage, as a stage that
    runs once sees it): each ``{"trial", "params", "ok", "error", "main", "summary"}``, ``main`` absolute."""
    if "trials" not in rec:
        raise ConfigError("this stage runs once, not per trial: there is nothing to gather")
    return list(rec["trials"])


def stage_law(st, done: dict, out: Path):
    """The stage's ``controller`` as a composite law, ``(law, extra)``, or ``None`` when it is a controller file.

    A law carries its own feedforward, so a stage naming one may not give ``feedforward`` too.
    """
    from ..models.modelfile import read_json
    from ..synth.composite_file import COMPOSITE_SCHEMA, composite_from_dict

    cpath = artefact_path(done, st.spec["controller"], out)
    cdict = read_json(cpath)
    if cdict.get("schema") != COMPOSITE_SCHEMA:
        return None
    if "feedforward" in st.spec:
        raise ConfigError("a composite law carries its own feedforward; drop 'feedforward'",
                          field=f"stages.{st.name}.feedforward")
    return composite_from_dict(cdict, cpath)
