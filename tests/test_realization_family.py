"""The same transfer function in other state coordinates gives the same answer: D-K on dkpy's examples and on
the distillation problem built from transfer functions, in a family of realizations (balanced, scaled over
1e±3, dense similarity transforms with cond(T) = 1e3, channels permuted within their blocks); μ's bounds under
the transforms that leave μ unchanged; the canonical realization itself."""

import json
from pathlib import Path

import control
import numpy as np
import pytest
from conftest import representative
from hypothesis import given, settings
from hypothesis import strategies as st

from apt_design.analysis.mu import mu_lower, mu_upper
from apt_design.errors import SynthesisError
from apt_design.synth.canonical import canonical_realization
from apt_design.synth.conditioning import gramian_balanced
from apt_design.synth.dk import dk_iteration

PEER = Path(__file__).parent / "peer"

BEST = {"dk_ex1": 1.0128, "dk_ex6": 0.9755}
"""The lowest μ D-K reached over the family (``python benchmarks/dk_family.py``); dkpy 0.1.9 reaches 1.036 and
0.9777 (tests/peer/README.md)."""


def _example(name):
    d = json.loads((PEER / f"{name}.json").read_text())
    return control.ss(*(np.array(d[k], float) for k in "ABCD")), d


def distillation_from_transfer_functions():
    """dk_ex1 as a python-control user builds it: the book's transfer functions, control.ss, control.minreal."""
    s = control.tf("s")
    G0 = np.array([[87.8, -86.4], [108.2, -109.6]])
    g, wI, wP = 1 / (75 * s + 1), (s + 0.2) / (0.5 * s + 1), (0.5 * s + 0.05) / (s + 1e-6)
    zero, one = 0 * s, 1 + 0 * s
    rows = [[zero] * 4 + [wI if i == j else zero for j in range(2)] for i in range(2)]
    rows += [[wP * G0[i, 0] * g, wP * G0[i, 1] * g] + [wP if i == j else zero for j in range(2)]
             + [wP * G0[i, 0] * g, wP * G0[i, 1] * g] for i in range(2)]
    rows += [[-G0[i, 0] * g, -G0[i, 1] * g] + [-one if i == j else zero for j in range(2)]
             + [-G0[i, 0] * g, -G0[i, 1] * g] for i in range(2)]
    num = [[list(np.atleast_1d(np.squeeze(e.num[0][0]))) for e in row] for row in rows]
    den = [[list(np.atleast_1d(np.squeeze(e.den[0][0]))) for e in row] for row in rows]
    return control.minreal(control.ss(control.tf(num, den)), verbose=False)


def _dense(P, seed, cond=1e3):
    rng = np.random.default_rng(seed)
    n = P.nstates
    Q, _ = np.linalg.qr(rng.standard_normal((n, n)))
    T = Q @ np.diag(10 ** rng.uniform(-np.log10(cond) / 2, np.log10(cond) / 2, n))
    A, B, C = (np.asarray(x, float) for x in (P.A, P.B, P.C))
    return control.ss(np.linalg.solve(T, A @ T), np.linalg.solve(T, B), C @ T, P.D)


def _permuted(P, d):
    """Channels reversed within each block (and within the measurements and controls): the same μ problem."""
    rows, cols, r0, c0 = [], [], 0, 0
    for n, m in d["blocks"]:
        nr, nc = (m if m else n), n
        rows += list(range(r0 + nr - 1, r0 - 1, -1))
        cols += list(range(c0 + nc - 1, c0 - 1, -1))
        r0, c0 = r0 + nr, c0 + nc
    rows += list(range(P.noutputs - 1, r0 - 1, -1))
    cols += list(range(P.ninputs - 1, c0 - 1, -1))
    return control.ss(P.A, np.asarray(P.B)[:, cols], np.asarray(P.C)[rows], np.asarray(P.D)[np.ix_(rows, cols)])


def _realization(name, kind):
    P, d = _example(name)
    A, B, C = (np.asarray(x, float) for x in (P.A, P.B, P.C))
    if kind == "given":
        return P, d
    if kind == "from transfer functions":
        return distillation_from_transfer_functions(), d
    if kind == "gramian-balanced":
        return gramian_balanced(P), d
    if kind == "scaled 1e±3":
        s = np.logspace(-3, 3, P.nstates)
        return control.ss(A * s[None, :] / s[:, None], B / s[:, None], C * s[None, :], P.D), d
    if kind == "permuted":
        return _permuted(P, d), d
    return _dense(P, int(kind.split()[-1])), d


KINDS = ["gramian-balanced", "scaled 1e±3", "permuted"] + [f"dense seed {k}" for k in range(4)]
CASES = [("dk_ex1", "from transfer functions")] + [(n, k) for n in ("dk_ex1", "dk_ex6") for k in KINDS]
IDS = [f"{n}, {k}" for n, k in CASES]


