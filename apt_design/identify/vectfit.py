"""Vector fitting in the z-domain (Gustavsen & Semlyen 1999), MIMO with common poles.

The sampled data are fitted by a discrete-time rational model
G(z) = Σ_i R_i / (z − a_i) + D with poles shared by every input/output pair; unstable
poles are reflected into the unit circle (a → 1/ā) at every iteration. The state space
of the result is converted to the continuous model whose first-order-hold discretisation
it is (:func:`foh_to_continuous`), so ``apt-sim predict`` reproduces the fitted discrete
model exactly.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg

from ..errors import ConfigError

__all__ = ["pf_basis", "pf_real_block", "VFResult", "vector_fit", "foh_to_continuous", "zoh_to_continuous",
           "hold_to_continuous", "frf_of_ss", "relative_fit_error"]


@dataclass(frozen=True)
class VFResult:
    """A fitted discrete model: poles, its real state space (A, B, C, D at ``dt``), and the fit error."""

    poles: np.ndarray
    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    D: np.ndarray
    dt: float
    rms_rel_error: float


def pf_basis(z: np.ndarray, poles: np.ndarray) -> np.ndarray:
    """Real-coefficient partial-fraction basis (nf, n): 1/(z−a), and for pairs (1/(z−a) + 1/(z−ā), j/(z−a) − j/(z−ā))."""
    cols = []
    k = 0
    while k < poles.size:
        a = poles[k]
        if abs(a.imag) < 1e-12 * max(1.0, abs(a)):
            cols.append(1.0 / (z - a.real))
            k += 1
        else:
            cols.append(1.0 / (z - a) + 1.0 / (z - np.conj(a)))
            cols.append(1j / (z - a) - 1j / (z - np.conj(a)))
            k += 2
    return np.column_stack(cols) if cols else np.zeros((z.size, 0))


def pf_real_block(poles: np.ndarray):
    """Real A (n×n) and b (n,) of the basis above: x' = A x + b u gives those transfer functions."""
    n = poles.size
    A = np.zeros((n, n))
    b = np.zeros(n)
    k = 0
    while k < n:
        a = poles[k]
        if abs(a.imag) < 1e-12 * max(1.0, abs(a)):
            A[k, k] = a.real
            b[k] = 1.0
            k += 1
        else:
            A[k:k + 2, k:k + 2] = [[a.real, a.imag], [-a.imag, a.real]]
            b[k:k + 2] = [2.0, 0.0]
            k += 2
    return A, b


def _sort_pairs(p: np.ndarray) -> np.ndarray:
    """Real poles first, then one representative per conjugate pair (positive imaginary) followed by its conjugate."""
    real = np.sort(p[np.abs(p.imag) < 1e-10].real).astype(complex)
    cplx = p[p.imag >= 1e-10]
    cplx = cplx[np.argsort(np.abs(np.angle(cplx)))]
    out = list(real)
    for c in cplx:
        out += [c, np.conj(c)]
    return np.array(out, complex)


def _stabilise(p: np.ndarray) -> np.ndarray:
    """Reflect unstable poles into the unit circle; move real poles off the negative axis (no continuous
    equivalent exists there, so the first-order-hold conversion would fail)."""
    p = np.where(np.abs(p) > 1.0, 1.0 / np.conj(p), p)
    p = np.where(np.abs(p) > 0.9999, 0.9999 * p / np.abs(p), p)
    neg = (np.abs(p.imag) < 1e-10) & (p.real <= 0)
    return np.where(neg, np.abs(p) * 0.5 + 1e-3, p)


def _initial_poles(f: np.ndarray, fs: float, n: int) -> np.ndarray:
    npair = n // 2
    fr = np.geomspace(max(f.min(), fs * 1e-5), min(f.max(), 0.45 * fs), max(npair, 1))[:npair]
    w = 2 * np.pi * fr / fs
    pairs = np.exp(-0.01 * w + 1j * w)
    p = []
    for c in pairs:
        p += [c, np.conj(c)]
    if n % 2:
        p = [np.exp(-2 * np.pi * f.min() / fs)] + p
    return np.array(p, complex)


