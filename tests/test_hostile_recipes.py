"""Recipes and output folders as untrusted input: refused with one line, nothing written outside --out."""

import os
import stat
import subprocess
import sys
from pathlib import Path

import pytest

from apt_design.errors import ConfigError
from apt_design.io.atomic import write_text_atomic
from apt_design.recipe.engine import check_out_dir, load_recipe, out_dir_lock

ROOT = Path(__file__).resolve().parents[1]
EXE = Path(sys.executable).parent
GOOD_STAGE = "  m:\n    kind: fsm-model\n    source: paper-fsm\n"


def _recipe(tmp_path, text: str) -> Path:
    p = tmp_path / "r.yaml"
    p.write_text(text)
    return p


@pytest.mark.parametrize("text,msg", [
    ("name: a\nname: b\nstages:\n" + GOOD_STAGE, "key 'name' given twice"),
    ("name: a\nstages:\n" + GOOD_STAGE + GOOD_STAGE, "key 'm' given twice"),
    ("name: a\nstages:\n  ../x:\n    kind: fsm-model\n    source: paper-fsm\n", "not an identifier"),
    ("name: a\nstages:\n  /abs/x:\n    kind: fsm-model\n    source: paper-fsm\n", "not an identifier"),
    ("name: a\nstages:\n  .apt-cache:\n    kind: fsm-model\n    source: paper-fsm\n", "not an identifier"),
    ("name: a\nstages:\n  manifest:\n    kind: fsm-model\n    source: paper-fsm\n", "reserved"),
    ("name: a\nstages:\n  report:\n    kind: fsm-model\n    source: paper-fsm\n", "reserved"),
    ("name: a\nfs: yes\nstages:\n" + GOOD_STAGE, "fs must be a positive number"),
    ("name: a\nfs: .nan\nstages:\n" + GOOD_STAGE, "fs must be a positive number"),
])
def test_bad_recipes_are_refused(tmp_path, text, msg):
    with pytest.raises(ConfigError, match=msg):
        load_recipe(_recipe(tmp_path, text))


def test_an_alias_bomb_is_refused_at_once(tmp_path):
    lines = ["a0: &a0 [x, x, x, x, x, x, x, x, x]"]
    for i in range(1, 9):
        lines.append(f"a{i}: &a{i} [" + ", ".join([f"*a{i - 1}"] * 9) + "]")
    text = "\n".join(lines) + "\nname: bomb\nstages:\n" + GOOD_STAGE
    with pytest.raises(ConfigError, match="aliases"):
        load_recipe(_recipe(tmp_path, text))


def test_non_utf8_recipe_is_one_line(tmp_path):
    p = tmp_path / "r.yaml"
    p.write_bytes(b"name: \xff\xfe\nstages: {}\n")
    with pytest.raises(ConfigError, match="not UTF-8"):
        load_recipe(p)


@pytest.mark.parametrize("out", ["", "   ", "/", "~"])
def test_out_folder_root_home_and_empty_are_refused(out):
    with pytest.raises(ConfigError):
        check_out_dir(out)


def test_a_second_run_on_a_locked_folder_is_refused(tmp_path):
    with out_dir_lock(tmp_path):
        with pytest.raises(ConfigError, match="another apt-run"):
            with out_dir_lock(tmp_path):
                pass
    assert not (tmp_path / ".apt-lock").exists()


def test_a_stale_lock_is_taken_over(tmp_path):
    (tmp_path / ".apt-lock").write_text("999999999")
    with out_dir_lock(tmp_path):
        assert (tmp_path / ".apt-lock").read_text() == str(os.getpid())


def test_artefacts_get_the_umask_permissions(tmp_path):
    p = write_text_atomic(tmp_path / "x.txt", "x")
    mask = os.umask(0)
    os.umask(mask)
    assert stat.S_IMODE(p.stat().st_mode) == 0o666 & ~mask


def test_apt_run_refuses_a_hostile_recipe_with_one_line(tmp_path):
    p = _recipe(tmp_path, "name: a\nstages:\n  ../../escape:\n    kind: fsm-model\n    source: paper-fsm\n")
    r = subprocess.run([str(EXE / "apt-run"), str(p), "--out", str(tmp_path / "o")], capture_output=True, text=True)
    assert r.returncode == 2
    assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (tmp_path.parent / "escape.json").exists()


def test_predict_refuses_to_overwrite_its_log(tmp_path):
    import shutil

    log = tmp_path / "log.npz"
    shutil.copy(ROOT / "data" / "fsm_triangle_2hz_30V_holdout.npz", log)
    before = log.read_bytes()
    model = tmp_path / "m.json"
    from apt_design.models import paper_sim_fsm, save_fsm_model

    save_fsm_model(model, paper_sim_fsm())
    r = subprocess.run([str(EXE / "apt-sim"), "predict", str(model), str(log), "-o", str(log)],
                       capture_output=True, text=True)
    assert r.returncode == 2 and "overwrite" in r.stderr and len(r.stderr.strip().splitlines()) == 1
    assert log.read_bytes() == before


