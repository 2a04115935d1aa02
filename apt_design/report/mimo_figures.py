"""Figures of a MIMO loop: singular-value loop shapes on each plant and the step-response matrix."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import save_figure, subplots

__all__ = ["loop_shapes_figure", "step_matrix_figure", "uncertainty_figure"]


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
    fig.tight_layout()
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
    fig.tight_layout()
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
    fig.tight_layout()
    return save_figure(fig, path)
