"""The fleet study of recipes/fleet.yaml: 50 units, one robust controller against one per unit.

Runs ``apt-run recipes/fleet.yaml`` into ``--out`` (default: a fresh temporary folder, so the time
is a full run; an existing folder reuses its finished stages) and prints the wall time, the fleet
controller's spread and μ, and the fleet summary table (median, 95th percentile toward the bad side,
worst, the units over the budget).

    python benchmarks/fleet_study.py [--out DIR] [--jobs N]
"""

from __future__ import annotations

import argparse
import json
import tempfile
import time
from pathlib import Path

from apt_design.recipe import run_recipe

ROOT = Path(__file__).resolve().parent.parent


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--out", type=Path, default=None)
    ap.add_argument("--jobs", type=int, default=None)
    a = ap.parse_args()
    out = a.out or Path(tempfile.mkdtemp(prefix="apt-fleet-")) / "fleet"
    t0 = time.perf_counter()
    m = run_recipe(ROOT / "recipes" / "fleet.yaml", out, jobs=a.jobs)
    wall = time.perf_counter() - t0
    work = sum(r.get("seconds", 0.0) for r in m["stages"].values() if "trials" not in r)
    for t in m["sweep"]["results"]:
        cache = out / "trials" / t["trial"] / ".apt-cache.json"
        if cache.is_file():
            work += sum(r.get("seconds", 0.0) for r in json.loads(cache.read_text()).values())
    f = m["stages"]["fleet_mu"]["summary"]
    print(f"recipes/fleet.yaml: {m['sweep']['trials']} units, {m['sweep']['failed']} failed; the stages' own time "
          f"{work / 60:.1f} min (summed over the processes, as first run); this invocation {wall / 60:.1f} min wall"
          + (f" (reusing the finished stages in {a.out})" if a.out else ""))
    print(f"fleet controller: designed on unit {f['nominal_trial']}, identified spread peak {f['fleet_spread_peak']:.3f}, "
          f"mu {f['mu_peak']:.3f}, {f.get('order_reduced', f.get('order_full'))} states, GM/PM with the delay "
          f"{f['gain_margin_db_with_delay']:.2f} dB / {f['phase_margin_deg_with_delay']:.1f} deg on its nominal unit")
    _spread_detail(out, m)
    print()
    print((out / "fleet_summary.md").read_text().split("\n", 2)[2].strip())


def _spread_detail(out: Path, m: dict) -> None:
    """Where the identified spread peaks, and the covering weight at a few frequencies."""
    import control
    import numpy as np

    from apt_design.models.modelfile import load_fsm_model
    from apt_design.synth.fleet import fleet_uncertainty

    ok = [t["trial"] for t in m["sweep"]["results"] if t["ok"]]
    models = [load_fsm_model(out / "trials" / t / "unit_model.json") for t in ok]
    fu = fleet_uncertainty([md.nominal_slope[0] * control.ss(md.linear) for md in models], cover=1.2)
    f = fu.omega / (2 * np.pi)
    i, k = np.unravel_index(np.argmax(fu.relative), fu.relative.shape)
    low = f < 1000
    near = [p for p in np.abs(control.poles(models[i].linear)) / (2 * np.pi) if abs(p / f[k] - 1) < 0.1]
    zeros = [z for z in np.abs(control.zeros(models[i].linear)) / (2 * np.pi) if abs(z / f[k] - 1) < 0.1]
    print(f"spread: peak {fu.peak:.3f} at {f[k]:.0f} Hz from {ok[i]} ({models[i].linear.nstates} states; its poles "
          f"{', '.join(f'{p:.0f}' for p in sorted(set(np.round(near))))} Hz and zeros "
          f"{', '.join(f'{z:.0f}' for z in sorted(set(np.round(zeros))))} Hz near it); below 1 kHz "
          f"{fu.spread[low].max():.3f} at {f[low][np.argmax(fu.spread[low])]:.0f} Hz")
    W = fu.weight
    print("covering weight |W_u|: " + ", ".join(f"{abs(complex(W(2j * np.pi * fr))):.2f} at {fr:g} Hz"
                                               for fr in (10, 100, 300, 1000)) +
          f", {abs(complex(W(2j * np.pi * 1e6))):.2f} at high frequency")


if __name__ == "__main__":
    main()
