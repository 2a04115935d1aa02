"""The composite FSM law as one discrete step, u = law(r, y), and its closed loop on the nonlinear FSM.

One sample of :class:`CompositeLaw`, in this order (the C export runs the same arithmetic):

1. **Reference shaping and step detection.** The commanded reference r is rate limited
   (``rate``, µrad/s) into r_s. A sample where r moves faster than ``step_rate`` or the limiter
   acts is a *step*: the law then holds the blend (4.) for ``hold`` samples.
2. **Feedforward filter** F (unit DC gain): w = F r_s, the angle the feedforward asks for, and the
   hysteresis output it needs, w_v = w / k_dc, limited to ±``w_max``.
3. **Reference model** M = z⁻¹·GL_zoh: p = M w_v, what the model says the feedforward alone does.
4. **Blend**: the feedback's reference is p + z, z following r_s − p through a first-order lag
   (``blend`` per sample) except while a step is held. During a step the feedback sees only
   what the feedforward could not do; between steps z restores the reference's low-frequency
   accuracy (p lags r_s by the plant's delay).
5. **Feedback** K on e = p + z − y, then by ``structure``:
   ``series``: u = H⁻¹(w_v + gain·v_K), the inverse linearises the actuator so that K sees
   gain·GL, the plant it was designed on; ``two-dof``/``additive``: u = H⁻¹(w_v) + v_K
   (``additive`` has no reference model: F = 1, no shaping, e = r − y, today's paper composite).
6. **Limits**: u is clipped to [u_min, u_max]; while clipped, K's state is frozen (anti-windup),
   the Bouc-Wen inverse's state follows the applied voltage and the reference model is fed the
   hysteresis output that voltage achieved, so that the feedback is not asked for the impossible.

H⁻¹ is the identified Bouc-Wen's exact inverse (``inverse = "bouc-wen"``,
:func:`apt_design.laws.bouc_wen.bw_inverse_step`) or the LS-SVM (``"lssvm"``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..signals import INVERSES, STRUCTURES
from ..errors import ConfigError
from ..laws.bouc_wen import bw_inverse_step, bw_law_step
from ..laws.jit import njit
from ..models.fsm import FSMModel
from .closed_loop import ClosedLoopRun, plant_kernel_arrays
from ..laws.path_memory import lssvm_step
from .kernels import fsm_plant_output, ss_next

__all__ = ["CompositeLaw", "STRUCTURES", "INVERSES", "simulate_composite", "law_replay", "law_arrays",
           "is_delay_line"]

_P = {"structure": 0, "inverse": 1, "k_dc": 2, "gain": 3, "lim": 4, "step_lim": 5, "hold": 6, "blend": 7,
      "u_min": 8, "u_max": 9, "w_max": 10, "d": 11, "alpha": 12, "beta": 13, "gamma": 14, "has_m": 15,
      "b": 16, "inv_s2": 17, "nh": 18, "delta": 19, "rev": 20, "time_mode": 21, "lag": 22, "f_shift": 23, "n": 24}
_NSTATE = 6  # r_prev, r_s, hold count, z, Bouc-Wen h of the inverse, last applied u


@dataclass(frozen=True)
class CompositeLaw:
    """A composite FSM law at ``fs``: the matrices and limits of the module's steps 1–6.

    ``K``, ``F``, ``M`` are discrete SISO systems ``(A, B (n,), C (n,), D)``; ``M`` is ``None`` for
    the additive structure. ``bouc_wen`` is (d, α, β, γ) or (d, α, β, γ, n) of the inverse; ``lssvm`` an
    :class:`apt_design.lssvm.inverse.InverseHysteresis`.
    """

    structure: str
    inverse: str
    fs: float
    K: tuple
    F: tuple
    M: tuple | None
    k_dc: float
    gain: float
    rate: float
    step_rate: float
    hold: int
    blend: float
    u_min: float
    u_max: float
    w_max: float
    bouc_wen: tuple | None = None
    lssvm: object | None = None
    info: dict = field(default_factory=dict)

    def __post_init__(self):
        if self.structure not in STRUCTURES:
            raise ConfigError(f"structure '{self.structure}' is not one of {', '.join(STRUCTURES)}", field="structure")
        if self.inverse not in INVERSES:
            raise ConfigError(f"inverse '{self.inverse}' is not one of {', '.join(INVERSES)}", field="inverse")
        if self.inverse == "bouc-wen" and self.bouc_wen is None:
            raise ConfigError("the Bouc-Wen inverse needs the model's Bouc-Wen parameters", field="inverse")
        if self.inverse == "lssvm" and self.lssvm is None:
            raise ConfigError("the LS-SVM inverse needs a trained inverse (a feedforward artefact)", field="inverse")
        if self.structure != "additive" and self.M is None:
            raise ConfigError(f"the {self.structure} structure needs a reference model", field="structure")
        if not self.u_min < self.u_max:
            raise ConfigError(f"voltage limits [{self.u_min}, {self.u_max}] are not ordered", field="u_limit")

    @property
    def dt(self) -> float:
        return 1.0 / self.fs


def _siso(sys) -> tuple:
    A, B, C, D = sys
    n = np.ravel(B).size
    A = np.ascontiguousarray(np.asarray(A, float).reshape(n, n))
    return (A, np.ascontiguousarray(np.ravel(B), dtype=float), np.ascontiguousarray(np.ravel(C), dtype=float),
            float(np.ravel(D)[0]))


def is_delay_line(sys) -> bool:
    """Whether the SISO ``(A, B, C, D)`` is a delay line (A the shift, B the first unit vector): an FIR whose
    state update is a shift, computed as one (n moves instead of n² products, the same numbers)."""
    A, B = np.asarray(sys[0], float), np.ravel(sys[1])
    n = B.size
    return n > 0 and A.shape == (n, n) and np.array_equal(A, np.eye(n, k=-1)) and np.array_equal(B, np.eye(n)[0])


def law_arrays(law: CompositeLaw) -> tuple:
    """The law as the kernel's arguments: (par, K…, F…, M…, LS-SVM arrays)."""
    par = np.zeros(len(_P))
    par[_P["structure"]] = STRUCTURES.index(law.structure)
    par[_P["inverse"]] = INVERSES.index(law.inverse)
    T = law.dt
    for k, v in (("k_dc", law.k_dc), ("gain", law.gain), ("lim", law.rate * T), ("step_lim", law.step_rate * T),
                 ("hold", law.hold), ("blend", law.blend), ("u_min", law.u_min), ("u_max", law.u_max),
                 ("w_max", law.w_max), ("has_m", 0.0 if law.M is None else 1.0),
                 ("f_shift", 1.0 if is_delay_line(law.F) else 0.0)):
        par[_P[k]] = v
    if law.bouc_wen is not None:
        par[[_P["d"], _P["alpha"], _P["beta"], _P["gamma"], _P["n"]]] = (tuple(law.bouc_wen) + (1.0,))[:5]
    M = law.M if law.M is not None else (np.zeros((0, 0)), np.zeros(0), np.zeros(0), 0.0)
    if law.lssvm is not None:
        inv = law.lssvm
        m = inv.model
        for k, v in (("b", m.b), ("inv_s2", 1.0 / m.sigma ** 2), ("nh", inv.nh), ("delta", inv.delta),
                     ("rev", inv.rev), ("time_mode", 1.0 if inv.mode == "time" else 0.0), ("lag", inv.lag)):
            par[_P[k]] = v
        ls = (np.ascontiguousarray(m.X_support, dtype=float), np.ascontiguousarray(m.alpha, dtype=float),
              np.ascontiguousarray(inv.mean, dtype=float), np.ascontiguousarray(inv.std, dtype=float))
    else:
        par[_P["nh"]] = 1
        ls = (np.zeros((0, 3)), np.zeros(0), np.zeros(3), np.ones(3))
    return (par, *_siso(law.K), *_siso(law.F), *_siso(M), *ls)


