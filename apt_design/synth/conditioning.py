"""What a synthesis solver should see: a minimal, balanced, time-normalised realization of the plant.

H∞ solvers (Riccati and LMI alike) depend on the realization although the problem does not.
A realization built from transfer functions (``control.ss(control.tf(P))``) is typically
non-minimal, and its cancelling pole pairs are perturbed off their place: a near-integrator
weight's pole at −10⁻⁴ comes back as a cluster at ±6·10⁻⁵, hidden unstable modes no controller
can move. The staircase reduction (SLICOT tb01pd) removes the uncontrollable and unobservable
parts; the reduction is accepted only when its frequency response equals the given one. Then
the states are diagonally balanced and, as a second attempt, the time scale normalised to the
mean pole magnitude.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Iterator

import control
import numpy as np
import scipy.linalg

from ..analysis.norms import freq_response
from ..models.fsm import balance_ss
from .io_scaling import controller_unscaled, io_scaled

__all__ = ["Conditioning", "MinimalRealization", "conditionings", "gramian_balanced", "lmi_conditionings",
           "minimal_realization", "slow_poles_shifted", "unscale_controller"]

MINIMAL_TOL = 1e-10
"""Rank tolerance of the staircase reduction (relative, on the equilibrated system)."""

MINIMAL_MATCH = 1e-3
"""Largest frequency-response difference, relative to the response's size at each frequency, for which a
reduced realization is accepted (from the slowest kept pole to three decades above the fastest)."""

SLOW_POLE_REL = 1e-5
"""Poles slower than this fraction of the fastest are moved there for the LMI γ estimate only."""


@dataclass(frozen=True)
class MinimalRealization:
    """The plant as used (``P``), the number of states given and kept, and the frequency-response
    difference between the two relative to the largest gain (``mismatch``)."""

    P: control.StateSpace
    n_given: int
    n_kept: int
    mismatch: float


@dataclass(frozen=True)
class Conditioning:
    """The plant the solver sees (``Ps``), the time scale ``w0`` (rad/s) and, when its signals are
    scaled too, ``u_scale`` and ``y_scale``: what :meth:`controller` needs to map K back."""

    label: str
    Ps: control.StateSpace
    w0: float
    u_scale: np.ndarray | None = None
    y_scale: np.ndarray | None = None

    def controller(self, Ks) -> control.StateSpace:
        """The controller of the given plant from the controller ``Ks`` of ``Ps``."""
        K = unscale_controller(Ks, self.w0)
        return K if self.u_scale is None else controller_unscaled(K, self.u_scale, self.y_scale)


def _mean_pole_magnitude(lam) -> float:
    """Geometric mean of the nonzero pole magnitudes (1 when there are none): the time scale to normalise to."""
    mags = np.abs(lam[np.abs(lam) > 0])
    return float(np.exp(np.mean(np.log(mags)))) if mags.size else 1.0


def _grid(P, n: int = 300) -> np.ndarray:
    """From the slowest pole to three decades above the fastest: below its slowest pole a realization's response
    is its DC gain, which a realization with a cluster of near-integrator poles (a weight's pole repeated by a
    conversion from transfer functions) does not determine."""
    lam = np.linalg.eigvals(np.asarray(P.A, float)) if P.nstates else np.array([1.0])
    mags = np.abs(lam[np.abs(lam) > 0]) if np.any(np.abs(lam) > 0) else np.array([1.0])
    return np.logspace(math.log10(mags.min()), math.log10(mags.max()) + 3, n)


def _response_unsafe(P, w):
    """Frequency response that tolerates poles on or right of the axis (no norm is taken from it)."""
    A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
    n = A.shape[0]
    M = 1j * w[:, None, None] * np.eye(n)[None] - A[None]
    return C[None] @ np.linalg.solve(M, np.broadcast_to(B.astype(complex), (w.size,) + B.shape)) + D[None]


def minimal_realization(P, tol: float = MINIMAL_TOL) -> MinimalRealization:
    """P with its uncontrollable and unobservable states removed, when that leaves its response unchanged.

    Examples
    --------
    >>> P = control.ss([[-1.0, 0.0], [0.0, -2.0]], [[1.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    >>> minimal_realization(P).n_kept
    1
    """
    import slycot

    P = control.ss(P)
    A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
    n, m, p = A.shape[0], B.shape[1], C.shape[0]
    if n == 0:
        return MinimalRealization(P, 0, 0, 0.0)
    mp = max(m, p)
    Bp, Cp = np.zeros((n, mp)), np.zeros((mp, n))
    Bp[:, :m], Cp[:p] = B, C
    try:
        out = slycot.tb01pd(n, m, p, A.copy(), Bp, Cp, job="M", equil="S", tol=tol)
    except Exception:  # the reduction is an improvement only: keep the plant as given
        return MinimalRealization(P, n, n, 0.0)
    nr = int(out[-1])
    if nr >= n:
        return MinimalRealization(P, n, n, 0.0)
    Pm = control.ss(out[0][:nr, :nr], out[1][:nr, :m], out[2][:p, :nr], D)
    w = _grid(Pm)
    F0 = _response_unsafe(P, w)
    F1 = freq_response(Pm, w) if nr else np.broadcast_to(D, F0.shape)
    scale = np.maximum(np.max(np.abs(F0), axis=(1, 2)), np.max(np.abs(F1), axis=(1, 2)))
    mismatch = float(np.max(np.max(np.abs(F1 - F0), axis=(1, 2)) / np.maximum(scale, 1e-300)))
    if not math.isfinite(mismatch) or mismatch > MINIMAL_MATCH:
        return MinimalRealization(P, n, n, 0.0)
    return MinimalRealization(Pm, n, nr, mismatch)


def gramian_balanced(P) -> control.StateSpace:
    """P in (square-root) balanced coordinates: equal, diagonal Gramians.

    Unique up to signs for a minimal realization, so solvers given it see the same problem
    whatever realization the user built. A plant with poles at or right of −10⁻³·(mean |λ|) is
    balanced on its shifted image A − σI (same eigenvectors, the transformation only). Falls
    back to P when the Gramians are singular.
    """
    A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
    n = A.shape[0]
    if not n:
        return P
    lam = np.linalg.eigvals(A)
    w = _mean_pole_magnitude(lam)
    shift = max(0.0, float(np.max(lam.real))) + 1e-3 * w if np.max(lam.real) > -1e-3 * w else 0.0
    As = A - shift * np.eye(n)
    try:
        Wc = scipy.linalg.solve_continuous_lyapunov(As, -B @ B.T)
        Wo = scipy.linalg.solve_continuous_lyapunov(As.T, -C.T @ C)
        ec, Vc = np.linalg.eigh(0.5 * (Wc + Wc.T))
        eo, Vo = np.linalg.eigh(0.5 * (Wo + Wo.T))
    except (np.linalg.LinAlgError, ValueError):
        return P
    if ec.max() <= 0 or eo.max() <= 0:
        return P
    Lc = Vc * np.sqrt(np.maximum(ec, 1e-14 * ec.max()))
    Lo = Vo * np.sqrt(np.maximum(eo, 1e-14 * eo.max()))
    U, sv, Vt = np.linalg.svd(Lo.T @ Lc)
    if not np.all(np.isfinite(sv)) or sv[-1] <= 1e-13 * sv[0]:
        return P
    T = Lc @ Vt.T / np.sqrt(sv)  # x = T x_b
    Ti = (U / np.sqrt(sv)).T @ Lo.T
    return control.ss(Ti @ A @ T, Ti @ B, C @ T, D)


def conditionings(P) -> Iterator[Conditioning]:
    """The plant as the solver should see it, in the order tried.

    Diagonally balanced; time-normalised (scaled to the mean pole magnitude) and balanced;
    Gramian-balanced, without and with diagonal balancing; time-normalised and Gramian-balanced. Near-integrator
    weights make every Riccati and LMI solver depend on the coordinates; each controller is verified
    on the plant itself, so trying more coordinates costs time, never correctness.
    """
    A, B = np.asarray(P.A, float), np.asarray(P.B, float)
    w0 = _mean_pole_magnitude(np.linalg.eigvals(A) if P.nstates else np.array([]))
    yield Conditioning("balanced", balance_ss(P), 1.0)
    Pt = control.ss(A / w0, B / w0, P.C, P.D)
    if not 0.5 < w0 < 2.0:
        yield Conditioning("time-normalised", balance_ss(Pt), w0)
    if P.nstates > 1:
        Pg = gramian_balanced(P)
        yield Conditioning("gramian-balanced", Pg, 1.0)
        yield Conditioning("gramian- and diagonally balanced", balance_ss(Pg), 1.0)
        yield Conditioning("time-normalised, gramian-balanced", gramian_balanced(Pt), w0)


def rotated(cond: Conditioning, seed: int) -> Conditioning:
    """``cond`` in other coordinates: a seeded random orthogonal similarity of its plant, then diagonal balancing.

    For a plant whose pole spread leaves SLICOT's Riccati solutions at the mercy of rounding (the paper's
    problem, a weight pole seven decades below the plant, in mixed states), another rotation is another draw
    of that rounding: the controller is mapped back by the same :meth:`Conditioning.controller`.

    Examples
    --------
    >>> P = control.ss([[-1.0, 0.5], [0.0, -20.0]], [[1.0], [1.0]], [[1.0, 0.0]], [[0.0]])
    >>> c = next(conditionings(P))
    >>> r = rotated(c, 0)
    >>> np.allclose(np.sort(np.linalg.eigvals(r.Ps.A).real), np.sort(np.linalg.eigvals(c.Ps.A).real))
    True
    >>> f = 2j * np.pi * np.array([0.1, 1.0, 10.0])
    >>> bool(np.allclose([complex(r.Ps(x)) for x in f], [complex(c.Ps(x)) for x in f]))
    True
    """
    Ps = cond.Ps
    n = Ps.nstates
    if n < 2:
        return cond
    Q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((n, n)))
    A, B, C = (np.asarray(x, float) for x in (Ps.A, Ps.B, Ps.C))
    Pr = balance_ss(control.ss(Q.T @ A @ Q, Q.T @ B, C @ Q, Ps.D))
    return Conditioning(f"{cond.label}, rotated (seed {seed})", Pr, cond.w0, cond.u_scale, cond.y_scale)


def lmi_conditionings(P, nmeas: int, ncon: int) -> Iterator[Conditioning]:
    """The coordinates tried by the LMI route: time-normalised with states and signals balanced
    (:func:`~apt_design.synth.io_scaling.io_scaled`), then those of :func:`conditionings`.

    An interior-point solver needs the entries balanced, not only the states: on the paper's
    problem built from transfer functions only the signal-scaled coordinates reach the optimum.
    """
    w0 = _mean_pole_magnitude(np.linalg.eigvals(np.asarray(P.A, float)) if P.nstates else np.array([]))
    s = io_scaled(control.ss(np.asarray(P.A) / w0, np.asarray(P.B) / w0, P.C, P.D), nmeas, ncon)
    yield Conditioning("time-normalised, signals scaled", s.P, w0, s.u_scale, s.y_scale)
    yield from conditionings(P)


def slow_poles_shifted(P, rel: float = SLOW_POLE_REL) -> tuple[control.StateSpace, int]:
    """P with every pole slower than ``rel``·max|λ| moved to −``rel``·max|λ| (same imaginary part).

    A rank-one modal update per pole, A + (λ' − λ) v wᴴ. Used only to *estimate* the LMI optimum
    of problems whose pole spread the interior-point solver cannot take (a near-integrator weight
    seven decades below the plant); controllers are never built on it. Returns the plant and how
    many poles moved.
    """
    A = np.asarray(P.A, float)
    lam, V = np.linalg.eig(A)
    if not lam.size:
        return P, 0
    eps = rel * float(np.max(np.abs(lam)))
    move = np.abs(lam) < eps
    if not np.any(move) or np.linalg.cond(V) > 1e10:
        return P, 0
    W = np.linalg.inv(V)
    lam2 = np.where(move, -eps + 1j * lam.imag, lam)
    return control.ss(np.real(V @ np.diag(lam2) @ W), P.B, P.C, P.D), int(np.sum(move))


def unscale_controller(Ks, w0: float) -> control.StateSpace:
    """K(s) = Ks(s/w0), balanced."""
    A, B, C, D = (np.asarray(x, float) for x in (Ks.A, Ks.B, Ks.C, Ks.D))
    return balance_ss(control.ss(A * w0, B * w0, C, D)) if A.size else control.ss([], [], [], D)
