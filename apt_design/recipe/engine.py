"""YAML recipes (``apt-run RECIPE.yaml --out DIR``): every stage from logs to headers, cached.

A recipe has ``name``, ``fs`` and ``stages``, an ordered mapping of stage name → stage. Each stage
has a ``kind`` and the inputs of that kind: log files (paths relative to the recipe), artefacts of
earlier stages (by stage name) and ``options``. Before anything runs the recipe is validated:
unknown keys, wrong types, missing files and references to unknown or later stages (so no cycles)
are reported with the file, line and key. A stage is skipped when the hash of its kind, options and
inputs matches the last run and its artefacts are intact; artefacts are written atomically, so an
interrupted run resumes without redoing finished stages. ``DIR/manifest.json`` lists every artefact
with its SHA-256; a ``report`` stage writes ``report.md`` and ``results.json``.
"""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

import yaml

from ..paper import RIG_FS_HZ
from ..progress import reporter
from .. import __version__
from ..errors import AptError, ConfigError
from ..io.atomic import json_safe, write_json_atomic
from ..io.files import not_a_file
from ..io.yaml_safe import load_yaml
from .kinds import REGISTRY
from .stages import run_stage

__all__ = ["Stage", "Recipe", "load_recipe", "run_recipe", "check_out_dir", "out_dir_lock", "KINDS",
           "STAGE_NAME_RE", "RESERVED_STAGE_NAMES"]

STAGE_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_-]{0,63}")
RESERVED_STAGE_NAMES = frozenset({"manifest"})  # and "report" for any kind but report

KINDS = {name: (set(k.inputs), set(k.optional)) for name, k in REGISTRY.items()}
"""kind -> (required keys, optional keys) of :data:`apt_design.recipe.kinds.REGISTRY`; "options" is always optional."""
REFERENCE_KEYS = {"model", "artefact", "controller", "feedforward", "simulations", "controllers", "cascade",
                  "terminal", "coupling_from"}


@dataclass(frozen=True)
class Stage:
    name: str
    kind: str
    spec: dict
    line: int


@dataclass(frozen=True)
class Recipe:
    path: Path
    name: str
    fs: float
    stages: tuple[Stage, ...]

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
    errors = [ConfigError(f"unknown key '{k}' (allowed: name, fs, stages, description)", path=path, field=k,
                          row=lines.get((k,))) for k in d if k not in ("name", "fs", "stages", "description")]
    fs = d.get("fs", RIG_FS_HZ)
    if isinstance(fs, bool) or not isinstance(fs, (int, float)) or not math.isfinite(fs) or fs <= 0:
        errors.append(ConfigError("fs must be a positive number (Hz)", path=path, field="fs", row=lines.get(("fs",))))
    stages_d = d.get("stages")
    if not isinstance(stages_d, dict) or not stages_d:
        errors.append(ConfigError("stages must be a non-empty mapping", path=path, field="stages",
                                  row=lines.get(("stages",))))
        raise errors[0] if len(errors) == 1 else RecipeErrors(errors)
    stages, seen, errors = [], set(), list(errors)
    for name, spec in stages_d.items():
        try:
            stages.append(_check_stage(name, spec, path, lines, seen))
        except ConfigError as exc:  # keep going: every problem of the recipe is reported at once
            errors.append(exc)
        seen.add(name)
    if errors:
        raise errors[0] if len(errors) == 1 else RecipeErrors(errors)
    return Recipe(path, str(d.get("name", path.stem)), float(fs), tuple(stages))


def _check_stage(name, spec, path, lines, seen) -> Stage:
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
    if "logs" in spec:
        logs = spec["logs"]
        if not isinstance(logs, list) or not all(isinstance(x, str) for x in logs):
            raise ConfigError("logs must be a list of file paths", path=path, field=f"stages.{name}.logs",
                              row=lines.get(("stages", name, "logs"), row))
        for lg in logs:
            p = Path(lg) if Path(lg).is_absolute() else path.parent / lg
            if not p.is_file():
                raise ConfigError(f"log file not found: {lg}", path=path, field=f"stages.{name}.logs",
                                  row=lines.get(("stages", name, "logs"), row))
    for k in REFERENCE_KEYS & set(spec):
        refs = spec[k] if isinstance(spec[k], list) else [spec[k]]
        for ref in refs:
            if not isinstance(ref, str) or ref not in seen:
                raise ConfigError(f"'{ref}' is not an earlier stage (stages run in order; no cycles)",
                                  path=path, field=f"stages.{name}.{k}", row=lines.get(("stages", name, k), row))
    return Stage(name, kind, spec, row or 0)


