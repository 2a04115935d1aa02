"""Command-line contracts: --help everywhere, one-line errors, predict/generate end to end."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from apt_design.io import load_log, make_log, save_log
from apt_design.models import paper_sim_fsm, save_fsm_model
from apt_design.sim import nrmse, predict

ROOT = Path(__file__).resolve().parents[1]
BIN = Path(sys.executable).parent


def run(cmd, *args, cwd=None):
    return subprocess.run([str(BIN / cmd), *map(str, args)], capture_output=True, text=True, cwd=cwd)


@pytest.mark.parametrize("cmd", ["apt-identify", "apt-synth", "apt-export", "apt-sim", "apt-run"])
def test_every_command_answers_help(cmd):
    r = run(cmd, "--help")
    assert r.returncode == 0 and "Usage" in r.stdout


@pytest.fixture
def model_file(tmp_path):
    return save_fsm_model(tmp_path / "fsm.json", paper_sim_fsm())


def test_predict_command_writes_the_contract(tmp_path, model_file):
    log = load_log(ROOT / "data" / "fsm_triangle_2hz_30V_holdout.npz")
    out = tmp_path / "pred.npz"
    r = run("apt-sim", "predict", model_file, ROOT / "data" / "fsm_triangle_2hz_30V_holdout.npz", "-o", out)
    assert r.returncode == 0, r.stderr
    z = np.load(out)
    assert {"t", "y"} <= set(z.files) and z["y"].shape == (log.n,)
    # the shipped log is the true model plus 0.02 µrad noise: prediction sits at the noise floor
    assert nrmse(log.y, z["y"]) < 1.5 * 0.02 / np.std(log.y)


def test_predict_mimo_writes_y1_yp(tmp_path):
    import control

    from apt_design.models import FSMModel

    G = control.ss(-100 * np.eye(2), 100 * np.eye(2), np.eye(2), np.zeros((2, 2)))
    mf = save_fsm_model(tmp_path / "m.json", FSMModel(G, (), ("u1", "u2"), ("y1", "y2")))
    t = np.arange(100) * 1e-4
    lf = save_log(tmp_path / "l.csv", make_log(t, u=np.ones((100, 2)), y=np.zeros((100, 2))))
    r = run("apt-sim", "predict", mf, lf, "-o", tmp_path / "p.npz")
    assert r.returncode == 0, r.stderr
    assert {"t", "y1", "y2"} <= set(np.load(tmp_path / "p.npz").files)


@pytest.mark.parametrize("text,msg", [
    ("t,u,y\n0,0,0\n0.001,nan,1\n", "bad.csv: column 'u': row 2: NaN value"),
    ("t,y\n0,0\n0.001,1\n", "bad.csv: column 'u': missing input column"),
    ("t,u,y\n0,0,0\n0.002,1,1\n0.003,2,2\n0.004,3,3\n", "bad.csv: column 't': row 2: sampling not uniform"),
])
def test_bad_log_is_one_line_and_nonzero(tmp_path, model_file, text, msg):
    bad = tmp_path / "bad.csv"
    bad.write_text(text)
    out = tmp_path / "pred.npz"
    r = run("apt-sim", "predict", model_file, bad, "-o", out)
    assert r.returncode == 2
    assert r.stderr.startswith("error: ") and msg in r.stderr
    assert r.stderr.count("\n") == 1 and "Traceback" not in r.stderr
    assert not out.exists()


def test_predict_rejects_input_count_mismatch(tmp_path, model_file):
    t = np.arange(10) * 1e-4
    lf = save_log(tmp_path / "two.npz", make_log(t, u=np.ones((10, 2)), y=np.zeros(10)))
    r = run("apt-sim", "predict", model_file, lf, "-o", tmp_path / "p.npz")
    assert r.returncode == 2 and "two.npz: column 'u': log has 2 inputs but the model has 1" in r.stderr


def test_bad_model_file_is_one_line(tmp_path):
    m = tmp_path / "m.json"
    m.write_text('{"schema": "apt-design/fsm-model/1",\n "inputs": [}')
    r = run("apt-sim", "predict", m, ROOT / "data" / "fsm_sine_10hz_50V.npz", "-o", tmp_path / "p.npz")
    assert r.returncode == 2 and "m.json: row 2: invalid JSON" in r.stderr


def test_generate_fsm_and_gimbal(tmp_path):
    r = run("apt-sim", "generate", "paper-fsm", "-e", "chirp", "--duration", "0.2", "--noise", "0.01",
            "--seed", "5", "-o", tmp_path / "c.csv")
    assert r.returncode == 0, r.stderr
    log = load_log(tmp_path / "c.csv")
    assert log.n == 2000 and log.meta["excitation"] == "chirp" and log.meta["seed"] == "5"
    clean = predict(paper_sim_fsm(), log.t, log.u, oversample=8).y
    assert 0.005 < np.std(log.y - clean) < 0.02
    r = run("apt-sim", "generate", "paper-gimbal", "-e", "step", "--axis", "el", "--duration", "0.1",
            "-o", tmp_path / "g.mat")
    assert r.returncode == 0, r.stderr
    g = load_log(tmp_path / "g.mat")
    assert {"i", "omega", "theta"} <= set(g.columns) and g.meta["axis"] == "el"


def test_generate_rejects_unknown_plant_and_excitation(tmp_path):
    r = run("apt-sim", "generate", "warp-drive", "-e", "sine", "-o", tmp_path / "x.npz")
    assert r.returncode == 2 and "unknown plant 'warp-drive'" in r.stderr
    r = run("apt-sim", "generate", "paper-fsm", "-e", "velocity", "-o", tmp_path / "x.npz")
    assert r.returncode == 2 and "unknown FSM excitation 'velocity'" in r.stderr
    assert not (tmp_path / "x.npz").exists()


def test_paper_check_report(tmp_path):
    r = run("apt-sim", "paper-check", "--data", ROOT / "data", "--out", tmp_path / "rep")
    assert r.returncode == 0, r.stderr
    text = (tmp_path / "rep" / "report.md").read_text()
    assert "PI gain margin (L = d·GL·KPI) | 1.863 | 1.9" in text
    assert (tmp_path / "rep" / "bode_gl.png").stat().st_size > 1000


def test_shipped_data_is_what_the_script_makes(tmp_path):
    """Regenerating one shipped log with the documented command gives the same numbers: bit for bit under the
    OpenBLAS kernel that made them, to the last bit or two under another (its dot products round differently)."""
    r = run("apt-sim", "generate", "paper-fsm", "-e", "triangle", "--duration", "1", "--amplitude", "30",
            "--freq", "2", "--noise", "0.02", "--seed", "5", "-o", tmp_path / "tri.npz")
    assert r.returncode == 0, r.stderr
    a, b = load_log(tmp_path / "tri.npz"), load_log(ROOT / "data" / "fsm_triangle_2hz_30V_holdout.npz")
    np.testing.assert_array_equal(a.u, b.u)
    np.testing.assert_allclose(a.y, b.y, rtol=0, atol=1e-12 * np.ptp(b.y))


def _cli(tool, *args, cwd=None):
    import subprocess
    import sys
    from pathlib import Path

    return subprocess.run([str(Path(sys.executable).parent / tool), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd)


def test_version_json_quiet_and_one_line_usage_errors(tmp_path):
    import json

    from apt_design import __version__

    for tool in ("apt-run", "apt-export", "apt-synth", "apt-identify", "apt-sim"):
        r = _cli(tool, "--version")
        assert r.returncode == 0 and r.stdout.strip() == f"apt-design {__version__}"
    r = _cli("apt-synth", "pi", "paper-fsm", "--method", "given", "--kp", "0.0052", "--ki", "23", "-o",
             tmp_path / "pi.json", "--json")
    doc = json.loads(r.stdout)  # stdout is the JSON document alone
    assert r.returncode == 0 and doc["kp"] == 0.0052 and doc["ki"] == 23.0 and abs(doc["gain_margin_db"] - 1.78) < 0.01
    r = _cli("apt-export", tmp_path / "pi.json", "--fs", "10000", "-o", tmp_path / "pi.h", "--json")
    assert json.loads(r.stdout)["kind"] == "pi" and (tmp_path / "pi.h").is_file()
    r = _cli("apt-run", "recipes/prototype.yaml", "--check", "--json", cwd=Path(__file__).resolve().parent.parent)
    assert json.loads(r.stdout)["valid"] is True
    r = _cli("apt-synth", "-q", "pi", "paper-fsm", "-o", tmp_path / "pi2.json")
    assert r.returncode == 0 and not [ln for ln in r.stderr.splitlines() if not ln.startswith("warning:")]
    for args in (("apt-synth", "pi", "paper-fsm", "--method", "bogus", "-o", tmp_path / "x.json"),
                 ("apt-export", tmp_path / "pi.json", "--fs", "10000", "--format", "xml", "-o", tmp_path / "x.h"),
                 ("apt-run",)):
        r = _cli(*args)
        assert r.returncode == 2 and r.stderr.count("\n") == 1 and r.stderr.startswith("error: "), r.stderr
    assert not (tmp_path / "x.json").exists() and not (tmp_path / "x.h").exists()


@pytest.mark.parametrize("verbose", [False, True])
def test_an_unexpected_error_is_one_line_and_the_traceback_only_with_v(capsys, verbose):
    # the safety net under every command: an input the checks missed (or a bug) is one line and exit 1
    from apt_design.cli.common import entry_point, make_app

    app = make_app("test")

    @app.command()
    def boom() -> None:
        raise TypeError("'<' not supported between instances of 'int' and 'str'")

    @app.command()
    def other() -> None:
        pass

    argv = sys.argv
    sys.argv = ["apt-test"] + (["-v"] if verbose else []) + ["boom"]
    try:
        if verbose:
            with pytest.raises(TypeError):
                entry_point(app)()
            return
        with pytest.raises(SystemExit) as exc:
            entry_point(app)()
    finally:
        sys.argv = argv
    assert exc.value.code == 1
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.startswith("error: internal error (TypeError:")
    assert "-v" in err