def _residues(z, poles, G, W):
    """Residues and constants of every element for the final poles (weighted least squares): the model's
    real state space (A, B, C, D) and its weighted relative RMS error."""
    nf, p, m = G.shape
    Phi = pf_basis(z, poles)
    n = Phi.shape[1]
    Cm = np.zeros((p, m, n))
    Dm = np.zeros((p, m))
    err2, tot = 0.0, 0.0
    for i in range(p):
        for j in range(m):
            g, w = G[:, i, j], W[:, i, j]
            Ael = np.column_stack([Phi, np.ones(nf)]) * w[:, None]
            M = np.vstack([Ael.real, Ael.imag])
            rhs = np.concatenate([(g * w).real, (g * w).imag])
            x = np.linalg.lstsq(M, rhs, rcond=None)[0]
            Cm[i, j], Dm[i, j] = x[:n], x[n]
            fit = Phi @ x[:n] + x[n]
            err2 += np.sum(np.abs((fit - g) * w) ** 2)
            tot += np.sum(np.abs(g * w) ** 2)
    Ab, bb = pf_real_block(poles)
    A = np.kron(np.eye(m), Ab)
    B = np.kron(np.eye(m), bb[:, None])
    C = np.hstack([Cm[:, j, :] for j in range(m)])
    return A, B, C, Dm, float(np.sqrt(err2 / tot))


def vector_fit(f, G, fs: float, n_poles: int, weight=None, n_iter: int = 15,
               init_poles: np.ndarray | None = None) -> VFResult:
    """Fit a discrete-time rational model with ``n_poles`` common poles to an FRF.

    Parameters
    ----------
    f : array (nf,)
        Frequencies (Hz), 0 < f < fs/2.
    G : array (nf, p, m)
        Frequency response samples.
    fs : float
        Sample rate (Hz) of the data.
    n_poles : int
        Model order (poles shared by all p·m elements).
    weight : array (nf, p, m), optional
        Least-squares weights (default: 1/|G|, a relative fit).

    Returns
    -------
    VFResult

    Examples
    --------
    >>> fs = 1000.0
    >>> f = np.linspace(1, 400, 200)
    >>> z = np.exp(2j * np.pi * f / fs)
    >>> G = (0.3 / (z - 0.8) + 0.1)[:, None, None]
    >>> r = vector_fit(f, G, fs, 1)
    >>> round(float(r.poles[0].real), 6), r.rms_rel_error < 1e-9
    (0.8, True)
    """
    f = np.asarray(f, float)
    G = np.asarray(G, complex)
    if G.ndim == 1:
        G = G[:, None, None]
    nf, p, m = G.shape
    if n_poles < 1 or 2 * n_poles + 2 > nf * 2:
        raise ConfigError(f"{n_poles} poles need more than {n_poles + 1} frequency points (have {nf})",
                          field="--poles")
    W = 1.0 / np.maximum(np.abs(G), 1e-12 * np.abs(G).max()) if weight is None else np.asarray(weight, float)
    W = np.broadcast_to(W, G.shape)
    z = np.exp(2j * np.pi * f / fs)
    poles = _initial_poles(f, fs, n_poles) if init_poles is None else np.asarray(init_poles, complex)
    for _ in range(n_iter):
        Phi = pf_basis(z, poles)  # (nf, n)
        n = Phi.shape[1]
        rows_c = []
        rhs_c = []
        # eliminate each element's residues and constant by QR (fast VF): keep the σ-part equations
        for i in range(p):
            for j in range(m):
                g, w = G[:, i, j], W[:, i, j]
                Ael = np.column_stack([Phi, np.ones(nf)]) * w[:, None]
                Asig = -(Phi * g[:, None]) * w[:, None]
                rhs = np.concatenate([(g * w).real, (g * w).imag])
                M = np.vstack([np.hstack([Ael.real, Asig.real, rhs[:nf, None]]),
                               np.hstack([Ael.imag, Asig.imag, rhs[nf:, None]])])
                R = np.linalg.qr(M, mode="r")  # of [M | rhs]: its last column is Qᵀrhs, Q never formed
                k, e = n + 1, 2 * n + 1
                rows_c.append(R[k:e, k:e])
                rhs_c.append(R[k:e, e])
        c = np.linalg.lstsq(np.vstack(rows_c), np.concatenate(rhs_c), rcond=None)[0]
        A, b = pf_real_block(poles)
        new = np.linalg.eigvals(A - np.outer(b, c))
        poles = _sort_pairs(_stabilise(new))
    A, B, C, Dm, rel = _residues(z, poles, G, W)
    return VFResult(poles, A, B, C, Dm, 1.0 / fs, rel)


