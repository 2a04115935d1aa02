"""Results that used to be written wrong with exit 0 are refused in one line (or warned), nothing written.

Each case is a way a user's input went wrong: an inverse trained on small-signal logs, a time column in
milliseconds, a phase column in radians, gains given to a method that designs its own, a Bouc-Wen
exponent just below 1, global flags after the subcommand.
"""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from apt_design.io.logs import load_log, make_log, save_log
from apt_design.models.hysteresis import BoucWen

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def _run(*args, cwd=None):
    return subprocess.run([str(BIN / args[0]), *map(str, args[1:])], capture_output=True, text=True, cwd=cwd)


def _one_line_refusal(r, code, *words):
    lines = [ln for ln in r.stderr.splitlines() if ln.startswith("error:")]
    assert r.returncode == code and len(lines) == 1, r.stderr
    for w in words:
        assert w in lines[0], lines[0]


def test_time_in_milliseconds_is_refused_with_the_unit_to_declare(tmp_path):
    lg = load_log(ROOT / "data" / "fsm_chirp_small.npz")
    ms = save_log(tmp_path / "ms.csv", make_log(lg.t * 1e3, lg.u, lg.y))  # a step of 0.1 read as seconds
    r = _run("apt-identify", "fsm", ms, "-o", tmp_path / "m.json")
    _one_line_refusal(r, 2, "ms.csv", "t", "10 Hz", "units t=ms")
    assert not (tmp_path / "m.json").exists()


def test_phase_in_radians_in_a_degrees_column_is_refused(tmp_path):
    f = np.logspace(0, 3, 60)
    G = 20.0 / (1 + 1j * f / 300.0) ** 2
    p = tmp_path / "frf.csv"
    p.write_text("f,mag,phase_deg\n" + "".join(f"{a},{abs(g)},{np.angle(g)}\n" for a, g in zip(f, G)))
    r = _run("apt-identify", "frd", p, "-o", tmp_path / "m.json")
    _one_line_refusal(r, 2, "frf.csv", "phase_deg", "radians")
    assert not (tmp_path / "m.json").exists()


def test_an_inverse_that_worsens_the_hysteresis_is_not_written(tmp_path):
    from apt_design.models import paper_sim_fsm, save_fsm_model

    mf = save_fsm_model(tmp_path / "fsm.json", paper_sim_fsm())
    r = _run("apt-identify", "inverse", mf, ROOT / "data" / "fsm_chirp_small.npz", "-o", tmp_path / "inv.json")
    _one_line_refusal(r, 1, "worse", "large-amplitude")
    assert not (tmp_path / "inv.json").exists()


def test_a_bouc_wen_exponent_below_one_simulates_from_rest():
    bw = BoucWen(1.5, -0.5, 0.02, 0.0, 0.99998)
    u = 40 * np.sin(np.linspace(0, 4 * np.pi, 2000))
    slow, fast = bw.h_path(u, fast=False), bw.h_path(u)
    assert np.all(np.isfinite(slow)) and np.allclose(slow, fast, rtol=1e-6, atol=1e-6)
    assert np.allclose(slow, BoucWen(1.5, -0.5, 0.02, 0.0, 1.0).h_path(u), atol=1e-2)


@pytest.mark.parametrize("args", [("apt-synth", "mu", "--version"), ("apt-identify", "fsm", "--version")])
def test_version_after_the_subcommand(args):
    r = _run(*args)
    assert r.returncode == 0 and r.stdout.startswith("apt-design ")


def test_quiet_after_the_subcommand_silences_progress(tmp_path):
    r = _run("apt-synth", "pi", "paper-fsm", "-q", "-o", tmp_path / "k.json")
    assert r.returncode == 0, r.stderr
    assert not [ln for ln in r.stderr.splitlines() if ln.startswith("[")]
