"""Controller files (docs/formats.md, controller file): continuous state space plus design figures and provenance.

``"schema": "apt-design/controller/1"``, ``A``, ``B``, ``C``, ``D`` (u = K e, continuous),
``kind`` (``pi``, ``hinf``, ``mu``, ...), a PI adds ``kp`` and ``ki`` (u = kp·e + ki·∫e),
``figures`` (γ, μ, margins, bandwidth) and ``provenance``. A file written by hand with
just the schema and A, B, C, D (or kp and ki) loads too.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np

from .. import __version__
from ..errors import ModelError
from ..io.atomic import json_safe, write_json_atomic
from ..laws.pi import pi_controller
from ..models.modelfile import MAX_STATES, check_states, has_bool, read_json

__all__ = ["CONTROLLER_SCHEMA", "ControllerFile", "save_controller", "load_controller",
           "controller_from_dict"]

CONTROLLER_SCHEMA = "apt-design/controller/1"


@dataclass(frozen=True)
class ControllerFile:
    """A loaded controller file."""

    K: control.StateSpace
    kind: str
    kp: float | None = None
    ki: float | None = None
    figures: dict = field(default_factory=dict)
    provenance: dict = field(default_factory=dict)
    path: str | None = None

    @property
    def is_pi(self) -> bool:
        return self.kp is not None and self.ki is not None


def save_controller(path, K: control.StateSpace | None = None, *, kind: str = "custom", kp: float | None = None,
                    ki: float | None = None, figures: dict | None = None,
                    provenance: dict | None = None) -> Path:
    """Write a controller file atomically: any python-control controller (u = K e) or a PI (kp, ki).

    The file is what ``apt-export`` discretises to C, JSON or MAT (format in the README).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> K = control.tf([1.0, 200.0], [1.0, 0.0])   # any continuous SISO or MIMO controller
    >>> p = save_controller(pathlib.Path(tempfile.mkdtemp()) / "k.json", K)
    >>> load_controller(p).K.nstates
    1
    """
    if K is None:
        if kp is None or ki is None:
            raise ModelError("give a state space K or kp and ki", field="K")
        K = pi_controller(kp, ki)
    K = control.ss(K)
    d = {"schema": CONTROLLER_SCHEMA, "kind": kind,
         "A": np.asarray(K.A, float).tolist(), "B": np.asarray(K.B, float).tolist(),
         "C": np.asarray(K.C, float).tolist(), "D": np.asarray(K.D, float).tolist(),
         "inputs": K.ninputs, "outputs": K.noutputs}
    if kp is not None:
        d["kp"], d["ki"] = float(kp), float(ki)
    d["figures"] = json_safe(figures or {})
    d["provenance"] = {"tool": f"apt-design {__version__}", **json_safe(provenance or {})}
    return write_json_atomic(path, d)


def controller_from_dict(d: dict, path=None, max_states: int | None = MAX_STATES) -> ControllerFile:
    """Validate a controller dictionary (docs/formats.md, controller file), at most ``max_states`` states."""
    if d.get("schema") != CONTROLLER_SCHEMA:
        raise ModelError(f"schema '{d.get('schema')}' is not '{CONTROLLER_SCHEMA}'", path=path, field="schema")
    if d.get("dt") not in (None, 0):
        raise ModelError(f"dt = {d['dt']!r}: a discrete-time system; controller files hold continuous-time "
                         "controllers (apt-export discretises them at --fs): give the continuous A, B, C, D",
                         path=path, field="dt")
    kp, ki = d.get("kp"), d.get("ki")
    if (kp is None) != (ki is None):
        raise ModelError("a PI needs both kp and ki", path=path, field="kp" if kp is None else "ki")
    if kp is not None and not all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                                  for v in (kp, ki)):
        raise ModelError("kp and ki must be finite numbers", path=path, field="kp")
    if all(k in d for k in "ABCD"):
        bad = next((k for k in "ABCD" if has_bool(d[k])), None)
        if bad:
            raise ModelError("holds true/false where numbers belong", path=path, field=bad)
        try:
            mats = [np.array(d[k], float) for k in "ABCD"]
        except (TypeError, ValueError):
            raise ModelError("A, B, C, D must be numeric matrices", path=path, field="A") from None
        for k, m in zip("ABCD", mats):
            if m.ndim != 2 and m.size:
                raise ModelError(f"must be a matrix, is {m.ndim}-D", path=path, field=k)
            if not np.all(np.isfinite(m)):
                raise ModelError("contains NaN or inf", path=path, field=k)
        A, B, C, D = mats
        n = A.shape[0] if A.size else 0
        check_states(n, path, "A", max_states)
        if A.size == 0:
            A, B, C = np.zeros((0, 0)), np.zeros((0, D.shape[1])), np.zeros((D.shape[0], 0))
        elif A.shape != (n, n) or B.shape[0] != n or C.shape[1] != n or D.shape != (C.shape[0], B.shape[1]):
            raise ModelError(f"inconsistent shapes A{A.shape} B{B.shape} C{C.shape} D{D.shape}", path=path,
                             field="A")
        K = control.ss(A, B, C, D)
    elif kp is not None:
        K = pi_controller(kp, ki)
    else:
        raise ModelError("missing A, B, C, D (or kp and ki for a PI)", path=path, field="A")
    return ControllerFile(K, str(d.get("kind", "pi" if kp is not None else "lti")),
                          None if kp is None else float(kp), None if ki is None else float(ki),
                          dict(d.get("figures", {})), dict(d.get("provenance", {})), None if path is None else str(path))


def load_controller(path) -> ControllerFile:
    """Load and validate a controller file (docs/formats.md).

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "pi.json"
    >>> _ = save_controller(p, kind="pi", kp=0.0052, ki=23.0)
    >>> c = load_controller(p)
    >>> c.is_pi, complex(c.K(1j)).imag   # −ki/ω at ω = 1
    (True, -23.0)
    """
    return controller_from_dict(read_json(path), path)
