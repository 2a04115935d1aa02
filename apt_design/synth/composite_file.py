"""Composite-law files: the whole FSM law of :class:`apt_design.sim.composite.CompositeLaw` as JSON.

``"schema": "apt-design/composite-law/1"``, ``structure``, ``inverse``, ``fs``; the discrete
systems ``feedback``, ``feedforward_filter``, ``reference_model`` (each ``{A, B, C, D}``, SISO,
x[k+1] = A x + B u, y = C x + D u); ``feedback_continuous`` (the controller as designed);
``k_dc``, ``gain``; ``shaping`` (``rate_urad_per_s``, ``step_rate_urad_per_s``, ``hold_samples``,
``blend``); ``limits`` (``u_min_V``, ``u_max_V``, ``w_max_V``); ``bouc_wen`` (d, alpha, beta,
gamma, n; n = 1 where absent) and/or ``lssvm`` (an embedded inverse-hysteresis artefact); ``figures`` and ``provenance``.
An infinite rate or limit is written as null.
"""

from __future__ import annotations

import math
from pathlib import Path

import control
import numpy as np

from .. import __version__
from ..errors import ConfigError, ModelError
from ..io.atomic import json_safe, write_json_atomic
from ..lssvm.inverse_file import inverse_from_dict, inverse_to_dict
from ..models.modelfile import MAX_STATES, check_states, has_bool, read_json
from ..sim.composite import CompositeLaw

__all__ = ["COMPOSITE_SCHEMA", "save_composite", "load_composite", "composite_from_dict", "composite_to_dict"]

COMPOSITE_SCHEMA = "apt-design/composite-law/1"


def _sys_dict(sys) -> dict:
    A, B, C, D = sys
    return {"A": np.asarray(A, float).tolist(), "B": np.asarray(B, float).tolist(),
            "C": np.asarray(C, float).tolist(), "D": float(D)}


def composite_to_dict(law: CompositeLaw, feedback_continuous=None, figures: dict | None = None,
                      provenance: dict | None = None) -> dict:
    """The JSON form of ``law`` (module docstring)."""
    d = {"schema": COMPOSITE_SCHEMA, "structure": law.structure, "inverse": law.inverse, "fs": law.fs,
         "feedback": _sys_dict(law.K), "feedforward_filter": _sys_dict(law.F),
         "reference_model": None if law.M is None else _sys_dict(law.M), "k_dc": law.k_dc, "gain": law.gain,
         "shaping": {"rate_urad_per_s": law.rate, "step_rate_urad_per_s": law.step_rate,
                     "hold_samples": law.hold, "blend": law.blend},
         "limits": {"u_min_V": law.u_min, "u_max_V": law.u_max, "w_max_V": law.w_max},
         "bouc_wen": None if law.bouc_wen is None else dict(zip(("d", "alpha", "beta", "gamma", "n"),
                                                                       (tuple(law.bouc_wen) + (1.0,))[:5])),
         "lssvm": None if law.lssvm is None else inverse_to_dict(law.lssvm), "design": law.info}
    if feedback_continuous is not None:
        K = control.ss(feedback_continuous)
        d["feedback_continuous"] = {k: np.asarray(getattr(K, k), float).tolist() for k in "ABCD"}
    d["figures"] = figures or {}
    d["provenance"] = {"tool": f"apt-design {__version__}", **(provenance or {})}
    return json_safe(d)


def save_composite(path, law: CompositeLaw, feedback_continuous=None, figures: dict | None = None,
                   provenance: dict | None = None) -> Path:
    """Write the law atomically (the artefact ``apt-export`` and ``simulate`` take)."""
    return write_json_atomic(path, composite_to_dict(law, feedback_continuous, figures, provenance))


def _num(d: dict, key: str, path, inf_if_null: float | None = None) -> float:
    v = d.get(key)
    if v is None and inf_if_null is not None:
        return inf_if_null
    if isinstance(v, bool) or not isinstance(v, (int, float)) or math.isnan(v):
        raise ModelError("must be a number", path=path, field=key)
    return float(v)


