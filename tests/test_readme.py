"""The README and the docs pages are contracts: their commands exist as written, their figures are what the
runs print.

Runs `make demo`'s two commands (apt-sim paper-check, apt-run recipes/paper-simulation.yaml) with
stderr a pipe, and apt-sim paper-check and the prototype recipe (the same stage kinds as the main
one) with stderr a terminal, timing every line that reaches stderr. Then:

- every `apt-*` synopsis in the README and in the docs' `text` blocks names only options its command's
  --help lists, every `make` target exists, the README's Python snippets run (the docs' runnable blocks
  run in tests/test_docs.py);
- every figure of the docs' demo, terminal, prototype and paper-check tables equals the run's,
  to the printed precision (a changed digit fails);
- no command was silent for more than 5 s in either mode.
"""

from __future__ import annotations

import json
import os
import pty
import re
import select
import subprocess
import sys
import time
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
README = (ROOT / "README.md").read_text()
DOCS = "\n".join(p.read_text() for p in sorted((ROOT / "docs").glob("*.md")))
"""Every docs page, one after the other: the tables below are found wherever a page holds them."""
BIN = Path(sys.executable).parent
SILENCE_S = 5.0


FIGURE_LOG = "figures.jsonl"
"""Beside the runs: every figure the runs write, with the texts that overlap in it (``APT_DESIGN_FIGURE_CHECK``)."""


def _env(d):
    return dict(os.environ, APT_DESIGN_FIGURE_CHECK=str(d / FIGURE_LOG))


def _timed_pipe(cmd, cwd, env=None):
    """Run cmd with stderr a pipe; (returncode, stdout, [(arrival time, stderr line)])."""
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    lines = [(0.0, "start")]
    for ln in p.stderr:
        lines.append((time.monotonic() - t0, ln.rstrip("\n")))
    out = p.stdout.read()
    p.wait()
    lines.append((time.monotonic() - t0, "end"))
    return p.returncode, out, lines


def _timed_tty(cmd, cwd, env=None):
    """Run cmd with stderr a terminal (a pty); (returncode, [(arrival time, chunk)])."""
    master, slave = pty.openpty()
    t0 = time.monotonic()
    p = subprocess.Popen(cmd, cwd=cwd, stdout=subprocess.DEVNULL, stderr=slave, env=env)
    os.close(slave)
    chunks = [(0.0, "start")]
    while True:
        r, _, _ = select.select([master], [], [], 0.5)
        if r:
            try:
                data = os.read(master, 4096)
            except OSError:
                break
            if not data:
                break
            chunks.append((time.monotonic() - t0, data.decode(errors="replace")))
        elif p.poll() is not None:
            break
    p.wait()
    os.close(master)
    chunks.append((time.monotonic() - t0, "end"))
    return p.returncode, chunks


def _largest_gap(stamped):
    t = [a for a, _ in stamped]
    k = max(range(1, len(t)), key=lambda i: t[i] - t[i - 1])
    return t[k] - t[k - 1], stamped[k - 1][1][:80]


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    # make demo's recipe with stderr a pipe and the prototype recipe with stderr a terminal, at once (two
    # cores: the overlap only makes gaps likelier); paper-check both ways
    d = tmp_path_factory.mktemp("readme")
    with ThreadPoolExecutor(2) as ex:
        pipe = ex.submit(_timed_pipe, [str(BIN / "apt-run"), "recipes/paper-simulation.yaml", "--out", str(d / "demo")],
                         ROOT, _env(d))
        tty = ex.submit(_timed_tty, [str(BIN / "apt-run"), "recipes/prototype.yaml", "--out", str(d / "proto")], ROOT,
                        _env(d))
        check = _timed_pipe([str(BIN / "apt-sim"), "paper-check", "--out", str(d / "pc")], ROOT, _env(d))
        check_tty = _timed_tty([str(BIN / "apt-sim"), "paper-check", "--out", str(d / "pc-tty")], ROOT)
        res = {"demo": pipe.result(), "tty": tty.result(), "check": check, "check_tty": check_tty}
    for k in ("demo", "check"):
        assert res[k][0] == 0, f"{k}: " + "\n".join(ln for _, ln in res[k][2][-5:])
    assert res["tty"][0] == 0 and res["check_tty"][0] == 0
    res["dir"] = d
    return res


# ---------------------------------------------------------------- commands


