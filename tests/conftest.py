import numpy as np
import pytest

from apt_design.io import make_log


@pytest.fixture
def siso_log():
    t = np.arange(200) * 1e-4
    return make_log(t, u=np.sin(2 * np.pi * 50 * t), y=20 * np.sin(2 * np.pi * 50 * t + 0.1),
                    meta={"device": "fsm", "excitation": "sine"})


@pytest.fixture
def write_csv(tmp_path):
    """Write raw CSV text to a file and return its path."""

    def _w(text, name="bad.csv"):
        p = tmp_path / name
        p.write_text(text)
        return p

    return _w


@pytest.fixture
def write_npz(tmp_path):
    def _w(name="bad.npz", **cols):
        p = tmp_path / name
        np.savez(p, **cols)
        return p

    return _w


@pytest.fixture(scope="session", autouse=True)
def _one_blas_thread():
    # as the commands do (apt_design.threads): small dense problems run faster on one BLAS thread
    from apt_design.threads import limit_blas_threads

    limit_blas_threads()
