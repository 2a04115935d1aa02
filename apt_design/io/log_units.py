"""Signals and units of rig logs (docs/formats.md, logs): column families, unit names, conversion to the project's units."""

from __future__ import annotations

import re
from typing import Mapping

import numpy as np

from ..errors import LogError

__all__ = ["INPUT_RE", "OUTPUT_RE", "GIMBAL_RE", "UNITS", "DEFAULT_UNITS", "signal_family", "parse_units",
           "convert_units", "lever_arm_to_angle"]

INPUT_RE = re.compile(r"^u(\d+|_az|_el)?$")
OUTPUT_RE = re.compile(r"^y(\d+)?$")
GIMBAL_RE = re.compile(r"^(i|omega|theta)(_az|_el)?$")

# unit name -> (kind, factor to the canonical unit of that kind)
UNITS: dict[str, tuple[str, float]] = {
    "s": ("time", 1.0), "ms": ("time", 1e-3), "us": ("time", 1e-6),
    "V": ("voltage", 1.0), "mV": ("voltage", 1e-3), "kV": ("voltage", 1e3),
    "A": ("current", 1.0), "mA": ("current", 1e-3),
    "rad/s": ("rate", 1.0), "deg/s": ("rate", np.pi / 180), "rpm": ("rate", 2 * np.pi / 60),
    "urad": ("angle", 1e-6), "mrad": ("angle", 1e-3), "rad": ("angle", 1.0),
    "deg": ("angle", np.pi / 180), "arcsec": ("angle", np.pi / 180 / 3600),
    "nm": ("length", 1e-9), "um": ("length", 1e-6), "mm": ("length", 1e-3), "m": ("length", 1.0),
}
_ALIASES = {"µrad": "urad", "μrad": "urad", "µm": "um", "μm": "um", "µs": "us", "v": "V", "mv": "mV",
            "a": "A", "ma": "mA", "sec": "s"}
# Canonical unit per (signal family, kind).
_CANON = {
    ("t", "time"): "s",
    ("u", "voltage"): "V",
    ("y", "angle"): "urad", ("y", "length"): "um",
    ("i", "current"): "A",
    ("omega", "rate"): "rad/s",
    ("theta", "angle"): "rad",
}
DEFAULT_UNITS = {"t": "s", "u": "V", "y": "urad", "i": "A", "omega": "rad/s", "theta": "rad"}


def signal_family(col: str) -> str:
    """The family of a column name: ``t``, ``u``, ``y``, ``i``, ``omega``, ``theta``, or ``''`` for any other."""
    if col == "t":
        return "t"
    for fam, rx in (("u", INPUT_RE), ("y", OUTPUT_RE)):
        if rx.match(col):
            return fam
    m = GIMBAL_RE.match(col)
    return m.group(1) if m else ""


def parse_units(spec, path) -> dict[str, str]:
    """Parse ``"t=s u=V y=um"`` (or a mapping) into {family-or-column: unit}."""
    if spec is None or spec == "":
        return {}
    if isinstance(spec, Mapping):
        items = list(spec.items())
    else:
        items = []
        for tok in re.split(r"[,\s]+", str(spec).strip()):
            if not tok:
                continue
            if "=" not in tok:
                raise LogError(f"cannot parse units entry '{tok}' (expected name=unit, e.g. 'y=urad')",
                               path=path, field="units")
            k, v = tok.split("=", 1)
            items.append((k.strip(), v.strip()))
    out = {}
    for k, v in items:
        v = _ALIASES.get(v, v)
        if v not in UNITS:
            raise LogError(f"unknown unit '{v}' for '{k}' (known: {', '.join(sorted(UNITS))})",
                           path=path, field="units")
        out[k] = v
    return out


def convert_units(cols: dict, units_spec: dict, path) -> tuple[dict, dict]:
    """Every column in the project's unit of its family; returns (columns, {family: unit})."""
    out_units: dict[str, str] = {}
    conv = {}
    for col, arr in cols.items():
        fam = signal_family(col)
        if not fam:
            conv[col] = arr
            continue
        unit = units_spec.get(col, units_spec.get(fam, DEFAULT_UNITS[fam]))
        kind, factor = UNITS[unit]
        canon = _CANON.get((fam, kind))
        if canon is None:
            raise LogError(f"unit '{unit}' is {'an' if kind[0] in 'aeiou' else 'a'} {kind}, which does not fit signal '{col}'",
                           path=path, field="units")
        with np.errstate(over="ignore"):  # an overflow to inf is reported by load_log, with its row
            conv[col] = arr * (factor / UNITS[canon][1])
        out_units.setdefault(fam, canon)
        if out_units[fam] != canon:
            raise LogError(f"columns of family '{fam}' mix units ({out_units[fam]} and {canon})",
                           path=path, field="units")
    return conv, out_units


def lever_arm_to_angle(cols: dict, units: dict, meta: Mapping, path) -> tuple[dict, dict]:
    """Outputs measured as a displacement (``y`` a length) turned into the mirror's angle by the log's
    ``lever_arm_m`` (m): θ = x / L (an optical lever's spot moves twice the tilt: state L as twice the
    distance). Without the entry the columns are returned as they are; an entry on outputs that are
    already an angle, or a lever arm that is not a positive number, is refused in one line.

    Examples
    --------
    >>> cols, units = lever_arm_to_angle({"y": np.array([50.0])}, {"y": "um"}, {"lever_arm_m": 0.05}, "x.csv")
    >>> cols["y"].tolist(), units["y"]
    ([1000.0], 'urad')
    """
    L = meta.get("lever_arm_m")
    if L is None:
        return cols, units
    if isinstance(L, str):  # a CSV header's entry
        try:
            L = float(L)
        except ValueError:
            pass
    if isinstance(L, bool) or not isinstance(L, (int, float)) or not (np.isfinite(L) and L > 0):
        raise LogError(f"lever arm {L!r} is not a positive number of metres", path=path, field="lever_arm_m")
    if units.get("y") != _CANON[("y", "length")]:
        raise LogError(f"a lever arm is given but y is {'an angle' if units.get('y') else 'missing'} "
                       f"({units.get('y', 'no y column')}): give y as a length (units y=mm) or drop lever_arm_m",
                       path=path, field="lever_arm_m")
    # µm / m = µrad
    out = {k: (v / float(L) if signal_family(k) == "y" else v) for k, v in cols.items()}
    return out, {**units, "y": _CANON[("y", "angle")]}