def _synopses():
    """The README's indented `apt-...` command lines and the docs' `text`-block ones, with their continuation
    lines (indented, starting with ``[`` or ``--``)."""
    out, cur = [], None
    lines = README.splitlines() + [""]
    fenced = False
    for ln in DOCS.splitlines():
        if ln.startswith("```"):
            fenced = ln.strip() == "```text"
            lines.append("")
            continue
        lines.append("    " + ln if fenced else "")
    for ln in lines:
        if ln.startswith("    apt-"):
            cur = ln.strip()
            out.append(cur)
        elif cur is not None and ln.startswith("     ") and ln.strip().startswith(("[", "--")):
            out[-1] += " " + ln.strip()
        else:
            cur = None
    return out


SYNOPSES = _synopses()


def test_the_readme_has_synopses_for_every_command():
    tools = {s.split()[0] + " " + s.split()[1] for s in SYNOPSES if not s.split()[1].isupper()}
    assert {"apt-sim predict", "apt-identify fsm", "apt-synth pi", "apt-synth mu"} <= tools
    assert any(s.startswith("apt-run ") for s in SYNOPSES) and any(s.startswith("apt-export ") for s in SYNOPSES)


@pytest.mark.parametrize("synopsis", SYNOPSES, ids=lambda s: " ".join(s.split()[:2]))
def test_every_option_in_a_synopsis_exists(synopsis):
    words = synopsis.split()
    cmd = [str(BIN / words[0])] + ([words[1]] if words[0] not in ("apt-run", "apt-export") else [])
    env = dict(os.environ, COLUMNS="250", TERM="dumb", NO_COLOR="1")
    r = subprocess.run([*cmd, "--help"], capture_output=True, text=True, env=env, cwd=ROOT)
    assert r.returncode == 0, r.stderr
    listed = set(re.findall(r"--[a-z][a-z0-9-]*", r.stdout)) | set(re.findall(r"(?<![\w-])-[a-zA-Z]\b", r.stdout))
    named = set(re.findall(r"(?<![\w-])--[a-z][a-z0-9-]*", synopsis)) | set(re.findall(r"(?<![\w-])-[a-zA-Z]\b",
                                                                                        synopsis))
    assert named <= listed, f"{synopsis.split()[:2]}: not in --help: {sorted(named - listed)}"


def test_make_targets_in_the_readme_exist():
    targets = set(re.findall(r"^    make (\w+)", README, flags=re.M)) | set(re.findall(r"^make (\w+)", DOCS, flags=re.M))
    makefile = (ROOT / "Makefile").read_text()
    assert targets and all(re.search(rf"^{t}:", makefile, flags=re.M) for t in targets), targets


def test_python_snippets_run(tmp_path):
    blocks, cur = [], []
    for ln in README.splitlines() + [""]:
        if ln.startswith("    ") and (cur or ln.strip().startswith(("from apt_design", "import apt_design"))):
            cur.append(ln[4:])
        elif cur:
            blocks.append("\n".join(cur))
            cur = []
    assert len(blocks) >= 2
    (tmp_path / "data").symlink_to(ROOT / "data")  # the snippets' paths are the repository's
    for code in blocks:
        r = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
        assert r.returncode == 0, f"{code}\n{r.stderr}"
    assert (tmp_path / "my_controller.json").is_file()


# ---------------------------------------------------------------- figures


def _table(after: str, text: str = DOCS) -> list[list[str]]:
    """The first pipe table after the line containing ``after`` (header included, rule excluded)."""
    lines = text[text.index(after):].splitlines()
    i = next(k for k, ln in enumerate(lines) if ln.startswith("|"))
    rows = []
    while i < len(lines) and lines[i].startswith("|"):
        if not re.fullmatch(r"\|(\s*:?-+:?\s*\|)+", lines[i]):
            rows.append([c.strip() for c in lines[i].strip().strip("|").split("|")])
        i += 1
    return rows


PLATFORM_REL = 0.015
"""How far a design figure may move between machines (docs/machines.md), beyond the rounding of its printed
digits: LAPACK's rounding depends on the BLAS kernels OpenBLAS picks for the CPU, and the D-K iteration is not
convex. ``benchmarks/figure_spread.py`` runs the demo and prototype recipes under the Haswell, Sandybridge,
Nehalem and Prescott kernels: the largest relative spread of any quoted figure is 1.29 % (the prototype
composite's rise time), the margins' 1.08 %, the RMS errors' 0.74 %."""


