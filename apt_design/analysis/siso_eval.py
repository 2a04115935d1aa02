"""Values C (xI − A)⁻¹ B + D of a SISO state space at many points x (s = jω, or z = e^{jωT}).

python-control evaluates a state space point by point through SLICOT (tb05ad, Laub's Hessenberg
method): right, but its per-call overhead dominated the margin grids (20 000 points per loop) of
every simulate stage. Up to :data:`BATCH_MAX_STATES` states the realization is diagonally balanced
and the points solved by LU in batches, refined once; larger systems go to python-control.
(A compiled Hessenberg solve on the balanced realization was tried and lost up to eight digits at
10⁶ rad/s on a 19-state loop with a Padé delay, where the gain is 10⁻¹⁰: it turned that loop's
−20.5 dB gain margin into +23.8 dB.) ``tests/test_margins.py`` checks the batch against python-control.
"""

from __future__ import annotations

import warnings

import numpy as np
import scipy.linalg

__all__ = ["siso_values", "BATCH_MAX_STATES"]

BATCH_MAX_STATES = 12
"""Systems up to this many states are evaluated in batches, larger ones by python-control: on 20 000 points the
batch took 0.045 s against SLICOT's 0.34 s at 4 states, and the two were equal at 14."""

_CHUNK = 512


def _balanced(A, B, C):
    with warnings.catch_warnings():  # scipy casts its (unused) permutation of huge scalings to int and warns
        warnings.simplefilter("ignore", RuntimeWarning)
        _, (sc, _) = scipy.linalg.matrix_balance(A, permute=False, separate=True)
    return A * (1 / sc)[:, None] * sc[None, :], B[:, 0] / sc, C[0] * sc


def siso_values(L, x) -> np.ndarray:
    """L(x) for a SISO ``control.StateSpace`` (any dt) at the complex points ``x`` (1-D).

    Examples
    --------
    >>> import control
    >>> G = control.ss(control.tf([1.0], [1.0, 1.0]))
    >>> complex(siso_values(G, np.array([1j]))[0])   # 1 / (1 + j)
    (0.5-0.5j)
    """
    x = np.ascontiguousarray(np.asarray(x, complex).ravel())
    if L.nstates > BATCH_MAX_STATES:
        return np.asarray(L(x), complex).ravel()
    A, B, C, D = (np.asarray(m, float) for m in (L.A, L.B, L.C, L.D))
    if A.shape[0] == 0:
        return np.full(x.size, complex(D[0, 0]))
    A, b, c = _balanced(A, B, C)
    n = A.shape[0]
    out = np.empty(x.size, complex)
    for k in range(0, x.size, _CHUNK):
        M = x[k:k + _CHUNK, None, None] * np.eye(n)[None] - A[None]
        rhs = np.broadcast_to(b.astype(complex), (M.shape[0], n))[..., None]
        X = np.linalg.solve(M, rhs)
        X = X + np.linalg.solve(M, rhs - M @ X)  # one refinement step
        out[k:k + _CHUNK] = X[..., 0] @ c + D[0, 0]
    return out
