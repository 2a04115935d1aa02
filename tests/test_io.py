"""Log files (docs/formats.md, logs): round trips and every bad input with its specific message."""

import json
from pathlib import Path

import numpy as np
import pytest
import scipy.io
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.errors import LogError
from apt_design.io import load_log, make_log, save_log

CUBESPEC = Path(__file__).resolve().parents[1] / "data" / "cubespec-fsm"  # CC BY 4.0, see its README


@pytest.mark.parametrize("ext", [".csv", ".npz", ".mat"])
def test_round_trip_siso(tmp_path, siso_log, ext):
    p = save_log(tmp_path / f"log{ext}", siso_log)
    back = load_log(p)
    np.testing.assert_array_equal(back.t, siso_log.t)
    np.testing.assert_array_equal(back.u, siso_log.u)
    np.testing.assert_array_equal(back.y, siso_log.y)
    assert back.meta["device"] == "fsm"
    assert back.input_names == ("u",) and back.output_names == ("y",)
    assert back.fs == pytest.approx(1e4)


@pytest.mark.parametrize("ext", [".csv", ".npz", ".mat"])
def test_round_trip_mimo(tmp_path, ext):
    t = np.arange(50) * 1e-3
    rng = np.random.default_rng(1)
    log = make_log(t, u=rng.standard_normal((50, 3)), y=rng.standard_normal((50, 2)), meta={"fs": 1000.0})
    back = load_log(save_log(tmp_path / f"m{ext}", log))
    assert back.u.shape == (50, 3) and back.y.shape == (50, 2)
    assert back.input_names == ("u1", "u2", "u3")
    np.testing.assert_array_equal(back.y, log.y)


@settings(max_examples=25, deadline=None)
@given(st.lists(st.floats(-1e6, 1e6, allow_nan=False), min_size=2, max_size=40),
       st.sampled_from([".csv", ".npz"]))
def test_round_trip_property(tmp_path_factory, values, ext):
    d = tmp_path_factory.mktemp("rt")
    y = np.array(values)
    log = make_log(np.arange(y.size) * 1e-4, u=np.zeros(y.size), y=y)
    np.testing.assert_array_equal(load_log(save_log(d / f"x{ext}", log)).y[:, 0], y)


def test_columns_sorted_naturally(write_csv):
    rows = "\n".join(f"{k * 1e-3},{k},{2 * k},{3 * k}" for k in range(5))
    log = load_log(write_csv("t,u10,u2,y\n" + rows))
    assert log.input_names == ("u2", "u10")
    np.testing.assert_array_equal(log.u[:, 1], np.arange(5))


def test_units_are_converted(write_csv):
    text = "# units: t=ms u=mV y=mrad\n# device: fsm\nt,u,y\n0,1000,1\n1,2000,2\n2,3000,3\n"
    log = load_log(write_csv(text))
    np.testing.assert_allclose(log.t, [0, 1e-3, 2e-3])
    np.testing.assert_allclose(log.u[:, 0], [1, 2, 3])
    np.testing.assert_allclose(log.y[:, 0], [1000, 2000, 3000])
    assert log.units["y"] == "urad" and log.meta["device"] == "fsm"


def test_cubespec_real_log_loads():
    log = load_log(CUBESPEC / "train_100mV_r1.npz")
    assert log.u.shape == (16384, 3) and log.y.shape == (16384, 3)
    assert log.fs == pytest.approx(6400.0)
    assert log.units["y"] == "um"  # a displacement stays a displacement


def test_gimbal_log_without_y(write_csv):
    log = load_log(write_csv("t,u_az,i_az,omega_az,theta_az\n0,1,0,0,0\n0.001,1,0.1,0,0\n"))
    assert log.input_names == ("u_az",) and log.y.shape == (2, 0)
    assert "omega_az" in log.columns


GOOD = "t,u,y\n0,0,0\n0.001,1,1\n0.002,2,2\n0.003,3,3\n"