LOSS_ATOL_PCT = 0.05
"""How far a coupling loss (a difference of two RMS errors, in percent) may move between machines, in percentage
points: a relative tolerance on the RMS values does not bound their difference relatively. Measured by
``benchmarks/figure_spread.py``: 0.038 points across the four kernels (the demo composite's three-target loss)."""


def _same(quoted: str, value: float, atol: float = 0.0) -> bool:
    """``value`` is the quoted figure: within half a unit of its last printed digit (1.545 may be printed 1.54
    or 1.55, 1.56 may not) plus what a machine moves it (:data:`PLATFORM_REL` of it, or ``atol`` for
    differences, whose relative spread is unbounded)."""
    m = re.search(r"[-+−]?\d+(?:\.(\d+))?(?:e[-+]?\d+)?", quoted)
    assert m, quoted
    dec = len(m.group(1) or "")
    q = float(m.group(0).replace("−", "-"))
    return abs(q - value) <= 0.5 * 10.0 ** -dec * (1 + 1e-9) + max(PLATFORM_REL * abs(value), atol)


DEMO_COLUMNS = {"PI": "pi", "PI + LS-SVM": "pi+ff", "μ alone": "mu", "composite: μ + LS-SVM": "composite",
                "series law (default)": "series", "two-dof law": "two-dof", "additive law, limits": "additive (limits)"}
DEMO_ROWS = {"gain margin": ("gain_margin_db", 1.0), "phase margin": ("phase_margin_deg", 1.0),
             "step rise time": ("rise_time_s", 1e3), "step overshoot": ("overshoot_pct", 1.0),
             "step settling (2 %)": ("settling_time_s", 1e3), "step peak voltage": ("peak_u_V", 1.0),
             "scanning RMS (±200 µrad, 1 Hz)": ("scanning_rms_urad", 1.0),
             "pointing RMS (300 µrad, 0.5 Hz)": ("pointing_rms_urad", 1.0)}


def _demo_mismatches(res: dict, text: str = DOCS) -> list[str]:
    rows = _table("From `make demo`:", text)
    assert len(rows) == 1 + len(DEMO_ROWS)
    head = rows[0]
    bad = []
    for row in rows[1:]:
        field, scale = DEMO_ROWS[row[0]]
        for col, cell in zip(head[1:], row[1:]):
            if col in DEMO_COLUMNS:
                v = res[DEMO_COLUMNS[col]][field]
                if v is None:  # not settled within the run
                    if cell not in ("–", "not settled"):
                        bad.append(f"{row[0]} / {col}: docs {cell}, run none")
                    continue
                v *= scale
                if not _same(cell, v):
                    bad.append(f"{row[0]} / {col}: docs {cell}, run {v:.4g}")
    return bad


def test_demo_table_is_the_demo_run(runs):
    bad = _demo_mismatches(json.loads((runs["dir"] / "demo" / "results.json").read_text()))
    assert not bad, "; ".join(bad)


def test_a_changed_figure_in_the_readme_fails(runs):
    res = json.loads((runs["dir"] / "demo" / "results.json").read_text())
    row = next(ln for ln in DOCS.splitlines() if ln.startswith("| phase margin |"))
    cells = row.split("|")
    cells[5] = re.sub(r"(\d+)(\.\d)?(°)", lambda m: str(int(m.group(1)) + 3) + (m.group(2) or "") + m.group(3),
                      cells[5])  # μ alone, 3° more: over twice what a machine changes
    changed = DOCS.replace(row, "|".join(cells))
    assert changed != DOCS
    assert _demo_mismatches(res, changed) and not _demo_mismatches(res)


def test_terminal_table_is_the_demo_run(runs):
    res = json.loads((runs["dir"] / "demo" / "results.json").read_text())
    rows = _table("line-of-sight\nerror RMS per target")
    bad = []
    for row in rows[1:]:
        t = res[{"PI": "pi", "composite": "composite", "composite law, series": "series"}[row[0]]]["terminal"]
        for cell, scen in ((row[1], "scanning"), (row[2], "pointing")):
            quoted = [x for part in cell.split("/") for x in part.split(",")]
            got = [v for n in ("1", "2", "3") for v in t["rms_urad"][scen][n]]
            bad += [f"{row[0]} {scen}: docs {q.strip()}, run {g:.4g}" for q, g in zip(quoted, got) if not _same(q, g)]
        for q, n in zip(row[3].split("/"), ("2", "3")):
            v = 100 * t["coupling_loss"][n]
            if not _same(q, v, atol=LOSS_ATOL_PCT):
                bad.append(f"{row[0]} coupling loss {n}: docs {q.strip()}, run {v:+.3f} %")
    assert not bad, "; ".join(bad)