def _sys(d, key: str, path) -> tuple:
    s = d.get(key)
    if not isinstance(s, dict) or any(k not in s for k in "ABCD"):
        raise ModelError("must be a system {A, B, C, D}", path=path, field=key)
    if any(has_bool(s[k]) for k in "ABCD"):
        raise ModelError("holds true/false where numbers belong", path=path, field=key)
    try:
        A, B, C = (np.array(s[k], float) for k in "ABC")
        D = float(s["D"])
    except (TypeError, ValueError):
        raise ModelError("A, B, C must be numeric, D a number", path=path, field=key) from None
    n = B.size
    check_states(n, path, f"{key}.A", MAX_STATES)
    if A.size != n * n or C.size != n or not all(np.all(np.isfinite(x)) for x in (A, B, C)) or not math.isfinite(D):
        raise ModelError(f"inconsistent or non-finite system (A {A.shape}, B {B.shape}, C {C.shape})", path=path,
                         field=key)
    return A.reshape(n, n), B.ravel(), C.ravel(), D


def composite_from_dict(d: dict, path=None) -> tuple[CompositeLaw, dict]:
    """Validate a composite-law dictionary; returns the law and ``{"feedback_continuous", "figures", ...}``."""
    if d.get("schema") != COMPOSITE_SCHEMA:
        raise ModelError(f"schema '{d.get('schema')}' is not '{COMPOSITE_SCHEMA}'", path=path, field="schema")
    sh, lim = d.get("shaping"), d.get("limits")
    if not isinstance(sh, dict) or not isinstance(lim, dict):
        raise ModelError("missing shaping or limits", path=path, field="shaping" if not isinstance(sh, dict) else "limits")
    bw = d.get("bouc_wen")
    bwt = None
    if bw is not None:
        if not isinstance(bw, dict):
            raise ModelError("must be {d, alpha, beta, gamma, n}", path=path, field="bouc_wen")
        bwt = tuple(_num(bw, k, path) for k in ("d", "alpha", "beta", "gamma")) + (_num(bw, "n", path, 1.0),)
        if not (0 < bwt[4] < math.inf):
            raise ModelError(f"n = {bwt[4]:g} is not a positive exponent", path=path, field="bouc_wen.n")
    inv = inverse_from_dict(d["lssvm"], path) if d.get("lssvm") is not None else None
    try:
        law = CompositeLaw(str(d.get("structure")), str(d.get("inverse")), _num(d, "fs", path),
                           _sys(d, "feedback", path), _sys(d, "feedforward_filter", path),
                           None if d.get("reference_model") is None else _sys(d, "reference_model", path),
                           _num(d, "k_dc", path), _num(d, "gain", path),
                           _num(sh, "rate_urad_per_s", path, math.inf), _num(sh, "step_rate_urad_per_s", path, math.inf),
                           int(_num(sh, "hold_samples", path)), _num(sh, "blend", path),
                           _num(lim, "u_min_V", path, -math.inf), _num(lim, "u_max_V", path, math.inf),
                           _num(lim, "w_max_V", path, math.inf), bouc_wen=bwt, lssvm=inv,
                           info=dict(d.get("design") or {}))
    except ConfigError as exc:  # the law's own checks name the field
        raise ModelError(exc.message, path=path, field=exc.field) from None
    extra = {"figures": dict(d.get("figures") or {}), "provenance": dict(d.get("provenance") or {})}
    fc = d.get("feedback_continuous")
    if fc is not None:
        try:
            extra["feedback_continuous"] = control.ss(*[np.atleast_2d(np.array(fc[k], float)) for k in "ABCD"])
        except (KeyError, TypeError, ValueError):
            raise ModelError("must be a system {A, B, C, D}", path=path, field="feedback_continuous") from None
    return law, extra


def load_composite(path) -> tuple[CompositeLaw, dict]:
    """Load and validate a composite-law file.

    Examples
    --------
    See :func:`save_composite`; ``apt-export`` and the recipe's ``simulate`` stage read these files.
    """
    return composite_from_dict(read_json(path), path)
