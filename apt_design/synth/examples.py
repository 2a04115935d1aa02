"""Reference robust-control problems from the literature, for tests and benchmarks."""

from __future__ import annotations

import control
import numpy as np

__all__ = ["distillation_rp_plant", "DISTILLATION_BLOCKS", "random_rp_plant"]

DISTILLATION_BLOCKS = [[1, 1], [1, 1], [2, 2]]
"""Two complex scalar input uncertainties and a 2×2 full performance block."""


def _rp_interconnect(Gs, wI, wP) -> control.StateSpace:
    """[w_Δ, w, u] → [w_I u, w_P e, e] with e = w − G(u + w_Δ): input uncertainty and weighted sensitivity."""
    WI = control.append(wI, wI)
    WP = control.append(wP, wP)
    sysG = control.ss(Gs.A, Gs.B, Gs.C, Gs.D, inputs=["up[0]", "up[1]"], outputs=["g[0]", "g[1]"], name="G")
    sin = control.summing_junction(inputs=["u", "wd"], output="up", dimension=2, name="in")
    err = control.summing_junction(inputs=["w", "-g"], output="e", dimension=2, name="err")
    sWI = control.ss(WI.A, WI.B, WI.C, WI.D, inputs=["u[0]", "u[1]"], outputs=["zd[0]", "zd[1]"], name="WI")
    sWP = control.ss(WP.A, WP.B, WP.C, WP.D, inputs=["e[0]", "e[1]"], outputs=["z[0]", "z[1]"], name="WP")
    P = control.interconnect([sysG, sin, err, sWI, sWP],
                             inplist=["wd[0]", "wd[1]", "w[0]", "w[1]", "u[0]", "u[1]"],
                             outlist=["zd[0]", "zd[1]", "z[0]", "z[1]", "e[0]", "e[1]"])
    return control.ss(P.A, P.B, P.C, P.D)


def random_rp_plant(seed: int) -> control.StateSpace:
    """A seeded robust-performance problem of the distillation problem's structure (blocks
    :data:`DISTILLATION_BLOCKS`), for D-K across a class rather than on one example.

    G: 2×2, 2–5 stable poles over 0.05–20 rad/s (a lightly damped pair in a third of the draws), its DC gain
    of condition number 1–300 (the distillation column's is 142); w_I = (τs + r₀)/((τ/2)s + 1) with r₀ in
    0.05–0.3 and 1/τ at 0.2–5 rad/s; w_P = (s/2 + ω_B)/(s + 10⁻⁴ω_B) with ω_B at 0.1–1 times G's slowest pole.

    Examples
    --------
    >>> random_rp_plant(0).ninputs, random_rp_plant(0).noutputs
    (6, 6)
    """
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    poles = -10 ** rng.uniform(np.log10(0.05), np.log10(20), n)
    A = np.diag(poles)
    if n >= 2 and rng.random() < 1 / 3:
        wn, z = abs(poles[0]), 10 ** rng.uniform(-1.5, -0.5)
        A[:2, :2] = [[0.0, 1.0], [-wn ** 2, -2 * z * wn]]
    B, C = rng.standard_normal((n, 2)), rng.standard_normal((2, n))
    G0 = C @ np.linalg.solve(-A, B)
    U, sv, Vt = np.linalg.svd(G0)
    target = np.array([1.0, 10 ** -rng.uniform(0, np.log10(300))]) * 10 ** rng.uniform(0, 2)
    C = U @ np.diag(target / sv) @ U.T @ C  # DC gain with the drawn singular values, the same directions
    Gs = control.ss(A, B, C, np.zeros((2, 2)))
    tau, r0 = 1 / 10 ** rng.uniform(np.log10(0.2), np.log10(5)), rng.uniform(0.05, 0.3)
    wB = rng.uniform(0.1, 1.0) * np.min(np.abs(np.linalg.eigvals(A)))
    wI = control.ss(control.tf([tau, r0], [tau / 2, 1.0]))
    wP = control.ss(control.tf([0.5, wB], [1.0, 1e-4 * wB]))
    return _rp_interconnect(Gs, wI, wP)


def distillation_rp_plant(A: float = 1e-4) -> control.StateSpace:
    """Skogestad & Postlethwaite, Multivariable Feedback Control (2nd ed.), Sec. 8.12.4: the LV distillation
    column with input uncertainty, robust-performance problem for μ-synthesis.

    G(s) = 1/(75s + 1)·[[87.8, −86.4], [108.2, −109.6]], w_I = (s + 0.2)/(0.5s + 1) on each input,
    w_P = (s/2 + 0.05)/(s + 0.05·A) on each error. Inputs [w_Δ (2), w (2), u (2)], outputs
    [z_Δ = w_I u (2), z = w_P e (2), e (2)] with e = w − G(u + w_Δ). The book reports μ ≈ 1.02
    after three D-K iterations.
    """
    G0 = np.array([[87.8, -86.4], [108.2, -109.6]])
    Gs = control.ss(-np.eye(2) / 75, G0 / 75, np.eye(2), np.zeros((2, 2)))  # 1/(75s+1)·G0 (G0 on the input)
    wI = control.ss(control.tf([1.0, 0.2], [0.5, 1.0]))
    wP = control.ss(control.tf([0.5, 0.05], [1.0, 0.05 * A]))
    return _rp_interconnect(Gs, wI, wP)