def _sha(p: Path) -> str:
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def _stage_hash(recipe: Recipe, st: Stage, done: dict) -> str:
    h = hashlib.sha256()
    plain = {k: v for k, v in st.spec.items() if k not in REFERENCE_KEYS and k != "logs"}  # options, weights, …
    h.update(json.dumps({"spec": plain, "fs": recipe.fs, "tool": __version__}, sort_keys=True, default=str).encode())
    for key in ("weights", "source"):
        w = st.spec.get(key)
        if isinstance(w, str) and recipe.resolve(w).is_file():  # a weights or model file: its content counts
            h.update(_sha(recipe.resolve(w)).encode())
    for lg in st.spec.get("logs", []):
        h.update(_sha(recipe.resolve(lg)).encode())
    for k in sorted(REFERENCE_KEYS & set(st.spec)):
        refs = st.spec[k] if isinstance(st.spec[k], list) else [st.spec[k]]
        for ref in refs:
            h.update(done[ref]["hash"].encode())
    if st.kind == "report" and "data" in st.spec:
        for p in sorted(recipe.resolve(st.spec["data"]).glob("fsm_*.npz")):
            h.update(_sha(p).encode())
    return h.hexdigest()


def run_recipe(path, out, *, progress: Callable[[str], None] | None = None, force: bool = False) -> dict:
    """Run (or resume) a recipe into ``out``; returns the manifest."""

    say = reporter(progress)
    recipe = load_recipe(path)
    out = check_out_dir(out)
    out.mkdir(parents=True, exist_ok=True)
    with out_dir_lock(out):
        return _run_locked(recipe, out, say, force)


def check_out_dir(out) -> Path:
    """The output folder, refused when it is empty, the file-system root or the home folder."""
    if out is None or not str(out).strip():
        raise ConfigError("the output folder is empty", field="--out")
    p = Path(out).expanduser()
    r = p.resolve()
    if r == Path(r.anchor) or r == Path.home().resolve():
        raise ConfigError(f"refusing to write a run into {r} (the root or the home folder): give a folder of its own",
                          path=p, field="--out")
    if r.exists() and not r.is_dir():
        raise ConfigError("the output path exists and is not a folder", path=p, field="--out")
    return p


@contextmanager
def out_dir_lock(out: Path):
    """Hold ``out/.apt-lock`` for a run: a second run on the same folder is refused, not interleaved.
    A lock left by a process that no longer exists is taken over."""
    lock = out / ".apt-lock"
    for _ in range(2):
        try:
            fd = os.open(lock, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            try:
                pid = int(lock.read_text().strip() or 0)
            except (OSError, ValueError):
                pid = 0
            if pid and _alive(pid):
                raise ConfigError(f"another apt-run (pid {pid}) is writing this folder; wait for it or use another "
                                  "--out", path=out, field="--out") from None
            lock.unlink(missing_ok=True)
            continue
        with os.fdopen(fd, "w") as fh:
            fh.write(str(os.getpid()))
        break
    try:
        yield
    finally:
        lock.unlink(missing_ok=True)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


def _read_cache(p: Path, say) -> dict:
    """The stage cache; an unreadable one (truncated, edited, not ours) only means every stage reruns."""
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (ValueError, RecursionError, OSError):
        d = None
    if not isinstance(d, dict) or not all(isinstance(v, dict) for v in d.values()):
        say(f"{p.name} is unreadable: every stage reruns")
        return {}
    return d


def _run_locked(recipe, out: Path, say, force: bool) -> dict:
    cache_p = out / ".apt-cache.json"
    cache = _read_cache(cache_p, say) if cache_p.is_file() and not force else {}
    done: dict = {}
    for i, st in enumerate(recipe.stages, 1):
        h = _stage_hash(recipe, st, done)
        prev = cache.get(st.name)
        intact = prev and prev.get("hash") == h and all(
            (out / a).is_file() and _sha(out / a) == s for a, s in prev.get("artefacts", {}).items())
        if intact:
            say(f"[{i}/{len(recipe.stages)}] {st.name} ({st.kind}): unchanged, cached")
            done[st.name] = prev
            continue
        say(f"[{i}/{len(recipe.stages)}] {st.name} ({st.kind}) ...")
        t0 = time.perf_counter()
        try:
            arts, summary = run_stage(recipe, st, done, out, say)
        except AptError as exc:
            raise type(exc)(f"stage '{st.name}' (line {st.line}): {exc}", path=recipe.path) from None
        rec = json_safe({"hash": h, "kind": st.kind, "artefacts": {a: _sha(out / a) for a in arts},
                      "main": arts[0] if arts else None, "summary": summary, "seconds": time.perf_counter() - t0})
        done[st.name] = rec
        cache[st.name] = rec
        write_json_atomic(cache_p, cache)  # after each stage: an interrupted run resumes here
        say(f"      done in {rec['seconds']:.1f} s: {', '.join(arts)}")
    manifest = {"recipe": str(recipe.path), "recipe_sha256": _sha(recipe.path), "name": recipe.name,
                "tool": f"apt-design {__version__}", "stages": done}
    write_json_atomic(out / "manifest.json", manifest)
    return manifest
