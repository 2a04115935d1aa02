"""Measured frequency responses from files: a network analyser's export or another tool's FRD.

CSV (one header row; ``#`` lines are comments) or NPZ/MAT with ``f`` (Hz, increasing, positive) and
the response as ``re``/``im`` or ``mag``/``phase_deg`` (SISO), or, in NPZ/MAT, ``G`` complex of
shape (nf,), (nf, p, m) or MATLAB's frd layout (p, m, nf). Reading only; the fit is in
:mod:`apt_design.identify.frd`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..errors import LogError
from .files import not_a_file

__all__ = ["load_frf"]


def _columns(path: Path) -> dict:
    suffix = path.suffix.lower()
    if suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    if suffix == ".mat":
        import scipy.io

        raw = scipy.io.loadmat(path, squeeze_me=True)
        return {k: np.asarray(v) for k, v in raw.items() if not k.startswith("__")}
    if suffix in (".csv", ".txt"):
        lines = [ln for ln in path.read_text(encoding="utf-8").splitlines() if ln.strip() and not ln.startswith("#")]
        if len(lines) < 2:
            raise LogError("needs a header row and at least one data row", path=path)
        head = [h.strip() for h in lines[0].split(",")]
        try:
            data = np.array([[float(x) for x in ln.split(",")] for ln in lines[1:]])
        except ValueError as exc:
            raise LogError(f"non-numeric cell ({exc})", path=path) from None
        if data.ndim != 2 or data.shape[1] != len(head):
            raise LogError(f"rows do not have the header's {len(head)} fields", path=path)
        return {h: data[:, k] for k, h in enumerate(head)}
    raise LogError(f"unknown FRF file type '{suffix}' (CSV, NPZ or MAT)", path=path)


def _response(cols: dict, nf: int, path) -> np.ndarray:
    if "G" in cols:
        G = np.asarray(cols["G"])
        if not np.iscomplexobj(G) and G.dtype.kind not in "fi":
            raise LogError(f"is not numeric (dtype {G.dtype})", path=path, field="G")
        G = G.astype(complex)
        if G.ndim == 1:
            G = G[:, None, None]
        elif G.ndim == 3 and G.shape[0] != nf and G.shape[2] == nf:
            G = np.moveaxis(G, 2, 0)  # MATLAB/python-control (p, m, nf)
        if G.ndim != 3 or G.shape[0] != nf:
            raise LogError(f"shape {G.shape} does not match {nf} frequencies", path=path, field="G")
        return G
    if "re" in cols and "im" in cols:
        return (np.asarray(cols["re"], float) + 1j * np.asarray(cols["im"], float))[:, None, None]
    if "mag" in cols and "phase_deg" in cols:
        ph = np.asarray(cols["phase_deg"], float)
        if ph.size >= 10 and np.all(np.isfinite(ph)) and np.ptp(ph) > 0 and np.max(np.abs(ph)) <= np.pi * 1.001 and \
                np.ptp(np.log(np.maximum(np.abs(np.asarray(cols["mag"], float)), 1e-300))) > np.log(3.0):
            raise LogError(f"stays within ±π (largest |value| {np.max(np.abs(ph)):.4g}) while the magnitude changes "
                           "threefold: radians, not degrees; convert the column to degrees", path=path,
                           field="phase_deg")
        return (np.asarray(cols["mag"], float) * np.exp(1j * np.radians(ph)))[:, None, None]
    raise LogError("missing response: give G, or re and im, or mag and phase_deg", path=path, field="G")


def load_frf(path) -> tuple[np.ndarray, np.ndarray]:
    """Frequencies (Hz) and response (nf, p, m) from a file.

    Examples
    --------
    >>> import tempfile, pathlib
    >>> p = pathlib.Path(tempfile.mkdtemp()) / "g.csv"
    >>> _ = p.write_text("f,re,im\\n10,1,0\\n100,0.5,-0.5\\n")
    >>> f, G = load_frf(p)
    >>> f.tolist(), G.shape
    ([10.0, 100.0], (2, 1, 1))
    """
    path = Path(path)
    if not path.is_file():
        raise LogError(not_a_file(path), path=path)
    cols = _columns(path)
    if "f" not in cols:
        raise LogError("missing column (frequency in Hz)", path=path, field="f")
    f = np.asarray(cols["f"], float).ravel()
    G = _response(cols, f.size, path)
    for name, arr in (("f", f), ("G", G)):
        bad = ~np.isfinite(arr)
        if bad.any():
            raise LogError("NaN or inf value", path=path, field=name, row=int(np.argwhere(bad)[0][0]) + 1)
    if np.any(f <= 0) or np.any(np.diff(f) <= 0):
        k = int(np.argmax(f <= 0)) if np.any(f <= 0) else int(np.argmax(np.diff(f) <= 0)) + 1
        raise LogError("frequencies must be positive and increasing", path=path, field="f", row=k + 1)
    return f, G
