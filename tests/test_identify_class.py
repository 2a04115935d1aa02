"""apt-identify fsm across the FSM class: six seeded generated FSMs, none of them seen while developing.

The distribution over the class (median, 95th, worst of 100 plants, seeds 0-99) is
``benchmarks/identify_class.py``'s, in BENCHMARKS.md. The suite runs a representative subset of
other seeds (100-119), chosen by what the draws are, not by how they fit: one to four modes,
zero pairs (four of six), Bouc-Wen exponents 1, 1.5 and 2 (four of six other than 1). A fresh
seed of the same class must give the same figures.
"""

import multiprocessing as mp
import os
from concurrent.futures import ProcessPoolExecutor
from types import SimpleNamespace

import control
import numpy as np
import pytest

from apt_design.identify.fsm import identify_fsm
from apt_design.models import FSMModel
from apt_design.sim.fsm_class import draw_fsm, held_out_scores, kdgl, shape_error, standard_logs

SEEDS = (101, 102, 104, 106, 114, 116)


def _one(seed):
    d = draw_fsm(seed)
    logs = standard_logs(d)
    res = identify_fsm(logs.train)
    G = res.model.linear  # a python-control StateSpace does not pickle: send its matrices
    return seed, [np.asarray(x) for x in (G.A, G.B, G.C, G.D)], res.model.hysteresis, res.band


@pytest.fixture(scope="module")
def sweep():
    # one plant per process: the sweep is embarrassingly parallel and CI has two cores
    with ProcessPoolExecutor(max_workers=min(4, os.cpu_count() or 1), mp_context=mp.get_context("fork")) as ex:
        done = {s: (abcd, h, b) for s, abcd, h, b in ex.map(_one, SEEDS)}
    out = []
    for s in SEEDS:
        d = draw_fsm(s)
        abcd, hyst, band = done[s]
        out.append((d, standard_logs(d), SimpleNamespace(model=FSMModel(control.ss(*abcd), hyst), band=band)))
    return out


def test_the_sweep_covers_the_class(sweep):
    draws = [d for d, _, _ in sweep]
    assert sum(d.n_zero_pairs > 0 for d in draws) >= 4
    assert sum(d.model.hysteresis[0].n != 1 for d in draws) >= 4
    assert {len(d.modes) for d in draws} == {1, 2, 3, 4}


def test_held_out_logs_are_predicted_at_the_noise_floor(sweep):
    bad = []
    for d, logs, res in sweep:
        for got, floor in held_out_scores(res.model, logs):
            if got > max(0.002, 2 * floor):
                bad.append(f"seed {d.seed}: {100 * got:.3f} % (floor {100 * floor:.3f} %)")
    assert not bad, "; ".join(bad)


def _shape_on_band(d, logs, res):
    """The K·d·GL error and the model's 1σ band on 100 points where the chirp's coherence exceeds 0.99."""
    _, (f_lo, f_hi) = shape_error(res.model, d.model, logs.train[0])
    f = np.logspace(np.log10(f_lo), np.log10(f_hi), 100)
    err = np.abs(kdgl(res.model, f) / kdgl(d.model, f) - 1)
    return f, err, np.interp(np.log(f), np.log(res.band.f), res.band.rel)


def test_kdgl_shape_within_one_percent(sweep):
    # issue 12's done-when, on every plant, over the band where the chirp's coherence exceeds 0.99
    bad = [f"seed {d.seed}: {100 * e:.2f} %" for d, logs, res in sweep
           if (e := shape_error(res.model, d.model, logs.train[0])[0]) > 0.01]
    assert not bad, "; ".join(bad)


def test_the_stated_band_covers_the_error(sweep):
    # the model's own band (parameter covariance plus the runner-up order's difference): the error stays
    # within 3σ of it, plus 0.25 % for what a linearised covariance cannot see, at every frequency
    bad = []
    for d, logs, res in sweep:
        f, err, rel = _shape_on_band(d, logs, res)
        if np.any(err > 3 * rel + 0.0025):
            k = int(np.argmax(err - 3 * rel))
            bad.append(f"seed {d.seed}: {100 * err[k]:.2f} % at {f[k]:.0f} Hz (1 sigma {100 * rel[k]:.2f} %)")
    assert not bad, "; ".join(bad)


def test_the_stated_band_is_not_vacuous(sweep):
    # a band that covered everything would pass the test above: on most plants it is well under 1 %
    widest = [float(np.max(_shape_on_band(d, logs, res)[2])) for d, logs, res in sweep]
    assert np.median(widest) < 0.005, widest
