"""Figures of a sweep: each summarised figure's histogram and empirical CDF, the budget marked."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .figures import save_figure, subplots

__all__ = ["distribution_figure", "fleet_spread_figure"]


def distribution_figure(columns: dict, spreads: dict, path: Path, title: str = "") -> Path:
    """One row per figure: histogram (left) and empirical CDF (right) of its values across the trials,
    with the median, the 95th percentile toward the bad side and the budget as vertical lines."""
    n = max(1, len(columns))
    fig, axes = subplots(n, 2, figsize=(9, 2.3 * n), squeeze=False)
    for row, (name, vals) in zip(axes, columns.items()):
        x = np.array([v for v in vals if isinstance(v, (int, float)) and np.isfinite(v)], float)
        s = spreads[name]
        ax_h, ax_c = row
        if x.size:
            ax_h.hist(x, bins=min(30, max(5, x.size // 3)), color="#4c72b0", alpha=0.8)
            xs = np.sort(x)
            ax_c.step(xs, np.arange(1, xs.size + 1) / xs.size, where="post", color="#4c72b0")
        for ax in row:
            for v, style, lab in ((s.median, "-", "median"), (s.p95, "--", "95th (bad side)"),
                                  (s.budget, ":", "budget")):
                if v is not None and np.isfinite(v):
                    ax.axvline(v, color="k" if lab != "budget" else "#c44e52", ls=style, lw=1, label=lab)
            ax.set_xlabel(name)
            ax.grid(True, alpha=0.3)
        ax_h.set_ylabel("trials")
        ax_c.set_ylabel("fraction ≤ x")
        ax_c.set_ylim(0, 1.02)
        ax_h.set_title(f"{name}: n {s.n}" + (f", {s.missing} missing" if s.missing else ""), fontsize=9)
    axes[0][1].legend(fontsize=7, loc="lower right")
    if title:
        fig.suptitle(title)
    return save_figure(fig, path)


def fleet_spread_figure(fu, path: Path, paper_wu: float | None = 0.05) -> Path:
    """Each unit's relative distance |G_i/G₀ − 1| to the nominal unit, their envelope and the covering
    weight |W_u| the fleet controller is designed with (and the paper's constant w_u)."""
    fig, ax = subplots(figsize=(7, 3.6))
    f = fu.omega / (2 * np.pi)
    for i, r in enumerate(fu.relative):
        if i != fu.nominal:
            ax.loglog(f, r, color="0.7", lw=0.6)
    ax.loglog(f, fu.spread, color="k", lw=1.2, label="envelope (identified units)")
    ax.loglog(f, np.abs(fu.weight(1j * fu.omega)), color="#c44e52", lw=1.5, label=f"|W_u| (cover {fu.cover:g}×)")
    if paper_wu:
        ax.axhline(paper_wu, color="#4c72b0", ls="--", lw=1, label=f"paper w_u = {paper_wu:g}")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("relative error")
    ax.set_title(f"fleet spread around unit {fu.nominal}: peak {fu.peak:.3g}", fontsize=9)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    return save_figure(fig, path)
