"""What every stage runner reads from its recipe entry: its options and the artefacts of earlier stages."""

from __future__ import annotations

from pathlib import Path

from ..errors import ConfigError

__all__ = ["artefact_path", "stage_options"]


def stage_options(st, allowed) -> dict:
    """The stage's ``options`` mapping, refused (naming the stage) when it holds a key not in ``allowed``."""
    o = dict(st.spec.get("options", {}))
    bad = set(o) - set(allowed)
    if bad:
        raise ConfigError(f"unknown option(s) {sorted(bad)} for {st.kind} (allowed: {', '.join(sorted(allowed))})",
                          field=f"stages.{st.name}.options")
    return o


def artefact_path(done: dict, ref: str, out: Path) -> Path:
    """The main artefact of the finished stage ``ref``."""
    return out / done[ref]["main"]
