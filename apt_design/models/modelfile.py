"""Model files (docs/formats.md, model file): JSON in, JSON out, validated with a message naming the key.

FSM models use schema ``apt-design/fsm-model/1``; gimbal models
``apt-design/gimbal-model/1`` (the same envelope with a ``gimbal`` section).
"""

from __future__ import annotations

import json
import math
from pathlib import Path

import control
import numpy as np

from .. import __version__
from ..errors import ModelError
from ..signals import INTERSAMPLE
from ..io.atomic import write_json_atomic
from ..io.files import not_a_file
from .fsm import FSMModel
from .gimbal import GimbalParams
from .hysteresis import BoucWen

__all__ = ["BUILTIN_FSMS", "FSM_SCHEMA", "MAX_STATES", "SYNTH_MAX_STATES", "check_states", "has_bool", "GIMBAL_SCHEMA", "load_fsm_or_builtin", "fsm_model_to_dict", "fsm_model_from_dict",
           "save_fsm_model", "load_fsm_model", "save_gimbal_model", "load_gimbal_model", "read_json"]

FSM_SCHEMA = "apt-design/fsm-model/1"
GIMBAL_SCHEMA = "apt-design/gimbal-model/1"


def _matrix(a) -> list:
    return np.asarray(a, dtype=float).tolist()


TF_MAX_STATES = 20
"""A SISO model file carries num/den (informative; A..D are what is read) up to this order: beyond it
polynomial coefficients lose every digit (and overflow), the state space does not."""


def fsm_model_to_dict(model: FSMModel) -> dict:
    """The JSON-ready dictionary (docs/formats.md) for ``model``."""
    G = model.linear
    lin = {"A": _matrix(G.A), "B": _matrix(G.B), "C": _matrix(G.C), "D": _matrix(G.D)}
    if G.ninputs == 1 and G.noutputs == 1 and G.nstates <= TF_MAX_STATES:
        tf = control.tf(G)
        num, den = (np.real(np.atleast_1d(x)) for x in (tf.num[0][0], tf.den[0][0]))
        if np.all(np.isfinite(num)) and np.all(np.isfinite(den)):  # coefficients overflow on high orders
            lin["num"], lin["den"] = num.tolist(), den.tolist()
    prov = {"tool": f"apt-design {__version__}"}
    prov.update(model.provenance)
    return {
        "schema": FSM_SCHEMA,
        "inputs": list(model.inputs),
        "outputs": list(model.outputs),
        "units": dict(model.units),
        "intersample": model.intersample,
        **({"input_delay_s": model.delay} if model.delay else {}),
        "linear": lin,
        "hysteresis": [h.to_dict() for h in model.hysteresis],
        "normalisation": model.normalisation,
        "fit": model.fit,
        "provenance": prov,
    }


def _require(d: dict, key: str, kind, path, where: str = ""):
    name = f"{where}{key}"
    if not isinstance(d, dict) or key not in d:
        raise ModelError("missing required key", path=path, field=name)
    val = d[key]
    if kind is not None and not isinstance(val, kind):
        raise ModelError(f"has the wrong type ({type(val).__name__})", path=path, field=name)
    return val


def has_bool(val) -> bool:
    """True when a JSON value (nested lists) holds true/false, which numpy would read as 1/0."""
    if isinstance(val, bool):
        return True
    return isinstance(val, list) and any(has_bool(v) for v in val)


def _array(val, key: str, path, ndim: int) -> np.ndarray:
    if has_bool(val):
        raise ModelError("holds true/false where numbers belong", path=path, field=key)
    try:
        a = np.array(val, dtype=float)
    except (TypeError, ValueError):
        raise ModelError("is not a numeric array", path=path, field=key) from None
    if a.size == 0:
        a = a.reshape((0,) * ndim) if ndim == 1 else a.reshape(0, 0)
    if a.ndim != ndim:
        raise ModelError(f"must be {ndim}-D, is {a.ndim}-D", path=path, field=key)
    if not np.all(np.isfinite(a)):
        raise ModelError("contains NaN or inf", path=path, field=key)
    return a


MAX_STATES = 2000
"""Largest model (states) a file may hold unless the caller lifts the limit (``--force``): the
simulation and synthesis cost grows as n² per sample and n³ per solve (README, "Limits")."""


