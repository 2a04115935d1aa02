"""apt-identify gimbal on the shipped simulated logs against the paper's gimbal (docs/physics.md, Gimbal)."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from apt_design.errors import ConfigError
from apt_design.identify.gimbal import identify_gimbal
from apt_design.io import load_log
from apt_design.models import PAPER_GIMBAL, load_gimbal_model

ROOT = Path(__file__).resolve().parents[1]
LOGS = sorted((ROOT / "data").glob("gimbal_*.npz"))


@pytest.fixture(scope="module")
def ident():
    return identify_gimbal([load_log(p) for p in LOGS])


@pytest.mark.parametrize("axis", ["az", "el"])
def test_axis_parameters_close_to_truth(ident, axis):
    f = ident.axes[axis]
    mot = PAPER_GIMBAL.motor_az
    fr = PAPER_GIMBAL.friction_az
    J = PAPER_GIMBAL.J_az(0.0) if axis == "az" else PAPER_GIMBAL.IEx
    assert f.J == pytest.approx(J, rel=0.03)
    assert f.motor.Rm == pytest.approx(mot.Rm, rel=0.01)
    assert f.motor.ke == pytest.approx(mot.ke, rel=0.02)
    assert f.motor.Lm == pytest.approx(mot.Lm, rel=0.06)
    assert f.friction.Tc == pytest.approx(fr.Tc, rel=0.05)
    assert f.friction.Ts == pytest.approx(fr.Ts, rel=0.05)
    assert f.friction.ws == pytest.approx(fr.ws, rel=0.1)
    assert f.friction.sigma2 == pytest.approx(fr.sigma2, rel=0.2)
    assert f.friction.sigma0 == pytest.approx(fr.sigma0, rel=0.05)
    assert f.friction.sigma1 == pytest.approx(fr.sigma1, rel=0.1)


def test_needs_velocity_runs():
    steps = [load_log(p) for p in LOGS if "steps" in p.name]
    with pytest.raises(ConfigError, match="needs constant-velocity logs"):
        identify_gimbal(steps)


def test_identify_gimbal_command(tmp_path):
    out = tmp_path / "g.json"
    r = subprocess.run([str(Path(sys.executable).parent / "apt-identify"), "gimbal", *map(str, LOGS), "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    g = load_gimbal_model(out)
    assert g.IEx == pytest.approx(0.0235, rel=0.03) and "LuGre" in r.stdout
    assert np.isfinite(g.friction_el.sigma0)