def test_sigterm_mid_stage_exits_130_and_leaves_nothing_partial(tmp_path):
    import signal
    import time

    logs = ", ".join(str(ROOT / "data" / f) for f in ("fsm_chirp_small.npz", "fsm_multisine_small.npz",
                                                       "fsm_sine_1hz_50V.npz", "fsm_sine_10hz_50V.npz"))
    p = _recipe(tmp_path, f"name: a\nstages:\n  m:\n    kind: identify-fsm\n    logs: [{logs}]\n")
    out = tmp_path / "o"
    proc = subprocess.Popen([str(EXE / "apt-run"), str(p), "--out", str(out)], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)
    deadline = time.monotonic() + 60
    while not (out / ".apt-lock").exists() and time.monotonic() < deadline:
        time.sleep(0.05)
    time.sleep(1.0)  # inside the identification
    proc.send_signal(signal.SIGTERM)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "interrupted by SIGTERM" in err and "Traceback" not in err
    assert sorted(q.name for q in out.iterdir()) == []  # no lock, no temporary, no half artefact


def test_an_unknown_option_in_a_late_stage_is_refused_before_anything_runs(tmp_path):
    # the option of the last stage is checked with the recipe, not after the stages before it have run
    text = ("name: a\nstages:\n" + GOOD_STAGE + "  k:\n    kind: synth-pi\n    model: m\n"
            "    options: {method: target, phase_margn: 60}\n")
    p = _recipe(tmp_path, text)
    r = subprocess.run([str(EXE / "apt-run"), str(p), "--check"], capture_output=True, text=True)
    assert r.returncode == 2
    line = r.stderr.strip()
    assert "\n" not in line and "Traceback" not in line
    assert "stages.k.options.phase_margn" in line and "row 9" in line and "phase_margin" in line
    out = tmp_path / "out"
    r = subprocess.run([str(EXE / "apt-run"), str(p), "--out", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and not (out / "m.json").exists()


def test_every_kind_is_declared_once_with_its_runner():
    from apt_design.recipe.engine import KINDS
    from apt_design.recipe.kinds import REGISTRY

    assert set(KINDS) == set(REGISTRY) >= {"synth-hinf", "synth-mu", "composite", "report"}
    for k in REGISTRY.values():
        assert callable(k.run) and not (k.inputs & k.optional)


@pytest.mark.parametrize("options,msg", [
    ("{method: target, phase_margin: sixty}", "stages.k.options.phase_margin: row 9: must be a number, got 'sixty'"),
    ("{method: target, phase_margin: 1e1}", "write 1.0e-3"),
    ("{method: target, phase_margin: true}", "must be a number, got True"),
    ("{method: 3}", "must be text, got 3"),
    ("{method: target, phase_margin: .nan}", "must be a finite number"),
])
def test_an_option_of_the_wrong_type_is_one_line_before_anything_runs(tmp_path, options, msg):
    p = _recipe(tmp_path, "name: a\nstages:\n" + GOOD_STAGE + "  k:\n    kind: synth-pi\n    model: m\n"
                f"    options: {options}\n")
    r = subprocess.run([str(EXE / "apt-run"), str(p), "--check"], capture_output=True, text=True)
    assert r.returncode == 2 and msg in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1


def test_declared_option_types_are_the_library_functions_annotations():
    import inspect

    from apt_design.identify.fsm import identify_fsm
    from apt_design.lssvm.training import train_inverse
    from apt_design.recipe import stages as S
    from apt_design.recipe.fleet_stages import FLEET_OPTIONS, UNIT_OPTIONS
    from apt_design.recipe.mimo_stages import MIMO_OPTIONS
    from apt_design.stages.mimo import design_mimo_controller
    from apt_design.recipe.terminal_stage import TERMINAL_OPTIONS
    from apt_design.sim.fleet import UnitSpread
    from apt_design.stages.composite import COMPOSITE_OPTIONS
    from apt_design.stages.fleet import design_fleet_robust
    from apt_design.stages.export import export_artefact
    from apt_design.stages.pi import design_fsm_pi
    from apt_design.stages.robust import design_fsm_robust
    from apt_design.synth.cascade import design_cascade
    from apt_design.synth.composite import design_composite

    checks = [(identify_fsm, S.IDENTIFY_FSM_OPTIONS, {}), (train_inverse, S.INVERSE_OPTIONS, {}),
              (design_fsm_pi, S.PI_OPTIONS, {}), (design_fsm_robust, S.ROBUST_OPTIONS, {}),
              (design_cascade, S.CASCADE_OPTIONS, {}), (export_artefact, S.EXPORT_OPTIONS, {"format": "fmt"}),
              (design_composite, S.COMPOSITE_TYPES, {}),
              (design_fsm_robust, {k: v for k, v in FLEET_OPTIONS.items() if k != "cover"}, {}),
              (design_fleet_robust, {"cover": FLEET_OPTIONS["cover"]}, {}),
              (UnitSpread, {k: v for k, v in UNIT_OPTIONS.items() if k != "seed"}, {}),
              (design_mimo_controller, MIMO_OPTIONS, {})]
    for f, declared, rename in checks:
        sig = inspect.signature(f).parameters
        for k, ann in declared.items():
            p = sig.get(rename.get(k, k))
            if p is None or ann == "":
                continue  # an option of the stage itself, or a structured one
            assert p.annotation == ann, f"{f.__name__}.{k}: declared {ann!r}, annotated {p.annotation!r}"
    assert set(S.COMPOSITE_TYPES) == set(COMPOSITE_OPTIONS)
    assert set(TERMINAL_OPTIONS) >= {"label", "plant", "n_fsm"}


_APP_TAIL = '''
@app.command()
def other() -> None:
    pass
sys.argv = ["t", "run"]
entry_point(app)()
'''
"""The end of each subprocess script below: a second command (so ``run`` is a subcommand) and the entry point."""

SWALLOWED = '''
import os, signal, sys, time, weakref
from apt_design.cli.common import entry_point, make_app
app = make_app("t")
@app.command()
def run() -> None:
    class O:
        pass
    o = O()
    def cb(_):
        os.kill(os.getpid(), signal.SIGTERM)
        for _ in range(100000):  # the handler runs here, in a weakref callback, where Python swallows exceptions
            pass
    r = weakref.ref(o, cb)
    del o
    time.sleep(5)
    print("finished")
''' + _APP_TAIL


def test_a_signal_swallowed_by_a_weakref_callback_still_interrupts(tmp_path):
    # CI saw SIGTERM land in importlib's module-lock callback: the Interrupted raised there was printed as
    # "Exception ignored" and the stage ran on to exit 0
    import sys

    r = subprocess.run([sys.executable, "-c", SWALLOWED], capture_output=True, text=True, timeout=60)
    assert r.returncode == 130, r.stderr
    assert "finished" not in r.stdout
    assert r.stderr.strip() == "error: interrupted by SIGTERM: no partial artefact was left; rerun to resume"


CAUGHT = '''
import os, signal, sys, time
from apt_design.cli.common import entry_point, make_app
app = make_app("t")
@app.command()
def run() -> None:
    try:  # a library that catches Exception to log and go on (matplotlib reading a style file did)
        os.kill(os.getpid(), signal.SIGTERM)
        time.sleep(2)
    except Exception:
        pass
    print("finished")
''' + _APP_TAIL


def test_a_signal_inside_a_librarys_except_exception_still_interrupts():
    # CI saw SIGTERM land while matplotlib parsed a style file: it caught the Interrupted as an Exception,
    # logged "Bad value in file ...: interrupted by SIGTERM" and the identification ran on to exit 0
    import sys

    r = subprocess.run([sys.executable, "-c", CAUGHT], capture_output=True, text=True, timeout=60)
    assert r.returncode == 130, r.stderr
    assert "finished" not in r.stdout
    assert r.stderr.strip() == "error: interrupted by SIGTERM: no partial artefact was left; rerun to resume"


IN_COMPILER = '''
import os, signal, sys, time
from apt_design.cli.common import entry_point, make_app
app = make_app("t")
COMPILER = """
def compile_kernel():
    os.kill(os.getpid(), signal.SIGTERM)
    for _ in range(2000000):  # the handler runs here, inside the compiler
        pass
    print("compiled", flush=True)
"""
ns = {"os": os, "signal": signal}
exec(compile(COMPILER, "/site-packages/numba/core/compiler.py", "exec"), ns)
@app.command()
def run() -> None:
    ns["compile_kernel"]()
    time.sleep(5)
    print("finished")
''' + _APP_TAIL


def test_a_signal_inside_numbas_compiler_waits_for_the_kernel_then_interrupts():
    # CI saw SIGTERM land while numba compiled a kernel on a fresh cache: LLVM, unwound midway, failed with
    # "no compiled object yet", and the interpreter then hung (or segfaulted) at exit
    import sys

    r = subprocess.run([sys.executable, "-c", IN_COMPILER], capture_output=True, text=True, timeout=60)
    assert r.returncode == 130, r.stderr
    assert "compiled" in r.stdout and "finished" not in r.stdout
    assert r.stderr.strip() == "error: interrupted by SIGTERM: no partial artefact was left; rerun to resume"


ECHOED = SWALLOWED.replace("""    time.sleep(5)
    print("finished")""", """    raise RuntimeError("no compiled object yet")  # a C library failing as its callback was unwound""")
assert ECHOED != SWALLOWED


def test_what_fails_after_a_swallowed_signal_is_reported_as_the_interruption():
    import sys

    r = subprocess.run([sys.executable, "-c", ECHOED], capture_output=True, text=True, timeout=60)
    assert r.returncode == 130, r.stderr
    assert r.stderr.strip() == "error: interrupted by SIGTERM: no partial artefact was left; rerun to resume"
