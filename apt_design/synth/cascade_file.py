"""The gimbal cascade's file (schema ``apt-design/cascade/1``): write, read."""

from __future__ import annotations

import math
from dataclasses import asdict
from pathlib import Path

from .. import __version__
from ..errors import ModelError
from ..io.atomic import write_json_atomic
from ..models.gimbal import GimbalParams
from ..models.modelfile import read_json
from .cascade import AxisCascade, CascadeDesign, Limits, LoopDesign

__all__ = ["CASCADE_SCHEMA", "save_cascade", "load_cascade"]

CASCADE_SCHEMA = "apt-design/cascade/1"


def _loop_dict(ld: LoopDesign) -> dict:
    d = asdict(ld)
    d["warnings"] = list(ld.warnings)
    return {k: (None if isinstance(v, float) and not math.isfinite(v) else v) for k, v in d.items()}


def save_cascade(path, c: CascadeDesign) -> Path:
    """Write the cascade file (``apt-design/cascade/1``) atomically."""
    axes = {}
    for name, ax in c.axes.items():
        mot = c.params.motor_az if name == "az" else c.params.motor_el
        fr = c.params.friction_az if name == "az" else c.params.friction_el
        axes[name] = {"inertia": ax.J, **{ld.name: _loop_dict(ld) for ld in ax.loops},
                      "friction_ff": {"enabled": c.friction_ff, "kt": mot.kt, "lugre": asdict(fr)}}
    return write_json_atomic(path, {
        "schema": CASCADE_SCHEMA, "fs": c.fs, "delay_s": c.delay_s, "separation": c.separation,
        "theta_el": c.theta_el, "limits": asdict(c.limits), "axes": axes,
        "control_law": "u = kp*e + ki*integral(e), back-calculation anti-windup with Tt = kp/ki, "
                       "outputs: position->rate ref (rad/s), velocity->current ref (A), current->voltage (V)",
        "plant": c.params.to_dict(), "provenance": {"tool": f"apt-design {__version__}", **c.provenance}})


def load_cascade(path) -> CascadeDesign:
    """Read a cascade file written by :func:`save_cascade`."""
    d = read_json(path)
    if d.get("schema") != CASCADE_SCHEMA:
        raise ModelError(f"schema '{d.get('schema')}' is not '{CASCADE_SCHEMA}'", path=path, field="schema")
    try:
        params = GimbalParams.from_dict(d["plant"])
        axes = {}
        for name, a in d["axes"].items():
            loops = [LoopDesign(**{**a[k], "warnings": tuple(a[k].get("warnings", ())),
                                   **{f: (float("nan") if a[k][f] is None else a[k][f])
                                      for f in ("gain_margin_db", "bandwidth_hz")}})
                     for k in ("current", "velocity", "position")]
            axes[name] = AxisCascade(name, float(a["inertia"]), *loops)
        return CascadeDesign(axes, params, Limits(**d["limits"]), float(d["fs"]), float(d["delay_s"]),
                             float(d["separation"]), float(d["theta_el"]),
                             bool(d["axes"]["az"]["friction_ff"]["enabled"]), dict(d.get("provenance", {})))
    except (KeyError, TypeError) as exc:
        raise ModelError(f"malformed cascade file ({exc})", path=path) from None
