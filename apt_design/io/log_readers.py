"""Readers of rig log files (docs/formats.md, logs): CSV with ``# key: value`` metadata, NPZ and MAT, to raw columns."""

from __future__ import annotations

import csv
import json
import re
from pathlib import Path

import numpy as np

from .limits import check_declared_rows
from ..errors import LogError
from .matlab import matlab_columns

__all__ = ["READERS", "read_csv_columns", "read_npz_columns", "read_mat_columns", "meta_from_value"]

_COLUMN_NAME = re.compile(r"[A-Za-z_][A-Za-z0-9_]{0,31}")


def read_csv_columns(path: Path) -> tuple[dict, dict]:
    """(columns, metadata) of a CSV log; malformed rows name their line."""
    meta: dict = {}
    header = None
    rows: list[list[float]] = []
    with open(path, newline="") as fh:
        for lineno, line in enumerate(fh, start=1):
            s = line.strip()
            if not s:
                continue
            if s.startswith("#"):
                if header is None and ":" in s:
                    k, v = s[1:].split(":", 1)
                    meta[k.strip()] = v.strip()
                continue
            fields = next(csv.reader([s]))
            if header is None:
                header = [f.strip() for f in fields]
                if not all(_COLUMN_NAME.fullmatch(h) for h in header):  # a file that is not a log: never echoed
                    raise LogError(f"line {lineno} is not a header of column names (letters, digits, _): not a CSV "
                                   "log", path=path)
                if len(set(header)) != len(header):
                    dup = next(h for h in header if header.count(h) > 1)
                    raise LogError(f"duplicate column in header (line {lineno})", path=path, field=dup)
                continue
            if len(fields) != len(header):
                raise LogError(f"has {len(fields)} fields, header has {len(header)} (line {lineno})",
                               path=path, row=len(rows) + 1)
            vals = []
            for name, f in zip(header, fields):
                try:
                    vals.append(float(f))
                except ValueError:
                    raise LogError(f"not a number (line {lineno})", path=path,
                                   field=name, row=len(rows) + 1) from None
            rows.append(vals)
    if header is None:
        raise LogError("no header row (expected e.g. 't,u,y')", path=path)
    data = np.array(rows, dtype=float).reshape(len(rows), len(header))
    return {h: data[:, k] for k, h in enumerate(header)}, meta


def meta_from_value(val, path) -> dict:
    """The metadata object stored as a JSON string (or a dict) in an NPZ or MAT log."""
    if isinstance(val, np.ndarray):
        val = val.item() if val.size == 1 else "".join(map(str, val.ravel()))
    if isinstance(val, bytes):
        val = val.decode()
    if isinstance(val, dict):
        return dict(val)
    try:
        meta = json.loads(str(val))
    except json.JSONDecodeError as exc:
        raise LogError(f"'meta' is not valid JSON ({exc.msg})", path=path, field="meta") from None
    if not isinstance(meta, dict):
        raise LogError("'meta' must be a JSON object", path=path, field="meta")
    return meta


def _npz_member_shape(z, key: str) -> tuple:
    """The shape an NPZ member's NPY header declares, read without loading the data."""
    try:
        with z.zip.open(f"{key}.npy") as fh:
            version = np.lib.format.read_magic(fh)
            read = {(1, 0): np.lib.format.read_array_header_1_0, (2, 0): np.lib.format.read_array_header_2_0}
            if version not in read:
                return ()
            shape, _, _ = read[version](fh)
    except Exception:  # a damaged member: loading it reports the problem
        return ()
    return tuple(shape)


def read_npz_columns(path: Path) -> tuple[dict, dict]:
    """(columns, metadata) of an NPZ log (no pickle)."""
    try:
        z = np.load(path, allow_pickle=False)
    except Exception as exc:  # zipfile / pickle errors vary by numpy version
        raise LogError(f"not a readable NPZ file ({exc.__class__.__name__})", path=path) from None
    with z:
        meta = meta_from_value(z["meta"], path) if "meta" in z.files else {}
        cols = {}
        for k in z.files:
            if k == "meta":
                continue
            check_declared_rows(_npz_member_shape(z, k), path=path, field=k)
            try:
                a = z[k]
            except ValueError as exc:  # object arrays need pickle, which is refused
                raise LogError(f"cannot be read without pickle ({exc}); store numbers", path=path, field=k) from None
            if a.ndim != 1 and not (a.ndim == 2 and 1 in a.shape):
                raise LogError(f"must be one-dimensional, has shape {a.shape}", path=path, field=k)
            if not np.issubdtype(a.dtype, np.number):
                raise LogError(f"is not numeric (dtype {a.dtype})", path=path, field=k)
            if np.iscomplexobj(a):
                raise LogError("is complex; a log holds real signals (store real and imaginary parts as two "
                               "columns)", path=path, field=k)
            cols[k] = np.asarray(a, dtype=float).ravel()
    return cols, meta


def read_mat_columns(path: Path) -> tuple[dict, dict]:
    """(columns, metadata) of a MAT log (v7 and older; the shapes MATLAB users write)."""
    import scipy.io

    try:
        raw = scipy.io.loadmat(path, squeeze_me=True, chars_as_strings=True)
    except NotImplementedError:
        raise LogError("MATLAB v7.3 (HDF5) files are not supported; save with save(..., '-v7')",
                       path=path) from None
    except Exception as exc:
        raise LogError(f"not a readable MAT file ({exc.__class__.__name__}: {exc})", path=path) from None
    cols, meta = matlab_columns(raw, path)
    if "meta" in raw:
        meta.update(meta_from_value(raw["meta"], path))
    return cols, meta


READERS = {".csv": read_csv_columns, ".txt": read_csv_columns, ".npz": read_npz_columns, ".mat": read_mat_columns}
