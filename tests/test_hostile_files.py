"""Malformed input files get one line naming the file (and the column) with exit 2, never a traceback."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

EXE = Path(sys.executable).parent


def _run(*args):
    return subprocess.run([str(EXE / args[0]), *args[1:]], capture_output=True, text=True)


@pytest.fixture()
def files(tmp_path):
    np.savez(tmp_path / "obj.npz", t=np.arange(10.0), u=np.array([object()] * 10, dtype=object), y=np.zeros(10))
    (tmp_path / "bad.csv").write_bytes(b"t,u,y\n0,\xff\xfe,1\n")
    (tmp_path / "list.json").write_text(json.dumps([1, 2, 3]))
    (tmp_path / "deep.json").write_text("[" * 100000 + "]" * 100000)
    (tmp_path / "latin1.json").write_bytes(b'{"schema": "\xe9"}')
    return tmp_path


@pytest.mark.parametrize("args,msg", [
    (("apt-identify", "fsm", "obj.npz", "-o", "m.json"), "cannot be read without pickle"),
    (("apt-identify", "fsm", "bad.csv", "-o", "m.json"), "not UTF-8"),
    (("apt-sim", "predict", "list.json", "obj.npz", "-o", "o.npz"), "is a JSON object, not a list"),
    (("apt-sim", "predict", "deep.json", "obj.npz", "-o", "o.npz"), "nested too deeply"),
    (("apt-sim", "predict", "latin1.json", "obj.npz", "-o", "o.npz"), "not UTF-8"),
])
def test_malformed_files_are_one_line(files, args, msg):
    r = _run(args[0], *[str(files / a) if "." in a and a[0] != "-" else a for a in args[1:]])
    assert r.returncode == 2, r.stderr
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert msg in r.stderr


def test_a_corrupt_stage_cache_only_reruns(tmp_path):
    from apt_design.recipe.engine import run_recipe

    r = tmp_path / "r.yaml"
    r.write_text("name: a\nstages:\n  m:\n    kind: fsm-model\n    source: paper-fsm\n")
    out = tmp_path / "o"
    run_recipe(r, out)
    (out / ".apt-cache.json").write_text('{"m": [1, 2')
    said = []
    run_recipe(r, out, progress=said.append)
    assert any("unreadable" in s for s in said) and (out / "m.json").is_file()


@pytest.mark.parametrize("name", ["two\nlines.json", "esc\x1b[31mred.json", "tab\tand ü $(x).json"])
def test_a_hostile_file_name_stays_on_one_escaped_line(tmp_path, name):
    (tmp_path / name).write_text("not json")
    missing = tmp_path / ("missing " + name)
    for target in (tmp_path / name, missing):
        r = _run("apt-export", str(target), "--fs", "1e4", "--name", "k", "-o", str(tmp_path / "k.h"))
        assert r.returncode == 2 and "Traceback" not in r.stderr
        assert len(r.stderr.strip().splitlines()) == 1 and "\x1b" not in r.stderr, repr(r.stderr)
        assert repr(name)[1:-1] in r.stderr  # the name, escaped
    assert not (tmp_path / "k.h").exists()
