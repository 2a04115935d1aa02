"""A recipe's ``sweep:`` section: the trials it multiplies the stages into, and ``${name}`` substitution.

A sweep names trial parameters three ways, combined as a product:

- ``matrix``: name → list of values (every combination);
- ``random``: name → a seeded draw, ``{uniform: [lo, hi]}``, ``{loguniform: [lo, hi]}``,
  ``{normal: [mean, sd]}`` or ``{spread: [centre, fraction]}`` (uniform within centre·(1 ± fraction)),
  ``trials`` draws per matrix point;
- ``folders``: a glob (relative to the recipe) of folders, one unit's logs each.

Draw ``k`` uses the generator seeded by ``[seed, k]`` at every matrix point and folder (common random
numbers: two designs compared on a matrix see the same plants). Every trial also has ``trial`` (its id),
``draw`` (k), ``seed`` (``1000·seed + k``, for a stage's own seeded draws), and with folders ``folder`` (the
path) and ``folder_name``. A stage value ``"${name}"`` becomes the parameter itself (a number stays a number);
``${name}`` inside a longer text is replaced by its text.
"""

from __future__ import annotations

import itertools
import math
import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import ConfigError

__all__ = ["Sweep", "Trial", "parse_sweep", "expand_trials", "substitute", "parameters_used", "DISTRIBUTIONS",
           "BUILTIN_PARAMETERS"]

DISTRIBUTIONS = ("uniform", "loguniform", "normal", "spread")
BUILTIN_PARAMETERS = ("trial", "draw", "seed", "folder", "folder_name")
SWEEP_KEYS = ("seed", "trials", "matrix", "random", "folders")
NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,63}")
REF_RE = re.compile(r"\$\{([^}]*)\}")
MAX_TRIALS = 100_000


@dataclass(frozen=True)
class Sweep:
    """The parsed ``sweep:`` section (see the module's docstring)."""

    seed: int = 0
    trials: int = 1
    matrix: dict = field(default_factory=dict)
    random: dict = field(default_factory=dict)
    folders: str | None = None

    @property
    def names(self) -> set:
        return set(self.matrix) | set(self.random) | {"trial", "draw", "seed"} | (
            {"folder", "folder_name"} if self.folders else set())


@dataclass(frozen=True)
class Trial:
    """One trial: its index, id (``t0007``, also its folder under ``OUT/trials``) and parameters."""

    index: int
    id: str
    params: dict


def _fail(msg, path, key, lines):
    return ConfigError(msg, path=path, field=f"sweep.{key}" if key else "sweep",
                       row=lines.get(("sweep", key.split(".")[0])) if key else lines.get(("sweep",)))


def _number(v) -> bool:
    return isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)


def _check_random(name, spec, path, lines) -> tuple:
    key = f"random.{name}"
    if not isinstance(spec, dict) or len(spec) != 1 or next(iter(spec)) not in DISTRIBUTIONS:
        raise _fail(f"a random parameter is one of {{{', '.join(k + ': [a, b]' for k in DISTRIBUTIONS)}}}",
                    path, key, lines)
    dist, ab = next(iter(spec.items()))
    if not isinstance(ab, list) or len(ab) != 2 or not all(_number(x) for x in ab):
        raise _fail(f"{dist} takes two numbers, got {ab!r}", path, key, lines)
    a, b = float(ab[0]), float(ab[1])
    if dist in ("uniform", "loguniform") and not a < b:
        raise _fail(f"{dist} needs lo < hi, got {ab}", path, key, lines)
    if dist == "loguniform" and a <= 0:
        raise _fail("loguniform needs lo > 0", path, key, lines)
    if dist == "normal" and b < 0:
        raise _fail("normal needs sd >= 0", path, key, lines)
    if dist == "spread" and not 0 <= b < 1:
        raise _fail("spread's fraction is in [0, 1)", path, key, lines)
    return dist, a, b


