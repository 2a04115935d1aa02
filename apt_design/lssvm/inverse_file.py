"""The inverse-hysteresis artefact (schema ``apt-design/inverse-hysteresis/1``): write, read, validate."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import __version__
from ..errors import ModelError
from ..io.atomic import write_json_atomic
from ..io.limits import MAX_LAG, MAX_NH
from ..models.modelfile import read_json
from .core import LSSVMModel
from .inverse import InverseHysteresis

__all__ = ["INVERSE_SCHEMA", "inverse_to_dict", "inverse_from_dict", "save_inverse", "load_inverse"]

INVERSE_SCHEMA = "apt-design/inverse-hysteresis/1"


def inverse_to_dict(inv: InverseHysteresis) -> dict:
    """The inverse as its artefact (JSON-ready)."""
    m = inv.model
    return {"schema": INVERSE_SCHEMA, "kernel": "rbf", "regressor": inv.mode, "nh": inv.nh,
            "delta": inv.delta, "rev": inv.rev, "lag": inv.lag,
            "sigma": m.sigma, "gamma": m.gamma, "b": m.b,
            "alpha": m.alpha.tolist(), "support_vectors": m.X_support.tolist(),
            "support_index": m.support.tolist(),
            "input_scaling": {"mean": inv.mean.tolist(), "std": inv.std.tolist()},
            "d_nominal": inv.d_nominal, "units": {"h": "V", "u": "V"},
            "output": "u = u_1 + sum(alpha_i k(sv_i, (x - mean)/std)) + b",
            "fit": inv.info.get("fit", {}), "provenance": {"tool": f"apt-design {__version__}",
                                                           **inv.info.get("provenance", {})}}


def inverse_from_dict(d: dict, path=None) -> InverseHysteresis:
    """The inverse from its artefact, every field checked (:class:`ModelError` naming the field)."""
    if d.get("schema") != INVERSE_SCHEMA:
        raise ModelError(f"schema '{d.get('schema')}' is not '{INVERSE_SCHEMA}'", path=path, field="schema")
    try:
        sv = np.array(d["support_vectors"], float)
        model = LSSVMModel(np.array(d["alpha"], float), float(d["b"]),
                           np.array(d.get("support_index", range(len(sv))), int), sv,
                           float(d["gamma"]), float(d["sigma"]))
        sc = d["input_scaling"]
        inv = InverseHysteresis(model, int(d["nh"]), float(d["delta"]), float(d["rev"]), str(d["regressor"]),
                                int(d["lag"]), np.array(sc["mean"], float), np.array(sc["std"], float),
                                float(d["d_nominal"]), {"fit": d.get("fit", {}), "provenance": d.get("provenance", {})})
    except KeyError as exc:
        raise ModelError("missing required key", path=path, field=str(exc.args[0])) from None
    except (TypeError, ValueError) as exc:
        raise ModelError(f"invalid value ({exc})", path=path) from None
    if inv.mode not in ("path", "time"):
        raise ModelError(f"regressor {inv.mode!r} is not path or time", path=path, field="regressor")
    for key, v, top in (("lag", inv.lag, MAX_LAG), ("nh", inv.nh, MAX_NH)):
        if not 1 <= v <= top and (key != "lag" or inv.mode == "time" or v > top):
            raise ModelError(f"{key} = {v} is outside 1..{top}", path=path, field=key)
    nums = [model.alpha, model.X_support, inv.mean, inv.std, [model.b, model.sigma, inv.delta, inv.rev]]
    if not all(np.all(np.isfinite(np.asarray(v, float))) for v in nums) or inv.nh < 1 or (inv.mode == "time" and inv.lag < 1):
        raise ModelError("non-finite or out-of-range number (alpha, support vectors, scaling, nh, lag)",
                         path=path, field="alpha")
    if sv.ndim != 2 or sv.shape[0] != model.alpha.size or sv.shape[1] != 2 * inv.nh + 1:
        raise ModelError(f"support_vectors shape {sv.shape} does not fit {model.alpha.size} alphas "
                         f"and nh={inv.nh}", path=path, field="support_vectors")
    return inv


def save_inverse(path, inv: InverseHysteresis, provenance: dict | None = None) -> Path:
    """Write the inverse-hysteresis artefact (JSON), atomically."""
    d = inverse_to_dict(inv)
    d["provenance"].update(provenance or {})
    return write_json_atomic(path, d)


def load_inverse(path) -> InverseHysteresis:
    """Read an inverse-hysteresis artefact written by :func:`save_inverse`."""
    return inverse_from_dict(read_json(path), path)
