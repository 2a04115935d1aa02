"""Each stage kind's own check, run before anything runs (and by ``apt-run --check``): the values of its options
that the kind's runner would refuse, and the kinds of the earlier stages it reads.

A check is ``check(options, spec, kinds, fs) -> [(key, problem)]`` (:attr:`apt_design.recipe.kinds.StageKind.check`),
where ``kinds`` maps every earlier stage to its kind. They import no numerical module (the vocabularies are in
:mod:`apt_design.signals`, the C names in :mod:`apt_design.io.c_names`), so reading a recipe stays fast.
"""

from __future__ import annotations

import math

from ..errors import ConfigError, check_option
from ..io.c_names import check_name
from ..io.limits import MAX_LAG, MAX_SAMPLES
from ..signals import INVERSES, PI_METHODS, SHAPINGS, STRUCTURES
from .kinds import reference_problem

__all__ = ["check_export", "check_simulate", "check_terminal", "check_composite", "check_pi", "check_robust",
           "check_inverse", "MODEL_KINDS", "FEEDBACK_KINDS", "EXPORTABLE_KINDS"]

MODEL_KINDS = frozenset({"identify-fsm", "fsm-model", "fsm-unit"})
FEEDBACK_KINDS = frozenset({"synth-pi", "synth-hinf", "synth-mu", "synth-fleet"})
EXPORTABLE_KINDS = frozenset({*FEEDBACK_KINDS, "synth-cascade", "synth-mimo", "composite", "inverse"})
_EXPORT_CHOICES = {"format": (None, "c", "json", "mat"), "precision": (None, "float", "double"),
                   "method": (None, "tustin", "zoh", "matched"), "realization": (None, "pi", "sos", "ss")}


def _choices(options: dict, choices: dict) -> list:
    return [(f"options.{k}", f"'{options[k]}' is not one of {', '.join(c for c in allowed if c)}")
            for k, allowed in choices.items() if k in options and options[k] not in allowed]


def _duration(options: dict, fs: float, default: float, key: str = "duration") -> list:
    d = options.get(key, default)
    if isinstance(d, bool) or not isinstance(d, (int, float)) or not (math.isfinite(d) and d > 0):
        return [(f"options.{key}", f"must be a positive number of seconds, got {d!r}")]
    if d * fs > MAX_SAMPLES:
        return [(f"options.{key}", f"{d:g} s at {fs:g} Hz is {d * fs:.3g} samples, over the limit of "
                                   f"{MAX_SAMPLES:.0e}: shorten it")]
    return []


def check_export(options: dict, spec: dict, kinds, fs: float) -> list:
    """An export stage: its name a C name, its choices known, its limits ordered, its artefact exportable."""
    out = _choices(options, _EXPORT_CHOICES)
    if options.get("name") is not None:
        try:
            check_name(options["name"])
        except ConfigError as exc:
            out.append(("options.name", exc.message))
    lo, hi = options.get("umin", -math.inf), options.get("umax", math.inf)
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in (lo, hi)) and not lo < hi:
        out.append(("options.umin", f"output limits [{lo!r}, {hi!r}] are not in order (umin < umax)"))
    return out + reference_problem(spec, "artefact", kinds, EXPORTABLE_KINDS, "an exportable artefact") \
        + reference_problem(spec, "model", kinds, MODEL_KINDS, "an FSM model")


def check_simulate(options: dict, spec: dict, kinds, fs: float) -> list:
    """A simulate stage: its duration within the limit, its inputs of the right kinds."""
    return (_duration(options, fs, 2.0)
            + reference_problem(spec, "controller", kinds, FEEDBACK_KINDS | {"composite"}, "a controller or law")
            + reference_problem(spec, "model", kinds, MODEL_KINDS, "an FSM model")
            + reference_problem(spec, "truth", kinds, MODEL_KINDS, "an FSM model")
            + reference_problem(spec, "feedforward", kinds, {"inverse"}, "an inverse"))