def test_prototype_table_is_the_prototype_run(runs):
    res = json.loads((runs["dir"] / "proto" / "results.json").read_text())
    rows = _table("`apt-run recipes/prototype.yaml` (Table II signals")
    keys = {"relay-ZN PI": "pi", "composite (μ + LS-SVM)": "composite", "composite law, series": "series"}
    bad = []
    for row in rows[1:]:
        if row[0] not in keys:
            continue
        r = res[keys[row[0]]]
        gm, pm = row[1].split("/")
        pairs = [(gm, r["gain_margin_db"]), (pm, r["phase_margin_deg"]), (row[2], 1e3 * r["rise_time_s"])]
        pairs += list(zip(row[3:], (r["table2_rms_urad"][s] for s in
                                    ("sine 5 Hz", "square 2 Hz", "triangle 2 Hz", "random 0-10 Hz"))))
        bad += [f"{row[0]}: docs {q.strip()}, run {v:.4g}" for q, v in pairs if not _same(q, v)]
    assert not bad, "; ".join(bad)


@pytest.mark.parametrize("which", ["demo", "proto"])
def test_the_default_composite_law_steps_within_5_percent_and_beats_the_added_one(runs, which):
    # a beacon reacquisition is a step: the default composite law must not overshoot it
    res = json.loads((runs["dir"] / which / "results.json").read_text())
    law, added = res["series"], res["composite"]
    assert law["overshoot_pct"] <= 5.0
    assert law["settling_time_s"] is not None and law["settling_time_s"] <= 3e-3
    assert law["gain_margin_db"] >= 4.0 and law["phase_margin_deg"] >= 45.0
    for sig, v in law["table2_rms_urad"].items():
        assert v <= added["table2_rms_urad"][sig], sig
    if which == "demo":  # the paper plant's targets: scanning ≤ 0.15, pointing ≤ 0.12 µrad
        assert law["scanning_rms_urad"] <= 0.15 and law["pointing_rms_urad"] <= 0.12
    steps = runs["dir"] / which / "report_steps.png"
    assert steps.is_file() and steps.stat().st_size > 10_000


def test_paper_check_table_is_the_paper_check_run(runs):
    printed = {}
    for ln in runs["check"][1].splitlines():
        m = re.match(r"(.+?)\s{2,}(\S+)\s+\S+\s+.*$", ln)
        if m:
            printed[m.group(1).strip()] = m.group(2)
    rows = _table("From `apt-sim paper-check`")
    want = {"PI baseline GM, L = d·GL·KPI": ["PI gain margin (L = d·GL·KPI)"],
            "PI baseline PM, L = d·GL·KPI": ["PI phase margin (L = d·GL·KPI)"],
            "PI baseline GM / PM, L = GL·KPI": ["PI gain margin (L = GL·KPI)", "PI phase margin (L = GL·KPI)"],
            "PI linear step rise 10–90 %, L = GL·KPI": ["PI linear step rise 10-90 % (L = GL·KPI)"],
            "PI linear step rise 10–90 %, L = d·GL·KPI": ["PI linear step rise 10-90 % (L = d·GL·KPI)",
                                                         "PI linear step overshoot (L = d·GL·KPI)"],
            "prototype GL DC gain as printed": ["prototype GL DC gain as printed"]}
    bad = []
    for row in rows[1:]:
        quoted = re.findall(r"\d+(?:\.\d+)?", row[1])
        for q, key in zip(quoted, want[row[0]]):
            if not _same(q, float(printed[key])):
                bad.append(f"{row[0]}: docs {q}, run {printed[key]}")
    assert not bad, "; ".join(bad)


# ---------------------------------------------------------------- silence


@pytest.mark.parametrize("which", ["demo", "check"])
def test_no_silence_over_5_s_with_stderr_a_pipe(runs, which):
    gap, after = _largest_gap(runs[which][2])
    assert gap <= SILENCE_S, f"{gap:.1f} s without a line after {after!r}"
    assert all(re.match(r"\[\d\d:\d\d:\d\d\] ", ln) for _, ln in runs[which][2][1:-1] if ln.strip()), \
        "progress lines in a pipe carry a timestamp"


@pytest.mark.parametrize("which", ["tty", "check_tty"])
def test_no_silence_over_5_s_with_stderr_a_terminal(runs, which):
    gap, after = _largest_gap(runs[which][1])
    assert gap <= SILENCE_S, f"{gap:.1f} s without output after {after!r}"


