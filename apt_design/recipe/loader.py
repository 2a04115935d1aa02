"""Reading a recipe: the YAML parsed and every stage checked before anything runs.

A recipe has ``name``, ``fs``, ``stages`` (an ordered mapping of stage name → stage) and optionally
``sweep`` (:mod:`apt_design.recipe.sweep`). Each stage has a ``kind`` and the inputs of that kind: log
files (paths relative to the recipe), artefacts of earlier stages (by stage name) and ``options``.
Unknown keys, wrong types, missing files and references to unknown or later stages (so no cycles) are
reported with the file, line and key, every problem at once. In a sweep, a stage that uses a
``${parameter}`` or an artefact of such a stage runs once per trial and is checked for every trial;
a gathering stage (``summary``, ``synth-fleet``) runs once on every trial's artefacts.
"""

from __future__ import annotations

import math
import re
from dataclasses import dataclass
from pathlib import Path

import yaml

from ..paper import RIG_FS_HZ
from ..errors import ConfigError
from ..io.files import not_a_file
from ..io.log_readers import READERS
from ..io.yaml_safe import load_yaml
from .stages import REGISTRY  # every stage kind, registered by importing their modules
from .sweep import Sweep, Trial, expand_trials, parameters_used, parse_sweep, substitute

__all__ = ["Stage", "Recipe", "RecipeErrors", "load_recipe", "stage_refs", "KINDS", "REFERENCE_KEYS",
           "STAGE_NAME_RE", "RESERVED_STAGE_NAMES", "TOP_KEYS"]

TOP_KEYS = ("name", "fs", "stages", "description", "sweep")

STAGE_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_-]{0,63}")
RESERVED_STAGE_NAMES = frozenset({"manifest"})  # and "report" for any kind but report

KINDS = {name: (set(k.inputs), set(k.optional)) for name, k in REGISTRY.items()}
"""kind -> (required keys, optional keys) of :data:`apt_design.recipe.kinds.REGISTRY`; "options" is always optional."""
REFERENCE_KEYS = {"model", "artefact", "controller", "feedforward", "simulations", "controllers", "cascade",
                  "terminal", "coupling_from", "models", "truth", "logs_from", "summaries"}
"""Stage keys whose values name earlier stages (a summary's ``fields`` name theirs as ``stage.field``)."""


@dataclass(frozen=True)
class Stage:
    """One stage: ``spec`` as written (with ``${parameters}`` in a sweep's template); ``per_trial`` when
    it runs once per trial of the sweep."""

    name: str
    kind: str
    spec: dict
    line: int
    per_trial: bool = False

    def for_trial(self, trial: Trial) -> "Stage":
        """This stage with the trial's parameters substituted."""
        return Stage(self.name, self.kind, substitute(self.spec, trial.params), self.line, self.per_trial)


@dataclass(frozen=True)
class Recipe:
    """A checked recipe: its stages in order, and with a ``sweep:`` section the sweep and its trials."""

    path: Path
    name: str
    fs: float
    stages: tuple[Stage, ...]
    sweep: Sweep | None = None
    trials: tuple[Trial, ...] = ()

    def resolve(self, p: str) -> Path:
        q = Path(p)
        return q if q.is_absolute() else (self.path.parent / q)


def _line_map(text: str, path) -> dict:
    """Line (1-based) of every stage key and of every key inside each stage, from the YAML node marks."""
    try:
        root = yaml.compose(text)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise ConfigError(f"invalid YAML: {getattr(exc, 'problem', exc)}", path=path,
                          row=None if mark is None else mark.line + 1) from None
    lines = {}
    if root is None or not isinstance(root, yaml.MappingNode):
        return lines
    for k, v in root.value:
        lines[(k.value,)] = k.start_mark.line + 1
        if k.value == "sweep" and isinstance(v, yaml.MappingNode):
            for sk, _ in v.value:
                lines[("sweep", sk.value)] = sk.start_mark.line + 1
        if k.value == "stages" and isinstance(v, yaml.MappingNode):
            for sk, sv in v.value:
                lines[("stages", sk.value)] = sk.start_mark.line + 1
                if isinstance(sv, yaml.MappingNode):
                    for kk, _ in sv.value:
                        lines[("stages", sk.value, kk.value)] = kk.start_mark.line + 1
    return lines


class RecipeErrors(ConfigError):
    """Several problems in one recipe, one line each (``errors``: the individual :class:`ConfigError`)."""

    def __init__(self, errors):
        self.errors = tuple(errors)
        super().__init__("\n".join(str(e) for e in self.errors))

    def __str__(self) -> str:
        return self.message


