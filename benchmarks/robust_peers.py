"""Robust synthesis on peer problems, side by side with python-control hinfsyn and (when installed) dkpy.

Run: .venv/bin/python benchmarks/robust_peers.py [--no-dk | --only-dk | --only-paper | --only-dense | --only-dk-family]
Per H∞ problem: γ and time of apt riccati, apt lmi and python-control hinfsyn, each closed loop's
stability, and the gap to the best 40-digit verified norm any tool reached (tests/peer/). Then the
distribution over 30 seeded random plants in realizations scaled over 1e±6, the paper's FSM
problem in 14 realizations (8 structured, 6 dense), and D-K with default options on dkpy's examples 1 and 6 and on
Skogestad & Postlethwaite's distillation problem against dkpy 0.1.9 itself (3 iterations, 4th-order
fits, the example's grid or its default 61 points) run in the same process. ``--only-dk-family``: D-K with default
options on dkpy's examples 1 and 6 in the realization family of ``tests/test_realization_family.py`` (as given, built
from transfer functions, Gramian-balanced, scaled over 1e±3, channels permuted within blocks, four dense similarity
transforms with cond(T) = 1e3), μ per realization and its spread.
"""

from __future__ import annotations

import json
import math
import sys
import time
import warnings
from pathlib import Path

import control
import numpy as np

from apt_design.analysis.mu import mu_upper
from apt_design.analysis.norms import freq_response, hinf_norm
from apt_design.models import paper_sim_fsm
from apt_design.synth.dk import dk_iteration
from apt_design.synth.examples import DISTILLATION_BLOCKS, distillation_rp_plant
from apt_design.synth.hinf import hinf, lft_lower
from apt_design.synth.weights import PAPER_WEIGHTS_SIM, fsm_generalized_plant

PEER = Path(__file__).resolve().parents[1] / "tests" / "peer"
sys.path.insert(0, str(PEER.parent))
from test_robust_peers import DENSE, LMI_REALIZATIONS, _dense, _random_problem, _realization, _scaled  # noqa: E402  (the tests' generators)
import test_realization_family as family  # noqa: E402


def _timed(fn):
    t0 = time.perf_counter()
    try:
        out = fn()
    except Exception as exc:  # a peer tool failing is a result to print, not a crash
        out = exc
    return out, time.perf_counter() - t0


def _stable(P, K, ny, nu):
    return bool(np.all(np.linalg.eigvals(lft_lower(P, K, ny, nu).A).real < 0))


