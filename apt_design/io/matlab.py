"""MATLAB's shapes of a log, mapped onto the log columns (t, u1..um, y1..yp).

What users save from MATLAB: ``u`` and ``y`` as n×m matrices (one column per channel, or one row
per channel when that is the shorter side), a sample time ``Ts`` (or a rate ``fs``) instead of a
time column, and System Identification Toolbox ``iddata``-like structs saved with ``save(...,
'-v7')`` after ``struct(data)``: fields ``InputData``, ``OutputData``, ``Ts`` (and ``Tstart``),
or ``u``, ``y``, ``t``/``Ts``. A struct is one level deep; its fields are read as top-level
variables.
"""

from __future__ import annotations

import numpy as np

from ..errors import LogError

__all__ = ["IDDATA_FIELDS", "matlab_columns", "save_mat"]

IDDATA_FIELDS = {"InputData": "u", "OutputData": "y", "Ts": "Ts", "Tstart": "Tstart", "SamplingInstants": "t"}
"""iddata field names and the log names they become."""


def _unpack_structs(raw: dict, path) -> dict:
    out = {}
    for k, v in raw.items():
        a = np.asarray(v)
        if a.dtype.names:  # a MATLAB struct (record array)
            if a.size != 1:
                raise LogError(f"is a struct array of {a.size} elements; save one experiment per file",
                               path=path, field=k)
            for f in a.dtype.names:
                name = IDDATA_FIELDS.get(f, f)
                if name in out or name in raw:
                    raise LogError(f"field '{f}' clashes with a variable of the same name", path=path, field=k)
                out[name] = a[f].item() if a[f].dtype == object else a[f]
        else:
            out[k] = v
    return out


def _channels(k: str, a: np.ndarray, path, n_hint: int | None) -> dict:
    """A 2-D ``u``/``y`` matrix split into ``k1..km`` (samples along the longer side, or along the side
    matching the time column's length)."""
    if a.ndim != 2:
        raise LogError(f"must be a vector or a samples×channels matrix, has shape {a.shape}", path=path, field=k)
    if n_hint is not None and a.shape[0] != n_hint and a.shape[1] == n_hint:
        a = a.T
    elif n_hint is None and a.shape[1] > a.shape[0]:
        a = a.T
    return {f"{k}{j + 1}": np.asarray(a[:, j], float) for j in range(a.shape[1])}


def matlab_columns(raw: dict, path) -> tuple[dict, dict]:
    """Columns and metadata of a loaded MAT file (``scipy.io.loadmat(..., squeeze_me=True)``).

    Examples
    --------
    >>> cols, meta = matlab_columns({"u": np.ones((4, 2)), "y": np.zeros(4), "Ts": 0.5}, "x.mat")
    >>> sorted(cols), cols["t"].tolist()
    (['t', 'u1', 'u2', 'y'], [0.0, 0.5, 1.0, 1.5])
    """
    raw = _unpack_structs({k: v for k, v in raw.items() if not k.startswith("__")}, path)
    meta, cols, mats = {}, {}, {}
    for k, v in raw.items():
        if k == "meta":
            continue
        a = np.asarray(v)
        if a.dtype.kind in "US" or a.dtype == object:
            meta[k] = str(a)  # a string variable is metadata, e.g. device='fsm'
            continue
        if not np.issubdtype(a.dtype, np.number) and a.dtype != bool:
            raise LogError(f"is not numeric (dtype {a.dtype})", path=path, field=k)
        if np.iscomplexobj(a):
            raise LogError("is complex; a log holds real signals (store real and imaginary parts as two "
                           "columns)", path=path, field=k)
        if a.ndim > 1 and 1 not in a.shape:
            if k not in ("u", "y"):
                raise LogError(f"must be a vector, has shape {a.shape}", path=path, field=k)
            mats[k] = a.astype(float)
        else:
            cols[k] = np.atleast_1d(a.astype(float)).ravel()
    n_hint = cols["t"].size if "t" in cols else None
    for k, a in mats.items():
        split = _channels(k, a, path, n_hint)
        clash = sorted(set(split) & set(cols))
        if clash:
            raise LogError(f"a {a.shape} matrix and a column '{clash[0]}' both given", path=path, field=k)
        cols.update(split)
    fs_given = _time_from_sample_time(cols, path)
    if fs_given is not None:
        meta.setdefault("fs", fs_given)  # checked against t by the validation
    return cols, meta


def _time_from_sample_time(cols: dict, path) -> float | None:
    """``t`` from ``Ts`` (s) or ``fs`` (Hz) and ``Tstart`` when the file has no time column; with a time
    column, the rate they state (for the validation to check), else None."""
    ts, t0 = cols.pop("Ts", None), cols.pop("Tstart", None)
    fs = cols.pop("fs", None) if ("fs" in cols and cols["fs"].size == 1) else None
    if "t" in cols:
        return (1.0 / float(ts[0]) if ts is not None and float(ts[0]) > 0 else
                float(fs[0]) if fs is not None else None)
    if ts is None and fs is None:
        return None  # the validation names the missing time column
    step = float(ts[0]) if ts is not None else 1.0 / float(fs[0])
    if not (np.isfinite(step) and step > 0):
        raise LogError(f"sample time {step:g} s is not a positive number", path=path,
                       field="Ts" if ts is not None else "fs")
    n = max(v.size for v in cols.values()) if cols else 0
    cols["t"] = (0.0 if t0 is None else float(t0[0])) + step * np.arange(n)
    return None


def save_mat(path, variables: dict):
    """Write ``variables`` (names to arrays, numbers or strings) as a MATLAB v5 MAT file, atomically
    (``load(path)`` in MATLAB or Octave; ``None`` values are left out).

    Examples
    --------
    >>> import tempfile, pathlib, scipy.io
    >>> p = save_mat(pathlib.Path(tempfile.mkdtemp()) / "k.mat", {"A": np.eye(2), "Ts": 1e-4, "name": "k"})
    >>> float(scipy.io.loadmat(p)["Ts"][0, 0])
    0.0001
    """
    import scipy.io

    from .atomic import atomic_path

    clean = {k: v for k, v in variables.items() if v is not None}
    with atomic_path(path, suffix=".mat") as tmp:
        scipy.io.savemat(tmp, clean, do_compression=True, oned_as="column")
    return path