SYNTH_MAX_STATES = 200
"""Largest plant a synthesis command takes unless ``--force``: H∞ and μ cost n³ per solve and per
frequency, so 300 states ran for minutes; reduce the model (balanced truncation) first."""


def check_states(n: int, path, field: str, max_states: int | None) -> None:
    """Refuse ``n`` states beyond ``max_states`` (None: no limit) with the remedy."""
    if max_states is not None and n > max_states:
        raise ModelError(f"{n} states is over the limit of {max_states} (time grows as n^3, memory as n^2); "
                         "reduce the model, or pass --force to go past the limit", path=path, field=field)


def fsm_model_from_dict(d: dict, path=None, max_states: int | None = MAX_STATES) -> FSMModel:
    """Validate a model-file dictionary (docs/formats.md) and build the :class:`FSMModel` (at most ``max_states`` states)."""
    schema = _require(d, "schema", str, path)
    if schema != FSM_SCHEMA:
        raise ModelError(f"schema '{schema}' is not '{FSM_SCHEMA}'", path=path, field="schema")
    inputs = _require(d, "inputs", list, path)
    outputs = _require(d, "outputs", list, path)
    units = _require(d, "units", dict, path)
    lin = _require(d, "linear", dict, path)
    extra = sorted(set(lin) - {"A", "B", "C", "D", "num", "den"})
    if extra:
        raise ModelError(f"unknown key '{extra[0]}' (the linear part is continuous time: A, B, C, D, and num, den "
                         "for SISO)", path=path, field=f"linear.{extra[0]}")
    mats = {k: _array(_require(lin, k, list, path, "linear."), f"linear.{k}", path, 2) for k in "ABCD"}
    A, B, C, D = mats["A"], mats["B"], mats["C"], mats["D"]
    nx = A.shape[0]
    check_states(nx, path, "linear.A", max_states)
    if D.shape != (len(outputs), len(inputs)):
        raise ModelError(f"shape {D.shape} does not match {len(outputs)} outputs x {len(inputs)} inputs",
                         path=path, field="linear.D")
    if nx:
        for key, m, shape in (("A", A, (nx, nx)), ("B", B, (nx, len(inputs))), ("C", C, (len(outputs), nx))):
            if m.shape != shape:
                raise ModelError(f"shape {m.shape}, expected {shape}", path=path, field=f"linear.{key}")
    else:
        A, B, C = np.zeros((0, 0)), np.zeros((0, len(inputs))), np.zeros((len(outputs), 0))
    hyst_raw = _require(d, "hysteresis", list, path)
    hyst = []
    for k, h in enumerate(hyst_raw):
        where = f"hysteresis[{k}]."
        model = _require(h, "model", str, path, where)
        if model != "bouc-wen":
            raise ModelError(f"unknown hysteresis model '{model}' (supported: bouc-wen)", path=path,
                             field=f"{where}model")
        vals = {}
        for key in ("d", "alpha", "beta", "gamma"):
            v = _require(h, key, (int, float), path, where)
            if isinstance(v, bool) or not math.isfinite(v):
                raise ModelError("is not a finite number", path=path, field=f"{where}{key}")
            vals[key] = float(v)
        n = h.get("n", 1)
        if isinstance(n, bool) or not isinstance(n, (int, float)) or not (math.isfinite(n) and n > 0):
            raise ModelError(f"exponent {n!r} is not a positive number", path=path, field=f"{where}n")
        hyst.append(BoucWen(n=float(n), **vals))
    for key, kind in (("fit", dict), ("provenance", dict), ("normalisation", str)):
        if key in d and not isinstance(d[key], kind):
            raise ModelError(f"has the wrong type ({type(d[key]).__name__}; a {kind.__name__} is expected)",
                             path=path, field=key)
    hold = d.get("intersample", "foh")  # files before the key: fitted and simulated with straight lines
    if hold not in INTERSAMPLE:
        raise ModelError(f"intersample {hold!r} is not one of {', '.join(INTERSAMPLE)}", path=path, field="intersample")
    delay = d.get("input_delay_s", 0.0)  # absent: no delay
    if isinstance(delay, bool) or not isinstance(delay, (int, float)):
        raise ModelError(f"is not a number of seconds ({delay!r})", path=path, field="input_delay_s")
    try:
        sys = control.ss(A, B, C, D)
        return FSMModel(sys, tuple(hyst), tuple(inputs), tuple(outputs), dict(units),
                        str(d.get("normalisation", "")), dict(d.get("fit", {})), dict(d.get("provenance", {})), hold,
                        float(delay))
    except ModelError as exc:
        raise ModelError(exc.message, path=path, field=exc.field) from None


