"""The bilinear (Tustin) map between discrete- and continuous-time state spaces, norm-preserving.

z = (1 + s/α)/(1 − s/α) with α = 2/T maps the unit circle onto the imaginary axis one-to-one, so
the H∞ norm, stability and every LFT are preserved exactly: a discrete H∞ problem is solved as
its continuous image and the controller mapped back. The symmetric √(2α) split of B and C keeps
the two realizations equally scaled.
"""

from __future__ import annotations

import control
import numpy as np

from ..errors import ConfigError

__all__ = ["to_continuous", "to_discrete"]


def to_continuous(sys) -> control.StateSpace:
    """Continuous image of a discrete-time system under s = α(z − 1)/(z + 1), α = 2/dt.

    Examples
    --------
    >>> Gd = control.c2d(control.ss(control.tf([1.0], [1.0, 1.0])), 0.1, "tustin")
    >>> round(float(np.real(complex(to_continuous(Gd)(0.0)))), 9)
    1.0
    """
    sys = control.ss(sys)
    dt = float(sys.dt) if sys.dt not in (None, True) else 1.0
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    if not n:
        return control.ss([], [], [], D)
    alpha = 2.0 / dt
    IA = np.eye(n) + A
    if np.linalg.cond(IA) > 1e12:
        raise ConfigError("the discrete-time system has a pole at z = -1 (the Nyquist frequency); "
                          "the bilinear map to continuous time is undefined there", field="dt")
    Ac = alpha * np.linalg.solve(IA, A - np.eye(n))
    Bc = np.sqrt(2 * alpha) * np.linalg.solve(IA, B)
    Cc = np.sqrt(2 * alpha) * np.linalg.solve(IA.T, C.T).T
    Dc = D - C @ np.linalg.solve(IA, B)
    return control.ss(Ac, Bc, Cc, Dc)


def to_discrete(sys, dt: float) -> control.StateSpace:
    """Discrete image (sampling time ``dt``) of a continuous system: the inverse of :func:`to_continuous`.

    Examples
    --------
    >>> G = control.ss(control.tf([1.0], [1.0, 1.0]))
    >>> Gd = to_discrete(G, 0.1)
    >>> bool(np.allclose(to_continuous(Gd).A, G.A))
    True
    """
    sys = control.ss(sys)
    A, B, C, D = (np.asarray(x, float) for x in (sys.A, sys.B, sys.C, sys.D))
    n = A.shape[0]
    if not n:
        return control.ss([], [], [], D, dt)
    alpha = 2.0 / dt
    IA = alpha * np.eye(n) - A
    Ad = np.linalg.solve(IA, alpha * np.eye(n) + A)
    Bd = np.sqrt(2 * alpha) * np.linalg.solve(IA, B)
    Cd = np.sqrt(2 * alpha) * np.linalg.solve(IA.T, C.T).T
    Dd = D + C @ np.linalg.solve(IA, B)
    return control.ss(Ad, Bd, Cd, Dd, dt)
