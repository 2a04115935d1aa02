import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest

from apt_design.io import make_log


@pytest.fixture
def siso_log():
    t = np.arange(200) * 1e-4
    return make_log(t, u=np.sin(2 * np.pi * 50 * t), y=20 * np.sin(2 * np.pi * 50 * t + 0.1),
                    meta={"device": "fsm", "excitation": "sine"})


@pytest.fixture
def write_csv(tmp_path):
    """Write raw CSV text to a file and return its path."""

    def _w(text, name="bad.csv"):
        p = tmp_path / name
        p.write_text(text)
        return p

    return _w


@pytest.fixture
def write_npz(tmp_path):
    def _w(name="bad.npz", **cols):
        p = tmp_path / name
        np.savez(p, **cols)
        return p

    return _w


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    # as the commands do (apt_design.threads): small dense problems run faster on one BLAS thread
    from apt_design.threads import limit_blas_threads

    limit_blas_threads()


CLASS_SEEDS = (100, 101, 102, 103, 104, 105, 106, 107, 114, 116)
"""Plants of ``apt_design.sim.fsm_class`` (seeds 100-119, none seen while developing a default) that the
default chain and the identification's class checks share: one to four modes, zero pairs, Bouc-Wen exponents
1, 1.5 and 2 (``tests/test_identify_class.py`` checks the coverage)."""
FAST_SEEDS = (106,)
"""What ``make test`` runs of :data:`CLASS_SEEDS` (three modes, two zero pairs, n = 1.5; the tutorial's chain in
``tests/test_docs.py`` is another plant, n = 2); ``make test-class`` (``APT_DESIGN_CLASS=full``, run by CI after
``make test``) runs them all, and :data:`CHAIN_EXTRA`."""
FULL = os.environ.get("APT_DESIGN_CLASS") == "full"
CHAIN_EXTRA = ("prototype", "recipe:302") if FULL else ()
"""``make test-class``: the same chain on the prototype's logs, and as one recipe of defaults on another plant."""


def representative(cases, ids, keep) -> list:
    """``cases`` for ``pytest.mark.parametrize`` with their ``ids``; those whose id is not in ``keep`` marked
    ``sweep``: ``make test`` runs the representative ones, ``make test-class`` the rest (``-m sweep``)."""
    return [pytest.param(*(c if isinstance(c, tuple) else (c,)), id=str(i),
                         marks=() if i in keep else pytest.mark.sweep) for c, i in zip(cases, ids)]


def class_seeds() -> tuple:
    """The class plants this run checks: :data:`CLASS_SEEDS` under ``APT_DESIGN_CLASS=full``, else
    :data:`FAST_SEEDS`."""
    return CLASS_SEEDS if FULL else FAST_SEEDS


@pytest.fixture(scope="session")
def class_chains(tmp_path_factory):
    """Every plant of :func:`class_seeds` and :data:`CHAIN_EXTRA` from its logs to headers with default options
    (``benchmarks/default_chain.py``, each command through its console entry point, two plants at a time);
    ``(rows by seed, root folder)``: a class seed's files are in ``root / f"s{seed}"``."""
    sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "benchmarks"))
    from default_chain import run_chains

    root = tmp_path_factory.mktemp("chains")
    rows = run_chains([*class_seeds(), *CHAIN_EXTRA], str(root), in_process=True)
    keep = Path(__file__).resolve().parents[1] / "out" / "test-artefacts"  # the figures of this run, to read after it
    keep.mkdir(parents=True, exist_ok=True)
    (keep / "default_chain_rows.jsonl").write_text("".join(json.dumps(r) + "\n" for r in rows))
    return {r["seed"]: r for r in rows}, root


SHARED_SESSION_FIXTURES = ("class_chains",)


def _shares_a_module_fixture(item) -> bool:
    info = getattr(item, "_fixtureinfo", None)
    defs = getattr(info, "name2fixturedefs", {}) if info is not None else {}
    return any(d.scope in ("module", "class") for fds in defs.values() for d in fds)


def pytest_collection_modifyitems(config, items):
    """Scheduling for ``make test`` (``--dist loadgroup``): the tests of a module that share a module-scoped
    fixture (a recipe run, a sweep of plants) go to one worker together, every other test on its own to
    whichever worker is free. Order: the tests marked slow, then those groups, then the rest: the long work
    starts first and the short tests fill in at the end. (With ``--dist loadfile`` one worker ran a 600-s
    module of short tests at the end while the other idled.)"""
    grouped = set()
    for item in items:
        shared = [f for f in SHARED_SESSION_FIXTURES if f in getattr(item, "fixturenames", ())]
        if shared:  # one worker computes a session fixture once for every module that uses it
            item.add_marker(pytest.mark.xdist_group(shared[0]))
            grouped.add(item.nodeid)
        elif _shares_a_module_fixture(item):
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
            grouped.add(item.nodeid)

    def rank(item):
        return 0 if item.get_closest_marker("slow") else 1 if item.nodeid in grouped else 2
    items.sort(key=rank)  # stable: collection order within each rank
