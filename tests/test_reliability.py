"""apt-run when things go wrong around it: killed at every stage, a full disk, a read-only folder.

A SIGKILL (no chance to clean up) is sent as each stage starts, the run resumed each time, and
the final results.json must equal an uninterrupted run's byte for byte. A disk that fills up while
an artefact is written must give one line, exit 2, no partial file and a run that resumes.
"""

from __future__ import annotations

import errno
import os
import re
import signal
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import run_in_process
from test_recipe import SMALL

from apt_design.cli import run as cli_run

EXE = Path(sys.executable).parent
RECIPE = SMALL  # model, pi, header, sim, report
N_STAGES = 5


@pytest.fixture(scope="module")
def recipe(tmp_path_factory):
    p = tmp_path_factory.mktemp("rel") / "r.yaml"
    p.write_text(RECIPE)
    return p


@pytest.fixture(scope="module")
def reference(recipe, tmp_path_factory):
    out = tmp_path_factory.mktemp("ref") / "out"
    subprocess.run([str(EXE / "apt-run"), str(recipe), "--out", str(out), "-q"], check=True, capture_output=True)
    return (out / "results.json").read_bytes()


def _kill_when_stage_starts(recipe, out, k):
    """Run until stage k announces itself, then SIGKILL; True if the kill landed before the run ended."""
    proc = subprocess.Popen([str(EXE / "apt-run"), str(recipe), "--out", str(out), "-v"], stdout=subprocess.DEVNULL,
                            stderr=subprocess.PIPE, text=True)
    for line in proc.stderr:
        if re.search(rf"\[{k}/{N_STAGES}\] ", line):
            proc.send_signal(signal.SIGKILL)
            break
    proc.wait()
    return proc.returncode == -signal.SIGKILL


def test_killed_at_every_stage_resumes_to_the_same_results(recipe, reference, tmp_path):
    out = tmp_path / "out"
    killed = [k for k in range(1, N_STAGES + 1) if _kill_when_stage_starts(recipe, out, k)]
    assert len(killed) >= N_STAGES - 1  # the last stages can finish before the signal lands
    r = subprocess.run([str(EXE / "apt-run"), str(recipe), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr  # a lock left by a killed process is taken over
    assert (out / "results.json").read_bytes() == reference
    assert not [p.name for p in out.iterdir() if p.name.startswith(".") and p.name != ".apt-cache.json"]


def _run_in_process(argv, capsys):
    code, _, err = run_in_process(cli_run.main, argv, capsys)
    return code, err


def test_a_full_disk_gives_one_line_no_partial_file_and_resumes(recipe, reference, tmp_path, capsys, monkeypatch):
    import apt_design.io.atomic as atomic

    real = atomic.os.replace
    calls = {"n": 0}

    def replace_then_fill_up(src, dst):
        calls["n"] += 1
        if calls["n"] == 3:  # the third artefact: the disk is full
            raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), str(dst))
        return real(src, dst)

    out = tmp_path / "out"
    monkeypatch.setattr(atomic.os, "replace", replace_then_fill_up)
    code, err = _run_in_process(["apt-run", str(recipe), "--out", str(out), "-q"], capsys)
    assert code == 2 and err.count("\n") == 1 and "No space left on device" in err, err
    assert not [p.name for p in out.iterdir() if p.name.startswith(".") and p.name != ".apt-cache.json"]
    monkeypatch.setattr(atomic.os, "replace", real)
    code, err = _run_in_process(["apt-run", str(recipe), "--out", str(out), "-q"], capsys)
    assert code == 0, err
    assert (out / "results.json").read_bytes() == reference


def test_a_read_only_output_folder_gives_one_line(recipe, tmp_path, capsys, monkeypatch):
    out = tmp_path / "ro"
    out.mkdir()
    out.chmod(0o555)
    if os.geteuid() == 0:  # root writes into read-only folders: refuse the artefact writes as they are for a user
        import apt_design.io.atomic as atomic

        def refuse(*args, **kwargs):
            raise PermissionError(errno.EACCES, os.strerror(errno.EACCES), str(out))

        monkeypatch.setattr(atomic.tempfile, "mkstemp", refuse)
    try:
        code, err = _run_in_process(["apt-run", str(recipe), "--out", str(out), "-q"], capsys)
    finally:
        out.chmod(0o755)
    assert code == 2 and err.count("\n") == 1 and "ermission denied" in err, err
