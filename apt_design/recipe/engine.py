"""``apt-run RECIPE.yaml --out DIR``: a recipe run (or resumed) into its output folder, under a lock.

:mod:`apt_design.recipe.loader` reads and checks the recipe; :mod:`apt_design.recipe.stage_loop`
runs its stages with the hash cache (artefacts written atomically, so an interrupted run resumes
without redoing finished stages); a recipe with a ``sweep:`` section runs its per-trial stages through
:mod:`apt_design.recipe.sweep_run`, in local processes or on a Dask cluster. ``DIR/manifest.json``
lists every artefact with its SHA-256; a ``report`` stage writes ``report.md`` and ``results.json``.
"""

from __future__ import annotations

import fcntl
import os
from contextlib import contextmanager
from pathlib import Path
from typing import Callable

from .. import __version__
from ..errors import ConfigError
from ..io.atomic import write_json_atomic
from ..progress import reporter
from .loader import (KINDS, REFERENCE_KEYS, RESERVED_STAGE_NAMES, STAGE_NAME_RE, Recipe, RecipeErrors, Stage,
                     load_recipe)
from .stage_loop import run_stages, sha256_file
from .sweep_run import run_sweep

__all__ = ["Stage", "Recipe", "RecipeErrors", "load_recipe", "run_recipe", "check_out_dir", "out_dir_lock", "KINDS",
           "REFERENCE_KEYS", "STAGE_NAME_RE", "RESERVED_STAGE_NAMES"]


def run_recipe(path, out, *, progress: Callable[[str], None] | None = None, force: bool = False,
               jobs: int | None = None, scheduler: str | None = None) -> dict:
    """Run (or resume) a recipe into ``out``; returns the manifest.

    Parameters
    ----------
    jobs : int, optional
        A sweep's trials run in this many local processes (default: the core count; 1 runs them here).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of a Dask distributed scheduler: the trials run on its workers instead
        (they need the package and this ``out`` at the same path).
    """
    say = reporter(progress)
    recipe = load_recipe(path)
    out = check_out_dir(out)
    check_out_holds_no_input(recipe, out)
    out.mkdir(parents=True, exist_ok=True)
    with out_dir_lock(out):
        if recipe.sweep is not None:
            done, extra = run_sweep(recipe, out, say, force=force, jobs=jobs, scheduler=scheduler)
        else:
            done, extra = run_stages(recipe, recipe.stages, {}, out, say, force=force), {}
        manifest = {"recipe": str(recipe.path), "recipe_sha256": sha256_file(recipe.path), "name": recipe.name,
                    "tool": f"apt-design {__version__}", "stages": done, **extra}
        write_json_atomic(out / "manifest.json", manifest)
        return manifest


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


INPUT_FILE_KEYS = ("logs", "weights", "source", "data")
"""Stage keys whose values are paths of the user's files (relative to the recipe)."""


def recipe_inputs(recipe: Recipe) -> list[Path]:
    """The user's files a recipe reads: the recipe itself, and every stage's logs, weights, model and data paths."""
    paths = [recipe.path]
    for st in recipe.stages:
        for key in INPUT_FILE_KEYS:
            v = st.spec.get(key)
            for p in (v if isinstance(v, list) else [v]):
                if isinstance(p, str) and "${" not in p and (key != "source" or recipe.resolve(p).exists()):
                    paths.append(recipe.resolve(p))
    return paths


def check_out_holds_no_input(recipe: Recipe, out: Path) -> None:
    """Refuse an output folder that holds (or is) one of the recipe's inputs: a stage's artefact could replace it."""
    r = out.expanduser().resolve()
    for p in recipe_inputs(recipe):
        q = p.resolve()
        if q == r or r in q.parents:
            raise ConfigError(f"the output folder holds the recipe's input {p}: an artefact could overwrite it; give "
                              "--out a folder of its own (for example out/<recipe name>)", path=out, field="--out")


LOCK_NAME = ".apt-lock"
_LOCK_TRIES = 20  # each try loses only to a holder that released and removed the lock in between


def _take_lock(lock: Path) -> int | None:
    """An open descriptor of ``lock`` holding its exclusive ``flock``, or None when another process holds it."""
    for _ in range(_LOCK_TRIES):
        try:
            fd = os.open(lock, os.O_RDWR | os.O_CREAT | os.O_NOFOLLOW | getattr(os, "O_CLOEXEC", 0), 0o644)
        except OSError as exc:
            raise ConfigError(f"cannot take the run lock {lock.name} ({exc.strerror})", path=lock.parent,
                              field="--out") from None
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            return None
        try:  # the holder before us may have removed the file after we opened it: lock the file at the path
            held, now = os.fstat(fd), os.stat(lock, follow_symlinks=False)
            same = (held.st_dev, held.st_ino) == (now.st_dev, now.st_ino)
        except FileNotFoundError:
            same = False
        if same:
            return fd
        os.close(fd)
    raise ConfigError(f"could not take the run lock {lock.name}: other runs keep taking it", path=lock.parent,
                      field="--out")


@contextmanager
def out_dir_lock(out: Path):
    """Hold ``out/.apt-lock`` for a run: a second run on the same folder is refused, not interleaved.

    The lock is the kernel's ``flock`` on that file, so it is held exactly as long as the holding process
    lives: a lock file left by a process that died is free, whatever process now has its pid. The file
    names the holder's pid for the message.
    """
    lock = Path(out) / LOCK_NAME
    fd = _take_lock(lock)
    if fd is None:
        try:
            pid = lock.read_text().strip() or "?"
        except OSError:
            pid = "?"
        raise ConfigError(f"another apt-run (pid {pid}) is writing this folder; wait for it or use another --out",
                          path=out, field="--out")
    try:
        os.ftruncate(fd, 0)
        os.write(fd, str(os.getpid()).encode())
        yield
    finally:
        try:
            lock.unlink(missing_ok=True)  # while still holding it: a waiter that opened it retries on the path
        finally:
            os.close(fd)
