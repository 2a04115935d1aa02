"""The low-frequency cut of a scheduled fit from the scatter between realizations (apt_design.identify.scatter)."""

from __future__ import annotations

from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from apt_design.errors import ConfigError
from apt_design.identify.scatter import choose_f_min
from apt_design.io import load_log, make_log
from apt_design.sim import excitation

DATA = Path(__file__).resolve().parents[1] / "data" / "cubespec-fsm"
T = np.arange(4096) / 6400.0


def _logs(drift_hz=(3.1, 7.7, 12.9), drift=0.05, levels=(0.1, 0.3), reals=4, seed=0):
    """One-input multisines (two periods of 2048) through an FIR plant, with a drift differing between
    realizations at ``drift_hz`` (``drift`` of the input level) and 0.1 % noise."""
    rng = np.random.default_rng(seed)
    out = []
    for lv in levels:
        for k in range(reals):
            u = excitation("multisine", T, 1.0, f0=5, f1=2500, periods=2, seed=k)
            u *= lv / np.sqrt(np.mean(u ** 2))
            d = sum(drift * lv * np.sin(2 * np.pi * f * T + rng.uniform(0, 2 * np.pi)) for f in drift_hz)
            y = np.convolve(u, [0.5, 0.3, -0.1])[:T.size] + d + 1e-3 * lv * rng.standard_normal(T.size)
            out.append(make_log(T, u, y, meta={"period_samples": 2048}))
    return out


def test_the_cut_lands_above_a_drift_the_realizations_do_not_share():
    c = choose_f_min(_logs())
    assert 12.9 < c.f_min < 2 * 12.9
    assert "disagree" in c.summary()


def test_logs_that_agree_everywhere_are_not_cut():
    c = choose_f_min(_logs(drift=0.0))
    assert c.f_min == 0.0 and "within" in c.reason


@pytest.mark.parametrize("seed", range(4))
def test_the_cut_does_not_depend_on_units_or_log_order(seed):
    # metamorphic: the output in other units (x 1e3), the input in mV, the logs shuffled: the same cut
    logs = _logs(seed=seed)
    base = choose_f_min(logs)
    rng = np.random.default_rng(100 + seed)
    scaled = [replace(lg, y=1e3 * lg.y, u=1e3 * lg.u) for lg in logs]
    shuffled = [logs[i] for i in rng.permutation(len(logs))]
    for other in (scaled, shuffled):
        c = choose_f_min(other)
        assert c.f_min == base.f_min
        assert c.band_scatter == pytest.approx(base.band_scatter, rel=1e-9)


def test_too_few_realizations_give_no_cut_and_say_why():
    c = choose_f_min(_logs(reals=1))
    assert c.f_min == 0.0 and "more than 1 realizations" in c.reason


def test_realizations_that_disagree_far_into_the_band_are_refused_with_the_remedy():
    with pytest.raises(ConfigError, match="give a fixed --f-min"):
        choose_f_min(_logs(drift_hz=tuple(np.geomspace(3, 400, 30)), drift=0.3))


def test_cubespec_cut_from_its_scatter_in_every_leave_one_out_set():
    # the real logs: below 5-9 Hz the realizations disagree by more than 10 % (drift, the start-up transient,
    # against 2-6 % in the band); the cut stays there whichever realization is left out
    logs = {(a, k): load_log(DATA / f"train_{a}mV_r{k}.npz") for a in (100, 200, 300) for k in range(1, 7)}
    cuts = [choose_f_min([lg for (a, k), lg in logs.items() if k != out]).f_min for out in range(1, 7)]
    assert all(4.0 < c < 10.0 for c in cuts), cuts
