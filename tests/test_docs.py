"""The docs site is a contract: it builds without a warning, and every runnable block in it runs.

- ``sphinx -W`` builds ``docs/`` (pages, API reference from the docstrings) with no warning;
- every ``console``, ``python`` and ``c`` block of a page runs, in order, in one fresh folder per page
  (``data/`` and ``recipes/`` linked in, so the shipped paths resolve); a C block is compiled as
  ``main.c`` with ``cc -std=c99 -Wall -Wextra -Werror -pedantic``;
- the API reference lists every public name of every package that declares them;
- no document or module cites a specification users cannot read, and the README stays short.
"""

from __future__ import annotations

import importlib
import os
import re
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
DOCS = ROOT / "docs"
PAGES = sorted(DOCS.glob("*.md"))
RUNNABLE = ("console", "python", "c")
FENCE = re.compile(r"^```([\w-]*)\n(.*?)^```$", re.S | re.M)


def blocks(page: Path) -> list[tuple[str, str]]:
    """(language, text) of every fenced block of a page, in order."""
    return [(m.group(1), m.group(2)) for m in FENCE.finditer(page.read_text())]


def console_commands(text: str) -> list[str]:
    """The commands of a console block: a line starting ``$ `` begins one, the lines after it continue it."""
    cmds = []
    for ln in text.splitlines():
        if ln.startswith("$ "):
            cmds.append(ln[2:])
        elif cmds:
            cmds[-1] += "\n" + ln
    return cmds


def _run_block(lang: str, text: str, cwd: Path, env: dict) -> None:
    if lang == "python":
        r = subprocess.run([sys.executable, "-c", text], cwd=cwd, env=env, capture_output=True, text=True)
        assert r.returncode == 0, f"python block:\n{text}\n{r.stderr[-3000:]}"
    elif lang == "c":
        (cwd / "main.c").write_text(text)
    else:
        for cmd in console_commands(text):
            r = subprocess.run(["bash", "-ec", cmd], cwd=cwd, env=env, capture_output=True, text=True)
            assert r.returncode == 0, f"$ {cmd}\n{r.stdout[-2000:]}\n{r.stderr[-3000:]}"


RUN_PAGES = [p for p in PAGES if any(lang in RUNNABLE for lang, _ in blocks(p))]


def test_the_tutorial_and_the_formats_page_have_runnable_blocks():
    names = {p.name for p in RUN_PAGES}
    assert {"tutorial.md", "formats.md"} <= names
    langs = {lang for lang, _ in blocks(DOCS / "tutorial.md")}
    assert set(RUNNABLE) <= langs


def test_console_commands_continue_over_lines():
    assert console_commands("$ a\n$ cat > f <<'E'\nx\nE\n") == ["a", "cat > f <<'E'\nx\nE"]


@pytest.mark.slow
@pytest.mark.parametrize("page", RUN_PAGES, ids=lambda p: p.name)
def test_every_runnable_block_of_a_page_runs(page, tmp_path):
    for name in ("data", "recipes"):
        (tmp_path / name).symlink_to(ROOT / name)
    env = dict(os.environ, PATH=f"{Path(sys.executable).parent}{os.pathsep}{os.environ.get('PATH', '')}",
               MPLBACKEND="Agg")
    for lang, text in blocks(page):
        if lang in RUNNABLE:
            _run_block(lang, text, tmp_path, env)
    if page.name == "tutorial.md":
        _judge_the_tutorial_on_its_mirror(tmp_path)
    if page.name == "formats.md":
        assert (tmp_path / "my_controller.json").is_file()


def _judge_the_tutorial_on_its_mirror(w: Path) -> None:
    """The tutorial is a default chain on a plant of the class (seed 301, a Bouc-Wen exponent of 2): judged on
    the plant that made its logs as ``benchmarks/default_chain.py`` judges every chain."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from default_chain import judge, shortfalls

    from apt_design.sim.fsm_class import draw_fsm

    truth = draw_fsm(301).model
    assert truth.hysteresis[0].n != 1
    r = judge(w, truth, pi="mirror_pi.json", mu="mirror_mu.json", law="mirror_law.json")
    assert not shortfalls(r), "; ".join(shortfalls(r))
    assert (w / "mirror_law.h").is_file() and (w / "law_demo").is_file()


@pytest.mark.slow
def test_the_docs_build_without_a_warning(tmp_path):
    r = subprocess.run([sys.executable, "-m", "sphinx", "-W", "--keep-going", "-q", "-E", "-b", "html",
                        "-d", str(tmp_path / "doctrees"), str(DOCS), str(tmp_path / "html")],
                       capture_output=True, text=True, env=dict(os.environ, MPLBACKEND="Agg"))
    assert r.returncode == 0, r.stderr[-5000:]
    index = (tmp_path / "html" / "index.html").read_text()
    assert "Tutorial: your own mirror" in index
    api = (tmp_path / "html" / "api.html").read_text()
    assert "dk_iteration" in api and "load_log" in api


@pytest.mark.parametrize("package", ["io", "models", "laws", "sim", "lssvm", "analysis", "synth", "export",
                                     "recipe"])
def test_the_api_reference_lists_every_public_name(package):
    api = (DOCS / "api.md").read_text()
    section = api[api.index(f"`apt_design.{package}`"):]
    names = importlib.import_module(f"apt_design.{package}").__all__
    missing = [n for n in names if not re.search(rf"^   {re.escape(n)}$", section, flags=re.M)]
    assert not missing, f"apt_design.{package}: not in docs/api.md: {missing}"


def test_no_document_or_module_cites_an_unshipped_spec():
    cited = []
    for path in [ROOT / "README.md", ROOT / "CONTRIBUTING.md", *PAGES, *ROOT.glob("apt_design/**/*.py"),
                 *ROOT.glob("recipes/*.yaml"), *ROOT.glob("benchmarks/*.py"), ROOT / "data" / "README.md"]:
        for k, ln in enumerate(path.read_text().splitlines(), 1):
            if re.search(r"\bSPEC\b", ln):
                cited.append(f"{path.relative_to(ROOT)}:{k}")
    assert not cited, cited


def test_the_readme_is_short_and_points_to_the_docs():
    text = (ROOT / "README.md").read_text()
    assert len(text.splitlines()) <= 150
    assert "make docs" in text and "make demo" in text and "make test" in text
    assert not re.search(r"\b[0-9a-f]{7,40}\b", text), "no commit hashes in the README"