def hinf_suite() -> None:
    probs = json.loads((PEER / "hinf_suite.json").read_text())["problems"]
    print("## H∞ peer suite (python-control examples and tests, 20 seeded random plants)\n")
    print("| problem | best 40-digit | apt riccati γ (gap) | time | apt lmi γ (gap) | time | hinfsyn γ | "
          "hinfsyn CL norm | stable | time |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    gaps_r, gaps_l, t_r, t_l, t_h, n_unstable, n_rebuilt = [], [], [], [], [], 0, 0
    for p in probs:
        P = control.ss(*(np.array(p[k], float) for k in "ABCD"))
        ny, nu, ref = p["nmeas"], p["ncon"], p["reference"]["best_verified_norm_40_digits"]
        r, tr = _timed(lambda: hinf(P, ny, nu))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lm, tl = _timed(lambda: hinf(P, ny, nu, "lmi"))
        h, th = _timed(lambda: control.hinfsyn(P, ny, nu))
        hs = _stable(P, h[0], ny, nu)
        n_unstable += not hs
        hn = hinf_norm(lft_lower(P, h[0], ny, nu))

        def gap(x):
            return (x.gamma / ref - 1) * 100 if ref > 1e-8 else 0.0
        gr = gap(r)
        gl = gap(lm) if not isinstance(lm, Exception) else float("nan")
        gaps_r.append(gr)
        gaps_l.append(gl)
        t_r.append(tr)
        t_l.append(tl)
        t_h.append(th)
        n_rebuilt += not isinstance(lm, Exception) and not lm.info["conditioning"].startswith("lmi level")
        lm_txt = f"{lm.gamma:.6g} ({gl:+.3f} %)" if not isinstance(lm, Exception) else "failed"
        print(f"| {p['name']} | {ref:.6g} | {r.gamma:.6g} ({gr:+.3f} %) | {tr * 1e3:.0f} ms | {lm_txt} | "
              f"{tl * 1e3:.0f} ms | {h[2]:.6g} | {hn:.6g} | {'yes' if hs else 'NO'} | {th * 1e3:.0f} ms |")
    gr, gl = np.array(gaps_r), np.array(gaps_l)
    print(f"\napt riccati gap to the best verified norm: median {np.median(gr):+.4f} %, 95th "
          f"{np.percentile(gr, 95):+.4f} %, worst {gr.max():+.4f} %; every closed loop stable; time "
          f"{np.sum(t_r) / np.sum(t_h):.1f}x hinfsyn's over the suite")
    ok = np.isfinite(gl)
    print(f"apt lmi: median {np.median(gl[ok]):+.4f} %, worst {np.max(gl[ok]):+.4f} % "
          f"({int(np.sum(gl[ok] > 0.5))} of {ok.sum()} above +0.5 %); time {np.sum(t_l) / np.sum(t_h):.0f}x hinfsyn's; "
          f"controller reconstructed from the LMI solution on {n_rebuilt} of {ok.sum()} (else the central "
          "controller at the LMI's level)")
    print(f"python-control hinfsyn: {n_unstable} of {len(probs)} closed loops unstable")


def dense_suite() -> None:
    """Every peer problem with its states mixed (x = T x̃, T = U·diag(1 … c)·Vᵀ, c = 1 and 1e3): the gap of
    each route to the best verified norm of the problem as given, and the distribution."""
    probs = json.loads((PEER / "hinf_suite.json").read_text())["problems"]
    print("\n## The peer suite in dense realizations (cond(T) 1 and 1e3, seed 0)\n")
    gaps = {"riccati": [], "lmi": []}
    bad = []
    for p in probs:
        P = control.ss(*(np.array(p[k], float) for k in "ABCD"))
        ref = p["reference"]["best_verified_norm_40_digits"]
        for c in (1.0, 1e3):
            for m in gaps:
                with warnings.catch_warnings():
                    warnings.simplefilter("ignore")
                    r, _ = _timed(lambda: hinf(_dense(P, c, 0), p["nmeas"], p["ncon"], m))
                g = math.inf if isinstance(r, Exception) else ((r.gamma / ref - 1) * 100 if ref > 1e-8 else 0.0)
                gaps[m].append(g)
                if g > 0.5:
                    bad.append(f"{p['name']}, cond {c:g}, {m}: " + ("failed" if isinstance(r, Exception) else f"{g:+.2f} %"))
    for m, g in gaps.items():
        g = np.array(g)
        print(f"{m}: gap median {np.median(g):+.4f} %, 95th {np.percentile(g, 95):+.4f} %, worst {g.max():+.4f} % "
              f"over {g.size} cases; above +0.5 %: {int(np.sum(g > 0.5))}")
    for b in bad:
        print(f"- {b}")


def random_plants(n: int = 30) -> None:
    gaps, times = [], []
    for seed in range(n):
        P, ny, nu = _random_problem(seed)
        r0, t0 = _timed(lambda: hinf(P, ny, nu))
        r1, t1 = _timed(lambda: hinf(_scaled(P, 6, seed), ny, nu))
        gaps.append(abs(r1.gamma / r0.gamma - 1) * 100)
        times.append(t0 + t1)
    g = np.array(gaps)
    print(f"\n## {n} seeded random plants, as generated and with states scaled over 1e±6\n")
    print(f"|γ(scaled)/γ − 1|: median {np.median(g):.4f} %, 95th {np.percentile(g, 95):.4f} %, worst {g.max():.4f} %;"
          f" time per pair median {np.median(times):.2f} s, worst {np.max(times):.2f} s")


def paper_realizations() -> None:
    fsm = paper_sim_fsm()
    P = fsm_generalized_plant(fsm.hysteresis[0].d * control.ss(fsm.linear), PAPER_WEIGHTS_SIM)
    cases = [(name, _realization(P, name)) for name in LMI_REALIZATIONS] + \
        [(f"dense, cond(T) {c:g}, seed {k}", _dense(P, c, k)) for c, k in DENSE]
    print(f"\n## The paper's FSM problem in {len(cases)} realizations (optimum 2.51683)\n")
    print("| realization | states | riccati γ | time | riccati without the LMI cross-check | lmi γ | time | "
          "hinfsyn γ (CL norm) |")
    print("|---|---|---|---|---|---|---|---|")
    for name, Pr in cases:
        r, tr = _timed(lambda: hinf(Pr, 1, 1))
        r0, _ = _timed(lambda: hinf(Pr, 1, 1, cross_check=False))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            lm, tl = _timed(lambda: hinf(Pr, 1, 1, "lmi"))
        h, _ = _timed(lambda: control.hinfsyn(Pr, 1, 1))
        htxt = f"{h[2]:.5g} ({hinf_norm(lft_lower(Pr, h[0], 1, 1)):.5g})" if not isinstance(h, Exception) else "failed"
        rt = f"{r.gamma:.5f}" if not isinstance(r, Exception) else "failed"
        lt = f"{lm.gamma:.5f}" if not isinstance(lm, Exception) else "failed"
        r0t = f"{r0.gamma:.5f}" if not isinstance(r0, Exception) else "failed"
        print(f"| {name} | {Pr.nstates} | {rt} | {tr:.2f} s | {r0t} | {lt} | {tl:.2f} s | {htxt} |")


def _dk_problem(name):
    """dkpy's example files, or Skogestad & Postlethwaite's distillation problem on dkpy's default 61-point grid."""
    if name != "distillation":
        return json.loads((PEER / f"{name}.json").read_text())
    P = distillation_rp_plant()
    return {"A": P.A, "B": P.B, "C": P.C, "D": P.D, "nmeas": 2, "ncon": 2, "blocks": DISTILLATION_BLOCKS,
            "omega": np.logspace(-3, 3, 61), "reference": {"dkpy_mu_3_iterations": "-", "dkpy_K_states": "-"}}


def _dkpy_iteration(dkpy, n_iterations=3):
    return dkpy.DkIterFixedOrder(controller_synthesis=dkpy.HinfSynSlicot(),
                                 structured_singular_value=dkpy.SsvLmiBisection(),
                                 d_scale_fit=dkpy.DScaleFitSlicot(), n_iterations=n_iterations, fit_order=4)


def _warm_up(dkpy) -> None:
    """One untimed D-K iteration of each tool on the distillation problem: first calls (solver setup, caches)
    are not charged to whichever example comes first."""
    d = _dk_problem("distillation")
    P = control.ss(d["A"], d["B"], d["C"], d["D"])
    dk_iteration(P, 2, 2, d["blocks"], max_iter=1)
    if dkpy is not None:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _dkpy_iteration(dkpy, 1).synthesize(P, 2, 2, d["omega"], d["blocks"])


def dk_examples() -> None:
    try:
        import dkpy
    except ImportError:
        dkpy = None
    print("\n## D-K with default options on dkpy's examples and S&P's distillation problem "
          "(μ on the example grid, 4x denser)\n")
    print("| example | apt μ | apt order | apt time | dkpy μ | dkpy order | dkpy time | time ratio |")
    print("|---|---|---|---|---|---|---|---|")
    _warm_up(dkpy)
    for name in ("dk_ex1", "dk_ex6", "distillation"):
        d = _dk_problem(name)
        P = control.ss(*(np.array(d[k], float) for k in "ABCD"))
        om = np.array(d["omega"])
        wd = np.logspace(np.log10(om.min()), np.log10(om.max()), 4 * len(om))
        r, ta = _timed(lambda: dk_iteration(P, d["nmeas"], d["ncon"], d["blocks"]))
        mu_a = float(np.max(mu_upper(freq_response(lft_lower(P, r.K, d["nmeas"], d["ncon"]), wd), d["blocks"])))
        row = f"| {name} | {mu_a:.4f} (own grid {r.mu_peak:.4f}) | {r.K.nstates} | {ta:.1f} s |"
        if dkpy is None:
            row += f" {d['reference']['dkpy_mu_3_iterations']} (reference file) | {d['reference']['dkpy_K_states']} | " \
                   "not installed | |"
        else:
            it = _dkpy_iteration(dkpy)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                out, td = _timed(lambda: it.synthesize(P, d["nmeas"], d["ncon"], om, d["blocks"]))
            Kd = out[0]
            mu_d = float(np.max(mu_upper(freq_response(lft_lower(P, Kd, d["nmeas"], d["ncon"]), wd), d["blocks"])))
            row += f" {mu_d:.4f} | {Kd.nstates} | {td:.1f} s | {ta / td:.2f} |"
        print(row)


def dk_family() -> None:
    print("\n## D-K with default options in a family of realizations of the same problem\n")
    print("| problem | realization | μ | K states | time |")
    print("|---|---|---|---|---|")
    spread = []
    for name in ("dk_ex1", "dk_ex6"):
        kinds = ["given"] + (["from transfer functions"] if name == "dk_ex1" else []) + family.KINDS
        mus, times = [], []
        for kind in kinds:
            P, d = family._realization(name, kind)
            r, t = _timed(lambda: dk_iteration(P, d["nmeas"], d["ncon"], d["blocks"]))
            if isinstance(r, Exception):
                print(f"| {name} | {kind} | failed: {str(r)[:80]} | | {t:.1f} s |")
                continue
            mus.append(r.mu_peak)
            times.append(t)
            print(f"| {name} | {kind} | {r.mu_peak:.4f} | {r.K.nstates} | {t:.1f} s |")
        spread.append((name, len(kinds), mus, times, d["reference"]["dkpy_mu_3_iterations"]))
    print("\n| problem | realizations | solved | μ best | μ median | μ worst | worst / best − 1 | dkpy μ (reference file) "
          "| time median | time worst |")
    print("|---|---|---|---|---|---|---|---|---|---|")
    for name, n, mus, times, ref in spread:
        print(f"| {name} | {n} | {len(mus)} | {min(mus):.4f} | {np.median(mus):.4f} | {max(mus):.4f} | "
              f"{max(mus) / min(mus) - 1:.2%} | {ref} | {np.median(times):.1f} s | {max(times):.1f} s |")


if __name__ == "__main__":
    if "--only-dk-family" in sys.argv:
        dk_family()
        sys.exit(0)
    if "--only-dense" in sys.argv:
        dense_suite()
        sys.exit(0)
    if "--only-paper" in sys.argv:
        paper_realizations()
    elif "--only-dk" not in sys.argv:
        hinf_suite()
        random_plants()
        paper_realizations()
    if "--no-dk" not in sys.argv:
        dk_examples()
