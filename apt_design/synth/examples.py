"""Reference robust-control problems from the literature, for tests and benchmarks."""

from __future__ import annotations

import control
import numpy as np

__all__ = ["distillation_rp_plant", "DISTILLATION_BLOCKS"]

DISTILLATION_BLOCKS = [[1, 1], [1, 1], [2, 2]]
"""Two complex scalar input uncertainties and a 2×2 full performance block."""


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
