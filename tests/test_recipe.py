"""apt-run: validation with file/line/key, caching by hash, resume, manifest, report and results.json."""

import json
import subprocess
import sys
from pathlib import Path

import pytest

from apt_design.errors import ConfigError
from apt_design.recipe import load_recipe, run_recipe

ROOT = Path(__file__).resolve().parents[1]

MODEL_AND_PI = f"""
  model:
    kind: identify-fsm
    logs: [{ROOT}/data/fsm_chirp_small.npz, {ROOT}/data/fsm_sine_1hz_50V.npz]
    options: {{structured: false}}
  pi:
    kind: synth-pi
    model: model
    options: {{method: given, kp: 0.0052, ki: 23.0}}
"""

SMALL = """
name: small
fs: 10000
stages:""" + MODEL_AND_PI + """  header:
    kind: export
    artefact: pi
    options: {name: fsm_pi}
  sim:
    kind: simulate
    model: model
    controller: pi
    options: {label: pi, duration: 0.6}
  report:
    kind: report
    simulations: [sim]
"""


def write(tmp_path, text, name="r.yaml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,msg", [
    ("name: x\nstages:\n  a:\n    kind: identify-fsm\n    logz: [x]\n", r"r.yaml: stages.a.logz: row 5: unknown key 'logz'"),
    ("name: x\ncolour: red\nstages: {}\n", r"r.yaml: colour: row 2: unknown key 'colour'"),
    ("name: x\nstages:\n  a:\n    kind: fly\n", r"stages.a.kind: row 4: unknown kind 'fly'"),
    ("name: x\nstages:\n  a:\n    kind: identify-fsm\n    logs: [nope.npz]\n", r"row 5: log file not found: nope.npz"),
    ("name: x\nstages:\n  a:\n    kind: synth-pi\n    model: b\n  b:\n    kind: identify-fsm\n    logs: []\n",
     r"stages.a.model: row 5: 'b' is not an earlier stage"),
    ("name: x\nfs: -1\nstages: {}\n", r"fs: row 2: fs must be a positive number"),
    ("name: [x\n", r"r.yaml: row 2: invalid YAML"),
])
def test_validation_names_file_line_and_key(tmp_path, text, msg):
    with pytest.raises(ConfigError, match=msg):
        load_recipe(write(tmp_path, text))


def test_run_cache_resume_and_outputs(tmp_path):
    recipe = write(tmp_path, SMALL)
    out = tmp_path / "out"
    man = run_recipe(recipe, out)
    assert set(man["stages"]) == {"model", "pi", "header", "sim", "report"}
    res = json.loads((out / "results.json").read_text())
    assert res["pi"]["paper"]["pointing_rms_urad"] == 1.53
    assert {"gain_margin_db", "phase_margin_deg", "rise_time_s", "scanning_rms_urad", "pointing_rms_urad"} <= set(res["pi"])
    assert (out / "header.h").read_text().count("fsm_pi_step") >= 1 and (out / "report.md").is_file()
    msgs = []
    run_recipe(recipe, out, progress=msgs.append)
    assert sum("unchanged, cached" in m for m in msgs) == 5  # nothing changed: nothing reruns
    (out / "header.h").unlink()  # a lost artefact: only its stage (and what hashes the same) reruns
    msgs = []
    run_recipe(recipe, out, progress=msgs.append)
    assert [m for m in msgs if m.endswith("...")] == ["[3/5] header (export) ..."]
    write(tmp_path, SMALL.replace("duration: 0.6", "duration: 0.5"))
    msgs = []
    run_recipe(recipe, out, progress=msgs.append)
    assert [m.split("]")[1].split("(")[0].strip() for m in msgs if m.endswith("...")] == ["sim", "report"]


def test_apt_run_command_errors_are_one_line(tmp_path):
    recipe = write(tmp_path, "name: x\nstages:\n  a:\n    kind: identify-fsm\n    logs: [missing.npz]\n")
    r = subprocess.run([str(Path(sys.executable).parent / "apt-run"), str(recipe), "--out", str(tmp_path / "o")],
                       capture_output=True, text=True)
    assert r.returncode == 2 and r.stderr.count("\n") == 1 and "log file not found" in r.stderr
    assert not (tmp_path / "o").exists()


