"""Rig log files (docs/formats.md, logs): CSV with ``# key: value`` metadata, NPZ and MAT.

One file is one experiment at a fixed sample rate. Columns: ``t`` (uniform),
inputs ``u`` or ``u1..um`` (or ``u_az``/``u_el`` on a gimbal), outputs ``y`` or
``y1..yp``, and gimbal signals ``i``, ``omega``, ``theta`` (optionally suffixed
``_az``/``_el``). Any other column is kept in :attr:`Log.columns`.

Loading converts to the project's units: t in s, u in V, currents in A,
rates in rad/s, gimbal angles in rad; FSM angles ``y`` in µrad (displacement
outputs, such as the CubeSpec mirror's µm, stay displacements in µm).
The units used are recorded in :attr:`Log.units`.
"""

from __future__ import annotations

import json
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np

from ..errors import LogError
from .atomic import atomic_path
from .files import not_a_file
from .log_readers import READERS
from .log_units import (DEFAULT_UNITS, GIMBAL_RE, INPUT_RE, OUTPUT_RE, convert_units, lever_arm_to_angle,
                        parse_units, signal_family)

__all__ = ["Log", "load_log", "save_log", "make_log"]

@dataclass(frozen=True)
class Log:
    """One loaded experiment.

    Attributes
    ----------
    t : ndarray, shape (n,)
        Time in seconds, uniform.
    u : ndarray, shape (n, m)
        Inputs in V (columns in :attr:`input_names` order).
    y : ndarray, shape (n, p)
        Outputs (µrad for angles); ``p`` may be 0 for gimbal logs.
    meta : dict
        Metadata from the file (``device``, ``fs``, ``units``, ...).
    columns : dict of str to ndarray
        Every column, converted to the project's units.
    units : dict of str to str
        Unit of each signal family after conversion (``t``, ``u``, ``y``, ...).
    path : str or None
        Where the log came from.
    """

    t: np.ndarray
    u: np.ndarray
    y: np.ndarray
    meta: dict
    columns: dict = field(repr=False)
    units: dict
    input_names: tuple
    output_names: tuple
    path: str | None = None

    @property
    def n(self) -> int:
        """Number of samples."""
        return int(self.t.size)

    @property
    def dt(self) -> float:
        """Sample period in s."""
        return float((self.t[-1] - self.t[0]) / (self.t.size - 1))

    @property
    def fs(self) -> float:
        """Sample rate in Hz."""
        return 1.0 / self.dt

    @property
    def name(self) -> str:
        """File name without directory, or ``'<memory>'``."""
        return Path(self.path).name if self.path else "<memory>"


def _natural_key(name: str):
    m = re.match(r"^([a-z_]+?)(\d+)$", name)
    return (m.group(1), int(m.group(2))) if m else (name, -1)


# --------------------------------------------------------------------------- validation

def _validate(cols: dict, meta: dict, path, *, min_samples: int, jitter_tol: float) -> None:
    if "t" not in cols:
        raise LogError("missing column (time in s)", path=path, field="t")
    lengths = {k: v.size for k, v in cols.items()}
    n = lengths["t"]
    for k, ln in lengths.items():
        if ln != n:
            raise LogError(f"has {ln} samples but 't' has {n}", path=path, field=k)
    for k, v in cols.items():
        bad = ~np.isfinite(v)
        if bad.any():
            r = int(np.argmax(bad))
            raise LogError(f"{'NaN' if np.isnan(v[r]) else 'inf'} value", path=path, field=k, row=r + 1)
    if n < max(2, min_samples):
        raise LogError(f"only {n} samples; at least {max(2, min_samples)} needed", path=path)
    t = cols["t"]
    dtv = np.diff(t)
    if (dtv <= 0).any():
        r = int(np.argmax(dtv <= 0))
        raise LogError(f"time does not increase ({t[r]:.9g} then {t[r + 1]:.9g})",
                       path=path, field="t", row=r + 2)
    dt = float(np.median(dtv))  # robust to the one bad step we want to point at
    dev = np.abs(dtv - dt) / dt
    if (dev > jitter_tol).any():
        r = int(np.argmax(dev > jitter_tol))
        raise LogError(f"sampling not uniform: step {dtv[r]:.6g} s vs typical {dt:.6g} s "
                       f"(tolerance {jitter_tol:.0%})", path=path, field="t", row=r + 2)
    if "fs" in meta:
        try:
            fs = float(meta["fs"])
        except (TypeError, ValueError):
            raise LogError(f"'{meta['fs']}' is not a number", path=path, field="fs") from None
        if abs(fs * dt - 1.0) > max(jitter_tol, 1e-6):
            raise LogError(f"{fs:g} Hz disagrees with t ({1 / dt:g} Hz)", path=path, field="fs")
    if not any(INPUT_RE.match(k) for k in cols):
        raise LogError("missing input column (expected 'u' or 'u1..um')", path=path, field="u")
    if not any(OUTPUT_RE.match(k) or GIMBAL_RE.match(k) for k in cols):
        raise LogError("missing output column (expected 'y' or 'y1..yp', or gimbal 'i'/'omega'/'theta')",
                       path=path, field="y")


