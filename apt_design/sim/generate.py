"""Synthetic rig logs (``apt-sim generate``): rehearse a campaign before the rig.

The "true" plant is simulated at an internal rate well above the log's
(``oversample``), then sampled, and Gaussian sensor noise is added with a
seeded generator, so a log is reproducible from its metadata.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ..paper import RIG_FS_HZ
from .. import __version__
from ..errors import ConfigError, check_option
from ..io.limits import MAX_SAMPLES, MAX_SEED, check_rate, check_samples
from ..io.logs import Log, make_log
from ..signals import GIMBAL_EXCITATIONS, VELOCITY_LEVELS
from ..models.fsm import MAX_DELAY_S, FSMModel
from ..models.gimbal import GimbalParams, GimbalPlant
from .excitation import excitation
from .hold import BL_OVERSAMPLE, check_intersample
from .predict import predict

__all__ = ["generate_fsm_log", "generate_gimbal_log", "GIMBAL_EXCITATIONS", "VELOCITY_LEVELS", "DRIFT_HZ", "MAX_DELAY_GRID"]

MAX_DELAY_GRID = 64
"""Finest grid multiple a generated delay is simulated on: delays are multiples of 1/64 of a step."""
DRIFT_HZ = 0.05
"""Frequency of the generated sensor drift: slower than any excitation, a tenth of a cycle in a 2-s log."""
MAX_PREROLL_S = 2.0
"""Longest time a plant with an input offset is settled on it before its log starts."""



def _time(duration: float, fs: float, force: bool = False) -> np.ndarray:
    check_option(duration, "--duration", minimum=0)
    check_rate(fs)
    n = check_samples(duration * fs, field="--duration", force=force)
    if n < 16:
        raise ConfigError(f"{n} samples is too short (duration {duration:g} s at {fs:g} Hz)", field="duration")
    return np.arange(n) / fs


def _check_excitation(fs: float, **o) -> None:
    """The excitation's options: finite, frequencies inside (0, fs/2), counts that are counts."""
    check_rate(fs)
    check_option(o.pop("amplitude"), "--amplitude")
    if "noise" in o:
        check_option(o.pop("noise"), "--noise", minimum=0, exclusive=False)
    check_option(o.pop("seed"), "--seed", minimum=0, exclusive=False, integer=True, maximum=MAX_SEED)
    for k in ("freq", "f1"):
        if o.get(k) is not None:
            check_option(o[k], f"--{k}", minimum=0, maximum=fs / 2)
    if o.get("f0") is not None:
        check_option(o["f0"], "--f0", minimum=0, exclusive=False, maximum=fs / 2)
        if o.get("f1") is not None and o["f0"] >= o["f1"]:
            raise ConfigError(f"the band {o['f0']:g}-{o['f1']:g} Hz is empty: f0 must be below f1", field="--f0")
    if o.get("periods") is not None:
        check_option(o["periods"], "--periods", minimum=1, exclusive=False, integer=True, maximum=MAX_SAMPLES)


def _delay_grid(steps: float) -> int:
    """The smallest multiple R ≤ :data:`MAX_DELAY_GRID` of a grid that makes ``steps`` of it whole in R·steps."""
    for R in range(1, MAX_DELAY_GRID + 1):
        if abs(steps * R - round(steps * R)) < 1e-6:
            return R
    raise ConfigError(f"a delay of {steps:.6g} simulation steps is not a multiple of 1/{MAX_DELAY_GRID} of one: "
                      "round it", field="--delay")


