"""The chain from a user's logs to a header with default options only, on seeded plants of the FSM class.

For each plant (``apt_design.sim.fsm_class.draw_fsm``, seeds given on the command line, default
300-309): its commissioning logs are written, then, as a user types them, ``apt-identify fsm`` →
``apt-synth pi`` → ``apt-synth mu`` → ``apt-synth composite`` → ``apt-export``, none with an
option. On the *true* plant: the digital-loop margins of the PI and the μ feedback (Tustin K, ZOH
plant, one sample of computation) and the composite law's 100 µrad step overshoot; and the μ loop's
margins as ``apt-synth mu``, ``apt-synth composite`` and ``apt-export --model`` each report them.

    .venv/bin/python benchmarks/default_chain.py [--in-process] [SEED|shipped|prototype|recipe:SEED ...]
    .venv/bin/python benchmarks/default_chain.py --summarise out/test-artefacts/default_chain_rows.jsonl

The shipped logs (``data/``, made by the paper's simulation plant) and ``data/prototype/`` (the
prototype's printed parameters) run the same chain, judged on the plants that made them.
"""

from __future__ import annotations

import io
import json
import multiprocessing
import os
import subprocess
import sys
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from contextlib import redirect_stderr, redirect_stdout
from functools import partial
from importlib.metadata import entry_points
from pathlib import Path

import control
import numpy as np

from apt_design.analysis.margins import digital_loop, loop_margins
from apt_design.export.discretize import discretize_as_exported
from apt_design.io.logs import save_log
from apt_design.models.modelfile import load_fsm_or_builtin
from apt_design.sim.fsm_class import draw_fsm, standard_logs
from apt_design.stages.composite import step_response
from apt_design.synth.composite_file import load_composite
from apt_design.synth.controller_file import load_controller

BIN = Path(sys.executable).parent


ROOT = Path(__file__).resolve().parents[1]
SHIPPED = {  # the shipped logs and the plants that made them (data/regenerate.sh)
    "shipped": ("paper-fsm", [f"data/fsm_{k}.npz" for k in ("chirp_small", "multisine_small", "sine_1hz_50V",
                                                             "sine_10hz_50V")]),
    "prototype": ("prototype-fsm", [f"data/prototype/fsm_{k}.npz" for k in (
        "chirp_small", "multisine_small", "sine_1hz_200V", "sine_10hz_200V", "amsine_2hz_200V")])}


def chain(seed, root, in_process: bool = False) -> dict:
    """One plant through the chain: a seed of the class (its logs generated), a key of :data:`SHIPPED`, or
    ``"recipe:SEED"`` (the chain as one recipe of defaults, :func:`chain_recipe`). ``in_process``: each command
    runs through its console script's entry point in this process (:func:`run_command`)."""
    if isinstance(seed, str) and seed.startswith("recipe:"):
        return chain_recipe(int(seed.split(":")[1]), root, in_process)
    if seed in SHIPPED:
        truth, logs = SHIPPED[seed]
        return chain_on_logs(seed, [str(ROOT / p) for p in logs], load_fsm_or_builtin(truth), Path(root) / seed,
                             in_process)
    d = draw_fsm(seed)
    w = Path(root) / f"s{seed}"
    w.mkdir(parents=True, exist_ok=True)
    logs = [str(save_log(w / f"log{i}.npz", lg)) for i, lg in enumerate(standard_logs(d).train)]
    return chain_on_logs(seed, logs, d.model, w, in_process) | {"modes": len(d.modes)}


def run_command(cmd, cwd, in_process: bool = False) -> tuple[int, str, str]:
    """(exit code, stdout, stderr) of the console command ``cmd`` run in ``cwd``: as a subprocess, or through
    the console script's own entry point in this process (the same code from the option parsing on, without
    an interpreter's start and imports per command)."""
    if not in_process:
        r = subprocess.run([str(BIN / cmd[0]), *cmd[1:]], cwd=cwd, capture_output=True, text=True)
        return r.returncode, r.stdout, r.stderr
    main = entry_points(group="console_scripts", name=cmd[0])[cmd[0]].load()
    out, err, argv, here = io.StringIO(), io.StringIO(), sys.argv, os.getcwd()
    try:
        sys.argv = [cmd[0], *cmd[1:]]
        os.chdir(cwd)
        with redirect_stdout(out), redirect_stderr(err):
            try:
                main()
                code = 0
            except SystemExit as exc:
                code = exc.code if isinstance(exc.code, int) else int(exc.code is not None)
    finally:
        sys.argv = argv
        os.chdir(here)
    return code, out.getvalue(), err.getvalue()