def load_log(path: str | Path, *, min_samples: int = 2, jitter_tol: float = 0.01) -> Log:
    """Load and validate one log file (CSV, NPZ or MAT; docs/formats.md, logs).

    Parameters
    ----------
    path : str or Path
        The log file; the format is chosen by its extension.
    min_samples : int, optional
        Fewest samples acceptable to the caller's method.
    jitter_tol : float, optional
        Largest relative deviation of a time step from the mean step.

    Returns
    -------
    Log
        With ``t`` (n,), ``u`` (n, m), ``y`` (n, p), ``meta`` and all columns.

    Raises
    ------
    LogError
        Naming the file and, where it applies, the column and the 1-based data row.

    Examples
    --------
    >>> import numpy as np, tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "x.csv"
    >>> t = np.arange(5) * 1e-4
    >>> _ = save_log(p, make_log(t, u=np.sin(t), y=2 * t, meta={"device": "fsm"}))
    >>> log = load_log(p)
    >>> log.u.shape, log.y.shape, round(log.fs)
    ((5, 1), (5, 1), 10000)
    """
    path = Path(path)
    if not path.is_file():
        raise LogError(not_a_file(path), path=path)
    reader = READERS.get(path.suffix.lower())
    if reader is None:
        raise LogError(f"unknown log format '{path.suffix}' (use .csv, .npz or .mat)", path=path)
    try:
        cols, meta = reader(path)
    except UnicodeDecodeError as exc:
        raise LogError(f"not UTF-8 text (byte {exc.start})", path=path) from None
    _validate(cols, meta, path, min_samples=min_samples, jitter_tol=jitter_tol)
    units_spec = parse_units(meta.get("units"), path)
    cols, units = convert_units(cols, units_spec, path)
    cols, units = lever_arm_to_angle(cols, units, meta, path)
    for k, v in cols.items():  # a conversion can overflow what was finite as written
        bad = ~np.isfinite(v)
        if bad.any():
            raise LogError(f"inf after converting to {units.get(k, 'SI')} (value too large for its unit)", path=path,
                           field=k, row=int(np.argmax(bad)) + 1)
    in_names = tuple(sorted((k for k in cols if INPUT_RE.match(k)), key=_natural_key))
    out_names = tuple(sorted((k for k in cols if OUTPUT_RE.match(k)), key=_natural_key))
    n = cols["t"].size
    u = np.column_stack([cols[k] for k in in_names]) if in_names else np.zeros((n, 0))
    y = np.column_stack([cols[k] for k in out_names]) if out_names else np.zeros((n, 0))
    return Log(t=cols["t"], u=u, y=y, meta=meta, columns=cols, units=units,
               input_names=in_names, output_names=out_names, path=str(path))


def make_log(t, u=None, y=None, *, meta: dict | None = None, extra: Mapping | None = None,
             units: dict | None = None) -> Log:
    """Build a :class:`Log` in memory (for writing or for the simulators).

    ``u`` and ``y`` may be 1-D (one channel, named ``u``/``y``) or 2-D (n, k),
    named ``u1..uk``/``y1..yk``. ``extra`` adds further named columns.

    Examples
    --------
    >>> import numpy as np
    >>> log = make_log(np.arange(3.0), u=np.zeros((3, 2)), y=np.ones(3))
    >>> log.input_names, log.output_names
    (('u1', 'u2'), ('y',))
    """
    t = np.asarray(t, dtype=float)
    cols: dict[str, np.ndarray] = {"t": t}

    def add(prefix, arr):
        if arr is None:
            return ()
        a = np.asarray(arr, dtype=float)
        if a.ndim == 1:
            cols[prefix] = a
            return (prefix,)
        names = tuple(f"{prefix}{k + 1}" for k in range(a.shape[1])) if a.shape[1] > 1 else (prefix,)
        for k, nm in enumerate(names):
            cols[nm] = a[:, k]
        return names

    in_names = add("u", u)
    out_names = add("y", y)
    for k, v in (extra or {}).items():
        cols[k] = np.asarray(v, dtype=float)
    in_names = in_names or tuple(k for k in cols if INPUT_RE.match(k))
    n = t.size
    uu = np.column_stack([cols[k] for k in in_names]) if in_names else np.zeros((n, 0))
    yy = np.column_stack([cols[k] for k in out_names]) if out_names else np.zeros((n, 0))
    un = dict(units or {})
    for fam in {signal_family(k) for k in cols} - {""}:
        un.setdefault(fam, DEFAULT_UNITS[fam])
    return Log(t=t, u=uu, y=yy, meta=dict(meta or {}), columns=cols, units=un,
               input_names=in_names, output_names=out_names)


def _units_string(log: Log) -> str:
    return " ".join(f"{k}={v}" for k, v in sorted(log.units.items()))


def save_log(path: str | Path, log: Log) -> Path:
    """Write ``log`` to ``path`` (CSV, NPZ or MAT by extension), atomically.

    The ``units`` metadata entry is set from :attr:`Log.units`, so a saved log
    loads back to the same numbers.
    """
    path = Path(path)
    suffix = path.suffix.lower()
    meta = dict(log.meta)
    meta["units"] = _units_string(log)
    if "fs" not in meta and log.n > 1:
        meta["fs"] = float(np.round(log.fs, 9))
    names = list(log.columns)
    if suffix in (".csv", ".txt"):
        with atomic_path(path) as tmp, open(tmp, "w", newline="") as fh:
            for k, v in meta.items():
                fh.write(f"# {k}: {v}\n")
            fh.write(",".join(names) + "\n")
            data = np.column_stack([log.columns[k] for k in names])
            np.savetxt(fh, data, delimiter=",", fmt="%.17g")
    elif suffix == ".npz":
        with atomic_path(path, suffix=".npz") as tmp:
            np.savez_compressed(tmp, meta=np.array(json.dumps(meta)), **log.columns)
    elif suffix == ".mat":
        import scipy.io

        with atomic_path(path, suffix=".mat") as tmp:
            scipy.io.savemat(tmp, {**log.columns, "meta": json.dumps(meta)}, oned_as="column")
    else:
        raise LogError(f"unknown log format '{path.suffix}' (use .csv, .npz or .mat)", path=path)
    return path