def load_recipe(path) -> Recipe:
    """Parse and validate a recipe; every problem names the file, the line and the key, all reported at once."""
    path = Path(path)
    if not path.is_file():
        raise ConfigError(not_a_file(path, "recipe file"), path=path)
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise ConfigError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    d = load_yaml(text, path)  # refuses duplicate keys and alias bombs before anything walks the tree
    lines = _line_map(text, path)
    if not isinstance(d, dict):
        raise ConfigError("a recipe is a mapping with name, fs and stages", path=path)
    errors = [ConfigError(f"unknown key '{k}' (allowed: {', '.join(TOP_KEYS)})", path=path, field=k,
                          row=lines.get((k,))) for k in d if k not in TOP_KEYS]
    fs = d.get("fs", RIG_FS_HZ)
    if isinstance(fs, bool) or not isinstance(fs, (int, float)) or not math.isfinite(fs) or fs <= 0:
        errors.append(ConfigError("fs must be a positive number (Hz)", path=path, field="fs", row=lines.get(("fs",))))
        fs = RIG_FS_HZ  # the stages are still checked, at the default rate
    sweep, trials = None, ()
    if "sweep" in d:
        try:
            sweep = parse_sweep(d["sweep"], path, lines)
            trials = expand_trials(sweep, path.parent, path, lines)
        except ConfigError as exc:
            errors.append(exc)
    stages_d = d.get("stages")
    if not isinstance(stages_d, dict) or not stages_d:
        errors.append(ConfigError("stages must be a non-empty mapping", path=path, field="stages",
                                  row=lines.get(("stages",))))
        raise errors[0] if len(errors) == 1 else RecipeErrors(errors)
    stages, seen, per_trial = [], {}, set()
    for name, spec in stages_d.items():
        try:
            st = _check_swept_stage(name, spec, path, lines, seen, sweep, trials, per_trial, fs)
            stages.append(st)
            if st.per_trial:
                per_trial.add(name)
        except ConfigError as exc:  # keep going: every problem of the recipe is reported at once
            errors.append(exc)
        seen[name] = spec.get("kind") if isinstance(spec, dict) else None
    if errors:
        raise errors[0] if len(errors) == 1 else RecipeErrors(errors)
    return Recipe(path, str(d.get("name", path.stem)), float(fs), tuple(stages), sweep, trials)


def _check_kind_problems(name, kind, spec, path, lines, seen, fs, row) -> None:
    """The kind's own check (its options' values, the kinds of the stages it reads), before any stage runs."""
    for key, msg in REGISTRY[kind].problems(spec.get("options") or {}, spec, seen, fs):
        raise ConfigError(msg, path=path, field=f"stages.{name}.{key}",
                          row=lines.get(("stages", name, key.split(".")[0]), row))


def stage_refs(spec: dict, keys=None) -> list:
    """The earlier stages a stage's spec names (under ``keys``, default every reference key), in order."""
    refs = []
    for k in sorted((REFERENCE_KEYS | {"fields"}) & set(spec) if keys is None else set(keys) & set(spec)):
        if k == "fields":
            vals = spec[k].values() if isinstance(spec[k], dict) else []
            refs += [v.split(".", 1)[0] if isinstance(v, str) else v.get("from") if isinstance(v, dict) else v
                     for v in vals]
        else:
            refs += spec[k] if isinstance(spec[k], list) else [spec[k]]
    return refs


def _check_swept_stage(name, spec, path, lines, seen, sweep, trials, per_trial: set, fs=RIG_FS_HZ) -> Stage:
    """A stage checked as written, or for every trial when it is one of the sweep's per-trial stages."""
    row = lines.get(("stages", name))
    if not isinstance(spec, dict) or "kind" not in spec or spec["kind"] not in REGISTRY:
        return _check_stage(name, spec, path, lines, seen, fs)
    used = parameters_used(spec)
    field = f"stages.{name}"
    if used and sweep is None:
        raise ConfigError(f"uses ${{{sorted(used)[0]}}} but the recipe has no sweep section", path=path,
                          field=field, row=row)
    if sweep is not None and used - sweep.names:
        raise ConfigError(f"${{{sorted(used - sweep.names)[0]}}} is not a sweep parameter (known: "
                          f"{', '.join(sorted(sweep.names))})", path=path, field=field, row=row)
    gather = REGISTRY[spec["kind"]].gather
    if gather:
        if sweep is None:
            raise ConfigError(f"a {spec['kind']} stage gathers the trials of a sweep: the recipe has no sweep "
                              "section", path=path, field=field, row=row)
        if used:
            raise ConfigError(f"a {spec['kind']} stage gathers every trial: it cannot use trial parameters",
                              path=path, field=field, row=row)
        for ref in stage_refs(spec, gather):
            if ref in seen and ref not in per_trial:
                raise ConfigError(f"'{ref}' runs once, not per trial: there is nothing to gather", path=path,
                                  field=field, row=row)
    fans = any(r in per_trial for r in stage_refs(spec) if r not in set(stage_refs(spec, gather)))
    if not (used or (fans and not gather)):
        return _check_stage(name, spec, path, lines, seen, fs)
    st = None
    for tr in trials:
        try:
            st = _check_stage(name, substitute(spec, tr.params), path, lines, seen, fs)
        except ConfigError as exc:
            raise ConfigError(f"trial {tr.id} ({_describe(tr)}): {exc.message}", path=path, field=exc.field,
                              row=exc.row) from None
    return Stage(name, spec["kind"], spec, st.line if st else (row or 0), True)


