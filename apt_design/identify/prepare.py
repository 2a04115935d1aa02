"""The first step of ``apt-identify fsm``: the logs checked against each other and the options checked.

Every log must have the first one's inputs, outputs and sample rate, enough samples, an output and
an FSM's rate; the logs' hold (:mod:`apt_design.sim.hold`) is one for all of them, stated by the
user or by their metadata. :func:`prepare` returns what the later steps need, as a
:class:`Prepared`.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence

import numpy as np

from ..errors import ConfigError, LogError, check_option
from ..io.logs import Log
from ..sim.hold import common_intersample, with_intersample
from .frf import is_broadband

__all__ = ["AUTO", "MAX_ORDER_LIMIT", "MIN_FSM_RATE_HZ", "MAX_DELAY_SAMPLES", "Prepared", "prepare", "check_options",
           "check_logs"]


@dataclass(frozen=True)
class Prepared:
    """The checked logs: ``logs``, their inputs ``m``, outputs ``p``, rate ``fs`` (Hz), the ``hold``, which are
    broadband (``is_broadband``) and the warnings to report (``warnings``: a hold no log stated)."""

    logs: list
    m: int
    p: int
    fs: float
    hold: str
    is_broadband: list
    warnings: list
    delay: float | None = 0.0
    """The logs' input delay (s) the user stated, 0 where none, ``None`` where it is to be estimated."""


def prepare(logs: Sequence[Log], intersample: str | None = None, delay_samples: float | str = 0.0) -> Prepared:
    """Check ``logs`` against each other and settle their hold (``intersample``: all of them; default each
    log's metadata, a DAC's hold where it says nothing) and their input delay (``delay_samples``, stated, or
    ``"auto"``: to be estimated, one input and one output only).

    Examples
    --------
    >>> from apt_design.models import paper_sim_fsm
    >>> from apt_design.sim import generate_fsm_log
    >>> lg = generate_fsm_log(paper_sim_fsm(), "chirp", duration=0.1, amplitude=0.5, f0=10, f1=1000)
    >>> p = prepare([lg])
    >>> p.hold, p.is_broadband
    ('foh', [True])
    """
    stated = intersample is not None or any(lg.meta.get("intersample") for lg in logs)
    logs = with_intersample(logs, intersample)
    m, p, fs = check_logs(logs)
    if delay_samples == AUTO:
        if (m, p) != (1, 1):
            raise ConfigError(f"--delay auto estimates one input's delay to one output; these logs have {m} input(s) "
                              f"and {p} output(s): state the delay in samples", field="--delay")
    else:
        check_option(delay_samples, "--delay", minimum=0, exclusive=False, maximum=MAX_DELAY_SAMPLES)
    hold = common_intersample(logs)
    warn = [] if stated else [f"no log states how its input moved between samples (intersample): taken as {hold}, a "
                              "DAC's staircase; if the input was ramped or smooth, say --intersample foh or bl"]
    return Prepared(logs, m, p, fs, hold, [is_broadband(lg) for lg in logs], warn,
                    None if delay_samples == AUTO else float(delay_samples) / fs)


MAX_DELAY_SAMPLES = 64.0
"""Largest input delay (log samples) an identification is told or estimates."""

AUTO = "auto"
"""The ``delay_samples`` that asks for the delay to be estimated."""

MAX_ORDER_LIMIT = 200  # poles of one FSM model; the SISO plants here need 4-12, CubeSpec's MIMO fit 40-60


def check_options(time_budget: float, bouc_wen_n: float | None, **orders) -> None:
    """Refuse a time budget, Bouc-Wen exponent or order (``n_poles``, ``n_zeros``, ``n_modes``,
    ``max_order``) out of range, naming its option.

    Examples
    --------
    >>> check_options(120.0, None, n_poles=6)
    >>> check_options(-1.0, None)
    Traceback (most recent call last):
    ...
    apt_design.errors.ConfigError: --time-budget: time budget -1.0 is not a positive number of seconds
    """
    if not (np.isfinite(time_budget) and time_budget > 0):
        raise ConfigError(f"time budget {time_budget!r} is not a positive number of seconds", field="--time-budget")
    if bouc_wen_n is not None:
        check_option(bouc_wen_n, "--bouc-wen-n", minimum=0.25, exclusive=False, maximum=4)
    for key, v in orders.items():
        if v is not None:
            opt = {"n_poles": "--poles", "n_zeros": "--zeros", "n_modes": "--modes"}.get(key, "--max-order")
            check_option(v, opt, minimum=0 if key in ("n_zeros", "n_modes") else 1, exclusive=False, integer=True,
                         maximum=MAX_ORDER_LIMIT)


def check_logs(logs: Sequence[Log]) -> tuple[int, int, float]:
    """The logs' inputs, outputs and rate, each log checked against the first; one line naming the log otherwise.

    Examples
    --------
    >>> from apt_design.io import make_log
    >>> t = np.arange(512) * 1e-4
    >>> check_logs([make_log(t, u=np.sin(t), y=np.cos(t), meta={})])
    (1, 1, 10000.0)
    """
    if not logs:
        raise ConfigError("no logs given", field="LOG")
    m, p, fs = logs[0].u.shape[1], logs[0].y.shape[1], logs[0].fs
    for lg in logs:
        if lg.u.shape[1] != m or lg.y.shape[1] != p:
            raise LogError(f"has {lg.u.shape[1]} inputs / {lg.y.shape[1]} outputs; the first log has {m} / {p}",
                           path=lg.path, field="u")
        if abs(lg.fs - fs) > 1e-6 * fs:
            raise LogError(f"sample rate {lg.fs:g} Hz differs from the first log's {fs:g} Hz", path=lg.path, field="t")
        if lg.n < 256:
            raise LogError(f"only {lg.n} samples; identification needs at least 256", path=lg.path)
        if p == 0:
            raise LogError("no output column y: not an FSM log", path=lg.path, field="y")
        if lg.fs < MIN_FSM_RATE_HZ:
            raise LogError(f"sampled at {lg.fs:.4g} Hz (a step of {1 / lg.fs:.4g} s): an FSM's modes (100 Hz to 5 kHz) "
                           f"need a log at {MIN_FSM_RATE_HZ:g} Hz or more; if the time column is not in seconds, "
                           "declare its unit (units t=ms, or t=us)", path=lg.path, field="t")
    return m, p, fs


MIN_FSM_RATE_HZ = 1000.0  # slower logs are refused: a time column in ms read as seconds is 1000 times too slow