def test_shipped_recipes_validate():
    for p in (ROOT / "recipes").glob("*.yaml"):
        assert load_recipe(p).stages


TERMINAL = """
name: terminal
fs: 10000
stages:""" + MODEL_AND_PI + f"""  gimbal:
    kind: identify-gimbal
    logs: [{ROOT}/data/gimbal_az_steps.npz, {ROOT}/data/gimbal_az_velocity.npz, {ROOT}/data/gimbal_az_presliding.npz,
           {ROOT}/data/gimbal_el_steps.npz, {ROOT}/data/gimbal_el_velocity.npz, {ROOT}/data/gimbal_el_presliding.npz]
  cascade:
    kind: synth-cascade
    model: gimbal
  term_a:
    kind: simulate-terminal
    model: model
    controller: pi
    cascade: cascade
    options: {{label: pi, n_fsm: [1, 2], coupling: 0.002, duration: 0.8, settle: 0.3,
              disturbances: {{vibration_rms_urad: 0.5}}}}
  term_b:
    kind: simulate-terminal
    model: model
    controller: pi
    cascade: cascade
    coupling_from: term_a
    options: {{label: other, n_fsm: [2], duration: 0.8, settle: 0.3}}
  report:
    kind: report
    terminal: [term_a, term_b]
"""


@pytest.fixture(scope="module")
def terminal_run(tmp_path_factory):
    d = tmp_path_factory.mktemp("terminal")
    run_recipe(write(d, TERMINAL), d / "out")
    return d / "out"


def test_terminal_stage_runs_and_reuses_coupling(terminal_run):
    out = terminal_run
    a = json.loads((out / "term_a.json").read_text())
    b = json.loads((out / "term_b.json").read_text())
    assert a["coupling"] == 0.002 and b["coupling"] == 0.002
    assert a["disturbances"]["vibration_rms_urad"] == 0.5
    assert set(a["rms_urad"]["scanning"]) == {"1", "2"} and len(a["rms_urad"]["pointing"]["2"]) == 2
    assert a["coupling_loss"]["2"] > 0
    report = (out / "report.md").read_text()
    assert "Whole terminal" in report and "term_a_spots.png" in report and (out / "term_a_spots.png").is_file()


@pytest.mark.parametrize("opts,msg", [
    ("{n_fsm: [0]}", "n_fsm must be a list"), ("{plant: moon}", "plant 'moon'"),
    ("{disturbances: {wind: 1}}", "unknown disturbance keys"), ("{coupling: -1}", "coupling must be")])
def test_terminal_stage_option_errors(terminal_run, tmp_path, opts, msg):
    import shutil

    out = tmp_path / "out"
    shutil.copytree(terminal_run, out)  # finished stages are reused from the cache: only term_b reruns
    text = TERMINAL.replace("options: {label: other, n_fsm: [2], duration: 0.8, settle: 0.3}", f"options: {opts}")
    text = text.replace("    coupling_from: term_a\n", "")
    with pytest.raises(ConfigError, match=msg):
        run_recipe(write(tmp_path, text), out)
    assert json.loads((out / "term_b.json").read_text())["label"] == "other"  # the old artefact is untouched


def test_report_html_alone_shows_every_figure(tmp_path):
    import base64
    import re
    import shutil

    out = tmp_path / "out"
    run_recipe(write(tmp_path, SMALL), out)
    alone = tmp_path / "mailed"
    alone.mkdir()
    shutil.copy(out / "report.html", alone / "report.html")  # nothing else travels with it
    html = (alone / "report.html").read_text()
    md_images = re.findall(r"!\[.*?\]\((.*?)\)", (out / "report.md").read_text())
    srcs = re.findall(r'<img src="([^"]*)"', html)
    assert md_images and len(srcs) == len(md_images)
    for src in srcs:
        assert src.startswith("data:image/png;base64,"), src[:60]
        png = base64.b64decode(src.split(",", 1)[1])
        assert png[:8] == b"\x89PNG\r\n\x1a\n" and len(png) > 2000  # a real, non-trivial image
    # what made it, and the verdict, at the top
    assert "apt-design" in html and "SHA-256" in html and "r.yaml" in html
    assert re.search(r"Recommended design: .*?(every check passes|\d+ of \d+ checks FAIL)", html)
    assert html.index('id="verdict"') < html.index("provenance") < html.index('id="controllers-compared"')
    assert '<a href="#controllers-compared">' in html