BAD_CSV = [
    ("u,y\n0,0\n1,1\n", r"bad\.csv: column 't': missing column"),
    ("t,y\n0,0\n0.001,1\n", r"column 'u': missing input column"),
    ("t,u\n0,0\n0.001,1\n", r"column 'y': missing output column"),
    ("t,u,y\n0,0,0\n0.001,nan,1\n0.002,2,2\n", r"column 'u': row 2: NaN value"),
    ("t,u,y\n0,0,0\n0.001,1,1\n0.002,2,inf\n", r"column 'y': row 3: inf value"),
    ("t,u,y\n0,0,0\n0.001,1,1\n0.001,2,2\n0.003,3,3\n", r"column 't': row 3: time does not increase"),
    ("t,u,y\n0,0,0\n0.001,1,1\n0.002,2,2\n0.0035,3,3\n0.0045,3,3\n", r"column 't': row 4: sampling not uniform"),
    ("t,u,y\n0,0,0\n0.001,abc,1\n", r"column 'u': row 2: not a number \(line 3\)"),
    ("t,u,y\n0,0,0\n0.001,1\n", r"bad\.csv: row 2: has 2 fields, header has 3"),
    ("# units: y=furlong\n" + GOOD, r"metadata 'units': unknown unit 'furlong' for 'y'"),
    ("# units: u=urad\n" + GOOD, r"metadata 'units': unit 'urad' is an angle, which does not fit signal 'u'"),
    ("# fs: 500\n" + GOOD, r"metadata 'fs': 500 Hz disagrees with t \(1000 Hz\)"),
    ("t,u,y\n0,0,0\n", r"only 1 samples; at least 2 needed"),
    ("# only: metadata\n", r"no header row"),
    ("t,u,u,y\n0,0,0,0\n", r"column 'u': duplicate column in header"),
]


@pytest.mark.parametrize("text,msg", BAD_CSV)
def test_bad_csv_is_rejected_with_its_message(write_csv, text, msg):
    with pytest.raises(LogError, match=msg) as exc:
        load_log(write_csv(text))
    assert "\n" not in str(exc.value)


def test_too_few_samples_for_the_method(write_csv):
    with pytest.raises(LogError, match="only 4 samples; at least 100 needed"):
        load_log(write_csv(GOOD), min_samples=100)


def test_missing_file_and_unknown_format(tmp_path):
    with pytest.raises(LogError, match="nope.csv: file not found"):
        load_log(tmp_path / "nope.csv")
    p = tmp_path / "x.xlsx"
    p.write_text("x")
    with pytest.raises(LogError, match="unknown log format '.xlsx'"):
        load_log(p)


def test_npz_columns_of_different_length(write_npz):
    p = write_npz(t=np.arange(5) * 1e-3, u=np.zeros(5), y=np.zeros(4))
    with pytest.raises(LogError, match=r"column 'y': has 4 samples but 't' has 5"):
        load_log(p)


def test_npz_bad_meta_and_shape(write_npz):
    t = np.arange(5) * 1e-3
    with pytest.raises(LogError, match=r"metadata 'meta': 'meta' is not valid JSON"):
        load_log(write_npz(t=t, u=t, y=t, meta=np.array("{not json")))
    with pytest.raises(LogError, match=r"column 'u': must be one-dimensional"):
        load_log(write_npz(name="b2.npz", t=t, u=np.zeros((5, 2)), y=t))


def test_not_an_npz(tmp_path):
    p = tmp_path / "x.npz"
    p.write_bytes(b"garbage")
    with pytest.raises(LogError, match="not a readable NPZ file"):
        load_log(p)


def test_mat_reader_with_string_meta(tmp_path):
    p = tmp_path / "rig.mat"
    t = np.arange(10) * 1e-4
    scipy.io.savemat(p, {"t": t, "u": np.sin(t), "y": t, "meta": json.dumps({"device": "fsm", "fs": 1e4})})
    log = load_log(p)
    assert log.meta["device"] == "fsm" and log.n == 10
    scipy.io.savemat(p, {"t": t, "u": t, "y": np.r_[t[:-1], np.nan]})
    with pytest.raises(LogError, match=r"column 'y': row 10: NaN"):
        load_log(p)