class _DuplicateKey(ValueError):
    pass


def _unique_keys(pairs) -> dict:
    d = {}
    for k, v in pairs:
        if k in d:
            raise _DuplicateKey(k)
        d[k] = v
    return d


def read_json(path) -> dict:
    """Read a JSON artefact, raising :class:`ModelError` with the file and line on failure."""
    path = Path(path)
    if not path.is_file():
        raise ModelError(not_a_file(path), path=path)
    try:
        d = json.loads(path.read_text(encoding="utf-8"), object_pairs_hook=_unique_keys)
    except _DuplicateKey as exc:
        raise ModelError(f"key '{exc.args[0]}' given twice", path=path, field=exc.args[0]) from None
    except json.JSONDecodeError as exc:
        raise ModelError(f"invalid JSON: {exc.msg}", path=path, row=exc.lineno) from None
    except UnicodeDecodeError as exc:
        raise ModelError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    except RecursionError:
        raise ModelError("JSON nested too deeply", path=path) from None
    if not isinstance(d, dict):
        raise ModelError(f"a model or artefact file is a JSON object, not a {type(d).__name__}", path=path)
    return d


def save_fsm_model(path, model: FSMModel) -> Path:
    """Write ``model`` as a model file (docs/formats.md), atomically."""
    return write_json_atomic(path, fsm_model_to_dict(model))


def load_fsm_model(path, max_states: int | None = MAX_STATES) -> FSMModel:
    """Load and validate an FSM model file (docs/formats.md).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> from apt_design.models import paper_sim_fsm
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "m.json"
    >>> _ = save_fsm_model(p, paper_sim_fsm())
    >>> load_fsm_model(p).hysteresis[0].alpha
    -0.475
    """
    return fsm_model_from_dict(read_json(path), path, max_states)


def save_gimbal_model(path, params: GimbalParams, fit: dict | None = None,
                      provenance: dict | None = None) -> Path:
    """Write gimbal parameters (docs/physics.md, Gimbal) as a gimbal model file, atomically."""
    prov = {"tool": f"apt-design {__version__}"}
    prov.update(provenance or {})
    return write_json_atomic(path, {"schema": GIMBAL_SCHEMA, "units": "SI",
                                    "gimbal": params.to_dict(), "fit": fit or {}, "provenance": prov})


def load_gimbal_model(path) -> GimbalParams:
    """Load a gimbal model file written by :func:`save_gimbal_model`."""
    d = read_json(path)
    schema = _require(d, "schema", str, path)
    if schema != GIMBAL_SCHEMA:
        raise ModelError(f"schema '{schema}' is not '{GIMBAL_SCHEMA}'", path=path, field="schema")
    g = _require(d, "gimbal", dict, path)
    try:
        return GimbalParams.from_dict(g)
    except KeyError as exc:
        raise ModelError("missing required key", path=path, field=f"gimbal.{exc.args[0]}") from None
    except (TypeError, ValueError) as exc:
        raise ModelError(f"invalid value ({exc})", path=path, field="gimbal") from None


BUILTIN_FSMS = ("paper-fsm", "prototype-fsm")
"""Names accepted wherever an FSM model file is: the paper's simulation and prototype plants."""


def load_fsm_or_builtin(ref) -> FSMModel:
    """A built-in plant by name (:data:`BUILTIN_FSMS`) or an FSM model file.

    Examples
    --------
    >>> load_fsm_or_builtin("paper-fsm").hysteresis[0].alpha
    -0.475
    """
    from .fsm import paper_prototype_fsm, paper_sim_fsm

    builtin = {"paper-fsm": paper_sim_fsm, "prototype-fsm": paper_prototype_fsm}
    return builtin[str(ref)]() if str(ref) in builtin else load_fsm_model(ref)
