"""The batched bracket maximiser against the scalar optimiser it replaces (scipy's bounded Brent, one peak at
a time), on σ̄ of random lightly damped systems, kinks and noisy plateaus."""

import control
import mpmath as mp
import numpy as np
import scipy.linalg
from hypothesis import example, given, settings, strategies as st
from scipy.optimize import minimize_scalar

from apt_design.analysis.norms import ResponseEvaluator, hinf_norm_peak
from apt_design.analysis.peaks import maximise_brackets


def _local_maxima(s):
    return np.array([i for i in range(1, len(s) - 1) if s[i] >= s[i - 1] and s[i] >= s[i + 1]], int)


def _random_modal(seed, n_modes):
    """A 2×2 sum of rank-one lightly damped modes over five decades."""
    rng = np.random.default_rng(seed)
    A, B, C = [], [], []
    for _ in range(n_modes):
        w0, z = 10 ** rng.uniform(-2, 3), 10 ** rng.uniform(-4, -0.5)
        A.append(np.array([[0.0, 1.0], [-w0 ** 2, -2 * z * w0]]))
        B.append(np.outer([0.0, w0 ** 2], rng.normal(size=2)))
        C.append(np.outer(rng.normal(size=2), [1.0, 0.0]))
    return control.ss(scipy.linalg.block_diag(*A), np.vstack(B), np.hstack(C), np.zeros((2, 2)))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.integers(1, 5))
@example(6776, 2)
def test_batched_peaks_match_brent_peak_by_peak(seed, n_modes):
    ev = ResponseEvaluator(_random_modal(seed, n_modes))
    w = np.logspace(-3, 4, 300)
    s = ev.sigmas(w)
    idx = _local_maxima(s)
    if not idx.size:
        return
    r = maximise_brackets(ev.sigmas, w[idx - 1], w[idx], w[idx + 1], s[idx - 1], s[idx], s[idx + 1],
                          xtol=1e-12 * w[idx + 1])
    assert np.allclose(ev.sigmas(r.x), r.f, rtol=1e-13)  # the values are f at the points returned
    for k, i in enumerate(idx):
        assert w[i - 1] <= r.x[k] <= w[i + 1]
        dense = ev.sigmas(np.geomspace(w[i - 1], w[i + 1], 4001))
        if _local_maxima(dense).size > 1:
            # two modes within one grid cell (seed 6776): a bracket method returns one of the peaks, as Brent does,
            # not necessarily the same one; it must still be a local maximum, no lower than the grid's
            h = 1e-9 * r.x[k]
            assert r.f[k] >= s[i] and r.f[k] >= ev.sigmas(np.array([r.x[k] - h, r.x[k] + h])).max() * (1 - 1e-12)
            continue
        b = minimize_scalar(lambda x: -ev.sigma_max(x), bounds=(w[i - 1], w[i + 1]), method="bounded",
                            options={"xatol": 1e-12 * w[i + 1], "maxiter": 500})
        assert r.f[k] >= -b.fun * (1 - 1e-10)  # never short of Brent's peak on a one-peak bracket


def test_kink_converges_to_xtol():
    # max of two lines: a non-smooth peak (two singular values crossing) at 0.3: golden steps take over
    f = lambda x: np.minimum(2 * x, 1.5 - 3 * x)  # noqa: E731
    r = maximise_brackets(f, [0.0], [0.2], [0.5], f(np.array([0.0])), f(np.array([0.2])), f(np.array([0.5])),
                          xtol=1e-12)
    assert abs(r.x[0] - 0.3) < 1e-11
    assert r.evaluations < 120


def test_noise_stall_stops_early_and_keeps_the_best_sample():
    rng = np.random.default_rng(3)
    seen = []

    def f(x):
        v = 1.0 - 1e-6 * (x - 0.4) ** 2 + 1e-10 * rng.standard_normal(x.size)  # flat below the noise
        seen.extend(v)
        return v

    r = maximise_brackets(f, [0.0], [0.5], [1.0], [1 - 1.6e-7], [1 - 1e-8], [1 - 3.6e-7], xtol=1e-12, ftol=1e-9)
    assert r.evaluations <= 12  # no rise above 1e-9 for six steps: done
    assert r.f[0] == max(max(seen), 1 - 1e-8)
    full = maximise_brackets(f, [0.0], [0.5], [1.0], [1 - 1.6e-7], [1 - 1e-8], [1 - 3.6e-7], xtol=1e-12)
    assert full.evaluations > 3 * r.evaluations  # without ftol it chases the noise


def test_norm_on_sharp_resonances_matches_40_digits():
    # ζ = 1e-5 modes: the peak is 1e-5 wide, the refinement must climb it. Reference: golden section on the
    # transfer function in 40-digit arithmetic (mpmath), which scipy's Brent on ±1e-4 misses by 2e-9
    G = control.ss(control.tf([1.0], [1, 2e-5, 1])) + control.ss(control.tf([4.0], [1, 4e-5 * 2, 4.0]))
    r = hinf_norm_peak(G)
    mp.mp.dps = 40
    z = mp.mpf("1e-5")
    f = lambda w: abs(1 / (1 - w ** 2 + 2j * z * w) + 4 / (4 - w ** 2 + 8j * z * w))  # noqa: E731
    a, b, g = 1 - mp.mpf("1e-4"), 1 + mp.mpf("1e-4"), (mp.sqrt(5) - 1) / 2
    for _ in range(150):
        c, d = b - g * (b - a), a + g * (b - a)
        a, b = (a, d) if f(c) > f(d) else (c, b)
    ref = float(f(a))
    assert abs(r.value - ref) <= 1e-10 * ref