def frf_of_ss(A, B, C, D, f, dt: float | None = None) -> np.ndarray:
    """Frequency response (nf, p, m) of a state space: continuous (dt None) at jω, discrete at e^{jωT}."""
    f = np.asarray(f, float)
    s = 2j * np.pi * f if dt is None else np.exp(2j * np.pi * f * dt)
    n = A.shape[0]
    if n == 0:
        return np.broadcast_to(np.asarray(D, complex), (f.size, *np.shape(D))).copy()
    M = s[:, None, None] * np.eye(n) - np.asarray(A)[None]  # batched (nf, n, n) solve
    X = np.linalg.solve(M, np.broadcast_to(np.asarray(B, complex), (f.size, *np.shape(B))))
    return np.einsum("ij,kjl->kil", np.asarray(C), X) + np.asarray(D)[None]


def relative_fit_error(G_model, G_data, weight=None) -> float:
    """Weighted RMS of (model − data), relative to the weighted RMS of the data."""
    W = 1.0 / np.maximum(np.abs(G_data), 1e-300) if weight is None else weight
    return float(np.sqrt(np.sum(np.abs((G_model - G_data) * W) ** 2) / np.sum(np.abs(G_data * W) ** 2)))


def foh_to_continuous(Ad, Bd, Cd, Dd, dt: float):
    """The continuous (A, B, C, D) whose triangle-hold discretisation is (Ad, Bd, Cd, Dd).

    Inverts :func:`apt_design.sim.predict.discretize_foh`: A = logm(Ad)/dt; with
    Γ1 = M1 B, Γ2 = M2 B from the block exponential, Bd = (M1 + (Ad − I) M2) B and
    Dd = D + C M2 B.
    """
    n = Ad.shape[0]
    A = _log_of_poles(Ad) / dt
    # M1 = ∫0^T e^{Aσ} dσ, M2 = (1/T) ∫0^T ∫0^σ e^{Aτ} dτ dσ, from one block exponential
    Mx = np.zeros((3 * n, 3 * n))
    Mx[:n, :n] = A * dt
    Mx[:n, n:2 * n] = np.eye(n) * dt
    Mx[n:2 * n, 2 * n:] = np.eye(n)
    E = scipy.linalg.expm(Mx)
    M1, M2 = E[:n, n:2 * n], E[:n, 2 * n:]
    B = np.linalg.solve(M1 + (Ad - np.eye(n)) @ M2, Bd)
    C = Cd
    D = Dd - C @ M2 @ B
    return A, B, C, D


def _log_of_poles(Ad) -> np.ndarray:
    Lg = scipy.linalg.logm(Ad)
    if np.max(np.abs(Lg.imag), initial=0.0) > 1e-8 * max(1.0, np.max(np.abs(Lg.real), initial=0.0)):
        raise ConfigError("the fitted discrete model has a pole on the negative real axis; no continuous "
                          "equivalent exists (lower the order or raise the sample rate)", field="--poles")
    return Lg.real


def zoh_to_continuous(Ad, Bd, Cd, Dd, dt: float):
    """The continuous (A, B, C, D) whose zero-order-hold discretisation is (Ad, Bd, Cd, Dd).

    A = logm(Ad)/dt and Bd = (∫0^T e^{Aσ} dσ) B; C and D are the discrete ones.

    Examples
    --------
    >>> A, B, C, D = zoh_to_continuous(np.array([[np.exp(-0.1)]]), np.array([[1 - np.exp(-0.1)]]),
    ...                                np.eye(1), np.zeros((1, 1)), 0.1)
    >>> round(float(A[0, 0]), 9), round(float(B[0, 0]), 9)
    (-1.0, 1.0)
    """
    n = Ad.shape[0]
    A = _log_of_poles(Ad) / dt
    Mx = np.zeros((2 * n, 2 * n))
    Mx[:n, :n], Mx[:n, n:] = A * dt, np.eye(n) * dt
    M1 = scipy.linalg.expm(Mx)[:n, n:]
    return A, np.linalg.solve(M1, Bd), Cd, Dd


def hold_to_continuous(Ad, Bd, Cd, Dd, dt: float, intersample: str):
    """The continuous model whose discretisation under the hold (:mod:`apt_design.sim.hold`) is the
    discrete one; for ``bl`` (no exact discrete model) the straight-line one's, a start that the
    output-error fit, simulating on the fine grid, corrects.

    Examples
    --------
    >>> A, B, C, D = hold_to_continuous(np.array([[0.5]]), np.array([[0.5]]), np.eye(1), np.zeros((1, 1)), 1.0, "zoh")
    >>> round(float(A[0, 0]), 6)
    -0.693147
    """
    if intersample == "zoh":
        return zoh_to_continuous(Ad, Bd, Cd, Dd, dt)
    return foh_to_continuous(Ad, Bd, Cd, Dd, dt)
