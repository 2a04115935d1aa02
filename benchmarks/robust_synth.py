"""Cost and accuracy of the robust synthesis: H∞ (Riccati, LMI) and D-K iteration.

Run: .venv/bin/python benchmarks/robust_synth.py
Times are ratios to one plain Riccati solve (python-control hinfsyn) of the same problem in this run.
"""

from __future__ import annotations

import time

import control
import numpy as np

from apt_design.models import paper_sim_fsm
from apt_design.analysis.margins import loop_margins
from apt_design.analysis.mu import mu_upper, mu_upper_sequential
from apt_design.synth.dk import closed_loop_frf, dk_iteration
from apt_design.synth.reduction import reduce_with_mu
from apt_design.synth.examples import DISTILLATION_BLOCKS, distillation_rp_plant
from apt_design.synth.hinf import hinf, hinf_norm, lft_lower
from apt_design.stages.robust import FSM_BLOCKS
from apt_design.synth.weights import PAPER_WEIGHTS_SIM, fsm_generalized_plant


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
    M = closed_loop_frf(P, dk.K, 2, 2, w)
    t_b, mb = timed(lambda: mu_upper(M, DISTILLATION_BLOCKS))
    t_s, ms = timed(lambda: mu_upper_sequential(M, DISTILLATION_BLOCKS), 1)
    print(f"\nμ upper bound of the D-K closed loop, {w.size} frequencies: batched {t_b * 1e3:.1f} ms, one scipy BFGS "
          f"per frequency {t_s * 1e3:.0f} ms ({t_s / t_b:.0f}x); largest relative difference "
          f"{np.max(np.abs(mb / ms - 1)):.1e}")
    fsm = paper_sim_fsm()
    G = fsm.hysteresis[0].d * control.ss(fsm.linear)
    P0 = fsm_generalized_plant(G, PAPER_WEIGHTS_SIM)
    t_ref0, (_, _, g_plain, _) = timed(lambda: control.hinfsyn(P0, 1, 1))
    t_f, f = timed(lambda: hinf(P0, 1, 1, "riccati"))
    t_fl, fl = timed(lambda: hinf(P0, 1, 1, "lmi"), 1)
    print("\n## The paper's FSM problem (weights of docs/physics.md, controllers as printed, 8 states, 1e-4 to 1e4 rad/s)")
    K0 = control.hinfsyn(P0, 1, 1)[0]
    print(f"- plain python-control hinfsyn: claims γ {g_plain:.5f}; its controller's true closed-loop norm "
          f"{hinf_norm(lft_lower(P0, K0, 1, 1)):.4g}")
    print(f"- hinf riccati: verified γ {f.gamma:.5f} (optimum {f.gamma_solver:.5f}, central controller at "
          f"+{100 * f.info['gamma_backoff']:.3g} %), {t_f * 1e3:.0f} ms = {t_f / t_ref0:.1f} plain solves; attempts: "
          + "; ".join(f.info["attempts"]))
    print(f"- hinf lmi: γ_LMI {fl.info['gamma_lmi']:.5f} ({100 * (fl.info['gamma_lmi'] / f.gamma_solver - 1):+.2f} % "
          f"vs Riccati), verified γ {fl.gamma:.5f}; {t_fl:.2f} s = {t_fl / t_ref0:.0f} plain solves; LMI solves "
          "(states rescaled between them): " + ", ".join(f"{g:.5f} ({st})" for g, st in fl.info["lmi_passes"]))
    dly = control.ss(control.tf(*control.pade(1.5 / 1e4, 6)))
    print("\nThe weights are unit-dependent (w2 weighs volts against the error in the plant's output unit); "
          "H-infinity loop of d*GL*K per design scale (the design is done on scale*d*GL):")
    print("| design scale | γ | GM (dB) | PM (°) | crossover (Hz) | GM, PM with the 1.5-sample delay |")
    print("|---|---|---|---|---|---|")
    for sc in (1.0, 1e-3, 5e-4, 2e-4, 1e-4):
        r = hinf(fsm_generalized_plant(sc * G, PAPER_WEIGHTS_SIM), 1, 1)
        K = sc * r.K
        m = loop_margins(control.series(K, G))
        md = loop_margins(control.series(K, G, dly))
        print(f"| {sc:g} | {r.gamma:.4f} | {m.gain_margin_db:.2f} | {m.phase_margin_deg:.1f} | {m.crossover_hz:.1f} | "
              f"{md.gain_margin_db:.2f} dB, {md.phase_margin_deg:.1f}° |")
    sc = 2e-4
    P = fsm_generalized_plant(sc * G, PAPER_WEIGHTS_SIM)
    lam = np.abs(np.linalg.eigvals(P.A))
    om = np.logspace(np.log10(lam.min()) - 1, np.log10(lam.max()) + 1, 160)
    t_d, d = timed(lambda: dk_iteration(P, 1, 1, FSM_BLOCKS, omega=om, max_iter=6), 1)
    t_red, red = timed(lambda: reduce_with_mu(P, d.K, 1, 1, FSM_BLOCKS, om, mu_full=d.mu_peak), 1)
    K = sc * red.K
    m = loop_margins(control.series(K, G))
    md = loop_margins(control.series(K, G, dly))
    print(f"\nD-K at design scale {sc:g} (the recipe's): μ per iteration "
          f"{', '.join(f'{h:.4f}' for h in d.history)}; returned K μ {d.mu_peak:.4f} (lower bound "
          f"{d.info['mu_lower_peak']:.4f}); {t_d:.2f} s = {t_d / t_ref0:.0f} plain solves")
    print(f"balanced truncation with μ re-checked: order {red.order_full} -> {red.order}, μ {red.mu_peak:.4f} "
          f"({t_red:.2f} s)")
    print(f"loop d*GL*K of the reduced controller: GM {m.gain_margin_db:.2f} dB, PM {m.phase_margin_deg:.1f}° at "
          f"{m.crossover_hz:.1f} Hz; with the delay GM {md.gain_margin_db:.2f} dB, PM {md.phase_margin_deg:.1f}° "
          "(paper composite 4.4 dB, 50°; PI baseline 1.9 dB, 52°)")
    # the recipe's design: the 1.5-sample delay of the 10 kHz loop in the design plant (second-order Padé)
    Gdl = control.series(control.ss(control.tf(*control.pade(1.5 / 1e4, 2))), sc * G)
    Pd = fsm_generalized_plant(Gdl, PAPER_WEIGHTS_SIM)
    lam = np.abs(np.linalg.eigvals(Pd.A))
    omd = np.logspace(np.log10(lam.min()) - 1, np.log10(lam.max()) + 1, 160)
    t_dd, dd = timed(lambda: dk_iteration(Pd, 1, 1, FSM_BLOCKS, omega=omd, max_iter=6), 1)
    redd = reduce_with_mu(Pd, dd.K, 1, 1, FSM_BLOCKS, omd, mu_full=dd.mu_peak)
    md = loop_margins(control.series(sc * redd.K, G, dly))
    print(f"\nD-K with the sampling delay in the design plant (the recipe's design_delay): μ per iteration "
          f"{', '.join(f'{h:.4f}' for h in dd.history)}; {t_dd:.2f} s; order {redd.order_full} -> {redd.order} "
          f"(μ {redd.mu_peak:.4f}); loop with the delay GM {md.gain_margin_db:.2f} dB, PM {md.phase_margin_deg:.1f}° "
          f"at {md.crossover_hz:.1f} Hz")
    print("closed-loop rise times on the nonlinear FSM: see the recipe's results.json (make demo)")


if __name__ == "__main__":
    main()
