"""D-K across a class of robust-performance problems: the default K step (SLICOT's claim, judged by μ) against
every K step verified, on seeded problems of the distillation problem's structure
(:func:`apt_design.synth.examples.random_rp_plant`).

Prints per problem μ (upper bound on a grid four times denser than the iteration's, peaks refined), controller
order and time of both, then the distributions of the μ difference and of the time ratio (both measured in the
same run). Usage: ``python benchmarks/dk_class.py [N] [FIRST_SEED]`` (default 12 problems from seed 100).
"""

from __future__ import annotations

import sys
import time
import warnings

import numpy as np

from apt_design.synth.dk import dk_iteration
from apt_design.synth.examples import DISTILLATION_BLOCKS, random_rp_plant


def _run(P, verified):
    t = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        r = dk_iteration(P, 2, 2, DISTILLATION_BLOCKS, verified_k=verified)
    return r, time.perf_counter() - t


def main(n: int = 12, first: int = 100) -> None:
    print(f"## D-K on {n} seeded robust-performance problems (seeds {first}-{first + n - 1}), default against "
          "every K step verified\n")
    print("| seed | states | μ default | iterations | time | μ verified K steps | iterations | time | μ diff | "
          "time ratio |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    diffs, ratios = [], []
    _run(random_rp_plant(first), False)  # warm-up: first calls (numba, solver setup) charged to neither
    for seed in range(first, first + n):
        P = random_rp_plant(seed)
        a, ta = _run(P, False)
        b, tb = _run(P, True)
        d = (a.mu_peak / b.mu_peak - 1) * 100
        diffs.append(d)
        ratios.append(ta / tb)
        print(f"| {seed} | {P.nstates} | {a.mu_peak:.4f} | {len(a.history) - 1} | {ta:.1f} s | {b.mu_peak:.4f} | "
              f"{len(b.history) - 1} | {tb:.1f} s | {d:+.2f} % | {ta / tb:.2f} |")
    d, r = np.array(diffs), np.array(ratios)
    print(f"\nμ default vs verified: median {np.median(d):+.3f} %, 95th {np.percentile(d, 95):+.3f} %, "
          f"worst {d.max():+.3f} %, best {d.min():+.3f} %")
    print(f"time default / verified: median {np.median(r):.2f}, 95th {np.percentile(r, 95):.2f}, worst {r.max():.2f}")


if __name__ == "__main__":
    main(*(int(x) for x in sys.argv[1:3]))
