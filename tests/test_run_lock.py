"""The run lock on ``--out``: racing processes never both hold it, and a dead holder's lock is free."""

from __future__ import annotations

import multiprocessing as mp
import os
import time

import pytest

from apt_design.errors import ConfigError
from apt_design.recipe.engine import LOCK_NAME, out_dir_lock

ROUNDS = 40
HOLD_S = 0.02


def _contend(folder, barrier, log):
    barrier.wait()
    try:
        with out_dir_lock(folder):
            with open(log, "a") as fh:
                fh.write(f"in {os.getpid()} {time.monotonic():.6f}\n")
            time.sleep(HOLD_S)
            with open(log, "a") as fh:
                fh.write(f"out {os.getpid()} {time.monotonic():.6f}\n")
    except ConfigError:
        with open(log, "a") as fh:
            fh.write(f"refused {os.getpid()}\n")


def _race(folder, log):
    ctx = mp.get_context("fork")
    barrier = ctx.Barrier(2)
    procs = [ctx.Process(target=_contend, args=(folder, barrier, log)) for _ in range(2)]
    for p in procs:
        p.start()
    for p in procs:
        p.join(10)
    return [ln.split() for ln in log.read_text().splitlines()]


def _never_two_holders(events):
    holders = 0
    for ev in events:
        if ev[0] == "in":
            holders += 1
            assert holders == 1, events
        elif ev[0] == "out":
            holders -= 1
    assert sum(ev[0] == "in" for ev in events) >= 1, events  # somebody always gets it


@pytest.mark.parametrize("stale", [False, True], ids=["fresh", "stale-lock"])
def test_racing_pairs_never_both_hold_the_lock(tmp_path, stale):
    for i in range(ROUNDS):
        folder = tmp_path / f"r{i}"
        folder.mkdir()
        if stale:  # left by a process that died; its pid may now be anybody's, ours included
            (folder / LOCK_NAME).write_text(str(os.getpid()))
        events = _race(folder, tmp_path / f"log{i}")
        _never_two_holders(events)
        assert not (folder / LOCK_NAME).exists()


def test_a_lock_file_naming_a_live_unrelated_process_is_free(tmp_path):
    (tmp_path / LOCK_NAME).write_text("1")  # init is alive, but holds no lock on the file
    with out_dir_lock(tmp_path):
        assert (tmp_path / LOCK_NAME).read_text() == str(os.getpid())


def test_a_symlinked_lock_is_refused_without_touching_its_target(tmp_path):
    target = tmp_path / "precious.txt"
    target.write_text("keep")
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_NAME).symlink_to(target)
    with pytest.raises(ConfigError, match="run lock"):
        with out_dir_lock(out):
            pass
    assert target.read_text() == "keep"