@njit(cache=True)
def _ss_y(C, D, x, u):
    """y = D u + C x."""
    y = D * u
    for i in range(x.size):
        y += C[i] * x[i]
    return y


@njit(cache=True)
def _ss_x(A, B, x, u):
    """x ← A x + B u (in place)."""
    if x.size:
        xn = np.empty(x.size)
        ss_next(A, B, x, u, xn)
        x[:] = xn


@njit(cache=True)
def _law_step(r, y, par, Ak, Bk, Ck, Dk, Af, Bf, Cf, Df, Am, Bm, Cm, Dm, Xs, al, mean, std,
              st, xk, xf, xm, hs, us, mem, xb):
    """One sample of the law (module steps 1–6); ``st`` = r_prev, r_s, hold count, z, h_inv, u_last."""
    lim, step_lim = par[4], par[5]
    jump = abs(r - st[0]) > step_lim
    st[0] = r
    dr = r - st[1]
    if dr > lim:
        dr, jump = lim, True
    elif dr < -lim:
        dr, jump = -lim, True
    rs = st[1] + dr
    st[1] = rs
    if jump:
        st[2] = par[6]
    w = _ss_y(Cf, Df, xf, rs)
    if par[23] != 0.0:  # F is a delay line
        for i in range(xf.size - 1, 0, -1):
            xf[i] = xf[i - 1]
        xf[0] = rs
    else:
        _ss_x(Af, Bf, xf, rs)
    wv = min(max(w / par[2], -par[10]), par[10])
    has_m = par[15] != 0.0
    if has_m:
        p = _ss_y(Cm, Dm, xm, wv)
        if st[2] > 0:
            st[2] -= 1
        else:
            st[3] += par[7] * (rs - p - st[3])
        ref = p + st[3]
    else:
        ref = rs
    e = ref - y
    vk = _ss_y(Ck, Dk, xk, e)
    series = par[0] == 0.0
    target = wv + par[3] * vk if series else wv
    if par[1] == 0.0:
        u = bw_inverse_step(st[4], st[5], target, par[11], par[12], par[13], par[14], par[24])
    else:
        u = lssvm_step(target, hs, us, mem, xb, Xs, al, par[16], par[17], mean, std, int(par[18]), par[19],
                       par[20], par[21] != 0.0, int(par[22]))
    if not series:
        u += vk
    ua = min(max(u, par[8]), par[9])
    if par[1] == 0.0:
        st[4] = bw_law_step(st[4], st[5], ua, par[12], par[13], par[14], par[24])
    w_done = wv
    if ua == u:  # anti-windup: K integrates only while the voltage is within its limits
        _ss_x(Ak, Bk, xk, e)
    else:  # clamped: the feedback loses its share first, the reference model gets what the feedforward got
        if series and par[1] == 0.0:
            v_got = par[11] * ua + st[4]
        elif series:
            v_got = target - par[3] * (u - ua)
        else:
            v_got = wv - par[3] * max(0.0, (u - vk - ua) if u > ua else (ua - (u - vk)))
        w_done = min(wv, v_got) if u > ua else max(wv, v_got)
    if has_m:
        _ss_x(Am, Bm, xm, w_done)
    st[5] = ua
    return ua, rs, ref


