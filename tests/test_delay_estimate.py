"""The input delay estimated from the FRF (``apt-identify fsm --delay auto``, docs/identify.md).

Reference: noise-free responses of the factor form with a known delay give it back. Metamorphic: the same
logs with the response one sample later give one sample more; the output in other units gives the same delay.
End to end: the command on logs with a latency, and its refusals.
"""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from apt_design.errors import ConfigError
from apt_design.identify.delay_estimate import estimate_delay
from apt_design.identify.frf import FRF, estimate_frf
from apt_design.identify.prepare import prepare
from apt_design.identify.structured import Factors, factor_abcd, factor_frf, factors_to_ss
from apt_design.identify.vectfit import frf_of_ss
from apt_design.io.logs import make_log, save_log
from apt_design.models import paper_sim_fsm
from apt_design.sim.generate import generate_fsm_log

FS = 1e4
EXE = Path(sys.executable).parent
TRUTH = Factors(12.0, (1 / (2 * np.pi * 1500),),
                ((2 * np.pi * 350, 0.08, 2 * np.pi * 420, 0.05), (2 * np.pi * 900, 0.2, None, None)))


def _estimate(frf: FRF):
    return estimate_delay(frf, 64)


def test_the_cascade_is_the_factor_forms_transfer_function():
    f = np.logspace(0, 3.7, 60)
    s = factors_to_ss(TRUTH)
    g = frf_of_ss(s.A, s.B, s.C, s.D, f)[:, 0, 0]
    assert np.max(np.abs(frf_of_ss(*factor_abcd(TRUTH), f)[:, 0, 0] / g - 1)) < 1e-12


SLOW = pytest.mark.sweep  # 10-40 s each: with the class tier (make test-class)


@pytest.mark.parametrize("hold,samples", [("zoh", 0.0), pytest.param("zoh", 1.0, marks=SLOW),
                                          pytest.param("zoh", 2.6875, marks=SLOW), ("foh", 1.5),
                                          pytest.param("bl", 0.75, marks=SLOW)])
def test_a_noise_free_factor_form_gives_its_delay_back(hold, samples):
    f = np.linspace(5.0, 2000.0, 100)
    G = factor_frf(TRUTH, f, FS, hold, delay=samples / FS)[:, None, None]
    est = _estimate(FRF(f, G, np.ones(G.shape), FS, intersample=hold))
    assert est.samples == pytest.approx(samples, abs=1e-4)


def _paper_frf(delay_samples: float, scale: float = 1.0, reverse: bool = False) -> FRF:
    m = paper_sim_fsm()
    kw = dict(duration=1, amplitude=0.5, f0=1, f1=2000, noise=0.02, intersample="zoh", delay=delay_samples / FS)
    logs = [generate_fsm_log(m, "chirp", seed=1, **kw), generate_fsm_log(m, "multisine", periods=4, seed=2, **kw)]
    frf = estimate_frf(prepare(logs[::-1] if reverse else logs).logs)
    return FRF(frf.f, scale * frf.G, frf.weight / scale, frf.fs, intersample=frf.intersample)


@SLOW
def test_one_sample_later_is_one_sample_more_and_units_and_log_order_do_not_matter():
    # the same noise, the response one sample later (the generator's exact delay): the estimate moves by one
    # sample; the output in nrad instead of µrad moves it by nothing
    a, b = _estimate(_paper_frf(0.5)), _estimate(_paper_frf(1.5))
    assert b.samples - a.samples == pytest.approx(1.0, abs=0.03)
    assert abs(a.samples - 0.5) < 0.1
    assert _estimate(_paper_frf(0.5, scale=1e3)).samples == pytest.approx(a.samples, abs=1e-6)
    assert _estimate(_paper_frf(0.5, reverse=True)).samples == pytest.approx(a.samples, abs=1e-3)  # the logs' order


@SLOW
def test_logs_without_a_latency_give_almost_none():
    assert _estimate(_paper_frf(0.0)).samples < 0.1


def test_a_response_that_ends_low_is_refused_with_a_remedy(monkeypatch):
    # a 1 s chirp's FRF ends at 303 Hz: there the plant's phase takes up samples of delay that are not there
    from apt_design.identify import delay_estimate

    m = paper_sim_fsm()
    lg = generate_fsm_log(m, "chirp", duration=1, amplitude=0.5, f0=1, f1=2000, noise=0.02, intersample="zoh", seed=1)
    frf = estimate_frf(prepare([lg]).logs)
    assert frf.f.max() < FS / 20
    with pytest.raises(ConfigError, match="excite up to 500 Hz or more, or state the delay"):
        _estimate(frf)
    monkeypatch.setattr(delay_estimate, "MIN_BAND_FRACTION", 0.0)  # what the check keeps from the user
    assert _estimate(frf).samples > 3


def test_the_command_estimates_it_and_refuses_what_it_cannot(tmp_path):
    m = paper_sim_fsm()
    kw = dict(duration=1, noise=0.02, intersample="zoh", delay=1.5 / FS)
    logs = []
    for name, lg in (("chirp", generate_fsm_log(m, "chirp", amplitude=0.5, f0=1, f1=2000, seed=1, **kw)),
                     ("multisine", generate_fsm_log(m, "multisine", amplitude=0.5, f0=1, f1=2000, periods=4, seed=2,
                                                    **kw))):
        logs.append(str(save_log(tmp_path / f"{name}.npz", lg)))
    out = tmp_path / "m.json"
    r = subprocess.run([str(EXE / "apt-identify"), "fsm", *logs, "--delay", "auto", "--no-hysteresis", "-o", str(out),
                        "--no-figures"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "input delay" in r.stdout
    assert json.loads(out.read_text())["input_delay_s"] * FS == pytest.approx(1.5, abs=0.1)
    bad = subprocess.run([str(EXE / "apt-identify"), "fsm", *logs, "--delay", "soon", "-o", str(tmp_path / "x.json")],
                         capture_output=True, text=True)
    assert bad.returncode != 0 and "Traceback" not in bad.stderr and "--delay" in bad.stderr
    assert len(bad.stderr.strip().splitlines()) == 1 and not (tmp_path / "x.json").exists()


def test_auto_is_refused_for_several_inputs():
    t = np.arange(2048) / FS
    u = np.c_[np.sin(2 * np.pi * 50 * t), np.cos(2 * np.pi * 70 * t)]
    lg = make_log(t, u, u @ np.eye(2))
    with pytest.raises(ConfigError, match="--delay"):
        prepare([lg], delay_samples="auto")