def check_terminal(options: dict, spec: dict, kinds, fs: float) -> list:
    """A simulate-terminal stage: target counts, durations, its inputs of the right kinds."""
    out = _duration(options, fs, 2.5)
    n_fsm = options.get("n_fsm", [1, 2, 3])
    if not (isinstance(n_fsm, list) and n_fsm and all(isinstance(n, int) and not isinstance(n, bool)
                                                       and 1 <= n <= 8 for n in n_fsm)):
        out.append(("options.n_fsm", f"n_fsm must be a list of target counts between 1 and 8, got {n_fsm!r}"))
    settle = options.get("settle", 0.5)
    if isinstance(settle, (int, float)) and isinstance(options.get("duration", 2.5), (int, float)) \
            and settle >= options.get("duration", 2.5):
        out.append(("options.settle", f"the settling time {settle!r} s must be shorter than the duration"))
    return (out + reference_problem(spec, "cascade", kinds, {"synth-cascade"}, "a gimbal cascade")
            + reference_problem(spec, "controller", kinds, FEEDBACK_KINDS | {"composite"}, "a controller or law")
            + reference_problem(spec, "model", kinds, MODEL_KINDS, "an FSM model")
            + reference_problem(spec, "truth", kinds, MODEL_KINDS, "an FSM model")
            + reference_problem(spec, "coupling_from", kinds, {"simulate-terminal"}, "a terminal study")
            + reference_problem(spec, "feedforward", kinds, {"inverse"}, "an inverse"))


def _numbers(options: dict, bounds: dict) -> list:
    """[(key, problem)] for the options outside ``bounds`` (name -> keyword arguments of check_option)."""
    out = []
    for k, kw in bounds.items():
        if options.get(k) is not None and not isinstance(options[k], str):
            try:
                check_option(options[k], k, **kw)
            except ConfigError as exc:
                out.append((f"options.{k}", exc.message))
    return out


def check_pi(options: dict, spec: dict, kinds, fs: float) -> list:
    """A synth-pi stage: a known method, gains only with method given, margins and rates that can be met."""
    out = _choices(options, {"method": (None, *PI_METHODS)})
    if options.get("method", "target") != "given":
        out += [(f"options.{k}", f"{k} is only used by method given") for k in ("kp", "ki") if k in options]
    return out + _numbers(options, {"phase_margin": dict(minimum=0, maximum=90), "crossover_hz":
                                    dict(minimum=0, maximum=fs / 2), "delay_samples": dict(minimum=0, exclusive=False),
                                    "relay": dict(minimum=0), "tau_c": dict(minimum=0)}) \
        + reference_problem(spec, "model", kinds, MODEL_KINDS, "an FSM model")


def check_robust(options: dict, spec: dict, kinds, fs: float) -> list:
    """A synth-hinf or synth-mu stage: a known route, iterations, a positive design scale."""
    return (_choices(options, {"method": (None, "riccati", "lmi")})
            + _numbers(options, {"max_iter": dict(minimum=1, exclusive=False, integer=True, maximum=100),
                                 "design_scale": dict(minimum=0), "eps": dict(minimum=0)})
            + reference_problem(spec, "model", kinds, MODEL_KINDS, "an FSM model"))


def check_inverse(options: dict, spec: dict, kinds, fs: float) -> list:
    """An inverse stage: a known regressor, counts that are counts."""
    return (_choices(options, {"mode": (None, "path", "time")})
            + _numbers(options, {"n_train": dict(minimum=10, exclusive=False, integer=True),
                                 "keep": dict(minimum=1, exclusive=False, integer=True),
                                 "lag": dict(minimum=1, exclusive=False, integer=True, maximum=MAX_LAG)})
            + reference_problem(spec, "model", kinds, MODEL_KINDS, "an FSM model"))


def check_composite(options: dict, spec: dict, kinds, fs: float) -> list:
    """A composite stage: known structure, inverse and shaping; its feedback a controller, its model an FSM
    model, its feedforward an inverse."""
    return (_choices(options, {"structure": (None, *STRUCTURES), "inverse": (None, *INVERSES),
                               "shaping": (None, *SHAPINGS)})
            + reference_problem(spec, "controller", kinds, FEEDBACK_KINDS, "a feedback controller")
            + reference_problem(spec, "model", kinds, MODEL_KINDS, "an FSM model")
            + reference_problem(spec, "feedforward", kinds, {"inverse"}, "an inverse"))
