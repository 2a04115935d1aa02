"""Figures of a MIMO loop: singular-value loop shapes on each plant and the step-response matrix."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import save_figure, subplots

__all__ = ["loop_shapes_figure", "step_matrix_figure", "uncertainty_figure", "bandwidth_trade_figure"]


def loop_shapes_figure(loops: dict, path: Path, bandwidth_hz: float | None = None) -> Path:
    """σ of L, S and T at the plant output for every plant in ``loops`` (name → :class:`MimoLoop`)."""
    fig, axes = subplots(1, 3, figsize=(11, 3.4))
    colours = ["#4c72b0", "#dd8452", "#55a868", "#c44e52", "#8172b3", "#937860"]
    for (name, lp), c in zip(loops.items(), colours * 3):
        for ax, s in zip(axes, (lp.sigma_L, lp.sigma_S, lp.sigma_T)):
            ax.loglog(lp.f, s[:, 0], color=c, lw=1.1, label=name)
            ax.loglog(lp.f, s[:, -1], color=c, lw=0.8, ls="--")
    for ax, t in zip(axes, ("σ(L) (solid max, dashed min)", "σ(S)", "σ(T)")):
        ax.set_title(t, fontsize=9)
        ax.set_xlabel("frequency (Hz)")
        ax.grid(True, which="both", alpha=0.3)
        if bandwidth_hz:
            ax.axvline(bandwidth_hz, color="0.5", ls=":", lw=1)
    axes[0].axhline(1.0, color="k", lw=0.6)
    axes[0].legend(fontsize=6)
    return save_figure(fig, path)


def step_matrix_figure(t: np.ndarray, steps: dict, path: Path) -> Path:
    """Row i, column j: output i for a unit step on reference j, one line per plant (name → (p, n, p))."""
    first = next(iter(steps.values()))
    p = first.shape[0]
    fig, axes = subplots(p, p, figsize=(3.0 * p, 2.2 * p), sharex=True)
    axes = np.atleast_2d(axes)
    for name, Y in steps.items():
        for j in range(p):
            for i in range(p):
                axes[i, j].plot(1e3 * t, Y[j, :, i], lw=1, label=name)
    for i in range(p):
        for j in range(p):
            ax = axes[i, j]
            ax.grid(True, alpha=0.3)
            ax.set_title(f"y{i + 1} for a step on r{j + 1}", fontsize=8)
            if i == j:
                ax.axhline(1.0, color="k", lw=0.5)
    for j in range(p):
        axes[-1, j].set_xlabel("time (ms)")
    axes[0, 0].legend(fontsize=6)
    return save_figure(fig, path)


def uncertainty_figure(f: np.ndarray, target: np.ndarray, weight: np.ndarray, path: Path) -> Path:
    """The identified relative spread between levels (and the reduction error) against |W_I|."""
    fig, ax = subplots(figsize=(6.5, 3.4))
    ax.loglog(f, target, color="k", lw=1.1, label="σ̄(G_red⁻¹(G_ℓ − G_red)) over the levels")
    ax.loglog(f, weight, color="#c44e52", lw=1.4, label="|W_I| (input uncertainty weight)")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("relative")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path)


def bandwidth_trade_figure(trials: list, chosen_hz: float, floor, path: Path) -> Path:
    """The bandwidth search's trade curve: μ and the worst multi-loop disk margins of each trial's design.

    Examples
    --------
    >>> import tempfile
    >>> t = [{"bandwidth_hz": b, "passed": b < 50, "mu": b / 60, "worst_disk_gm_db": 9 - b / 10,
    ...       "worst_disk_pm_deg": 60 - b / 2} for b in (10.0, 30.0, 70.0)]
    >>> bandwidth_trade_figure(t, 30.0, (3.0, 30.0), Path(tempfile.mkdtemp()) / "b.png").exists()
    True
    """
    ok = [t for t in trials if np.isfinite(t["mu"])]
    f = np.array([t["bandwidth_hz"] for t in ok])
    fig, axes = subplots(1, 2, figsize=(8.0, 3.2))
    for ax, key, lim, label in ((axes[0], "mu", 1.0, "robust-performance μ"),
                                (axes[1], "worst_disk_gm_db", floor[0], "worst disk GM (dB)")):
        y = np.array([t[key] for t in ok])
        passed = np.array([t["passed"] for t in ok], bool)
        ax.semilogx(f[passed], y[passed], "o", color="#4c72b0", label="kept the floor")
        ax.semilogx(f[~passed], y[~passed], "x", color="#c44e52", label="refused")
        ax.axhline(lim, color="k", lw=0.6, ls="--", label="limit")
        ax.axvline(chosen_hz, color="#55a868", lw=1.0, label=f"chosen {chosen_hz:.3g} Hz")
        ax.set_xlabel("bandwidth (Hz)")
        ax.set_ylabel(label)
        ax.grid(True, which="both", alpha=0.3)
    axes[0].legend(fontsize=7, loc="best")
    return save_figure(fig, path)
