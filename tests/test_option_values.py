"""Every numeric option of every command, given NaN or −inf: refused in one line naming the option (exit 2), or
taken where the value means something (an open limit), never an internal error or a traceback.

The options are read from the commands themselves, so a new option is covered when it is added.
"""

from __future__ import annotations

import inspect
import json
import typing
from pathlib import Path

import pytest
import typer
from cli_helpers import run_in_process

from apt_design.cli import export, identify, sim, synth

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
MODEL = ROOT / "tests" / "corpus" / "base" / "fsm.json"
PI = json.dumps({"schema": "apt-design/controller/1", "kind": "pi", "kp": 0.0052, "ki": 23.0})
FSM_LOGS = [str(DATA / f) for f in ("fsm_chirp_small.npz", "fsm_multisine_small.npz", "fsm_sine_1hz_50V.npz",
                                    "fsm_sine_10hz_50V.npz")]
BASE = {("apt-identify", "fsm"): FSM_LOGS + ["-o", "{out}/m.json", "--no-figures"],
        ("apt-identify", "inverse"): [str(MODEL), str(DATA / "fsm_sine_1hz_50V.npz"), "-o", "{out}/i.json"],
        ("apt-synth", "pi"): ["paper-fsm", "-o", "{out}/p.json", "--no-figure"],
        ("apt-synth", "cascade"): ["paper-gimbal", "-o", "{out}/c.json", "--no-figure"],
        ("apt-synth", "hinf"): ["paper-fsm", "-o", "{out}/h.json"],
        ("apt-synth", "mu"): ["paper-fsm", "-o", "{out}/u.json"],
        ("apt-synth", "composite"): ["paper-fsm", "-k", "{out}/pi.json", "-o", "{out}/l.json"],
        ("apt-sim", "predict"): ["paper-fsm", str(DATA / "fsm_chirp_small.npz"), "-o", "{out}/p.npz"],
        ("apt-sim", "generate"): ["paper-fsm", "-e", "sine", "-o", "{out}/g.npz", "--duration", "0.1"],
        ("apt-export", None): ["{out}/pi.json", "--fs", "1e4", "-o", "{out}/k.h"]}
APPS = {"apt-identify": identify, "apt-synth": synth, "apt-sim": sim, "apt-export": export}
OPEN_ENDED = {("apt-export", None, "--umin", "-inf")}
"""Values that mean something: an export's lower output limit at −inf is no limit."""


def _numeric_options():
    out = []
    for prog, mod in APPS.items():
        cmd = typer.main.get_command(mod.app)
        for sub, c in (cmd.commands.items() if hasattr(cmd, "commands") else [(None, cmd)]):
            if (prog, sub) not in BASE:
                continue
            hints = typing.get_type_hints(c.callback)
            for name, prm in inspect.signature(c.callback).parameters.items():
                decls = getattr(prm.default, "param_decls", None)
                kinds = typing.get_args(hints.get(name)) or (hints.get(name),)
                if decls is not None and (float in kinds or (int in kinds and bool not in kinds)):
                    flag = next((d for d in decls if d.startswith("--")), "--" + name.replace("_", "-"))
                    out.append((prog, sub, flag))
    return out


CASES = [(p, s, o, v) for p, s, o in _numeric_options() for v in ("nan", "-inf")]


def test_the_sweep_covers_the_commands_numeric_options():
    assert len({(p, s) for p, s, _, _ in CASES}) == len(BASE) and len(CASES) >= 120


@pytest.mark.parametrize("prog,sub,opt,value", CASES, ids=[f"{p}-{s}-{o}-{v}" for p, s, o, v in CASES])
def test_a_non_finite_option_value_is_refused_naming_the_option(tmp_path, capsys, prog, sub, opt, value):
    (tmp_path / "pi.json").write_text(PI)
    argv = [a.replace("{out}", str(tmp_path)) for a in BASE[(prog, sub)]]
    if opt in argv:
        argv[argv.index(opt) + 1] = value
    else:
        argv += [opt, value]
    code, _, err = run_in_process(APPS[prog].main, [prog, *([sub] if sub else []), *argv], capsys)
    assert "Traceback" not in err and "internal error" not in err, err
    if (prog, sub, opt, value) in OPEN_ENDED:
        assert code == 0, err
        return
    assert code == 2, err
    assert len([ln for ln in err.splitlines() if ln.startswith("error: ")]) == 1, err
    assert opt in err or opt.lstrip("-").replace("-", "_") in err, err