def chain_on_logs(label, logs, truth, w, in_process: bool = False) -> dict:
    """The steps' times, the first failure, and the figures on the ``truth`` plant, for logs ``logs``."""
    w = Path(w)
    w.mkdir(parents=True, exist_ok=True)
    out = {"seed": label, "n": truth.hysteresis[0].n}
    steps = [("identify", ["apt-identify", "fsm", *logs, "-o", "fsm.json"]),
             ("pi", ["apt-synth", "pi", "fsm.json", "-o", "pi.json"]),
             ("mu", ["apt-synth", "mu", "fsm.json", "-o", "mu.json"]),
             ("composite", ["apt-synth", "composite", "fsm.json", "-k", "mu.json", "-o", "law.json"]),
             ("export", ["apt-export", "law.json", "-o", "law.h"]),
             ("export_mu", ["apt-export", "mu.json", "-o", "mu.h", "--model", "fsm.json", "--json"])]
    for name, cmd in steps:
        t = time.perf_counter()
        code, stdout, stderr = run_command(cmd, w, in_process)
        out[f"{name}_s"] = round(time.perf_counter() - t, 1)
        if code:
            out["failed"] = f"{name}: {(stderr.strip().splitlines() or ['?'])[-1][:300]}"
            return out
        if name == "export_mu":
            dm = json.loads(stdout)["discrete_loop_margins"]
            out["margins_export"] = [dm["gain_margin_db"], dm["phase_margin_deg"]]
    return out | judge(w, truth)


def judge(w, truth, pi="pi.json", mu="mu.json", law="law.json") -> dict:
    """The figures of a chain's files in ``w`` on the ``truth`` plant, and the μ loop's margins as ``apt-synth mu``
    and ``apt-synth composite`` recorded them."""
    return {"margins_synth": _synth_margins(Path(w) / mu), "margins_composite": _law_margins(Path(w) / law),
            **_on_truth(w, truth, "fsm.json", pi, mu, law)}


def shortfalls(r: dict) -> list[str]:
    """What a judged chain (:func:`judge`'s figures) misses: a PI or μ loop unstable or under 3 dB / 30° on the
    true plant, a composite step over 5 %, or one loop with margins that differ by over 0.01 between the commands
    that report them. Empty when the chain holds."""
    out = [f"{k}: {r[k]}" for k in ("pi", "mu")
           if not (r[k]["stable"] and r[k]["gm_db"] >= 3.0 and abs(r[k]["pm_deg"]) >= 30.0)]
    if r["overshoot_pct"] > 5.0:
        out.append(f"composite step overshoot {r['overshoot_pct']} %")
    ref = r["margins_synth"]
    out += [f"{k} {r[k]} against apt-synth mu's {ref}" for k in ("margins_composite", "margins_export")
            if k in r and not (abs(r[k][0] - ref[0]) <= 0.01 and abs(r[k][1] - ref[1]) <= 0.01)]
    return out


RECIPE = """name: defaults
fs: 10000
stages:
  fsm: {{kind: identify-fsm, logs: [{logs}]}}
  pi: {{kind: synth-pi, model: fsm}}
  mu: {{kind: synth-mu, model: fsm}}
  law: {{kind: composite, model: fsm, controller: mu}}
  law_header: {{kind: export, artefact: law}}
  mu_header: {{kind: export, artefact: mu, model: fsm}}
  sim_law: {{kind: simulate, model: fsm, controller: law}}
  report: {{kind: report}}
"""
"""A recipe that names its stages and nothing else: every option is the default."""