@pytest.mark.parametrize("name,kind", representative(CASES, IDS, {"dk_ex1, from transfer functions"}))
def test_dk_gives_the_same_mu_in_every_realization(name, kind):
    P, d = _realization(name, kind)
    r = dk_iteration(P, d["nmeas"], d["ncon"], d["blocks"])
    assert r.info["stable"]
    assert r.mu_peak <= BEST[name] * 1.01 and r.mu_peak <= d["reference"]["dkpy_mu_3_iterations"]
    if name == "dk_ex1":
        assert r.mu_peak <= 1.02  # the book's figure after three iterations


def test_unstable_modes_no_channel_reaches_are_refused_with_a_remedy():
    P, d = _example("dk_ex1")
    n, m, p = P.nstates, P.ninputs, P.noutputs
    A = np.block([[np.asarray(P.A), np.zeros((n, 1))], [np.zeros((1, n)), np.ones((1, 1))]])
    hidden = control.ss(A, np.vstack([P.B, np.zeros((1, m))]), np.hstack([P.C, np.zeros((p, 1))]), P.D)
    with pytest.raises(SynthesisError, match="1 unstable mode.*interconnection"):
        dk_iteration(hidden, d["nmeas"], d["ncon"], d["blocks"])


BLOCKS = [[1, 1], [1, 1], [2, 2]]


def _unitary_of_blocks(rng):
    Q, _ = np.linalg.qr(rng.standard_normal((2, 2)) + 1j * rng.standard_normal((2, 2)))
    U = np.zeros((4, 4), complex)
    U[0, 0], U[1, 1], U[2:, 2:] = np.exp(2j * np.pi * rng.random()), np.exp(2j * np.pi * rng.random()), Q
    return U


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), spread=st.floats(0.0, 3.0))
def test_mu_bounds_are_unchanged_by_the_transforms_that_leave_mu_unchanged(seed, spread):
    # μ(M) = μ(D M D⁻¹) for D commuting with Δ, = μ(M U) for U unitary in Δ's structure, and swapping the two
    # scalar blocks (rows and columns alike) is the same structure (Packard & Doyle 1993)
    rng = np.random.default_rng(seed)
    M = rng.standard_normal((6, 4, 4)) + 1j * rng.standard_normal((6, 4, 4))
    d = 10 ** rng.uniform(-spread, spread, 3)
    Dv = np.array([d[0], d[1], d[2], d[2]])
    perm = [1, 0, 3, 2]
    forms = [Dv[:, None] * M / Dv[None, :], M @ _unitary_of_blocks(rng), M[:, perm][:, :, perm]]
    up, lo = mu_upper(M, BLOCKS), mu_lower(M, BLOCKS)
    for Mt in forms:
        assert np.allclose(mu_upper(Mt, BLOCKS), up, rtol=1e-5)
        lo_t = mu_lower(Mt, BLOCKS)
        assert np.all(lo_t <= up * (1 + 1e-5)) and np.all(lo <= mu_upper(Mt, BLOCKS) * (1 + 1e-5))


@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2 ** 31 - 1), cond=st.floats(1.0, 3.0))
def test_the_canonical_realization_does_not_depend_on_the_given_one(seed, cond):
    # poles over six decades in three time scales, generic B and C: distinct Hankel singular values
    rng = np.random.default_rng(seed)
    lam = -np.r_[10 ** rng.uniform(-4, -3.5, 2), 10 ** rng.uniform(-0.5, 0.5, 3), 10 ** rng.uniform(2, 2.5, 2)]
    A, B, C = np.diag(lam), rng.standard_normal((7, 2)), rng.standard_normal((2, 7))
    P = control.ss(A, B, C, np.zeros((2, 2)))
    Pc0 = canonical_realization(P)
    Pc1 = canonical_realization(_dense(P, seed + 1, 10 ** cond))
    for X0, X1 in ((Pc0.A, Pc1.A), (Pc0.B, Pc1.B), (Pc0.C, Pc1.C)):
        assert np.abs(np.asarray(X1) - np.asarray(X0)).max() <= 1e-6 * np.abs(np.asarray(X0)).max()


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 10_000))
def test_the_peak_refinement_does_not_move_with_rounding(seed):
    # a μ curve with a flat asymptote and plateaus: which plateau point is a local maximum is decided by the
    # last digits, so refine_peaks must not take it for a peak (it had moved the paper demo's grid from 168 to
    # 172 frequencies when the shipped logs changed by 5e-15)
    from apt_design.synth.dk_grid import refine_peaks

    rng = np.random.default_rng(seed)
    w = np.logspace(-2, 3, 126)
    lw = np.log10(w)
    mu = 0.3 + sum(rng.uniform(0.2, 1.0) / (1 + ((lw - c) / rng.uniform(0.05, 0.4)) ** 2)
                   for c in rng.uniform(-1, 2, int(rng.integers(1, 4))))
    mu = np.where(lw > 2.2, mu[np.searchsorted(lw, 2.2)], mu)  # a flat tail to the grid's end
    mu[30:40] = mu[30]  # and a plateau
    noisy = mu * (1 + 1e-13 * rng.standard_normal(mu.size))
    assert np.array_equal(refine_peaks(w, mu), refine_peaks(w, noisy))