def _true_response(model: FSMModel, t, fs: float, hold: str, oversample: int, delay: float, exc) -> tuple:
    """The logged input and the true output: the plant driven on a grid fine enough to make ``delay`` whole
    steps (the response shifted there, the plant at rest before), both sampled at ``t``."""
    # a smooth input: the plant driven on a grid 4·oversample finer (straight lines there lose < 1e-4 to fs/5)
    r0 = 4 * max(int(oversample), BL_OVERSAMPLE) if hold == "bl" else 1
    r = r0 * _delay_grid(delay * fs * r0)
    tt = np.arange(t.size * r) / (r * fs)
    plant = replace(model, delay=0.0) if model.delay else model
    u = np.column_stack([exc(tt if hold == "bl" else t, j) for j in range(model.ninputs)])
    if hold == "bl":  # the smooth input drives the plant on the fine grid; both are sampled
        y, u = predict(plant, tt, u, intersample="foh").y, u[::r]
    elif r == 1:
        y = predict(plant, t, u, oversample=oversample, intersample=hold).y  # a staircase needs no finer grid
    elif hold == "zoh":
        y = predict(plant, tt, np.repeat(u, r, axis=0), intersample="zoh").y
    else:
        uf = np.column_stack([np.interp(tt, t, u[:, j]) for j in range(u.shape[1])])
        y = predict(plant, tt, uf, oversample=max(1, -(-int(oversample) // r)), intersample="foh").y
    k = int(round(delay * fs * r))
    if k:
        y = np.concatenate([np.zeros((min(k, y.shape[0]), y.shape[1])), y[:max(y.shape[0] - k, 0)]])
    return u, y[::r] if r > 1 else y


def _offset_response(model: FSMModel, t, fs: float, hold: str, oversample: int, delay: float, exc,
                     offset_u: float) -> tuple:
    """:func:`_true_response` with the plant driven by the input plus ``offset_u`` (V) and settled on it first (a
    pre-roll of ten of its slowest time constants, at most :data:`MAX_PREROLL_S`); the logged input without it.
    A log whose input starts away from 0 starts with a jump from the offset, which the hysteresis remembers."""
    p = np.linalg.eigvals(np.asarray(model.linear.A, float)) if model.linear.nstates else np.zeros(0)
    slowest = float(np.min(-p.real)) if p.size else np.inf
    n0 = int(np.ceil(min(MAX_PREROLL_S, 10.0 / slowest) * fs)) if np.isfinite(slowest) and slowest > 0 else 0
    t0 = n0 / fs
    longer = np.arange(t.size + n0) / fs

    def driven(tt, j):  # the excitation evaluated on the log's own times only (a random one's draws alike)
        out, k = np.zeros(tt.shape), np.arange(tt.size) >= tt.size - round(t.size * tt.size / longer.size)
        out[k] = exc(tt[k] - t0, j)
        return out + offset_u

    u, y = _true_response(model, longer, fs, hold, oversample, delay, driven)
    return u[n0:] - offset_u, y[n0:]


def generate_fsm_log(model: FSMModel, kind: str, *, duration: float = 2.0, fs: float = RIG_FS_HZ,
                     amplitude: float = 1.0, noise: float = 0.0, seed: int = 0, oversample: int = 8,
                     force: bool = False, intersample: str = "foh", offset_y: float = 0.0, drift_y: float = 0.0,
                     delay: float = 0.0, offset_u: float = 0.0, **exc_kwargs) -> Log:
    """A synthetic FSM log: the excitation on every input, the model's output plus noise.

    MIMO models get independent excitations per input (seeds ``seed + j``).

    Parameters
    ----------
    model : FSMModel
        The true plant.
    kind : str
        Excitation (see :func:`apt_design.sim.excitation.excitation`).
    duration, fs : float
        Record length (s) and sample rate (Hz).
    amplitude : float
        Input amplitude (V).
    noise : float
        Standard deviation of the output sensor noise (µrad).
    seed : int
        Seed of the excitation and the noise.
    oversample : int
        Internal rate multiple of the true plant's simulation.
    force : bool
        Go past :data:`apt_design.io.limits.MAX_SAMPLES` samples.
    intersample : {"foh", "zoh", "bl"}
        How the input moves between the log's samples (:mod:`apt_design.sim.hold`), stated in the
        log's metadata: straight lines (a function generator's ramp, the default), a DAC's staircase
        (simulated exactly), or smooth (the excitation itself evaluated 4·``oversample`` times finer,
        the plant driven by it there, both sampled).
    offset_y, drift_y : float
        A sensor offset (µrad) and the amplitude of a slow drift (µrad, a 0.05 Hz sine of seeded phase)
        added to every output.
    delay : float
        An input-to-output latency (s) on top of the model's own (``model.delay``), simulated by running
        the plant on a grid that makes it whole steps (it must be a multiple of 1/:data:`MAX_DELAY_GRID`
        of that grid's step): a DAC's and an ADC's conversion.
    offset_u : float
        A DAC's or amplifier's input offset (V): the mirror is driven by the input plus it, settled on it before
        the log starts, and the log records the input without it.

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> log = generate_fsm_log(paper_sim_fsm(), "sine", duration=0.1, amplitude=5, freq=10)
    >>> log.u.shape, log.meta["excitation"]
    ((1000, 1), 'sine')
    """
    _check_excitation(fs, amplitude=amplitude, noise=noise, seed=seed, **exc_kwargs)
    hold = check_intersample(intersample, field="--intersample")
    check_option(delay, "--delay", minimum=0, exclusive=False, maximum=MAX_DELAY_S)
    for value, field in ((offset_u, "--offset-u"), (offset_y, "--offset-y"), (drift_y, "--drift-y")):
        check_option(value, field)
    t = _time(duration, fs, force)

    def exc(tt, j):
        return excitation(kind, tt, amplitude, seed=seed + j, **exc_kwargs)

    if offset_u:
        u, y = _offset_response(model, t, fs, hold, oversample, model.delay + delay, exc, offset_u)
    else:
        u, y = _true_response(model, t, fs, hold, oversample, model.delay + delay, exc)
    rng = np.random.default_rng(seed + 10_000)
    y = y + noise * rng.standard_normal(y.shape)
    if offset_y or drift_y:
        y = y + offset_y + drift_y * np.sin(2 * np.pi * DRIFT_HZ * t + rng.uniform(0, 2 * np.pi))[:, None]
    meta = {"device": "fsm", "fs": fs, "excitation": kind, "amplitude_V": amplitude, "noise_urad": noise,
            "seed": seed, "intersample": hold, "generator": f"apt-design {__version__}", **{k: v for k, v in exc_kwargs.items()}}
    meta.update({f"truth_{k}": v for k, v in model.provenance.items() if isinstance(v, (str, int, float))})
    if model.delay + delay:
        meta["truth_delay_s"] = model.delay + delay
    if offset_y or drift_y:
        meta.update({"offset_urad": offset_y, "drift_urad": drift_y, "drift_hz": DRIFT_HZ})
    if offset_u:
        meta["input_offset_V"] = offset_u
    return make_log(t, u=u if model.ninputs > 1 else u[:, 0], y=y if model.noutputs > 1 else y[:, 0],
                    meta=meta, units={"t": "s", "u": "V", "y": "urad"})


def _velocity_profile(t: np.ndarray, levels) -> np.ndarray:
    """Constant-velocity runs: each level in both directions, held equally long, rest between."""
    seq = []
    for w in levels:
        seq += [w, 0.0, -w, 0.0]
    idx = np.minimum((t / (t[-1] + t[1]) * len(seq)).astype(int), len(seq) - 1)
    return np.asarray(seq)[idx]


def generate_gimbal_log(params: GimbalParams, kind: str, *, axis: str = "az", duration: float = 4.0,
                        fs: float = RIG_FS_HZ, amplitude: float = 2.0, noise_i: float = 1e-3,
                        noise_omega: float = 1e-4, noise_theta: float = 8e-6, seed: int = 0,
                        levels=VELOCITY_LEVELS, vel_kp: float | None = None, vel_ki: float | None = None,
                        force: bool = False, **exc_kwargs) -> Log:
    """A synthetic gimbal log on one axis (the other held at rest).

    ``kind`` is ``step`` (voltage steps +A, 0, −A, 0 for the motor's R, L, kt, ke
    and the inertia), ``velocity`` (constant-velocity runs at ``levels`` rad/s in
    both directions under a velocity PI, for the friction curve), or any open-loop
    voltage excitation. Columns: ``t``, ``u`` (V), ``i`` (A), ``omega`` (rad/s),
    ``theta`` (rad); ``velocity`` logs add ``omega_ref``.

    Examples
    --------
    >>> from apt_design.models import PAPER_GIMBAL
    >>> log = generate_gimbal_log(PAPER_GIMBAL, "step", duration=0.2, axis="el")
    >>> sorted(log.columns)
    ['i', 'omega', 't', 'theta', 'u']
    """
    if axis not in ("az", "el"):
        raise ConfigError(f"axis '{axis}' is not 'az' or 'el'", field="axis")
    if kind not in GIMBAL_EXCITATIONS:
        raise ConfigError(f"unknown gimbal excitation '{kind}' (choose from {', '.join(GIMBAL_EXCITATIONS)})",
                          field="excitation")
    _check_excitation(fs, amplitude=amplitude, seed=seed, **exc_kwargs)
    t = _time(duration, fs, force)
    dt = 1.0 / fs
    j = 0 if axis == "az" else 1
    plant = GimbalPlant(params, substeps=8)
    x = plant.initial_state()
    n = t.size
    X = np.empty((n, 8))
    U = np.zeros(n)
    extra = {}
    if kind == "velocity":
        J = params.J_az(0.0) if j == 0 else params.IEx
        vel_kp = 850.0 * J if vel_kp is None else vel_kp  # about a 40 rad/s velocity loop on either axis
        vel_ki = 100.0 * vel_kp if vel_ki is None else vel_ki  # integral strong enough to break away quickly
        wref = _velocity_profile(t, levels)
        integ = 0.0
        for k in range(n):
            X[k] = x
            e = wref[k] - x[1 + 4 * j]
            U[k] = vel_kp * e + vel_ki * integ
            integ += e * dt
            uu = (U[k], 0.0) if j == 0 else (0.0, U[k])
            x = plant.step(x, uu, dt)
        extra["omega_ref"] = wref
    else:
        if kind == "step":
            seq = np.array([0.0, 1.0, 0.0, -1.0, 0.0])
            idx = np.minimum((t / (t[-1] + dt) * seq.size).astype(int), seq.size - 1)
            U = amplitude * seq[idx]
        else:
            U = excitation(kind, t, amplitude, seed=seed, **exc_kwargs)
        uu = np.zeros((n, 2))
        uu[:, j] = U
        X = plant.simulate(t, uu)
    rng = np.random.default_rng(seed + 10_000)
    cols = {"i": X[:, 4 * j] + noise_i * rng.standard_normal(n),
            "omega": X[:, 4 * j + 1] + noise_omega * rng.standard_normal(n),
            "theta": X[:, 4 * j + 2] + noise_theta * rng.standard_normal(n)}
    cols.update(extra)
    meta = {"device": "gimbal", "axis": axis, "fs": fs, "excitation": kind, "amplitude_V": amplitude,
            "seed": seed, "generator": f"apt-design {__version__}",
            "noise": f"i={noise_i:g} omega={noise_omega:g} theta={noise_theta:g}"}
    return make_log(t, u=U, extra=cols, meta=meta,
                    units={"t": "s", "u": "V", "i": "A", "omega": "rad/s", "theta": "rad"})