def chain_recipe(seed, root, in_process: bool = False) -> dict:
    """The same chain as one ``apt-run`` of :data:`RECIPE` on a seed's generated logs."""
    d = draw_fsm(seed)
    w = Path(root) / f"r{seed}"
    w.mkdir(parents=True, exist_ok=True)
    logs = [str(save_log(w / f"log{i}.npz", lg)) for i, lg in enumerate(standard_logs(d).train)]
    (w / "defaults.yaml").write_text(RECIPE.format(logs=", ".join(logs)))
    out = {"seed": f"recipe:{seed}", "n": d.model.hysteresis[0].n}
    t = time.perf_counter()
    code, _, stderr = run_command(["apt-run", "defaults.yaml", "--out", "out"], w, in_process)
    out["recipe_s"] = round(time.perf_counter() - t, 1)
    if code:
        return out | {"failed": f"apt-run: {(stderr.strip().splitlines() or ['?'])[-1][:300]}"}
    return out | judge(w / "out", d.model)


def _synth_margins(path) -> list:
    f = load_controller(path).figures
    return [f["gain_margin_db_with_delay"], f["phase_margin_deg_with_delay"]]


def _law_margins(path) -> list:
    f = json.loads(Path(path).read_text())["figures"]
    return [f["gain_margin_db"], f["phase_margin_deg"]]


def _on_truth(w, truth, model, pi, mu, law) -> dict:
    """The margins of the PI and the μ feedback as exported, and the composite step's overshoot, on ``truth``."""
    out = {}
    G = truth.nominal_slope[0] * control.ss(truth.linear)
    for k, name in (("pi", pi), ("mu", mu)):
        c = load_controller(Path(w) / name)
        L = digital_loop(discretize_as_exported(c.K, 1e4, c.is_pi, c.figures.get("crossover_hz")).ss, G, 1)
        m = loop_margins(L, npts=100_000)
        stable = bool(np.all(np.abs(control.poles(control.feedback(L, 1))) < 1))
        out[k] = {"stable": stable, "gm_db": round(m.gain_margin_db, 2), "pm_deg": round(m.phase_margin_deg, 1)}
    *_, sm = step_response(truth, load_composite(Path(w) / law)[0])
    out["overshoot_pct"] = round(sm.overshoot_pct, 2)
    return out


def run_chains(seeds, root, in_process: bool = False, workers: int = 2) -> list:
    """:func:`chain` of every seed under ``root``, ``workers`` plants at a time (one process each).

    The processes are spawned, not forked: a fork copies the caller's threads' locks (a test runner's, a
    progress heartbeat's) in whatever state they are, and a child that runs the commands in-process can wait on
    one forever."""
    with ProcessPoolExecutor(workers, mp_context=multiprocessing.get_context("spawn")) as ex:
        return list(ex.map(partial(chain, root=root, in_process=in_process), seeds))


def main(seeds, in_process: bool = False) -> list:
    with tempfile.TemporaryDirectory() as root:
        rows = run_chains(seeds, root, in_process)
    summarise(rows)
    return rows


def summarise(rows) -> None:
    """Print each row and the distributions over the rows that ran (median, worst; the overshoot's 95th)."""
    for r in rows:
        print(json.dumps(r))
    ok = [r for r in rows if "failed" not in r]
    print(f"{len(ok)} of {len(rows)} plants through the whole chain with default options")
    for k in ("pi", "mu"):
        gm = np.array([r[k]["gm_db"] for r in ok])
        pm = np.array([abs(r[k]["pm_deg"]) for r in ok])
        if ok:
            print(f"{k} on the true plant: GM median {np.median(gm):.2f} dB, worst {gm.min():.2f}; "
                  f"|PM| median {np.median(pm):.1f} deg, worst {pm.min():.1f}")
    ov = np.array([r["overshoot_pct"] for r in ok])
    if ok:
        print(f"composite step overshoot on the true plant: median {np.median(ov):.2f} %, "
              f"95th {np.percentile(ov, 95):.2f} %, worst {ov.max():.2f} %")


if __name__ == "__main__" and sys.argv[1:2] == ["--summarise"]:  # rows a run wrote (make test-class's artefact)
    summarise([json.loads(line) for line in Path(sys.argv[2]).read_text().splitlines() if line.strip()])
elif __name__ == "__main__":
    args = [a for a in sys.argv[1:] if a != "--in-process"]
    main([a if a in SHIPPED or a.startswith("recipe:") else int(a) for a in args]
         or [*range(300, 310), *SHIPPED, "recipe:303"], "--in-process" in sys.argv[1:])
