"""Every ``Example:`` line of every command's ``--help`` runs on the shipped data and exits 0.

The examples are read from the commands' docstrings (what ``--help`` prints) and run in that
order of dependence in one folder holding a link to ``data/``: the model that ``apt-identify fsm``
writes is the one ``apt-synth mu`` designs on, whose controller ``apt-export`` exports.
"""

import json
import os
import re
import shlex
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent

ORDER = ["apt-identify fsm", "apt-identify gimbal", "apt-identify inverse", "apt-sim predict", "apt-sim generate",
         "apt-synth pi", "apt-synth cascade", "apt-synth hinf", "apt-synth mu", "apt-synth composite", "apt-export"]
"""The examples run here, in this order (each may use the files of the ones before)."""

ELSEWHERE = {"apt-identify scheduled": "a placeholder (LOGS...): the CubeSpec fit runs in tests/test_scheduled*.py",
             "apt-identify frd": "a placeholder file (an analyser's export): tests/test_identify_frd.py",
             "apt-run": "the demo recipe: tests/test_readme.py runs it as make demo does",
             "apt-sim paper-check": "tests/test_cli.py runs it"}
"""Examples this test does not run, and where they are run instead."""


def _examples() -> dict:
    out = {}
    for src in sorted((ROOT / "apt_design" / "cli").glob("*.py")):
        for line in src.read_text(encoding="utf-8").splitlines():
            m = re.match(r"\s*Example: (.+)$", line)
            if m:
                words = shlex.split(m.group(1))
                key = " ".join(words[:2]) if words[0] in ("apt-identify", "apt-sim", "apt-synth") else words[0]
                out[key] = m.group(1)
    return out


def test_every_example_is_run_here_or_named_with_where_it_runs():
    assert set(_examples()) == set(ORDER) | set(ELSEWHERE)


@pytest.fixture(scope="module")
def ran(tmp_path_factory):
    work = tmp_path_factory.mktemp("examples")
    (work / "data").symlink_to(ROOT / "data")
    ex = _examples()
    env = dict(os.environ, PATH=f"{BIN}{os.pathsep}{os.environ.get('PATH', '')}")
    done = {}
    for key in ORDER:  # as a user types it: by the shell, which expands the globs
        r = subprocess.run(["bash", "-c", ex[key]], cwd=work, capture_output=True, text=True, env=env)
        done[key] = r
        if r.returncode:
            break
    return work, done


@pytest.mark.parametrize("key", ORDER)
def test_the_example_exits_0(ran, key):
    work, done = ran
    assert key in done, "an earlier example failed"
    r = done[key]
    assert r.returncode == 0, f"{_examples()[key]}: {r.stderr[-800:]}"
    assert "Traceback" not in r.stderr and "error:" not in r.stderr


def test_the_examples_chain_holds_on_the_plant_that_made_the_shipped_logs(ran):
    # the examples are the default chain on the shipped logs (benchmarks/default_chain.py's "shipped" row): judged,
    # with the default PI beside them, on the paper's plant that generated the logs (data/regenerate.sh)
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from default_chain import judge, shortfalls

    from apt_design.models.modelfile import load_fsm_or_builtin

    work, done = ran
    assert all(k in done and done[k].returncode == 0 for k in ("apt-synth mu", "apt-synth composite"))
    for cmd in (["apt-synth", "pi", "fsm.json", "-o", "pi_default.json"],
                ["apt-export", "mu.json", "-o", "mu_check.h", "--model", "fsm.json", "--json"]):
        r = subprocess.run([str(BIN / cmd[0]), *cmd[1:]], cwd=work, capture_output=True, text=True)
        assert r.returncode == 0, f"{' '.join(cmd)}: {r.stderr[-800:]}"
    dm = json.loads(r.stdout)["discrete_loop_margins"]
    got = judge(work, load_fsm_or_builtin("paper-fsm"), pi="pi_default.json")
    got["margins_export"] = [dm["gain_margin_db"], dm["phase_margin_deg"]]
    assert not shortfalls(got), "; ".join(shortfalls(got))