def parse_sweep(d, path, lines: dict) -> Sweep:
    """The ``sweep:`` mapping checked: every problem names the file, the line and the key."""
    if not isinstance(d, dict):
        raise _fail("sweep is a mapping (seed, trials, matrix, random, folders)", path, "", lines)
    for k in d:
        if k not in SWEEP_KEYS:
            raise _fail(f"unknown key '{k}' (allowed: {', '.join(SWEEP_KEYS)})", path, str(k), lines)
    seed, n = d.get("seed", 0), d.get("trials", 1)
    if not isinstance(seed, int) or isinstance(seed, bool) or seed < 0:
        raise _fail(f"seed must be a non-negative integer, got {seed!r}", path, "seed", lines)
    if not isinstance(n, int) or isinstance(n, bool) or n < 1:
        raise _fail(f"trials must be a positive integer, got {n!r}", path, "trials", lines)
    matrix, random = d.get("matrix") or {}, d.get("random") or {}
    for key, m in (("matrix", matrix), ("random", random)):
        if not isinstance(m, dict):
            raise _fail(f"{key} is a mapping of parameter names", path, key, lines)
        for name in m:
            if not isinstance(name, str) or not NAME_RE.fullmatch(name) or name in BUILTIN_PARAMETERS:
                raise _fail(f"parameter name {name!r} is not an identifier, or is one of the built-in "
                            f"{', '.join(BUILTIN_PARAMETERS)}", path, f"{key}.{name}", lines)
    for name, vals in matrix.items():
        if not isinstance(vals, list) or not vals:
            raise _fail("a matrix parameter is a non-empty list of values", path, f"matrix.{name}", lines)
    both = set(matrix) & set(random)
    if both:
        raise _fail(f"{sorted(both)} in both matrix and random", path, "random", lines)
    rnd = {name: _check_random(name, spec, path, lines) for name, spec in random.items()}
    folders = d.get("folders")
    if folders is not None and (not isinstance(folders, str) or not folders.strip()):
        raise _fail("folders is a glob of folders relative to the recipe, e.g. units/*", path, "folders", lines)
    return Sweep(seed, n, dict(matrix), rnd, folders)


def _draw(rng, dist: str, a: float, b: float) -> float:
    if dist == "uniform":
        return float(rng.uniform(a, b))
    if dist == "loguniform":
        return float(np.exp(rng.uniform(np.log(a), np.log(b))))
    if dist == "normal":
        return float(rng.normal(a, b))
    return float(a * (1 + rng.uniform(-b, b)))


def expand_trials(sweep: Sweep, recipe_dir: Path, path=None, lines: dict | None = None) -> tuple[Trial, ...]:
    """Every trial of the sweep, in a fixed order: matrix points, then folders, then draws.

    Examples
    --------
    >>> s = Sweep(seed=1, trials=2, matrix={"k": [1, 2]}, random={"g": ("spread", 10.0, 0.1)})
    >>> ts = expand_trials(s, Path("."))
    >>> [t.id for t in ts], [t.params["k"] for t in ts]
    (['t0000', 't0001', 't0002', 't0003'], [1, 1, 2, 2])
    >>> ts[0].params["g"] == ts[2].params["g"]  # the same draw at every matrix point
    True
    """
    folders = [None]
    if sweep.folders:
        found = sorted(p for p in Path(recipe_dir).glob(sweep.folders) if p.is_dir())
        if not found:
            raise _fail(f"no folder matches {sweep.folders!r} (relative to the recipe)", path, "folders", lines or {})
        folders = found
    points = list(itertools.product(*sweep.matrix.values())) if sweep.matrix else [()]
    total = len(points) * len(folders) * sweep.trials
    if total > MAX_TRIALS:
        raise _fail(f"{total} trials (more than {MAX_TRIALS}): split the study", path, "trials", lines or {})
    draws = []
    for k in range(sweep.trials):
        rng = np.random.default_rng([sweep.seed, k])
        draws.append({name: _draw(rng, *spec) for name, spec in sweep.random.items()})
    out = []
    for point in points:
        for folder in folders:
            for k in range(sweep.trials):
                i = len(out)
                p = dict(zip(sweep.matrix, point)) | draws[k] | {"trial": f"t{i:04d}", "draw": k,
                                                                  "seed": 1000 * sweep.seed + k}
                if folder is not None:
                    rel = folder.relative_to(recipe_dir) if folder.is_relative_to(recipe_dir) else folder
                    p |= {"folder": str(rel), "folder_name": folder.name}
                out.append(Trial(i, f"t{i:04d}", p))
    return tuple(out)


def parameters_used(obj) -> set:
    """The parameter names an object (a stage's spec) refers to with ``${name}``."""
    if isinstance(obj, str):
        return {m.strip() for m in REF_RE.findall(obj)}
    if isinstance(obj, dict):
        return set().union(*(parameters_used(v) for v in obj.values())) if obj else set()
    if isinstance(obj, list):
        return set().union(*(parameters_used(v) for v in obj)) if obj else set()
    return set()


def substitute(obj, params: dict):
    """``obj`` with every ``${name}`` replaced from ``params`` (a whole-value reference keeps the value's type).

    Examples
    --------
    >>> substitute({"a": "${x}", "b": ["u_${x}.npz"]}, {"x": 3})
    {'a': 3, 'b': ['u_3.npz']}
    """
    if isinstance(obj, str):
        whole = REF_RE.fullmatch(obj)
        if whole:
            return params[whole.group(1).strip()]
        return REF_RE.sub(lambda m: str(params[m.group(1).strip()]), obj)
    if isinstance(obj, dict):
        return {k: substitute(v, params) for k, v in obj.items()}
    if isinstance(obj, list):
        return [substitute(v, params) for v in obj]
    return obj
