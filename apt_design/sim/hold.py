"""How a log's input behaved between its samples (docs/formats.md, logs: ``intersample``).

A log holds samples of a continuous input. What the plant saw between them decides the exact discrete
model of the sampled response, so simulation and identification take it from the log:

- ``zoh``: a DAC holds each sample until the next (a staircase). The default for a log that does not
  say, as in MATLAB's ``iddata``: a rig's input comes from a DAC.
- ``foh``: a straight line from sample to sample (a function generator's ramp; the simulated logs
  of ``apt-sim generate`` by default).
- ``bl``: a smooth, band-limited input sampled through an anti-alias filter. It has no exact
  finite discrete model; the linear part is simulated on a grid :data:`BL_OVERSAMPLE` times finer,
  its input (the hysteresis output) interpolated band-limited there (a windowed-sinc polyphase
  filter) and joined by straight lines.

The hysteresis is rate independent: on a staircase its output is exact at the samples and held
between them, on straight lines exact along them, so the zoh and foh models are exact for the whole
chain u → H → GL. A smooth input reverses only near its samples' turning points, so for ``bl`` H is
evaluated along the samples and its output interpolated (interpolating u instead would add ripples
that H takes for reversals).
"""

from __future__ import annotations

from dataclasses import dataclass, replace
from typing import Sequence

import numpy as np
import scipy.linalg
import scipy.signal

from ..errors import LogError
from ..signals import INTERSAMPLE

__all__ = ["INTERSAMPLE", "DEFAULT_INTERSAMPLE", "BL_OVERSAMPLE", "Discrete", "check_intersample",
           "log_intersample", "common_intersample", "discretize_hold", "fine_grid", "with_intersample"]

DEFAULT_INTERSAMPLE = "zoh"
"""What a log without an ``intersample`` entry is taken to be: a DAC's hold."""
BL_OVERSAMPLE = 4
"""Grid multiple a band-limited input is simulated on (the straight lines' loss there is 0.2 % at fs/10)."""


@dataclass(frozen=True)
class Discrete:
    """A discrete model ``ξ[k+1] = Ad ξ + Bd u``, ``y = Cd ξ + Dd u`` of a continuous one under a hold.

    ``G2`` maps the input into the state (ξ = x − G2·u; zero for ``zoh``), so that rest (x = 0)
    is ξ0 = −G2·u[0]."""

    Ad: np.ndarray
    Bd: np.ndarray
    Cd: np.ndarray
    Dd: np.ndarray
    G2: np.ndarray


def check_intersample(value, *, field: str = "intersample", path=None) -> str:
    """``value`` as one of :data:`INTERSAMPLE`, or a one-line :class:`~apt_design.errors.LogError`.

    Examples
    --------
    >>> check_intersample("ZOH")
    'zoh'
    """
    v = str(value).strip().lower()
    if v not in INTERSAMPLE:
        raise LogError(f"intersample {value!r} is not one of {', '.join(INTERSAMPLE)} (zoh: a DAC's hold, foh: "
                       "straight lines, bl: a smooth band-limited input)", path=path, field=field)
    return v


def log_intersample(log) -> str:
    """The log's ``intersample`` metadata, :data:`DEFAULT_INTERSAMPLE` where it has none.

    Examples
    --------
    >>> from apt_design.io import make_log
    >>> log_intersample(make_log(np.arange(4) * 1e-4, u=np.zeros(4), y=np.zeros(4), meta={"intersample": "foh"}))
    'foh'
    """
    v = log.meta.get("intersample")
    return DEFAULT_INTERSAMPLE if v in (None, "") else check_intersample(v, path=log.path)


def common_intersample(logs: Sequence) -> str:
    """The one intersample behaviour of ``logs``; refused in one line naming the first log that differs.

    Examples
    --------
    >>> from apt_design.io import make_log
    >>> lg = make_log(np.arange(4) * 1e-4, u=np.zeros(4), y=np.zeros(4), meta={})
    >>> common_intersample([lg, lg])
    'zoh'
    """
    kinds = [log_intersample(lg) for lg in logs]
    for lg, k in zip(logs, kinds):
        if k != kinds[0]:
            raise LogError(f"intersample {k} differs from the first log's {kinds[0]}: identify logs of one hold "
                           "together, or state the hold of all of them (--intersample)", path=lg.path,
                           field="intersample")
    return kinds[0] if kinds else DEFAULT_INTERSAMPLE


