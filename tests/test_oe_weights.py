"""Per-log weights of the output-error fit (apt_design.identify.output_error): the likelihood with a noise
variance per log, and the BIC that compares fits whatever their weights."""

import numpy as np
import pytest

from apt_design.identify.oe_weights import log_likelihood_bic, log_weights, residual_levels
from apt_design.identify.output_error import fit_output_error
from apt_design.sim.fsm_class import draw_fsm, standard_logs


@pytest.fixture(scope="module")
def low_noise_plant():
    # class draw 3: 0.012 µrad of noise, so its large sines' relative noise is ~100x the chirp's smaller
    d = draw_fsm(3)
    return d, standard_logs(d).train


def test_weights_are_the_likelihoods():
    logs = standard_logs(draw_fsm(0)).train
    n_all = sum(lg.n for lg in logs)
    w = log_weights(logs, [0.1, 0.2, 0.3, 0.4])
    assert np.allclose(w, [1 / (s * np.sqrt(n_all)) for s in (0.1, 0.2, 0.3, 0.4)])
    w0 = log_weights(logs)
    assert np.allclose(w0, [1 / (np.std(lg.y[:, 0]) * np.sqrt(lg.n)) for lg in logs])
    for bad in ([0.1, 0.2], [0.1, 0.2, 0.3, -1.0], [0.1, 0.2, 0.3, np.nan]):
        with pytest.raises(ValueError, match="one positive residual level per log"):
            log_weights(logs, bad)


def test_bic_is_the_per_log_gaussian_likelihood():
    # Σ nᵢ log σᵢ² + k log N (the concentrated likelihood, constants dropped), by hand
    rms, n = [0.01, 0.5], [1000, 3000]
    want = 1000 * np.log(1e-4) + 3000 * np.log(0.25) + 7 * np.log(4000)
    assert log_likelihood_bic(rms, n, 7) == pytest.approx(want, rel=1e-12)


def test_the_large_logs_reach_the_noise_when_weighted_by_their_levels(low_noise_plant):
    d, logs = low_noise_plant
    p0, bw0 = np.linalg.eigvals(d.model.linear.A), d.model.hysteresis[0]
    equal = fit_output_error(logs, p0, bw0, fit_n=False, max_nfev=40)
    sigma = residual_levels(equal)
    ml = fit_output_error(logs, p0, bw0, fit_n=False, max_nfev=40, sigma=sigma)
    noise_rel = [d.noise / np.std(lg.y[:, 0]) for lg in logs]
    # the sines (logs 2 and 3) at the noise with their own levels, and the broadband logs no worse
    assert all(r < 1.15 * f for r, f in zip(ml.rms_rel, noise_rel)), (ml.rms_rel, noise_rel)
    assert all(r <= 1.01 * e for r, e in zip(ml.rms_rel[:2], equal.rms_rel[:2]))
    # the likelihood prefers it, whatever weights each fit used
    n = [lg.n for lg in logs]
    assert log_likelihood_bic(residual_levels(ml, 0.0), n, 1) < log_likelihood_bic(residual_levels(equal, 0.0), n, 1)


def test_a_common_scale_of_the_levels_changes_nothing(low_noise_plant):
    d, logs = low_noise_plant
    p0, bw0 = np.linalg.eigvals(d.model.linear.A), d.model.hysteresis[0]
    sigma = np.array([0.012, 0.012, 0.012, 0.012])
    a = fit_output_error(logs, p0, bw0, fit_n=False, max_nfev=10, sigma=sigma)
    b = fit_output_error(logs, p0, bw0, fit_n=False, max_nfev=10, sigma=7.0 * sigma)
    assert np.allclose(a.rms_rel, b.rms_rel, rtol=1e-6)
    assert a.cost == pytest.approx(49.0 * b.cost, rel=1e-6)
