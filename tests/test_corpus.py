"""The bad-input corpus (tests/corpus/): every case gets a one-line error naming what is wrong, exit 2,
no traceback, and nothing written.

Each case is a folder of files and a command (tests/corpus/cases.json, written by
tests/corpus/make_corpus.py). The commands run in-process through the console scripts' entry
points (the same code path as the installed commands, without a process per case).
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
from cli_helpers import run_in_process

from apt_design.cli import export as cli_export
from apt_design.cli import identify as cli_identify
from apt_design.cli import run as cli_run
from apt_design.cli import sim as cli_sim
from apt_design.cli import synth as cli_synth

CORPUS = Path(__file__).resolve().parent / "corpus"
CASES = json.loads((CORPUS / "cases.json").read_text(encoding="utf-8"))
MAINS = {"apt-export": cli_export.main, "apt-identify": cli_identify.main, "apt-run": cli_run.main,
         "apt-sim": cli_sim.main, "apt-synth": cli_synth.main}


def test_the_corpus_is_large_and_covers_every_input_kind():
    assert len(CASES) >= 280
    kinds = {c["id"].split("-")[0] for c in CASES}
    assert {"csv", "npz", "mat", "model", "recipe", "export", "ctrl"} <= kinds


@pytest.mark.parametrize("c", CASES, ids=[c["id"] for c in CASES])
def test_corpus_case(c, tmp_path, capsys):
    work = tmp_path / "case"
    shutil.copytree(CORPUS / "cases" / c["id"], work)
    out = tmp_path / "out"
    out.mkdir()
    before = sorted(p.name for p in work.iterdir())
    argv = [a.replace("{case}", str(work)).replace("{base}", str(CORPUS / "base")).replace("{out}", str(out))
            for a in c["argv"]]
    code, stdout, stderr = run_in_process(MAINS[argv[0]], argv, capsys)
    lines = stderr.strip().splitlines()
    assert code == 2, f"exit {code}: {stderr[-500:]}"
    assert "Traceback" not in stderr
    errors = [ln for ln in lines if ln.startswith("error: ")]
    assert errors and all(ln.startswith(("error: ", "warning: ")) for ln in lines), stderr
    assert len(errors) == 1 or c["id"] == "recipe-many-problems", stderr
    assert c["expect"] in stderr, f"expected {c['expect']!r} in: {stderr}"
    assert not list(out.iterdir()), f"written: {sorted(p.name for p in out.iterdir())}"
    assert sorted(p.name for p in work.iterdir()) == before  # no artefact beside the inputs either


def test_the_docs_quote_the_corpus_counts():
    import collections
    import re

    readme = (Path(__file__).resolve().parent.parent / "docs" / "limits.md").read_text()
    n = collections.Counter(c["id"].split("-")[0] for c in CASES)
    quoted = {"total": r"holds (\d+) bad inputs", "csv": r"(\d+) CSV logs", "npz": r"(\d+) NPZ", "mat": r"(\d+) MAT logs",
              "model": r"(\d+) model files", "recipe": r"(\d+)\s+recipes", "export": r"(\d+) export",
              "ctrl": r"(\d+) controller-file"}
    got = {k: int(re.search(p, readme).group(1)) for k, p in quoted.items()}
    want = {"total": len(CASES), **{k: n[k] for k in quoted if k != "total"}}
    assert got == want
