"""An input delay, whole and fractional samples, simulated exactly (docs/formats.md, model file: ``input_delay_s``).

A rig's logs show the mirror answering later than its input: the DAC's and the ADC's conversions, a
transport delay. With the delay τ the plant's state is x(t − τ), so the delayed model is the undelayed
simulation read between its samples: with τ = (M + f)·h on a grid of step h (M whole steps, 0 ≤ f < 1),

    x_τ[k] = x((k − M − 1)·h + σ),   σ = (1 − f)·h,

one partial step of length σ from the undelayed state x[k − M − 1] under the input's hold: the staircase's
step-invariant model over σ, or the straight line's triangle hold over σ with the ramp's slope
(Franklin, Powell & Workman, Sec. 6.3.2). Before the log the plant rests (x = 0, no input). Its
derivative in τ is −ẋ(t − τ) = −(A·x_τ + B·v_τ), which the output-error fit uses.
"""

from __future__ import annotations

import numpy as np

from .hold import discretize_hold

__all__ = ["split_delay", "delay_states", "delayed_input", "zoh_delayed"]

WHOLE_TOL = 1e-9
"""A delay within this fraction of a step of a whole number of steps is that whole number."""


def split_delay(steps: float) -> tuple[int, float]:
    """A delay in grid steps as whole steps M and the fraction f (0 ≤ f < 1).

    Examples
    --------
    >>> split_delay(2.25)
    (2, 0.25)
    >>> split_delay(2.9999999999)
    (3, 0.0)
    """
    s = max(float(steps), 0.0)
    M = int(np.floor(s + WHOLE_TOL))
    f = s - M
    return M, (0.0 if f < WHOLE_TOL else float(f))


def _shift(Z: np.ndarray, k: int) -> np.ndarray:
    out = np.zeros_like(Z)
    if k < Z.shape[0]:
        out[k:] = Z[:Z.shape[0] - k]
    return out


def delayed_input(v, steps: float, hold: str) -> np.ndarray:
    """The input the plant sees at the grid's samples, ``steps`` grid steps late (zero before the log).

    Examples
    --------
    >>> delayed_input(np.array([[1.0], [2.0], [3.0]]), 0.5, "foh")[:, 0].tolist()
    [0.0, 1.5, 2.5]
    """
    v = np.asarray(v, float)
    M, f = split_delay(steps)
    if f == 0.0:
        return _shift(v, M)
    between = v[:-1] if hold == "zoh" else f * v[:-1] + (1.0 - f) * v[1:]
    return _shift(np.concatenate([between, v[-1:]]), M + 1)


def delay_states(X, v, A, B, dt: float, hold: str, steps: float) -> tuple[np.ndarray, np.ndarray]:
    """States and input ``steps`` grid steps late, from the undelayed states ``X`` (n, nx) of ẋ = Ax + Bv.

    Parameters
    ----------
    X : array (n, nx)
        Physical states of the undelayed model on the grid, from rest.
    v : array (n, m)
        Its input on the grid.
    A, B : array
        The continuous model.
    dt : float
        The grid's step (s).
    hold : {"zoh", "foh", "bl"}
        The input between grid points: held (``zoh``), or straight lines (``foh``; ``bl``, which runs straight
        lines on its fine grid).
    steps : float
        The delay in grid steps (≥ 0).

    Returns
    -------
    (X_delayed, v_delayed) : arrays (n, nx), (n, m)

    Examples
    --------
    >>> X = np.array([[0.0], [1.0], [2.0]])                      # x' = v, v = 1/dt held
    >>> Xd, vd = delay_states(X, np.full((3, 1), 10.0), [[0.0]], [[1.0]], 0.1, "zoh", 0.5)
    >>> [round(float(x), 12) for x in Xd[:, 0]], vd[:, 0].tolist()
    ([0.0, 0.5, 1.5], [0.0, 10.0, 10.0])
    """
    X, v = np.asarray(X, float), np.asarray(v, float)
    M, f = split_delay(steps)
    if f == 0.0:
        return _shift(X, M), _shift(v, M)
    A, B = np.atleast_2d(np.asarray(A, float)), np.atleast_2d(np.asarray(B, float))
    sigma = (1.0 - f) * dt
    zero_c, zero_d = np.zeros((1, A.shape[0])), np.zeros((1, B.shape[1]))
    if hold == "zoh":
        d = discretize_hold(A, B, zero_c, zero_d, sigma, "zoh")
        Xs = X[:-1] @ d.Ad.T + v[:-1] @ d.Bd.T
    else:
        d = discretize_hold(A, B, zero_c, zero_d, sigma, "foh")
        G1 = d.Bd - d.Ad @ d.G2 + d.G2  # the held part's response; G2 the ramp's over σ
        Xs = X[:-1] @ d.Ad.T + v[:-1] @ G1.T + (v[1:] - v[:-1]) @ ((sigma / dt) * d.G2).T
    Xs = np.concatenate([Xs, X[-1:]])  # the last row is never read: shifted past the end
    return _shift(Xs, M + 1), delayed_input(v, steps, hold)


def zoh_delayed(A, B, C, D, dt: float, delay: float) -> tuple:
    """The exact discrete model of (A, B, C, D) under a DAC's hold with an input delay of ``delay`` seconds,
    as one state space (the delayed inputs as extra states): for a loop run sample by sample.

    With the delay (M + f)·dt, the sample k − M − 1 drives the plant for f·dt and the sample k − M for the
    rest of the step; the last M + 1 inputs are the extra states (single input).

    Examples
    --------
    >>> Ad, Bd, Cd, Dd = zoh_delayed([[0.0]], [[1.0]], [[1.0]], [[0.0]], 0.1, 0.15)   # x' = v, 1.5 steps late
    >>> Ad.shape, [round(float(x), 12) for x in Ad[0]]
    ((3, 3), [1.0, 0.05, 0.05])
    """
    A, B, C, D = (np.atleast_2d(np.asarray(x, float)) for x in (A, B, C, D))
    n = A.shape[0]
    M, f = split_delay(delay / dt)
    full = discretize_hold(A, B, C, D, dt, "zoh")
    if M == 0 and f == 0.0:
        return full.Ad, full.Bd, C, D
    q = M + (1 if f > 0.0 else 0)  # buffered inputs: z_i = v[k - i], i = 1..q
    Ad = np.zeros((n + q, n + q))
    Bd = np.zeros((n + q, 1))
    Ad[:n, :n] = full.Ad
    if f > 0.0:
        late = discretize_hold(A, B, C, D, (1.0 - f) * dt, "zoh")  # the step's last (1 − f)·dt: sample k − M
        early = discretize_hold(A, B, C, D, f * dt, "zoh")        # its first f·dt: sample k − M − 1
        taps = {M: late.Bd[:, 0], M + 1: late.Ad @ early.Bd[:, 0]}
    else:
        taps = {M: full.Bd[:, 0]}
    for lag, g in taps.items():  # lag 0 is the input itself
        if lag == 0:
            Bd[:n, 0] += g
        else:
            Ad[:n, n + lag - 1] += g
    Bd[n, 0] = 1.0
    for i in range(1, q):
        Ad[n + i, n + i - 1] = 1.0
    Cd = np.zeros((1, n + q))
    Cd[0, :n] = C[0]
    Cd[0, n + q - 1] = D[0, 0]  # the input the plant sees at the sample: v[k − q]
    return Ad, Bd, Cd, np.zeros((1, 1))
