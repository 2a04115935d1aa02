"""LS-SVM pruning cost: 3000 -> 300 at step 0.05, against one plain fit and naive retraining.

Run: .venv/bin/python benchmarks/lssvm_prune.py [--naive]
All times are medians of repeated runs in this process; ratios use references timed here.
"""

from __future__ import annotations

import sys
import time
import tracemalloc

import numpy as np

from apt_design.lssvm import fit, prune, prune_naive
from apt_design.lssvm.core import rbf_kernel

N, KEEP, STEP, D = 3000, 300, 0.05, 5
GAMMA, SIGMA = 100.0, 1.0


def median_time(fn, reps=3):
    ts = []
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), out


def kkt_dense(X, y):
    n = y.size
    A = np.zeros((n + 1, n + 1))
    A[0, 1:] = A[1:, 0] = 1.0
    A[1:, 1:] = rbf_kernel(X, X, SIGMA) + np.eye(n) / GAMMA
    return np.linalg.solve(A, np.r_[0.0, y])


def main() -> None:
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (N, D))
    y = np.sin(2 * X[:, 0]) + X[:, 1] * X[:, 2] + 0.01 * rng.standard_normal(N)
    t_fit, _ = median_time(lambda: fit(X, y, GAMMA, SIGMA), 5)
    t_kkt, _ = median_time(lambda: kkt_dense(X, y), 3)
    t_prune, m = median_time(lambda: prune(X, y, GAMMA, SIGMA, KEEP, STEP), 3)
    print(f"## LS-SVM pruning {N} -> {KEEP}, step {STEP}, d = {D} (RBF)")
    print("| what | time (s) | ratio |")
    print("|---|---|---|")
    print(f"| one plain fit (Cholesky of the kernel block) | {t_fit:.3f} | 1 |")
    print(f"| one plain bordered KKT solve (dense LU) | {t_kkt:.3f} | {t_kkt / t_fit:.2f} x fit |")
    print(f"| whole pruning path (fast, in-place downdates) | {t_prune:.3f} | {t_prune / t_fit:.2f} x fit, "
          f"{t_prune / t_kkt:.2f} x KKT solve |")
    if "--naive" in sys.argv:
        t_naive, m2 = median_time(lambda: prune_naive(X, y, GAMMA, SIGMA, KEEP, STEP), 1)
        same = np.array_equal(np.sort(m.support), np.sort(m2.support))
        dpred = float(np.max(np.abs(m.predict(X) - m2.predict(X))))
        print(f"| naive retraining every round (explicit inverse) | {t_naive:.3f} | "
              f"{t_naive / t_prune:.1f} x slower than fast |")
        print(f"\nfast == naive: same support set {same}, max prediction difference {dpred:.1e}")
    tracemalloc.start()
    prune(X, y, GAMMA, SIGMA, KEEP, STEP)
    _, peak = tracemalloc.get_traced_memory()
    tracemalloc.stop()
    floor = (N + 1) ** 2 * 8
    print(f"\npeak memory of the pruning path {peak / 2**20:.0f} MiB = {peak / floor:.2f} x the bordered "
          f"matrix ({floor / 2**20:.0f} MiB)")
    Xt = rng.uniform(-1, 1, (20000, D))
    t_pred, _ = median_time(lambda: m.predict(Xt), 5)
    print(f"predict, batch of {Xt.shape[0]}: {t_pred / Xt.shape[0] * 1e9:.0f} ns per sample "
          f"({m.n_support} support vectors)")


if __name__ == "__main__":
    main()
