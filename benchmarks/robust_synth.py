"""Cost and accuracy of the robust synthesis: H∞ (Riccati, LMI) and D-K iteration.

Run: .venv/bin/python benchmarks/robust_synth.py
Times are ratios to one plain Riccati solve (python-control hinfsyn) of the same problem in this run.
"""

from __future__ import annotations

import time

import control
import numpy as np

from apt_design.models import paper_sim_fsm
from apt_design.synth.dk import dk_iteration
from apt_design.synth.examples import DISTILLATION_BLOCKS, distillation_rp_plant
from apt_design.synth.hinf import hinf, hinf_fsm
from apt_design.synth.weights import PAPER_WEIGHTS_SIM


def timed(fn, reps=3):
    ts, out = [], None
    for _ in range(reps):
        t0 = time.perf_counter()
        out = fn()
        ts.append(time.perf_counter() - t0)
    return float(np.median(ts)), out


def main() -> None:
    P = distillation_rp_plant()
    t_ref, (K, CL, g_ref, _) = timed(lambda: control.hinfsyn(P, 2, 2))
    t_r, r = timed(lambda: hinf(P, 2, 2, "riccati"))
    t_l, l = timed(lambda: hinf(P, 2, 2, "lmi"), 1)
    w = np.logspace(-3, 3, 120)
    t_dk, dk = timed(lambda: dk_iteration(P, 2, 2, DISTILLATION_BLOCKS, omega=w), 1)
    print("## Skogestad & Postlethwaite distillation column, robust performance (6 states, 2 scalar "
          "uncertainties + 2x2 performance block)")
    print("| step | result | time | ratio to one plain Riccati solve |")
    print("|---|---|---|---|")
    print(f"| plain python-control hinfsyn | γ {g_ref:.5f} (unverified) | {t_ref * 1e3:.1f} ms | 1 |")
    print(f"| apt-design hinf riccati (verified) | γ {r.gamma:.5f} | {t_r * 1e3:.1f} ms | {t_r / t_ref:.1f} |")
    print(f"| apt-design hinf lmi (Clarabel) | γ_LMI {l.info['gamma_lmi']:.5f} "
          f"({100 * (l.info['gamma_lmi'] / r.gamma_solver - 1):+.3f} % vs Riccati) | {t_l * 1e3:.0f} ms | "
          f"{t_l / t_ref:.0f} |")
    print(f"| D-K iteration | μ per iteration {', '.join(f'{h:.4f}' for h in dk.history)}; returned K: μ "
          f"{dk.mu_peak:.4f} (lower bound {dk.info['mu_lower_peak']:.4f}); book: 1.02 after 3 | {t_dk:.2f} s | "
          f"{t_dk / t_ref:.0f} |")
    fsm = paper_sim_fsm()
    G = fsm.hysteresis[0].d * control.ss(fsm.linear)
    t_f, f = timed(lambda: hinf_fsm(G, PAPER_WEIGHTS_SIM), 1)
    print("\n## The paper's FSM problem (weights of SPEC 4.3 as printed, 8 states, 1e-4 to 1e4 rad/s)")
    print("\n".join(f"- {a}" for a in f.info["attempts"]))
    print(f"- returned: γ {f.gamma:.5f} verified, weight poles moved to −{f.info['weight_eps']:g} rad/s, "
          f"γ with the original weights {f.info['gamma_original_weights']:.4g}; {t_f:.2f} s")


if __name__ == "__main__":
    main()
