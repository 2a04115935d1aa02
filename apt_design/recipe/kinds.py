"""The registry of recipe stage kinds: each kind declared once, with its inputs, its options and its runner.

A runner module declares a kind with :func:`stage_kind`; the recipe engine validates every stage
against :data:`REGISTRY` before anything runs (unknown keys, missing inputs, unknown options, each
named with the file and line) and runs it through the kind's ``run``. Adding a stage kind is one
decorated function.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Callable

from ..errors import ConfigError

__all__ = ["StageKind", "REGISTRY", "stage_kind", "stage_options"]


@dataclass(frozen=True)
class StageKind:
    """One stage kind: ``inputs`` the keys a stage must give, ``optional`` the keys it may give, ``options``
    the names allowed under ``options``; ``run(recipe, stage, done, out, say, logs) -> (artefacts, summary)``."""

    name: str
    run: Callable
    inputs: frozenset
    optional: frozenset
    options: frozenset
    summary: str = ""

    def unknown_options(self, options: dict) -> list:
        return sorted(set(options) - self.options)


REGISTRY: dict[str, StageKind] = {}
"""Every stage kind by name, in the order declared."""


def stage_kind(name: str, *, inputs=(), optional=(), options=()):
    """Declare the decorated runner as the stage kind ``name`` (see :class:`StageKind`)."""
    def register(run):
        doc = (run.__doc__ or "").strip().splitlines()
        REGISTRY[name] = StageKind(name, run, frozenset(inputs), frozenset(optional), frozenset(options),
                                   doc[0] if doc else "")
        return run
    return register


def stage_options(st) -> dict:
    """The stage's ``options`` mapping, refused (naming the stage) when it holds a name its kind does not take."""
    kind = REGISTRY[st.kind]
    o = dict(st.spec.get("options", {}))
    bad = kind.unknown_options(o)
    if bad:
        raise ConfigError(f"unknown option(s) {bad} for {st.kind} (allowed: {', '.join(sorted(kind.options)) or 'none'})",
                          field=f"stages.{st.name}.options")
    return o
