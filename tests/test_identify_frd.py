"""apt-identify frd / fit_frd: continuous models from measured frequency responses, across the FSM class."""

import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest

from apt_design.errors import ConfigError, LogError
from apt_design.identify.frd import fit_frd
from apt_design.io.frf_file import load_frf
from apt_design.models.modelfile import load_fsm_model
from apt_design.sim.fsm_class import draw_fsm

SEEDS = range(200, 230)  # the FSM class generator's draws (1-2 lags, 1-4 modes, zero pairs)
W = 2 * np.pi * np.logspace(0, np.log10(5000), 200)


def _worst(fit, G):
    return float(np.max(np.abs(fit.model(1j * W) - G(1j * W)) / np.abs(G(1j * W))))


def test_noise_free_frd_gives_the_order_and_the_response_on_every_plant():
    bad = []
    for s in SEEDS:
        G = draw_fsm(s).model.linear
        fit = fit_frd(control.frd(G, W))
        if fit.model.nstates != G.nstates or _worst(fit, G) > 1e-5:
            bad.append(f"seed {s}: {fit.model.nstates} states (true {G.nstates}), error {_worst(fit, G):.2e}")
    assert not bad, "; ".join(bad)


def test_noisy_frd_is_fitted_to_the_noise_level():
    rng = np.random.default_rng(7)
    worst = []
    for s in SEEDS[:10]:
        G = draw_fsm(s).model.linear
        H = G(1j * W) * (1 + 1e-3 * (rng.standard_normal(W.size) + 1j * rng.standard_normal(W.size)))
        fit = fit_frd((W / (2 * np.pi), H))
        worst.append(_worst(fit, G))
    assert np.median(worst) < 2e-3 and max(worst) < 1e-2, worst  # 0.1 % complex noise on each point


def test_mimo_frd_in_python_control_layout():
    G = control.ss(control.tf([[[1e6], [2e5]], [[5e5], [1e6]]],
                              [[[1, 300, 1e6], [1, 300, 1e6]], [[1, 300, 1e6], [1, 300, 1e6]]]))
    fit = fit_frd(control.frd(G, W))
    err = np.max(np.abs(fit.model(1j * W) - G(1j * W))) / np.max(np.abs(G(1j * W)))
    assert err < 1e-6 and fit.model.ninputs == 2 and fit.model.noutputs == 2


def test_cli_from_an_analyser_csv(tmp_path):
    G = draw_fsm(201).model.linear
    H = np.asarray(G(1j * W)).ravel()
    p = tmp_path / "analyser.csv"
    p.write_text("# exported\nf,re,im\n" + "".join(f"{float(w) / (2 * np.pi)!r},{float(h.real)!r},{float(h.imag)!r}\n" for w, h in zip(W, H)))
    out = tmp_path / "m.json"
    r = subprocess.run([str(Path(sys.executable).parent / "apt-identify"), "frd", str(p), "-o", str(out)],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    m = load_fsm_model(out)
    assert m.linear.nstates == G.nstates and not m.hysteresis
    np.testing.assert_allclose(m.linear(1j * W), G(1j * W), rtol=1e-5)


@pytest.mark.parametrize("text,msg", [
    ("f,re\n1,2\n", "missing response"),
    ("f,re,im\n10,1,0\n5,1,0\n", r"column 'f': row 2: frequencies must be positive and increasing"),
    ("f,re,im\n10,nan,0\n20,1,0\n", "NaN or inf"),
    ("f,re,im\n10,x,0\n", "non-numeric"),
])
def test_bad_frf_files_one_line(tmp_path, text, msg):
    p = tmp_path / "bad.csv"
    p.write_text(text)
    with pytest.raises(LogError, match=msg):
        load_frf(p)


def test_too_few_points_refused():
    with pytest.raises(ConfigError, match="at least 4"):
        fit_frd((np.array([1.0, 2.0]), np.array([1.0, 1.0])))