def test_save_is_atomic_on_failure(tmp_path, siso_log, monkeypatch):
    target = tmp_path / "out.npz"

    def boom(*a, **k):
        raise RuntimeError("disk full")

    monkeypatch.setattr(np, "savez_compressed", boom)
    with pytest.raises(RuntimeError):
        save_log(target, siso_log)
    assert not target.exists() and list(tmp_path.iterdir()) == []


# MATLAB's shapes (apt_design.io.matlab): what users save with save(..., '-v7')
def _mat(tmp_path, name, **vars_):
    import scipy.io

    p = tmp_path / name
    scipy.io.savemat(p, vars_)
    return p


def test_mat_matrices_sample_time_and_iddata_structs(tmp_path):
    t = np.arange(500) / 1e4
    u = np.random.default_rng(0).standard_normal((500, 3))
    y = u @ np.arange(9.0).reshape(3, 3)
    for p in (_mat(tmp_path, "a.mat", u=u, y=y, Ts=1e-4),  # n×m matrices and Ts, no t
              _mat(tmp_path, "b.mat", u=u.T, y=y, t=t),  # channels as rows
              _mat(tmp_path, "c.mat", data={"InputData": u, "OutputData": y, "Ts": 1e-4})):  # struct(iddata)
        log = load_log(p)
        assert log.u.shape == (500, 3) and log.y.shape == (500, 3)
        np.testing.assert_allclose(log.u, u)
        np.testing.assert_allclose(log.y, y)
        assert abs(log.dt - 1e-4) < 1e-12


@pytest.mark.parametrize("vars_,msg", [
    ({"u": np.ones((50, 2)) + 1j, "y": np.ones(50), "Ts": 1e-4}, "column 'u': is complex"),
    ({"u": np.ones(50), "y": np.ones(50), "t": np.arange(50) / 1e4, "Ts": 2e-4}, "disagrees with t"),
    ({"u": np.ones(50), "y": np.ones(50), "Ts": -1.0}, "column 'Ts': sample time -1 s is not a positive"),
    ({"q": np.ones((50, 2)), "u": np.ones(50), "y": np.ones(50), "Ts": 1e-4}, "column 'q': must be a vector"),
])
def test_mat_shapes_refused_with_one_line(tmp_path, vars_, msg):
    with pytest.raises(LogError, match=msg):
        load_log(_mat(tmp_path, "bad.mat", **vars_))


@pytest.mark.parametrize("name", ["b" * 245 + ".npz", "é" * 120 + ".json", "x." + "y" * 200])
def test_atomic_write_takes_any_name_the_file_system_takes(tmp_path, name):
    # the temporary name keeps only a part of the target's: a 249-byte name is written, nothing is left beside it
    from apt_design.io.atomic import write_text_atomic

    write_text_atomic(tmp_path / name, "ok")
    assert (tmp_path / name).read_text() == "ok" and len(list(tmp_path.iterdir())) == 1


def test_a_name_too_long_is_one_line_naming_the_output_and_leaves_nothing(tmp_path):
    import subprocess
    import sys

    out = tmp_path / ("a" * 300 + ".npz")
    log = Path(__file__).resolve().parents[1] / "data" / "fsm_chirp_small.npz"
    exe = Path(sys.executable).parent / "apt-sim"
    r = subprocess.run([str(exe), "predict", "paper-fsm", str(log), "-o", str(out)], capture_output=True, text=True)
    assert r.returncode == 2 and len(r.stderr.strip().splitlines()) == 1
    assert r.stderr.startswith(f"error: {out}: ") and "too long" in r.stderr
    assert list(tmp_path.iterdir()) == []


def test_a_folder_or_device_given_as_a_log_or_model_says_what_it_is(tmp_path):
    from apt_design.errors import ModelError
    from apt_design.models.modelfile import load_fsm_model

    d = tmp_path / "run.npz"
    d.mkdir()
    with pytest.raises(LogError, match="is a folder, not a file"):
        load_log(d)
    with pytest.raises(LogError, match="is not a regular file"):
        load_log("/dev/null")
    with pytest.raises(ModelError, match="is a folder, not a file"):
        load_fsm_model(tmp_path)
