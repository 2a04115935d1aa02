"""Each compiled law against its plain-Python twin, sample for sample (CONTRIBUTING rule 7)."""

from pathlib import Path

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.laws.lugre import LuGreFeedforward, friction_current
from apt_design.laws.pi import AntiWindupPI, pi_controller, pi_step, tracking_gain
from apt_design.models import PAPER_GIMBAL


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 10_000), kp=st.floats(0.01, 10.0), ki=st.floats(0.0, 500.0), aw=st.booleans())
def test_pi_step_is_its_python_twin(seed, kp, ki, aw):
    rng = np.random.default_rng(seed)
    dt, limit = 1e-4, 1.0
    pi, x = AntiWindupPI(kp, ki, limit, dt, aw), 0.0
    kaw = tracking_gain(kp, ki, aw)
    for e, ff in zip(rng.standard_normal(300), 0.3 * rng.standard_normal(300)):
        u, x = pi_step(kp, ki, limit, kaw, x, e, ff, dt)
        assert u == pi.step(e, ff)
        assert x == pi.x
        assert abs(u) <= limit


def test_pi_anti_windup_recovers_faster_than_a_plain_integrator():
    # a long saturation: with back-calculation the state stays near the limit instead of winding up
    dt = 1e-3
    runs = {}
    for aw in (True, False):
        pi = AntiWindupPI(1.0, 50.0, 1.0, dt, aw)
        for _ in range(2000):
            pi.step(5.0)
        runs[aw] = pi.x
    assert abs(runs[True]) < 2.0 < abs(runs[False])


def test_pi_controller_is_kp_plus_ki_over_s():
    K = pi_controller(0.0052, 23.0)
    for w in (1.0, 100.0, 1e4):
        assert complex(K(1j * w)) == complex(0.0052 + 23.0 / (1j * w))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 10_000), scale=st.floats(1e-3, 2.0))
def test_friction_current_is_the_feedforwards_python_twin(seed, scale):
    f, kt, dt = PAPER_GIMBAL.friction_az, PAPER_GIMBAL.motor_az.kt, 1e-4
    ff, z = LuGreFeedforward(f, kt, dt), 0.0
    w = scale * np.cumsum(np.random.default_rng(seed).standard_normal(400)) * 0.05
    for wk in w:
        # compiled code may fuse or reorder one operation: equal to 1e-12 (the kernels' twin tolerance), and
        # near zero to 1e-14 of the current's scale (Tc/kt, 0.08 A: exp's last bit differs between numpy's
        # SIMD paths and libm, and the friction cancels there)
        i, z = friction_current(f.sigma0, f.sigma1, f.sigma2, f.Tc, f.Ts, f.ws, kt, wk, z, dt)
        assert i == pytest.approx(ff.step(wk), rel=1e-12, abs=1e-14 * f.Tc / kt)
        assert z == pytest.approx(ff.z, rel=1e-12, abs=1e-14 * f.Tc / f.sigma0)


def test_every_law_names_the_template_that_runs_it_in_c():
    from importlib import resources

    from apt_design.laws import bouc_wen, lugre, path_memory, pi

    for mod in (bouc_wen, lugre, path_memory, pi):
        assert resources.files("apt_design.export").joinpath("templates", mod.C_TEMPLATE).is_file(), mod.__name__


def test_compiled_kernels_are_cached_per_content_of_every_compiling_module(tmp_path, monkeypatch):
    # numba checks a cached kernel against its own file only: the law's kernel (sim/composite.py) calls the
    # inverse in laws/bouc_wen.py, so a changed inverse must change the cache, or the law runs stale code
    import os
    import shutil

    import numba

    from apt_design.laws import jit

    if not os.environ.get("NUMBA_CACHE_DIR"):
        assert numba.config.CACHE_DIR == jit.kernel_cache_dir()
    pkg = tmp_path / "apt_design"
    shutil.copytree(Path(jit.__file__).resolve().parents[1], pkg, ignore=shutil.ignore_patterns("__pycache__"))
    monkeypatch.setattr(jit, "__file__", str(pkg / "laws" / "jit.py"))
    before = jit.kernel_cache_dir()
    (pkg / "cli" / "run.py").write_text((pkg / "cli" / "run.py").read_text() + "\n# no kernel here\n")
    assert jit.kernel_cache_dir() == before
    (pkg / "laws" / "bouc_wen.py").write_text((pkg / "laws" / "bouc_wen.py").read_text() + "\n# changed\n")
    assert jit.kernel_cache_dir() != before
