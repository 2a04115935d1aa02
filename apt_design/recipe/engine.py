"""``apt-run RECIPE.yaml --out DIR``: a recipe run (or resumed) into its output folder, under a lock.

:mod:`apt_design.recipe.loader` reads and checks the recipe; :mod:`apt_design.recipe.stage_loop`
runs its stages with the hash cache (artefacts written atomically, so an interrupted run resumes
without redoing finished stages); a recipe with a ``sweep:`` section runs its per-trial stages through
:mod:`apt_design.recipe.sweep_run`, in local processes or on a Dask cluster. ``DIR/manifest.json``
lists every artefact with its SHA-256; a ``report`` stage writes ``report.md`` and ``results.json``.
"""

from __future__ import annotations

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