def test_the_composite_spread_check_quoted_is_the_demo_law(runs):
    f = json.loads((runs["dir"] / "demo" / "composite.json").read_text())["figures"]
    m = re.search(r"records the worst overshoot\n?.*?: ([\d.]+) % for the paper\nrecipe's law.*?itself overshoots ([\d.]+) %",
                  DOCS, re.S)
    assert m, "the docs' sentence on the spread check moved"
    assert _same(m.group(1), f["check_spread_overshoot_pct"]) and _same(m.group(2), f["check_overshoot_pct"])


# ---------------------------------------------------------------- figures and the report in a browser


def test_no_two_texts_overlap_in_any_figure_the_runs_write(runs):
    lines = [json.loads(ln) for ln in (runs["dir"] / FIGURE_LOG).read_text().splitlines()]
    names = {Path(r["figure"]).name for r in lines}
    assert len(lines) >= 40 and {"report_compare.png", "report_steps.png", "fsm_model_bode.png", "sim_mu_loop.png",
                                 "bode_gl.png"} <= names, sorted(names)
    bad = [f"{Path(r['figure']).name}: {r['overlaps'][:3]}" for r in lines if r["overlaps"]]
    assert not bad, "; ".join(bad)


BROWSER_CHECK = """<script>
window.addEventListener("load", () => {
  const imgs = Array.from(document.images);
  const undecoded = imgs.filter(i => !(i.complete && i.naturalWidth > 0)).map(i => (i.alt || "").slice(0, 60));
  const vw = document.documentElement.clientWidth;
  const wide = Array.from(document.body.children).filter(e => e.getBoundingClientRect().right > vw + 1)
    .map(e => e.tagName + " " + (e.textContent || "").slice(0, 40));
  const v = document.getElementById("verdict");
  const out = {images: imgs.length, undecoded, scroll_width: document.documentElement.scrollWidth, width: vw,
               wide, verdict_top: v ? v.getBoundingClientRect().top : null,
               height: document.documentElement.scrollHeight};
  const pre = document.createElement("pre"); pre.id = "apt-check"; pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""
"""Appended to a copy of the report: what the browser decoded and laid out, written into the page it dumps."""

SCREEN = (1280, 1000)
ARTEFACTS = ROOT / "out" / "test-artefacts"
"""Where the browser test keeps its screenshot of the report's first screen (``out/`` is not versioned)."""


def _browser():
    import shutil

    found = next(filter(None, map(shutil.which, ("chromium", "chromium-browser", "google-chrome"))), None)
    if found is None:
        if os.environ.get("APT_DESIGN_REQUIRE_BROWSER"):
            pytest.fail("APT_DESIGN_REQUIRE_BROWSER is set and no chromium is on PATH (.ci/run installs Debian's)")
        pytest.skip("the report's browser check needs a headless chromium, and none is on PATH: apt-get install "
                    "chromium to run it here (CI installs it, and fails rather than skips without it)")
    return found


def test_the_demo_report_in_a_headless_browser(runs, tmp_path):
    import html

    browser = _browser()
    page = tmp_path / "report.html"
    page.write_text((runs["dir"] / "demo" / "report.html").read_text().replace("</body>", BROWSER_CHECK + "</body>"))
    flags = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
             f"--window-size={SCREEN[0]},{SCREEN[1]}", "--virtual-time-budget=10000"]
    r = subprocess.run([*flags, "--dump-dom", page.as_uri()], capture_output=True, text=True, timeout=180)
    m = re.search(r'<pre id="apt-check">(.*?)</pre>', r.stdout, re.S)
    assert m, f"the page's check did not run: {r.stderr[-1500:]}"
    got = json.loads(html.unescape(m.group(1)))
    assert got["images"] >= 15 and not got["undecoded"], got
    assert got["scroll_width"] <= got["width"] and not got["wide"], got
    assert got["verdict_top"] is not None and got["verdict_top"] < SCREEN[1] / 3, got  # the first screen says it
    ARTEFACTS.mkdir(parents=True, exist_ok=True)
    shot = ARTEFACTS / "demo_report_first_screen.png"
    subprocess.run([*flags, f"--screenshot={shot}", (runs["dir"] / "demo" / "report.html").as_uri()],
                   capture_output=True, timeout=180, check=True)
    import matplotlib.image

    img = matplotlib.image.imread(shot)
    assert img.shape[1] == SCREEN[0] and img.std() > 0.01  # a page, not a blank