@njit(cache=True)
def _law_states(par, nk, nf, nm):
    nh = int(par[18])
    return (np.zeros(_NSTATE), np.zeros(nk), np.zeros(nf), np.zeros(nm), np.zeros(nh), np.zeros(nh), np.zeros(4),
            np.zeros(1 + 2 * nh))


@njit(cache=True)
def _replay(r, y, par, Ak, Bk, Ck, Dk, Af, Bf, Cf, Df, Am, Bm, Cm, Dm, Xs, al, mean, std):
    st, xk, xf, xm, hs, us, mem, xb = _law_states(par, Ak.shape[0], Af.shape[0], Am.shape[0])
    n = r.size
    u = np.empty(n)
    for k in range(n):
        u[k], _, _ = _law_step(r[k], y[k], par, Ak, Bk, Ck, Dk, Af, Bf, Cf, Df, Am, Bm, Cm, Dm, Xs, al, mean, std,
                               st, xk, xf, xm, hs, us, mem, xb)
    return u


@njit(cache=True)
def _loop(A, B, C, D, bw, r, par, Ak, Bk, Ck, Dk, Af, Bf, Cf, Df, Am, Bm, Cm, Dm, Xs, al, mean, std):
    """The law around the ZOH plant with Bouc-Wen (any n) at its input, one sample of computation delay."""
    st, xk, xf, xm, hs, us, mem, xb = _law_states(par, Ak.shape[0], Af.shape[0], Am.shape[0])
    n, nx = r.size, A.shape[0]
    x = np.zeros(nx)
    y = np.empty(n)
    u = np.empty(n)
    rs = np.empty(n)
    ref = np.empty(n)
    xn = np.zeros(nx)
    h = 0.0
    u_prev = 0.0
    u_apply = 0.0
    for k in range(n):
        yk, v, h = fsm_plant_output(C, D, bw, x, h, u_prev, u_apply)
        u_prev = u_apply
        y[k] = yk
        un, rs[k], ref[k] = _law_step(r[k], yk, par, Ak, Bk, Ck, Dk, Af, Bf, Cf, Df, Am, Bm, Cm, Dm, Xs, al, mean,
                                      std, st, xk, xf, xm, hs, us, mem, xb)
        ss_next(A, B, x, v, xn)
        x, xn = xn, x
        u[k] = u_apply
        u_apply = un
    return y, u, rs, ref


def law_replay(law: CompositeLaw, r, y) -> np.ndarray:
    """The law's voltages for the recorded references ``r`` and measurements ``y`` (from rest).

    What a firmware implementation must reproduce sample by sample (the C export's test).
    """
    r = np.ascontiguousarray(np.asarray(r, float).ravel())
    y = np.ascontiguousarray(np.asarray(y, float).ravel())
    if r.shape != y.shape:
        raise ConfigError(f"r has {r.size} samples, y {y.size}", field="y")
    return _replay(r, y, *law_arrays(law))


def simulate_composite(plant: FSMModel, law: CompositeLaw, t, r) -> ClosedLoopRun:
    """The law around ``plant`` (GL by ZOH, Bouc-Wen of any n or none) on the commanded reference ``r``.

    Errors of the returned run are against the commanded reference; ``ref`` is the feedback's
    reference and ``shaped`` the rate-limited one.

    Examples
    --------
    See :func:`apt_design.synth.composite.design_composite`.
    """
    t = np.asarray(t, float)
    r = np.ascontiguousarray(np.asarray(r, float).ravel())
    A, B, C, D, bwa = plant_kernel_arrays(plant, law.dt)
    y, u, rs, ref = _loop(A, B, C, D, bwa, r, *law_arrays(law))
    if not (np.all(np.isfinite(y)) and np.all(np.isfinite(u))):
        raise ConfigError("the composite loop diverged (non-finite output)", field="structure")
    return ClosedLoopRun(t, r, y, u, ref=ref, shaped=rs)

