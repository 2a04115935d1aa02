"""apt-export: headers compiled with strict C99 flags and run against the Python discrete systems."""

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import control
import numpy as np
import pytest
import scipy.signal

import apt_design

from apt_design.errors import ConfigError
from apt_design.export import check_sensitivity, discrete_frequency_error, discretize
from apt_design.stages.export import export_artefact
from apt_design.io import load_log
from apt_design.lssvm import load_inverse, save_inverse, train_inverse
from apt_design.models import paper_sim_fsm, save_fsm_model
from apt_design.synth.controller_file import save_controller

FS = 10_000.0
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-O2"]
ROOT = Path(__file__).resolve().parents[1]
CC = shutil.which("cc") or shutil.which("gcc") or "cc"  # no compiler: the tests fail, as they should

HARNESS = r"""
#include <stdio.h>
#include "%(hdr)s"
int main(void)
{
    static %(name)s_state_t s;
    int n, k, j;
    %(name)s_init(&s);
    if (scanf("%%d", &n) != 1) return 1;
    for (k = 0; k < n; ++k) {
        %(name)s_real_t e[%(nin)d], u[%(nout)d];
        for (j = 0; j < %(nin)d; ++j) { double v; if (scanf("%%lf", &v) != 1) return 2; e[j] = (%(name)s_real_t)v; }
        %(call)s
        for (j = 0; j < %(nout)d; ++j) printf("%%.17g%%c", (double)u[j], j + 1 == %(nout)d ? '\n' : ' ');
    }
    return 0;
}
"""


