"""Sweeps in recipes (issue #14): parsing and substitution, runs in local processes and on a Dask cluster
(scheduler and two workers started here on 127.0.0.1), a worker killed mid-sweep, failures recorded."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from apt_design.analysis.spread import spread
from apt_design.errors import ConfigError
from apt_design.recipe import load_recipe, run_recipe
from apt_design.recipe.executors import map_tasks
from apt_design.recipe.sweep import Sweep, expand_trials, substitute

SMALL = Path(__file__).parent / "data" / "small_sweep.yaml"
DASK = Path(sys.executable).parent / "dask"


def _recipe(tmp_path, text: str) -> Path:
    p = tmp_path / "r.yaml"
    p.write_text(text)
    return p


HEAD = """name: t
fs: 10000
sweep:
  seed: 1
  trials: 2
  matrix: {k: [1, 2]}
stages:
  model: {kind: fsm-model, source: paper-fsm}
"""


def _summary(out: Path) -> dict:
    d = json.loads((out / "summary.json").read_text())
    return {k: d[k] for k in ("fields", "values", "failed", "errors")}


# ---- parsing ---------------------------------------------------------------------------------------------

def test_trials_are_the_product_with_common_random_numbers():
    s = Sweep(seed=5, trials=3, matrix={"a": [1, 2], "b": ["x", "y"]}, random={"g": ("uniform", 0.0, 1.0)})
    ts = expand_trials(s, Path("."))
    assert len(ts) == 12 and len({t.id for t in ts}) == 12
    by_draw = {}
    for t in ts:
        by_draw.setdefault(t.params["draw"], set()).add(t.params["g"])
    assert all(len(v) == 1 for v in by_draw.values())  # draw k is the same plant at every matrix point
    assert len({next(iter(v)) for v in by_draw.values()}) == 3
    assert expand_trials(s, Path("."))[7].params == ts[7].params  # seeded: the same trials every time


def test_random_distributions_stay_in_their_ranges():
    s = Sweep(seed=0, trials=400, random={"u": ("uniform", 2.0, 3.0), "l": ("loguniform", 1.0, 100.0),
                                          "s": ("spread", 10.0, 0.2)})
    ts = expand_trials(s, Path("."))
    u, lg, sp = (np.array([t.params[k] for t in ts]) for k in ("u", "l", "s"))
    assert 2 <= u.min() and u.max() <= 3 and 1 <= lg.min() and lg.max() <= 100 and 8 <= sp.min() and sp.max() <= 12
    assert abs(np.median(np.log10(lg)) - 1) < 0.15  # log-uniform: half the draws below 10


def test_substitution_keeps_types():
    assert substitute({"a": "${x}", "b": "f_${x}.npz", "c": [1, "${y}"]}, {"x": 2.5, "y": True}) == {
        "a": 2.5, "b": "f_2.5.npz", "c": [1, True]}


def test_folders_make_one_trial_each(tmp_path):
    for name in ("unit_b", "unit_a"):
        (tmp_path / "units" / name).mkdir(parents=True)
    (tmp_path / "units" / "notes.txt").write_text("not a unit")
    ts = expand_trials(Sweep(folders="units/*"), tmp_path)
    assert [t.params["folder_name"] for t in ts] == ["unit_a", "unit_b"]
    assert ts[0].params["folder"] == os.path.join("units", "unit_a")


def test_per_trial_stages_are_found_and_checked_per_trial(tmp_path):
    r = load_recipe(SMALL)
    assert [st.name for st in r.stages if st.per_trial] == ["unit", "pi", "sim"]
    assert len(r.trials) == 8
    bad = HEAD + """  pi: {kind: synth-pi, model: model, options: {method: target, crossover_hz: "${k}x"}}\n"""
    with pytest.raises(ConfigError, match=r"crossover_hz: row 9: trial t0000 \(k=1, seed=1000\): must be a number"):
        load_recipe(_recipe(tmp_path, bad))


@pytest.mark.parametrize("stage, message", [
    ("  pi: {kind: synth-pi, model: model, options: {crossover_hz: '${nope}'}}\n", r"\$\{nope\} is not a sweep parameter"),
    ("  s: {kind: summary, fields: {g: model.source}}\n", "runs once, not per trial"),
    ("  s: {kind: summary, fields: {g: later.x}}\n", "'later' is not an earlier stage"),
])
def test_recipe_errors_name_the_stage(tmp_path, stage, message):
    with pytest.raises(ConfigError, match=message):
        load_recipe(_recipe(tmp_path, HEAD + stage))


@pytest.mark.parametrize("sweep, message", [
    ("  matrix: {k: []}\n", "non-empty list"),
    ("  random: {g: {gauss: [0, 1]}}\n", "one of"),
    ("  random: {g: {uniform: [2, 1]}}\n", "lo < hi"),
    ("  trials: 0\n", "positive integer"),
    ("  matrix: {seed: [1]}\n", "built-in"),
    ("  folders: nowhere/*\n", "no folder matches"),
    ("  colour: red\n", "unknown key 'colour'"),
])
def test_bad_sweep_sections_are_refused_with_their_line(tmp_path, sweep, message):
    text = f"name: t\nsweep:\n{sweep}stages:\n  model: {{kind: fsm-model, source: paper-fsm}}\n"
    with pytest.raises(ConfigError, match=message) as exc:
        load_recipe(_recipe(tmp_path, text))
    assert exc.value.row == 3 and exc.value.field.startswith("sweep")


def test_parameters_without_a_sweep_are_refused(tmp_path):
    text = "name: t\nstages:\n  pi: {kind: fsm-model, source: '${x}'}\n"
    with pytest.raises(ConfigError, match="no sweep section"):
        load_recipe(_recipe(tmp_path, text))


def test_spread_against_numpy():
    rng = np.random.default_rng(2)
    x = rng.normal(size=101)
    s = spread(list(x), [f"t{i}" for i in range(101)], budget=1.0)
    assert s.median == np.median(x) and s.p95 == np.percentile(x, 95) and s.worst == x.max()
    assert set(s.over_budget) == {f"t{i}" for i in np.flatnonzero(x > 1.0)}
    low = spread(list(x), [f"t{i}" for i in range(101)], worse="low")
    assert low.worst == x.min() and low.p95 == np.percentile(x, 5)


def test_map_tasks_in_processes_matches_serial():
    assert map_tasks(abs, list(range(-6, 6)), jobs=2) == [abs(i) for i in range(-6, 6)]


# ---- runs ------------------------------------------------------------------------------------------------

@pytest.fixture(scope="module")
def local_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("sweep") / "local"
    lines = []
    m = run_recipe(SMALL, out, progress=lines.append, jobs=2)
    return out, m, lines


def test_local_sweep_summarises_every_trial(local_run):
    out, m, lines = local_run
    s = json.loads((out / "summary.json").read_text())
    assert s["trials"] == 8 and s["failed"] == 0 and len(s["values"]) == 8
    assert s["fields"]["gm"]["n"] == 8 and s["fields"]["gm"]["worse"] == "low"
    gms = [v["gm"] for v in s["values"]]
    assert s["fields"]["gm"]["worst"] == min(gms) and s["fields"]["gm"]["median"] == float(np.median(gms))
    # each trial simulated its own unit: the margins differ between units at one crossover
    assert len({round(v["gm"], 6) for v in s["values"] if v["params"]["crossover"] == 80}) == 4
    assert sum("ETA" in ln for ln in lines) == 7 and any("phase done" in ln for ln in lines)
    assert m["sweep"]["trials"] == 8 and all(r["ok"] for r in m["sweep"]["results"])
    for rec in m["stages"]["sim"]["trials"]:  # every trial's artefacts listed with their hashes
        assert Path(rec["main"]).is_file()
    assert all((out / a).is_file() for a in m["stages"]["sim"]["artefacts"])
    assert (out / "summary.png").stat().st_size > 10_000


def test_serial_run_and_resume_give_the_same_summary(local_run, tmp_path):
    out, _, _ = local_run
    serial = tmp_path / "serial"
    run_recipe(SMALL, serial, jobs=1)
    assert _summary(serial) == _summary(out)
    lines = []
    run_recipe(SMALL, serial, progress=lines.append, jobs=1)  # resumed: every trial's stages are cached
    log = (serial / "trials" / "t0003" / "progress.log").read_text()
    assert log.count("unchanged, cached") == 3 and _summary(serial) == _summary(out)


def test_a_failing_trial_is_recorded_not_dropped(tmp_path):
    text = SMALL.read_text().replace("crossover: [80, 120]", "crossover: [80, 20]")
    r = tmp_path / "sweep.yaml"
    r.write_text(text)
    out = tmp_path / "out"
    m = run_recipe(r, out, jobs=2)
    s = json.loads((out / "summary.json").read_text())
    assert s["failed"] == 4 and s["fields"]["gm"]["n"] == 4
    assert all("stage 'pi'" in e["error"] for e in s["errors"])
    assert sum(not r["ok"] for r in m["sweep"]["results"]) == 4
    assert "4 failed" in (out / "summary.md").read_text()


def _run_and_kill(out: Path, kill, after: int, **executor) -> dict:
    """Run the small sweep in a thread; once ``after`` trials have finished call ``kill()``; the manifest."""
    finished, result = [], {}

    def go():
        try:
            result["m"] = run_recipe(SMALL, out, progress=lambda s: finished.append(s) if "trial " in s else None,
                                     **executor)
        except BaseException as exc:  # re-raised in the test's thread below
            result["error"] = exc

    th = threading.Thread(target=go)
    th.start()
    t0 = time.time()
    while len(finished) < after and th.is_alive():
        assert time.time() - t0 < 300
        time.sleep(0.05)
    assert len(finished) < 8, "the sweep finished before a worker could be killed"
    kill()
    th.join(600)
    assert "error" not in result, result.get("error")
    assert all(r["ok"] for r in result["m"]["sweep"]["results"])
    return result["m"]


def test_a_local_worker_killed_mid_sweep_loses_no_trial(local_run, tmp_path):
    import psutil

    def kill():  # the pool's workers are the forkserver's children (the forkserver is this process's child)
        workers = [c for p in psutil.Process().children() if "forkserver" in " ".join(p.cmdline())
                   for c in p.children()]
        assert workers
        workers[0].kill()

    _run_and_kill(tmp_path / "killed_local", kill, 2, jobs=2)
    assert _summary(tmp_path / "killed_local") == _summary(local_run[0])


# ---- the Dask path ---------------------------------------------------------------------------------------

class _Cluster:
    """A Dask scheduler and workers on 127.0.0.1, started as the README says, stopped at the end."""

    def __init__(self, folder: Path, n_workers: int = 2):
        self.folder, self.procs, self.workers = folder, [], []
        self.file = folder / "scheduler.json"
        env = os.environ | {"MPLBACKEND": "Agg", "DASK_DISTRIBUTED__WORKER__DAEMON": "False"}
        self.env = env
        self._start([str(DASK), "scheduler", "--host", "127.0.0.1", "--port", "0", "--no-dashboard",
                     "--scheduler-file", str(self.file)], "scheduler")
        for i in range(n_workers):
            self.workers.append(self.add_worker(i))
        self.address = json.loads(self.file.read_text())["address"]
        self.wait_for(n_workers)

    def _start(self, cmd, name):
        log = open(self.folder / f"{name}.log", "w")
        p = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, env=self.env, start_new_session=True)
        self.procs.append(p)
        if name == "scheduler":
            t0 = time.time()
            while not self.file.is_file():
                assert time.time() - t0 < 60, (self.folder / "scheduler.log").read_text()
                time.sleep(0.1)
        return p

    def add_worker(self, i):
        return self._start([str(DASK), "worker", "--scheduler-file", str(self.file), "--nthreads", "1",
                            "--nworkers", "1", "--no-dashboard", "--name", f"w{i}"], f"worker{i}")

    def wait_for(self, n):
        from distributed import Client

        with Client(self.address, timeout="30s") as c:
            c.wait_for_workers(n, timeout=90)

    def kill(self, p):
        os.killpg(p.pid, signal.SIGKILL)
        p.wait()

    def stop(self):
        for p in self.procs:
            if p.poll() is None:
                os.killpg(p.pid, signal.SIGTERM)
        for p in self.procs:
            try:
                p.wait(timeout=20)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)


@pytest.fixture(scope="module")
def cluster(tmp_path_factory):
    if not DASK.is_file():
        pytest.fail(f"{DASK} missing: dask distributed is a dependency (pyproject.toml)")
    c = _Cluster(tmp_path_factory.mktemp("dask"))
    yield c
    c.stop()


def test_dask_cluster_gives_the_local_summary(local_run, cluster, tmp_path):
    out = tmp_path / "dask"
    m = run_recipe(SMALL, out, scheduler=cluster.address)
    assert m["sweep"]["scheduler"] == cluster.address
    assert _summary(out) == _summary(local_run[0])


def test_killing_a_worker_mid_sweep_loses_no_trial(local_run, cluster, tmp_path):
    _run_and_kill(tmp_path / "killed", lambda: cluster.kill(cluster.workers[0]), 3, scheduler=cluster.address)
    assert _summary(tmp_path / "killed") == _summary(local_run[0])
    cluster.workers[0] = cluster.add_worker(0)  # the cluster as it was, for any later test
    cluster.wait_for(2)


# ---- the command -----------------------------------------------------------------------------------------

def test_apt_run_check_counts_the_trials(capsys):
    from apt_design.cli.run import main
    from cli_helpers import run_in_process

    code, out, err = run_in_process(main, ["apt-run", str(SMALL), "--check"], capsys)
    assert code == 0 and "valid, 5 stages, 8 trials" in out + err


@pytest.mark.parametrize("argv, message", [
    (["--jobs", "2", "--scheduler", "tcp://127.0.0.1:9"], "--jobs: give --jobs (local processes) or --scheduler"),
    (["--scheduler", "tcp://127.0.0.1:9"], "cannot reach the Dask scheduler"),
])
def test_apt_run_executor_options_fail_in_one_line(tmp_path, capsys, argv, message):
    from apt_design.cli.run import main
    from cli_helpers import run_in_process

    code, out, err = run_in_process(main, ["apt-run", str(SMALL), "--out", str(tmp_path / "o"), *argv], capsys)
    assert code == 2 and message in err and "Traceback" not in err
    assert len([ln for ln in err.splitlines() if not ln.startswith("[")]) == 1
    assert not (tmp_path / "o" / "trials").exists()


def test_a_terminal_shows_a_bar_under_the_trial_lines_and_a_pipe_does_not():
    import io

    from apt_design.cli.progress import Progress

    lines = ["trial 1/4 t0000 ok (2.0 s); ETA 6 s", "trial 2/4 t0001 ok (2.0 s); ETA 4 s", "[2/2] summary ..."]
    for tty in (True, False):
        s = io.StringIO()
        p = Progress(stream=s, tty=tty, level=0, heartbeat=None)
        for ln in lines:
            p(ln)
        p.close()
        text = s.getvalue()
        assert all(ln in text for ln in lines)  # every finished trial keeps its line
        assert ("[##############..............] 2/4 trials, ETA 4 s" in text) == tty
        if tty:  # the bar is wiped, not left between the lines
            assert text.endswith("\r" + " " * 72 + "\r[2/2] summary ...\n")


def test_one_trial_per_unit_folder(tmp_path):
    from apt_design.models.modelfile import save_fsm_model
    from apt_design.sim.fleet import draw_unit
    from apt_design.models import paper_sim_fsm

    for i in (7, 3):
        (tmp_path / "units" / f"sn{i:03d}").mkdir(parents=True)
        save_fsm_model(tmp_path / "units" / f"sn{i:03d}" / "model.json", draw_unit(paper_sim_fsm(), i))
    r = tmp_path / "units.yaml"
    r.write_text("name: units\nsweep: {folders: 'units/*'}\nstages:\n"
                 "  unit: {kind: fsm-model, source: '${folder}/model.json'}\n"
                 "  pi: {kind: synth-pi, model: unit, options: {method: target, phase_margin: 60, crossover_hz: 110}}\n"
                 "  summary: {kind: summary, fields: {kp: pi.kp}}\n")
    run_recipe(r, tmp_path / "out", jobs=1)
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert [v["params"]["folder_name"] for v in s["values"]] == ["sn003", "sn007"]
    assert s["failed"] == 0 and len({v["kp"] for v in s["values"]}) == 2  # each unit's own PI
    (tmp_path / "units" / "sn003" / "model.json").unlink()  # a unit without its file: that trial fails, named
    run_recipe(r, tmp_path / "out", jobs=1)
    s = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert s["failed"] == 1 and s["errors"][0]["trial"] == "t0000" and "sn003" in s["errors"][0]["error"]
    assert s["values"][1]["kp"] is not None  # the other unit's trial is untouched (cached)


def test_artefacts_a_worker_wrote_elsewhere_are_refused(tmp_path):
    from apt_design.recipe.sweep_run import _check_shared

    here = tmp_path / "m.json"
    here.write_text("{}")
    done = {"sim": {"trials": [{"trial": "t0000", "ok": True, "main": str(here)},
                               {"trial": "t0001", "ok": False, "main": None}]}}
    _check_shared(done, ["sim"], tmp_path, "tcp://h:1")  # present: fine; a failed trial has none
    done["sim"]["trials"][0]["main"] = str(tmp_path / "on-the-worker.json")
    with pytest.raises(ConfigError, match="must be a folder the workers share"):
        _check_shared(done, ["sim"], tmp_path, "tcp://h:1")