def with_intersample(logs: Sequence, intersample: str | None) -> list:
    """``logs`` with their metadata stating ``intersample`` (None: as they are).

    Examples
    --------
    >>> from apt_design.io import make_log
    >>> lg = make_log(np.arange(4) * 1e-4, u=np.zeros(4), y=np.zeros(4), meta={})
    >>> log_intersample(with_intersample([lg], "bl")[0])
    'bl'
    """
    if intersample is None:
        return list(logs)
    v = check_intersample(intersample, field="--intersample")
    return [replace(lg, meta={**lg.meta, "intersample": v}) for lg in logs]


def discretize_hold(A, B, C, D, dt: float, intersample: str) -> Discrete:
    """The exact discrete model of (A, B, C, D) advancing ``dt`` under the hold.

    ``zoh`` is the step-invariant model; ``foh`` and ``bl`` the triangle hold (Franklin, Powell &
    Workman, Sec. 6.3.2), exact for inputs that are straight lines over ``dt``: ``bl`` is run on the
    grid of :func:`fine_grid`, so ``dt`` is that grid's step.

    Examples
    --------
    >>> d = discretize_hold([[-1.0]], [[1.0]], [[1.0]], [[0.0]], 0.1, "zoh")
    >>> round(float(d.Bd[0, 0]), 6), float(d.Dd[0, 0])
    (0.095163, 0.0)
    """
    v = check_intersample(intersample)
    A, B, C, D = (np.atleast_2d(np.asarray(x, float)) for x in (A, B, C, D))
    n, m = A.shape[0], B.shape[1]
    if v == "zoh":
        M = np.zeros((n + m, n + m))
        M[:n, :n], M[:n, n:] = A * dt, B * dt
        E = scipy.linalg.expm(M)
        return Discrete(E[:n, :n], E[:n, n:], C, D, np.zeros((n, m)))
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n] = A * dt
    M[:n, n:n + m] = B * dt
    M[n:n + m, n + m:] = np.eye(m)
    E = scipy.linalg.expm(M)
    Phi, G1, G2 = E[:n, :n], E[:n, n:n + m], E[:n, n + m:]
    # x[k+1] = Φ x[k] + Γ1 u[k] + Γ2 (u[k+1]-u[k]); with ξ = x − Γ2 u this is causal
    return Discrete(Phi, G1 + Phi @ G2 - G2, C, D + C @ G2, G2)


def fine_grid(u: np.ndarray, intersample: str, oversample: int = 1) -> tuple[np.ndarray, int]:
    """The input on the grid its discrete model advances on, and that grid's multiple of the log rate.

    ``zoh`` needs no finer grid (its model is exact per sample); ``foh`` joins the samples by straight
    lines ``oversample`` times finer; ``bl`` interpolates band-limited at least :data:`BL_OVERSAMPLE`
    times finer (a Kaiser-windowed sinc, the log's ends extended along their trend, pre-emphasised for the
    straight lines that join the fine samples): give it the linear part's input, the hysteresis output.

    Examples
    --------
    >>> uu, r = fine_grid(np.array([[0.0], [1.0], [2.0]]), "foh", 2)
    >>> r, uu[:, 0].tolist()
    (2, [0.0, 0.5, 1.0, 1.5, 2.0])
    """
    u = np.asarray(u, float)
    v = check_intersample(intersample)
    if v == "zoh":
        return u, 1
    r = max(int(oversample), BL_OVERSAMPLE if v == "bl" else 1)
    if r == 1:
        return u, 1
    n = u.shape[0]
    if v == "foh":
        tt = np.arange((n - 1) * r + 1) / r
        return np.column_stack([np.interp(tt, np.arange(n), u[:, j]) for j in range(u.shape[1])]), r
    h = scipy.signal.firwin(2 * 10 * r + 1, 1.0 / r, window=("kaiser", 8.0))  # passband ripple ~3e-5 to 0.4 fs
    uu = scipy.signal.resample_poly(u, r, 1, axis=0, window=h, padtype="line")
    # the straight lines joining the fine samples lose sinc²(ωh/2) (0.8 % at 0.2 fs with r = 4): this 3-tap
    # pre-emphasis, 1 + (ωh)²/12 + O((ωh)⁴), gives it back to 1e-4 there
    e = np.concatenate([uu[:1], uu, uu[-1:]])
    uu = (7.0 / 6.0) * e[1:-1] - (e[:-2] + e[2:]) / 12.0
    return uu[:(n - 1) * r + 1], r