def run_header(tmp_path, header: Path, name: str, e: np.ndarray, mimo=False, nout: int | None = None) -> np.ndarray:
    """Compile an independent harness around the header and feed it ``e``; return its outputs."""
    e = np.asarray(e, float).reshape(len(e), -1)
    nin = e.shape[1]
    nout = nout or (2 if mimo else 1)
    call = f"{name}_step_vec(&s, e, u);" if mimo else f"u[0] = {name}_step(&s, e[0]);"
    src = tmp_path / f"harness_{name}.c"
    src.write_text(HARNESS % {"hdr": header.name, "name": name, "nin": nin, "nout": nout, "call": call})
    exe = tmp_path / f"harness_{name}"
    r = subprocess.run([CC, *CFLAGS, "-I", str(header.parent), str(src), "-o", str(exe), "-lm"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr  # warning-free under -Wall -Wextra -Werror -pedantic
    data = f"{len(e)}\n" + "\n".join(" ".join(repr(float(v)) for v in row) for row in e)
    out = subprocess.run([str(exe)], input=data, capture_output=True, text=True, check=True).stdout
    return np.array([[float(v) for v in line.split()] for line in out.strip().splitlines()])


def hinf_like_8_states():
    """A hand-written 8-state loop-shaping controller: integrator, two leads, a 400 Hz notch, roll-off."""
    s = control.tf("s")
    w = 2 * np.pi
    K = (23.0 / s * (1 + s / (w * 60)) / (1 + s / (w * 600)) * (1 + s / (w * 100)) / (1 + s / (w * 900))
         * (s ** 2 + 2 * 0.05 * w * 400 * s + (w * 400) ** 2) / (s ** 2 + 2 * 0.7 * w * 400 * s + (w * 400) ** 2)
         * (w * 2000) ** 2 / (s ** 2 + 2 * 0.6 * w * 2000 * s + (w * 2000) ** 2) / (1 + s / (w * 3000)))
    return control.ss(K)


@pytest.fixture
def stimulus():
    rng = np.random.default_rng(0)
    t = np.arange(4000) / FS
    return 0.5 * np.sin(2 * np.pi * 37 * t) + 0.2 * rng.standard_normal(t.size)


def write_hand_controller(path, K):
    """The controller file written by hand in the controller-file schema (docs/formats.md) (no tool involved)."""
    K = control.ss(K)
    path.write_text(json.dumps({"schema": "apt-design/controller/1", "A": np.asarray(K.A).tolist(),
                                "B": np.asarray(K.B).tolist(), "C": np.asarray(K.C).tolist(),
                                "D": np.asarray(K.D).tolist(), "figures": {"crossover_hz": 150.0}}))
    return path


@pytest.mark.parametrize("precision,tol", [("double", 1e-9), ("float", 1e-4)])
def test_pi_header_matches_json_system(tmp_path, stimulus, precision, tol):
    src = tmp_path / "pi.json"
    src.write_text(json.dumps({"schema": "apt-design/controller/1", "kp": 0.0052, "ki": 23.0}))  # by hand
    js = export_artefact(src, fs=FS, fmt="json", name="pi", out=tmp_path / "pi_d.json", precision=precision)
    d = json.loads(js.path.read_text())
    Ad, Bd, Cd, Dd = (np.array(d[k]) for k in ("Ad", "Bd", "Cd", "Dd"))
    x = np.zeros(Ad.shape[0])
    y = []
    for e in stimulus:
        y.append((Cd @ x + Dd[:, 0] * e)[0])
        x = Ad @ x + Bd[:, 0] * e
    y = np.array(y)
    np.testing.assert_allclose(scipy.signal.sosfilt(np.array(d["sos"]), stimulus), y, atol=1e-12 * np.std(y))
    h = export_artefact(src, fs=FS, fmt="c", name="pi", out=tmp_path / "pi.h", precision=precision)
    yc = run_header(tmp_path, h.path, "pi", stimulus)[:, 0]
    assert np.max(np.abs(yc - y)) <= tol * np.sqrt(np.mean(y ** 2))


def test_pi_header_limits_and_antiwindup(tmp_path):
    src = save_controller(tmp_path / "pi.json", kind="pi", kp=0.5, ki=200.0)
    h = export_artefact(src, fs=FS, fmt="c", name="lim", out=tmp_path / "lim.h", umin=-1.0, umax=1.0)
    e = np.r_[np.full(3000, 5.0), np.full(3000, -0.2)]
    yc = run_header(tmp_path, h.path, "lim", e)[:, 0]
    # Python mirror of the documented law (independent of the C): v = b0 e + x, u = clamp(v), x += kiT e + kaw (u − v)
    T = 1 / FS
    x, ref = 0.0, []
    for ek in e:
        v = (0.5 + 200 * T / 2) * ek + x
        u = min(max(v, -1.0), 1.0)
        x += 200 * T * ek + (T * 200 / 0.5) * (u - v)
        ref.append(u)
    np.testing.assert_allclose(yc, ref, atol=1e-12)
    assert yc.max() == 1.0 and yc[-1] < 0  # limited, and recovers promptly after the sign change


@pytest.mark.parametrize("realization", ["sos", "ss"])
@pytest.mark.parametrize("precision,tol", [("double", 1e-9), ("float", 2e-3)])
def test_8_state_controller_headers(tmp_path, stimulus, realization, precision, tol):
    K = hinf_like_8_states()
    assert K.nstates == 8
    src = write_hand_controller(tmp_path / "k8.json", K)
    js = export_artefact(src, fs=FS, fmt="json", name="k8", out=tmp_path / "k8_d.json", realization=realization,
                         precision=precision)
    d = json.loads(js.path.read_text())
    Ad, Bd, Cd, Dd = (np.array(d[k]) for k in ("Ad", "Bd", "Cd", "Dd"))
    x, y = np.zeros(8), []
    for e in stimulus:
        y.append((Cd @ x + Dd[:, 0] * e)[0])
        x = Ad @ x + Bd[:, 0] * e
    y = np.array(y)
    h = export_artefact(src, fs=FS, fmt="c", name="k8", out=tmp_path / "k8.h", realization=realization,
                        precision=precision)
    yc = run_header(tmp_path, h.path, "k8", stimulus)[:, 0]
    assert np.max(np.abs(yc - y)) <= tol * np.sqrt(np.mean(y ** 2))


def test_discretisation_within_2_percent_below_200_hz():
    # within 2 % of the continuous controller below 200 Hz at 10 kHz
    for K in (hinf_like_8_states(), control.ss(control.tf([0.0052, 23.0], [1, 0]))):
        dc = discretize(K, FS, "tustin", prewarp_hz=150.0)
        assert discrete_frequency_error(K, dc, 200.0) < 0.02
    # and a Tustin integral errs by about (ωT/2)²/3 at fs/10, as documented
    dc = discretize(control.ss(control.tf([1.0], [1, 0])), FS, "tustin")
    err = discrete_frequency_error(control.ss(control.tf([1.0], [1, 0])), dc, 1000.0)
    assert err == pytest.approx((np.pi * 1000 / FS) ** 2 / 3, rel=0.05)


@pytest.mark.parametrize("method", ["tustin", "zoh", "matched"])
def test_methods_keep_dc_and_low_frequency(method):
    K = control.ss(control.tf([100.0], [1 / (2 * np.pi * 50), 1]))  # first-order lag at 50 Hz
    dc = discretize(K, FS, method)
    assert complex(dc.ss(1.0)).real == pytest.approx(100.0, rel=1e-9 if method != "matched" else 1e-2)
    assert discrete_frequency_error(K, dc, 20.0) < 0.01


def test_mimo_state_space_header(tmp_path, stimulus):
    K = control.ss(np.diag([-50.0, -80.0]), [[1.0, 0.2], [0.0, 1.0]], [[10.0, 0.0], [1.0, 5.0]], [[0.1, 0.0], [0.0, 0.2]])
    src = write_hand_controller(tmp_path / "mimo.json", K)
    e = np.column_stack([stimulus, stimulus[::-1]])
    h = export_artefact(src, fs=FS, fmt="c", name="mimo", out=tmp_path / "mimo.h")
    dc = discretize(K, FS, "tustin", prewarp_hz=h.info["prewarp_hz"])
    yc = run_header(tmp_path, h.path, "mimo", e, mimo=True)
    np.testing.assert_allclose(yc, dc.simulate(e), atol=1e-9 * np.std(dc.simulate(e)))
    with pytest.raises(ConfigError, match="second-order sections need a SISO controller"):
        export_artefact(src, fs=FS, fmt="c", name="mimo", out=tmp_path / "x.h", realization="sos")


def test_lssvm_header_matches_python(tmp_path):
    m = paper_sim_fsm()
    res = train_inverse(m, [load_log(ROOT / "data" / "fsm_sine_1hz_50V.npz")], n_train=600, keep=60, nh=1)
    src = save_inverse(tmp_path / "inv.json", res.inverse)
    h = export_artefact(src, fs=FS, fmt="c", name="ff", out=tmp_path / "ff.h")
    hd = 50 * np.sin(2 * np.pi * 2 * np.arange(6000) / FS) * np.linspace(0.3, 1, 6000)
    ref = load_inverse(src).run(hd)
    yc = run_header(tmp_path, h.path, "ff", hd)[:, 0]
    assert np.max(np.abs(yc - ref)) <= 1e-9 * np.sqrt(np.mean(ref ** 2))
    hf = export_artefact(src, fs=FS, fmt="c", name="fff", out=tmp_path / "fff.h", precision="float")
    yf = run_header(tmp_path, hf.path, "fff", hd)[:, 0]
    assert np.max(np.abs(yf - ref)) <= 2e-3 * np.sqrt(np.mean(ref ** 2))


def test_header_hygiene(tmp_path):
    src = write_hand_controller(tmp_path / "k8.json", hinf_like_8_states())
    text = export_artefact(src, fs=FS, fmt="c", name="k8", out=tmp_path / "k8.h").path.read_text()
    guard = re.search(r"#ifndef (APT_DESIGN_K8_[0-9A-F]{8}_H)\n#define \1\n", text).group(1)
    assert text.rstrip().endswith(f"#endif /* {guard} */")
    assert f"apt-design {apt_design.__version__}" in text and "sample rate 10000 Hz" in text
    import hashlib

    assert hashlib.sha256(src.read_bytes()).hexdigest() in text
    assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", text)
    assert not re.search(r"^static (?!const|inline)", text, re.M)  # no mutable globals


def test_sensitivity_check_refuses(tmp_path):
    # an 8th-order 2 Hz low-pass at 10 kHz: poles crowd z = 1; at float their shift is ~1e-6,
    # a thousandth of their distance to the unit circle, which a tolerance of 1e-5 refuses
    z, p, k = scipy.signal.butter(8, 2 * np.pi * 2.0, analog=True, output="zpk")
    K = control.ss(*scipy.signal.zpk2ss(z, p, k))
    dc = discretize(K, FS, "zoh", realization="ss")
    assert not check_sensitivity(dc, "float", pole_tol=1e-5).ok
    assert check_sensitivity(dc, "double", pole_tol=1e-5).ok
    src = write_hand_controller(tmp_path / "lp.json", K)
    with pytest.raises(ConfigError, match="refusing to export at float precision: a pole moves by"):
        export_artefact(src, fs=FS, fmt="c", name="lp", out=tmp_path / "lp.h", precision="float",
                        realization="ss", method="zoh", pole_tol=1e-5)
    assert not (tmp_path / "lp.h").exists()


def test_integrator_pole_stays_on_the_unit_circle_in_float():
    # paired in a biquad, float rounding pushed the integrator to |z| = 1 + 1.9e-7; alone it is exact
    dc = discretize(hinf_like_8_states(), FS, "tustin", prewarp_hz=150.0)
    rep = check_sensitivity(dc, "float")
    assert rep.ok and rep.max_radius_quantized <= 1.0
    assert any(row[4] == -1.0 and row[5] == 0.0 for row in dc.sos)


def test_export_command_and_errors(tmp_path):
    mf = save_fsm_model(tmp_path / "fsm.json", paper_sim_fsm())
    src = save_controller(tmp_path / "pi.json", kind="pi", kp=0.0052, ki=23.0,
                          figures={"phase_margin_deg": 48.93, "gain_margin_db": 1.78, "crossover_hz": 124.6})
    exe = str(Path(sys.executable).parent / "apt-export")
    r = subprocess.run([exe, str(src), "--fs", "10000", "--format", "c", "--name", "fsm_pi", "-o",
                        str(tmp_path / "fsm_pi.h"), "--model", str(mf)], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    assert "discrete loop" in r.stdout and (tmp_path / "fsm_pi.h").exists()
    for args, msg in ((["--name", "9bad"], "'9bad' is not a C identifier"),
                      (["--format", "xml"], "'--format': Value error, 'xml' is not one of 'c', 'json'"),
                      (["--precision", "half"], "'half' is not one of 'float', 'double'")):
        r = subprocess.run([exe, str(src), "--fs", "10000", "-o", str(tmp_path / "x.h"), *args],
                           capture_output=True, text=True)
        assert r.returncode == 2 and msg in r.stderr and r.stderr.count("\n") == 1
    assert not (tmp_path / "x.h").exists()
    r = subprocess.run([exe, str(mf), "--fs", "10000", "-o", str(tmp_path / "x.h")], capture_output=True, text=True)
    assert r.returncode == 2 and "neither a controller, a composite law, an LS-SVM inverse nor a cascade" in r.stderr


CASCADE_HARNESS = r"""
#include <stdio.h>
#include "%(hdr)s"
int main(void)
{
    static %(name)s_state_t s;
    int n, k;
    %(name)s_init(&s);
    if (scanf("%%d", &n) != 1) return 1;
    for (k = 0; k < n; ++k) {
        double r, w, th, om, i;
        if (scanf("%%lf %%lf %%lf %%lf %%lf", &r, &w, &th, &om, &i) != 5) return 2;
        printf("%%.17g\n", (double)%(name)s_step_%(ax)s(&s, r, w, th, om, i, %(vm)d));
    }
    return 0;
}
"""


@pytest.mark.parametrize("axis,velocity_mode", [("az", 0), ("el", 0), ("el", 1)])
def test_cascade_header_matches_python_controller(tmp_path, axis, velocity_mode):
    from apt_design.models import PAPER_GIMBAL
    from apt_design.synth.cascade import CascadeAxisController, design_cascade
    from apt_design.synth.cascade_file import save_cascade

    c = design_cascade(PAPER_GIMBAL)
    src = save_cascade(tmp_path / "cascade.json", c)
    export_artefact(src, fs=FS, fmt="c", name="gim", out=tmp_path / "gim.h")
    rng = np.random.default_rng(1)
    n = 3000
    t = np.arange(n) / FS
    ins = np.column_stack([0.01 * np.sin(2 * np.pi * 3 * t), 0.05 * np.cos(2 * np.pi * 3 * t),
                           0.01 * np.sin(2 * np.pi * 3 * t - 0.2) + 1e-4 * rng.standard_normal(n),
                           0.05 * rng.standard_normal(n), 0.5 * rng.standard_normal(n)])  # saturates at times
    ctrl = CascadeAxisController(c, axis, velocity_mode=bool(velocity_mode))
    ref = np.array([ctrl.step(*row) for row in ins])
    (tmp_path / "h.c").write_text(CASCADE_HARNESS % {"hdr": "gim.h", "name": "gim", "ax": axis, "vm": velocity_mode})
    r = subprocess.run([CC, *CFLAGS, "-I", str(tmp_path), str(tmp_path / "h.c"), "-o", str(tmp_path / "h"), "-lm"],
                       capture_output=True, text=True)
    assert r.returncode == 0, r.stderr
    data = f"{n}\n" + "\n".join(" ".join(repr(float(v)) for v in row) for row in ins)
    yc = np.array(subprocess.run([str(tmp_path / "h")], input=data, capture_output=True, text=True,
                                 check=True).stdout.split(), float)
    assert np.max(np.abs(ref)) == pytest.approx(24.0)  # the voltage limit was reached
    assert np.max(np.abs(yc - ref)) <= 1e-9 * np.sqrt(np.mean(ref ** 2))


def test_an_export_beyond_the_error_bound_is_refused_unless_accepted(tmp_path):
    # a lightly damped 180 Hz section prewarped at 2 kHz: Tustin moves its peak, several times the bound
    from apt_design.synth.controller_file import save_controller

    w = 2 * np.pi * 180
    save_controller(tmp_path / "k.json", control.ss(control.tf([w ** 2], [1, 2 * 0.02 * w, w ** 2])), kind="lti")
    with pytest.raises(ConfigError, match=r"refusing to export: .* below 200 Hz.*--accept-error"):
        export_artefact(tmp_path / "k.json", fs=FS, out=tmp_path / "k.h", prewarp_hz=2000.0)
    assert not (tmp_path / "k.h").exists()
    res = export_artefact(tmp_path / "k.json", fs=FS, out=tmp_path / "k.h", prewarp_hz=2000.0, accept_error=5.0)
    assert (tmp_path / "k.h").is_file() and any("accepted" in w for w in res.warnings)


def test_the_automatic_prewarp_meets_the_bound_where_the_crossover_would_not(tmp_path):
    from apt_design.synth.controller_file import save_controller

    w = 2 * np.pi * 180
    save_controller(tmp_path / "k.json", control.ss(control.tf([w ** 2], [1, 2 * 0.02 * w, w ** 2])), kind="lti")
    res = export_artefact(tmp_path / "k.json", fs=FS, out=tmp_path / "k.h")
    assert res.info["frequency_error"]["max_relative"] <= 0.02


def test_mat_export_is_the_same_system(tmp_path):
    # MATLAB users: s = load('k.mat'); K = ss(s.A, s.B, s.C, s.D); Kd = ss(s.Ad, s.Bd, s.Cd, s.Dd, s.Ts)
    import scipy.io

    from apt_design.stages.export import export_artefact

    K = control.ss(control.tf([1.0, 300.0], [1.0, 3000.0, 0.0]) * 50)
    src = save_controller(tmp_path / "k.json", K, kind="custom")
    res = export_artefact(src, fs=10_000.0, fmt="mat", name="k", out=tmp_path / "k.mat", realization="ss")
    m = scipy.io.loadmat(res.path)
    Kc = control.ss(m["A"], m["B"], m["C"], m["D"])
    Kd = control.ss(m["Ad"], m["Bd"], m["Cd"], m["Dd"], float(m["Ts"][0, 0]))
    w = np.array([10.0, 100.0, 1000.0])
    np.testing.assert_allclose(Kc(1j * w), K(1j * w), rtol=1e-12)
    assert float(m["Ts"][0, 0]) == 1e-4 and str(m["name"][0]) == "k"
    np.testing.assert_allclose(Kd(np.exp(1j * w * 1e-4)), K(1j * w), rtol=0.02)