def test_every_recipe_problem_is_reported_at_once(tmp_path):
    from apt_design.recipe.engine import RecipeErrors

    text = ("name: x\ncolour: red\nfs: -3\nstages:\n  a:\n    kind: fly\n  b:\n    kind: identify-fsm\n"
            "    logs: [nope.npz]\n  c:\n    kind: synth-pi\n    model: zz\n")
    with pytest.raises(RecipeErrors) as ei:
        load_recipe(write(tmp_path, text))
    lines = str(ei.value).splitlines()
    assert [e.row for e in ei.value.errors] == [2, 3, 6, 9, 12] and len(lines) == 5
    assert all(ln.startswith(str(tmp_path / "r.yaml")) for ln in lines)


def _verdict_case():
    from types import SimpleNamespace as NS

    stages = [NS(name="pi", kind="synth-pi", spec={}), NS(name="mu", kind="synth-mu", spec={}),
              NS(name="law", kind="composite", spec={"controller": "mu"}),
              NS(name="hdr", kind="export", spec={"artefact": "law"})]
    sims = {"s_pi": "pi", "s_mu": "mu", "s_law": "law"}
    stages += [NS(name=s, kind="simulate", spec={"controller": c}) for s, c in sims.items()]
    done = {"pi": {"kind": "synth-pi"}, "mu": {"kind": "synth-mu", "summary": {"mu_peak": 0.8}},
            "law": {"kind": "composite", "summary": {"structure": "series", "check_spread_overshoot_pct": 3.0}},
            "hdr": {"kind": "export", "summary": {"warnings": []}}}
    done |= {s: {"kind": "simulate", "summary": {"label": s[2:]}} for s in sims}
    good = {"gain_margin_db": 4.5, "phase_margin_deg": 57.0, "overshoot_pct": 1.7, "settling_time_s": 2e-3,
            "scanning_rms_urad": 0.05, "pointing_rms_urad": 0.002, "plant": "model"}
    results = {"pi": good | {"gain_margin_db": 1.8, "scanning_rms_urad": 1.8, "pointing_rms_urad": 1.5},
               "mu": dict(good), "law": dict(good)}
    return NS(stages=stages), list(sims), done, results


def test_the_verdict_judges_the_most_complete_design_and_names_the_baselines():
    from apt_design.recipe.report_verdict import verdict

    recipe, sims, done, results = _verdict_case()
    v = verdict(recipe, sims, done, results, {})
    assert v.label == "law" and v.baselines == ("pi",) and v.passed
    names = [c.name for c in v.checks]
    assert any("μ" in n for n in names) and any("exported" in n for n in names) and any("8 plants" in n for n in names)
    mu = verdict(recipe, sims, done, results, {}, recommend="mu")  # not exported: that check fails
    assert mu.label == "mu" and not mu.passed and [c.passed for c in mu.checks if "exported" in c.name] == [False]


def test_a_failing_margin_fails_the_verdict_and_an_unknown_recommendation_is_refused():
    from apt_design.recipe.report_verdict import verdict

    recipe, sims, done, results = _verdict_case()
    results["law"]["phase_margin_deg"] = 25.0
    v = verdict(recipe, sims, done, results, {})
    assert not v.passed and [c.passed for c in v.checks if c.name.startswith("phase margin")] == [False]
    with pytest.raises(ConfigError, match="recommend 'nope'"):
        verdict(recipe, sims, done, results, {}, recommend="nope")
