"""Running stages with the hash cache: a stage is skipped when its hash and artefacts match the last run.

The hash covers the stage's kind, options and every input: log and weight files by content, earlier
stages by their own hashes (so a change reruns everything downstream), the tool's version and the
recipe's rate. The cache file is rewritten after each stage, atomically, so an interrupted run resumes
at the first stage that did not finish. The same loop runs a plain recipe and each trial of a sweep
(in the trial's own folder, with its own cache).
"""

from __future__ import annotations

import hashlib
import json
import time
from pathlib import Path

from .. import __version__
from ..errors import AptError
from ..io.atomic import json_safe, write_json_atomic
from .loader import REFERENCE_KEYS, Recipe, Stage, stage_refs
from .stages import run_stage

__all__ = ["sha256_file", "stage_hash", "read_cache", "run_cached", "CACHE_NAME"]

CACHE_NAME = ".apt-cache.json"


def sha256_file(p) -> str:
    """SHA-256 of a file's bytes (hex)."""
    return hashlib.sha256(Path(p).read_bytes()).hexdigest()


def stage_hash(recipe: Recipe, st: Stage, done: dict) -> str:
    """The cache key of a stage given the records of the stages it reads (``done``)."""
    h = hashlib.sha256()
    plain = {k: v for k, v in st.spec.items() if k not in REFERENCE_KEYS and k != "logs"}  # options, weights, …
    h.update(json.dumps({"spec": plain, "fs": recipe.fs, "tool": __version__}, sort_keys=True, default=str).encode())
    for key in ("weights", "source"):
        w = st.spec.get(key)
        if isinstance(w, str) and recipe.resolve(w).is_file():  # a weights or model file: its content counts
            h.update(sha256_file(recipe.resolve(w)).encode())
    for lg in st.spec.get("logs", []):
        h.update(sha256_file(recipe.resolve(lg)).encode())
    for ref in stage_refs(st.spec):
        h.update(done[ref]["hash"].encode())
    if st.kind == "report" and "data" in st.spec:
        for p in sorted(recipe.resolve(st.spec["data"]).glob("fsm_*.npz")):
            h.update(sha256_file(p).encode())
    return h.hexdigest()


def read_cache(p: Path, say) -> dict:
    """The stage cache; an unreadable one (truncated, edited, not ours) only means every stage reruns."""
    try:
        d = json.loads(p.read_text(encoding="utf-8"))
    except (ValueError, RecursionError, OSError):
        d = None
    if not isinstance(d, dict) or not all(isinstance(v, dict) for v in d.values()):
        say(f"{p.name} is unreadable: every stage reruns")
        return {}
    return d


def _intact(prev, h: str, out: Path) -> bool:
    return bool(prev) and prev.get("hash") == h and all(
        (out / a).is_file() and sha256_file(out / a) == s for a, s in prev.get("artefacts", {}).items())


def run_cached(recipe: Recipe, st: Stage, done: dict, out: Path, cache: dict, say, label: str) -> dict:
    """Run one stage into ``out`` unless the cache holds it intact; returns its record (also put in ``cache``,
    which the caller writes). ``label`` prefixes the progress lines (``[3/12]``)."""
    h = stage_hash(recipe, st, done)
    prev = cache.get(st.name)
    if _intact(prev, h, out):
        say(f"{label} {st.name} ({st.kind}): unchanged, cached")
        return prev
    say(f"{label} {st.name} ({st.kind}) ...")
    t0 = time.perf_counter()
    try:
        arts, summary = run_stage(recipe, st, done, out, say)
    except AptError as exc:
        raise type(exc)(f"stage '{st.name}' (line {st.line}): {exc}", path=recipe.path) from None
    rec = json_safe({"hash": h, "kind": st.kind, "artefacts": {a: sha256_file(out / a) for a in arts},
                     "main": arts[0] if arts else None, "summary": summary, "seconds": time.perf_counter() - t0})
    cache[st.name] = rec
    say(f"      done in {rec['seconds']:.1f} s: {', '.join(arts)}")
    return rec


def run_stages(recipe: Recipe, stages, done: dict, out: Path, say, *, force: bool = False) -> dict:
    """Run ``stages`` in order into ``out`` with its cache (``out/.apt-cache.json``); ``done`` gets each record."""
    cache_p = out / CACHE_NAME
    cache = read_cache(cache_p, say) if cache_p.is_file() and not force else {}
    for i, st in enumerate(stages, 1):
        done[st.name] = run_cached(recipe, st, done, out, cache, say, f"[{i}/{len(stages)}]")
        write_json_atomic(cache_p, cache)  # after each stage: an interrupted run resumes here
    return done
