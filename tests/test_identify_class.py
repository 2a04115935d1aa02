"""apt-identify fsm across the FSM class: ten seeded generated FSMs, none of them seen while developing.

The distribution over the class (median, 95th, worst of 100 plants, seeds 0-99) is
``benchmarks/identify_class.py``'s, in BENCHMARKS.md. The suite checks the identifications of the default
chain's plants (``conftest.CLASS_SEEDS``, other seeds, 100-119, chosen by what the draws are, not by how they
fit: one to four modes, zero pairs, Bouc-Wen exponents 1, 1.5 and 2), from the model files ``apt-identify fsm``
wrote. A fresh seed of the same class must give the same figures.
"""

import json
from types import SimpleNamespace

import numpy as np
import pytest
from conftest import CLASS_SEEDS, FULL, class_seeds


from apt_design.models.modelfile import load_fsm_or_builtin
from apt_design.sim.fsm_class import draw_fsm, held_out_scores, kdgl, shape_error, standard_logs

pytestmark = pytest.mark.class_plants


@pytest.fixture(scope="module")
def sweep(class_chains):
    # the default chain's identifications (tests/test_default_chain.py): `apt-identify fsm` on each plant's logs
    rows, root = class_chains
    out = []
    for s in class_seeds():
        assert "identify_s" in rows[s] and not rows[s].get("failed", "").startswith("identify"), rows[s]
        path = root / f"s{s}" / "fsm.json"
        band = json.loads(path.read_text())["fit"]["band"]
        d = draw_fsm(s)
        res = SimpleNamespace(model=load_fsm_or_builtin(str(path)),
                              band=SimpleNamespace(f=np.array(band["f_hz"]), rel=np.array(band["rel_1sigma"])))
        out.append((d, standard_logs(d), res))
    return out


def test_the_sweep_covers_the_class(sweep):
    # make test checks one of the plants; make test-class all ten, which cover the class
    draws = [d for d, _, _ in sweep] if FULL else [draw_fsm(s) for s in CLASS_SEEDS]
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
