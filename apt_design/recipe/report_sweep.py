"""The report's sweep section: each summary stage's table and distribution figure, and the failed trials."""

from __future__ import annotations

from pathlib import Path

from .report_images import image_lines as _img

__all__ = ["sweep_section"]


def sweep_section(L: list, recipe, st, done: dict, out) -> None:
    """Each summary stage's table and distribution figure, and the sweep's failed trials."""
    sums = st.spec.get("summaries", [])
    sums = sums if isinstance(sums, list) else [sums]
    if recipe.sweep is None and not sums:
        return
    L += ["## Sweep", ""]
    if recipe.sweep is not None:
        L += [f"{len(recipe.trials)} trials (seed {recipe.sweep.seed}); each trial's artefacts are in "
              "`trials/<id>/`, its parameters in `manifest.json`.", ""]
    for s in sums:
        rec = done[s]
        md = [a for a in rec["artefacts"] if a.endswith(".md")]
        L += [f"### {rec['summary'].get('title', s)}", ""]
        if md:
            L += (Path(out) / md[0]).read_text(encoding="utf-8").splitlines()[2:] + [""]
        for a in rec["artefacts"]:
            if a.endswith(".png"):
                _img(L, a, f"{s}: each figure's histogram and CDF over the trials; median, 95th percentile "
                           "toward the bad side and the budget marked")
