"""The registry of recipe stage kinds: each kind declared once, with its inputs, its options and its runner.

A runner module declares a kind with :func:`stage_kind`; the recipe engine validates every stage
against :data:`REGISTRY` before anything runs (unknown keys, missing inputs, unknown options, each
named with the file and line) and runs it through the kind's ``run``. Adding a stage kind is one
decorated function.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Callable, Mapping

from ..errors import ConfigError

__all__ = ["StageKind", "REGISTRY", "stage_kind", "stage_options", "value_problem", "reference_problem"]


@dataclass(frozen=True)
class StageKind:
    """One stage kind: ``inputs`` the keys a stage must give, ``optional`` the keys it may give, ``options``
    the names allowed under ``options`` with their types (as the library function annotates them:
    ``"float"``, ``"int | None"``, …; ``""`` when any value goes); ``run(recipe, stage, done, out, say, logs)
    -> (artefacts, summary)``."""

    name: str
    run: Callable
    inputs: frozenset
    optional: frozenset
    options: Mapping[str, str]
    summary: str = ""
    gather: frozenset = frozenset()
    """Keys whose references to per-trial stages of a sweep are gathered: the stage runs once and gets
    every trial's record (``done[ref]["trials"]``)."""
    check: Callable | None = None
    """``check(options, spec, kinds, fs) -> [(key, problem)]``: the kind's own validation of its options and of the
    kinds of the stages it reads (``kinds``: earlier stage name -> kind), run by ``apt-run --check`` and before any
    stage runs, so a recipe that passes the check does not fail later on them."""

    def problems(self, options: dict, spec: dict, kinds: Mapping, fs: float) -> list:
        """(key under the stage, problem) of the kind's own check, or [] when it has none."""
        return list(self.check(options, spec, kinds, fs)) if self.check else []

    def unknown_options(self, options: dict) -> list:
        return sorted(set(options) - set(self.options))

    def bad_values(self, options: dict) -> list:
        """(name, problem) for every option whose value does not have its declared type."""
        out = []
        for k, v in options.items():
            msg = value_problem(self.options.get(k, ""), v)
            if msg:
                out.append((k, msg))
        return out


def value_problem(annotation: str, value) -> str | None:
    """Why ``value`` is not of the annotated type (``"float"``, ``"int | None"``, ``"bool"``, ``"str"``), or None."""
    kinds = {t.strip() for t in annotation.split("|")} if annotation else set()
    known = kinds & {"float", "int", "bool", "str", "None"}
    if not known or kinds - known:
        return None  # a structured value (list, mapping, …): the library checks it
    if value is None:
        return None if "None" in kinds else "must be given (null is not allowed)"
    if "bool" in kinds and isinstance(value, bool):
        return None
    if isinstance(value, bool):
        return f"must be {_describe(kinds)}, got {value!r}"
    if "float" in kinds and isinstance(value, (int, float)):
        return None if math.isfinite(value) else f"must be a finite number, got {value!r}"
    if "int" in kinds and isinstance(value, int):
        return None
    if "str" in kinds and isinstance(value, str):
        return None
    hint = ""
    if isinstance(value, str) and kinds & {"float", "int"}:
        try:
            float(value)
            hint = " (YAML reads a number like 1e-3 as text: write 1.0e-3)"
        except ValueError:
            pass
    return f"must be {_describe(kinds)}, got {value!r}{hint}"


def _describe(kinds) -> str:
    names = {"float": "a number", "int": "an integer", "bool": "true or false", "str": "text", "None": "null"}
    return " or ".join(names[k] for k in ("float", "int", "bool", "str", "None") if k in kinds)


REGISTRY: dict[str, StageKind] = {}
"""Every stage kind by name, in the order declared."""


def stage_kind(name: str, *, inputs=(), optional=(), options=(), gather=(), check=None):
    """Declare the decorated runner as the stage kind ``name`` (see :class:`StageKind`); ``options`` maps each
    option to its type (a sequence of names means untyped); ``gather`` names the keys that gather a sweep's
    trials; ``check`` is the kind's own validation (:attr:`StageKind.check`)."""
    opts = dict(options) if isinstance(options, Mapping) else {k: "" for k in options}

    def register(run):
        doc = (run.__doc__ or "").strip().splitlines()
        REGISTRY[name] = StageKind(name, run, frozenset(inputs), frozenset(optional), opts, doc[0] if doc else "",
                                   frozenset(gather), check)
        return run
    return register


def stage_options(st) -> dict:
    """The stage's ``options`` mapping, refused (naming the stage) when it holds a name its kind does not take."""
    kind = REGISTRY[st.kind]
    o = dict(st.spec.get("options", {}))
    bad = kind.unknown_options(o)
    for k, msg in kind.bad_values(o):
        raise ConfigError(msg, field=f"stages.{st.name}.options.{k}")
    if bad:
        raise ConfigError(f"unknown option(s) {bad} for {st.kind} (allowed: {', '.join(sorted(kind.options)) or 'none'})",
                          field=f"stages.{st.name}.options")
    return o


def reference_problem(spec: dict, key: str, kinds: Mapping, allowed, what: str) -> list:
    """[(key, problem)] when ``spec[key]`` names an earlier stage whose kind is not in ``allowed``."""
    ref = spec.get(key)
    kind = kinds.get(ref) if isinstance(ref, str) else None
    if kind is None or kind in allowed:
        return []
    return [(key, f"'{ref}' is a {kind} stage, not {what} ({', '.join(sorted(allowed))})")]
