"""The lower linear fractional transformation F_l(P, K) of a generalized plant and a controller."""

from __future__ import annotations

import control
import numpy as np

__all__ = ["lft_lower"]


def lft_lower(P: control.StateSpace, K: control.StateSpace, nmeas: int, ncon: int) -> control.StateSpace:
    """Lower LFT F_l(P, K): the closed loop from P's first inputs to its first outputs (u = K y).

    Examples
    --------
    >>> P = control.ss([[-1.0]], [[1.0, 1.0]], [[1.0], [1.0]], [[0.0, 0.0], [0.0, 0.0]])
    >>> float(lft_lower(P, control.ss([], [], [], [[-1.0]]), 1, 1).A[0, 0])
    -2.0
    """
    P, K = control.ss(P), control.ss(K)
    nw, nz = P.ninputs - ncon, P.noutputs - nmeas
    A, B, C, D = (np.asarray(x, float) for x in (P.A, P.B, P.C, P.D))
    B1, B2 = B[:, :nw], B[:, nw:]
    C1, C2 = C[:nz], C[nz:]
    D11, D12, D21, D22 = D[:nz, :nw], D[:nz, nw:], D[nz:, :nw], D[nz:, nw:]
    Ak, Bk, Ck, Dk = (np.asarray(x, float) for x in (K.A, K.B, K.C, K.D))
    nk, nx = Ak.shape[0], A.shape[0]
    M = np.linalg.inv(np.eye(ncon) - Dk @ D22)
    N = np.linalg.inv(np.eye(nmeas) - D22 @ Dk)
    Acl = np.block([[A + B2 @ M @ Dk @ C2, B2 @ M @ Ck], [Bk @ N @ C2, Ak + Bk @ N @ D22 @ Ck]])
    Bcl = np.vstack([B1 + B2 @ M @ Dk @ D21, Bk @ N @ D21])
    Ccl = np.hstack([C1 + D12 @ M @ Dk @ C2, D12 @ M @ Ck])
    Dcl = D11 + D12 @ M @ Dk @ D21
    if nk == 0:
        Acl, Bcl, Ccl = Acl[:nx, :nx], Bcl[:nx], Ccl[:, :nx]
    return control.ss(Acl, Bcl, Ccl, Dcl)
