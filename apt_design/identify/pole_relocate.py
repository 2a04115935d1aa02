"""Spare modes of a pole schedule moved to where the fit's error is, before the output-error refinement.

A vector fit on a dense, noisy FRF places some of its poles where they do almost nothing: lightly
damped modes on the low-frequency lines, or clusters hugging a strong resonance. They are not
harmless to the refinement that follows (:mod:`.pole_refine`): a local search must drag such a pole
across the band to use it, and whether it does can depend on rounding: on CubeSpec's 40-pole schedule
two equivalent forms of the same MINPACK search ended at relative FRF errors of 4.1 % and 5.2 %
(``benchmarks/identify_cubespec.py --sensitivity``), by whether four modes at 9–26 Hz were dragged
to where they were needed.

Here a mode is *spare* when leaving it out (the other residues refitted) raises the relative FRF
error by less than ``tol`` of itself. Spare modes are taken out, then put back one at a time at the
frequency where the remaining error is largest (a moving average over 2 % of the lines, away from
the frequencies already chosen), damped at ``zeta``, with a schedule that the refinement may move.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .pole_refine import ScheduleProblem

__all__ = ["Relocation", "relocate_spare_modes"]


@dataclass(frozen=True)
class Relocation:
    """Schedule after :func:`relocate_spare_modes` (``s0``, ``c``, ``moving`` as given, spare modes moved)."""

    s0: np.ndarray
    c: np.ndarray
    moving: np.ndarray
    spare_hz: tuple  # where the spare modes were
    placed_hz: tuple  # where they were put
    rel_error_before: float
    rel_error_after: float


def _problem(blocks, s0, c, fs, moving, level_residues, keep):
    real = np.abs(s0.imag) <= 1e-10
    pb = ScheduleProblem(blocks, real[keep], moving[keep], fs, [np.ones(b[0].size) for b in blocks], level_residues)
    s_lo, s_hi = (s0 + c * pb.lo)[keep], (s0 + c * pb.hi)[keep]
    M, B, _, X, _ = pb.solve(np.concatenate([s_lo.real, s_lo.imag, s_hi.real, s_hi.imag]))
    return B - M @ X, np.linalg.norm(B)


def _errors_without_each(blocks, s0, c, fs, moving, level_residues, modes):
    """(‖residual‖ of the whole fit, ‖B‖, ‖residual‖ without each of ``modes``), the refits all from one QR:
    leaving out the column group J raises the residual sum of squares by tr(X_Jᵀ (S_JJ)⁻¹ X_J),
    S = (MᵀM)⁻¹ = R⁻¹R⁻ᵀ (Frisch-Waugh); with an ill-conditioned R each fit is solved again instead."""
    real = np.abs(s0.imag) <= 1e-10
    pb = ScheduleProblem(blocks, real, moving, fs, [np.ones(b[0].size) for b in blocks], level_residues)
    s_lo, s_hi = s0 + c * pb.lo, s0 + c * pb.hi
    M, B, Q, X, _ = pb.solve(np.concatenate([s_lo.real, s_lo.imag, s_hi.real, s_hi.imag]))
    rss = float(np.sum((B - M @ X) ** 2))
    whole, tot = np.sqrt(rss), float(np.linalg.norm(B))
    R = Q.T @ M
    if np.linalg.cond(R) > 1e8:
        out = []
        for k in modes:
            keep = np.ones(s0.size, bool)
            keep[k] = False
            out.append(float(np.linalg.norm(_problem(blocks, s0, c, fs, moving, level_residues, keep)[0])))
        return whole, tot, np.array(out)
    Ri = np.linalg.inv(R)
    S = Ri @ Ri.T
    n_lin = X.shape[0] // 2 if level_residues else X.shape[0]
    out = []
    for k in modes:
        J = [pb.ci[k]] + ([] if real[k] else [pb.ci[k] + 1])
        J = J + [j + n_lin for j in J] if level_residues else J
        XJ = X[J]
        out.append(np.sqrt(rss + float(np.sum(XJ * np.linalg.solve(S[np.ix_(J, J)], XJ)))))
    return whole, tot, np.array(out)


def _error_spectrum(E, blocks):
    """Squared error per line, summed over levels, elements and real/imaginary parts."""
    e2, row = 0.0, 0
    for z, _, _ in blocks:
        nf = z.size
        e2 = e2 + np.sum(E[row:row + nf] ** 2, axis=1) + np.sum(E[row + nf:row + 2 * nf] ** 2, axis=1)
        row += 2 * nf
    return e2


def relocate_spare_modes(blocks, s0: np.ndarray, c: np.ndarray, fs: float, moving: np.ndarray, *,
                         level_residues: bool = False, tol: float = 0.01, zeta: float = 0.05) -> Relocation:
    """Move the schedule's spare complex modes to where the fit's error is largest (module docstring).

    Parameters
    ----------
    blocks : sequence of (z, G, level)
        As :func:`.pole_refine.refine_schedule`'s; every level must have the same lines.
    s0, c, moving : ndarray
        The schedule (continuous poles at level 0, their slopes, which modes move with the level).
    tol : float
        A mode is spare when the fit without it is worse by less than this fraction of its error.
    zeta : float
        Damping ratio of a relocated mode's start.

    Examples
    --------
    >>> fs = 1000.0
    >>> f = np.linspace(5, 450, 400); z = np.exp(2j * np.pi * f / fs)
    >>> s = np.array([-30 + 2j * np.pi * 120, -20 + 2j * np.pi * 300])
    >>> p = np.exp(s / fs)
    >>> G = sum(1 / (z - q) + 1 / (z - q.conj()) for q in p)[:, None, None]
    >>> start = np.array([s[0], -1 + 2j * np.pi * 8])  # the second mode misplaced at 8 Hz
    >>> out = relocate_spare_modes([(z, G, 0.0)], start, np.zeros(2), fs, np.zeros(2, bool))
    >>> out.spare_hz, abs(out.placed_hz[0] - 300) < 10
    ((8.0,), True)
    """
    s0, c, moving = np.array(s0, complex), np.array(c, complex), np.array(moving, bool)
    real = np.abs(s0.imag) <= 1e-10
    everything = np.ones(s0.size, bool)
    cand = np.flatnonzero(~real)
    whole, tot, without = _errors_without_each(blocks, s0, c, fs, moving, level_residues, cand)
    err0, without = whole / tot, without / tot
    spare = [int(k) for k, e in zip(cand, without) if e < (1 + tol) * err0]
    f = np.angle(blocks[0][0]) * fs / (2 * np.pi)
    spare_hz = tuple(round(float(abs(s0[k].imag)) / (2 * np.pi), 1) for k in spare)
    keep = everything.copy()
    keep[spare] = False
    w = max(5, int(0.02 * f.size))
    blocked = np.zeros(f.size, bool)
    placed = []
    for k in spare:
        E, _ = _problem(blocks, s0, c, fs, moving, level_residues, keep)
        sm = np.convolve(_error_spectrum(E, blocks), np.ones(w) / w, mode="same")
        sm[blocked] = -1.0
        fk = float(f[int(np.argmax(sm))])
        blocked |= np.abs(f - fk) <= 0.03 * fk
        s0[k], c[k], moving[k], keep[k] = 2 * np.pi * fk * (-zeta + 1j), 0.0, True, True
        placed.append(round(fk, 1))
    E, _ = _problem(blocks, s0, c, fs, moving, level_residues, everything)
    return Relocation(s0, c, moving, spare_hz, tuple(placed), err0, float(np.linalg.norm(E)) / tot)