def _describe(tr: Trial) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in tr.params.items() if k not in ("trial", "draw"))


def _check_stage(name, spec, path, lines, seen, fs=RIG_FS_HZ) -> Stage:
    """One stage of the recipe checked: name, kind, keys, options, log files, references to earlier stages."""
    row = lines.get(("stages", name))
    if not isinstance(name, str) or not STAGE_NAME_RE.fullmatch(name):
        raise ConfigError(f"stage name {name!r} is not an identifier (letters, digits, _ and -, starting with a "
                          "letter or _): its artefacts are named after it", path=path, field="stages", row=row)
    if name in RESERVED_STAGE_NAMES or (name == "report" and isinstance(spec, dict) and spec.get("kind") != "report"):
        raise ConfigError(f"stage name '{name}' is reserved (the tool's own {name} file)", path=path,
                          field=f"stages.{name}", row=row)
    if not isinstance(spec, dict) or "kind" not in spec:
        raise ConfigError("a stage is a mapping with a kind", path=path, field=f"stages.{name}", row=row)
    kind = spec["kind"]
    if kind not in KINDS:
        raise ConfigError(f"unknown kind '{kind}' (known: {', '.join(KINDS)})", path=path,
                          field=f"stages.{name}.kind", row=lines.get(("stages", name, "kind"), row))
    req, opt = KINDS[kind]
    for k in spec:
        if k not in req | opt | {"kind", "options"}:
            raise ConfigError(f"unknown key '{k}' for a {kind} stage (allowed: "
                              f"{', '.join(sorted(req | opt | {'kind', 'options'}))})", path=path,
                              field=f"stages.{name}.{k}", row=lines.get(("stages", name, k), row))
    for k in req:
        if k not in spec:
            raise ConfigError(f"a {kind} stage needs '{k}'", path=path, field=f"stages.{name}", row=row)
    if "options" in spec and not isinstance(spec["options"], dict):
        raise ConfigError("options must be a mapping", path=path, field=f"stages.{name}.options",
                          row=lines.get(("stages", name, "options"), row))
    bad = REGISTRY[kind].unknown_options(spec.get("options") or {})
    for k, msg in REGISTRY[kind].bad_values({k: v for k, v in (spec.get("options") or {}).items() if k not in bad}):
        raise ConfigError(f"{msg}", path=path, field=f"stages.{name}.options.{k}",
                          row=lines.get(("stages", name, "options"), row))
    if bad:
        allowed = ", ".join(sorted(REGISTRY[kind].options)) or "none"
        raise ConfigError(f"unknown option(s) {bad} for a {kind} stage (allowed: {allowed})", path=path,
                          field=f"stages.{name}.options.{bad[0]}", row=lines.get(("stages", name, "options"), row))
    _check_kind_problems(name, kind, spec, path, lines, seen, fs, row)
    if "logs" in spec:
        logs = spec["logs"]
        if not isinstance(logs, list) or not all(isinstance(x, str) for x in logs):
            raise ConfigError("logs must be a list of file paths", path=path, field=f"stages.{name}.logs",
                              row=lines.get(("stages", name, "logs"), row))
        for lg in logs:
            p = Path(lg) if Path(lg).is_absolute() else path.parent / lg
            if not p.is_file():
                why = not_a_file(p, "log file")
                raise ConfigError(f"log file not found: {lg}" if why.endswith("not found") else f"log file {lg} {why}",
                                  path=path,
                                  field=f"stages.{name}.logs", row=lines.get(("stages", name, "logs"), row))
            if p.suffix.lower() not in READERS:
                raise ConfigError(f"{lg} is not a log ({', '.join(sorted(READERS))} files)", path=path,
                                  field=f"stages.{name}.logs", row=lines.get(("stages", name, "logs"), row))
    for k in (REFERENCE_KEYS | {"fields"}) & set(spec):
        for ref in stage_refs(spec, {k}):
            if not isinstance(ref, str) or ref not in seen:
                raise ConfigError(f"'{ref}' is not an earlier stage (stages run in order; no cycles)",
                                  path=path, field=f"stages.{name}.{k}", row=lines.get(("stages", name, k), row))
    return Stage(name, kind, spec, row or 0)


