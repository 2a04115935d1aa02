"""The H∞ γ LMIs assembled directly for Clarabel against the same program through cvxpy, timed in one run.

Run: .venv/bin/python benchmarks/lmi_assembly.py [--repeat 3]

On the paper's H∞ problem (the paper's weights of docs/physics.md on d·GL) in the realizations the tests use, and on
random problems of 4-16 states, each γ-minimising program is built and solved both ways
(:func:`apt_design.synth.hinf_lmi.gamma_problem_cvxpy`, the textbook block matrices, against
the congruence assembly of :mod:`apt_design.synth.lmi_conic`), in the coordinates the LMI route
starts from (balanced, time-normalised). Printed per problem: states, the best time of each over
``--repeat`` solves, their ratio, and the two γ (the same program: equal to the solver's accuracy).
"""

from __future__ import annotations

import argparse
import time
import warnings

import control
import numpy as np

from apt_design.models import paper_sim_fsm
from apt_design.synth.conditioning import lmi_conditionings
from apt_design.synth.hinf_lmi import gamma_problem_cvxpy
from apt_design.synth.weights import PAPER_WEIGHTS_SIM, fsm_generalized_plant
from apt_design.synth import hinf_lmi


def _paper():
    fsm = paper_sim_fsm()
    return fsm_generalized_plant(fsm.hysteresis[0].d * control.ss(fsm.linear), PAPER_WEIGHTS_SIM)


def _random(seed: int, n: int):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 2.0 * np.sqrt(n) * np.eye(n)
    B, C = rng.standard_normal((n, 3)), rng.standard_normal((3, n))
    D = np.zeros((3, 3))
    D[:2, 2] = [1.0, 0.0]
    D[2, :2] = [1.0, 0.0]
    return control.ss(A, B, C, D)


def _cases():
    P = _paper()
    yield "paper, as built", P
    yield "paper, from transfer functions", control.ss(control.tf(P))
    yield "paper, from transfer functions, minreal", control.ss(control.tf(P)).minreal()
    for n in (4, 8, 16):
        yield f"random, {n} states", _random(n, n)


def _best(f, repeat: int):
    out, best = None, np.inf
    for _ in range(repeat):
        t = time.perf_counter()
        out = f()
        best = min(best, time.perf_counter() - t)
    return best, out


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args(argv)
    print("| problem | states | cvxpy (build + solve) | direct (build + solve) | ratio | γ cvxpy | γ direct |")
    print("|---|---|---|---|---|---|---|")
    ratios = []
    for label, P in _cases():
        Pc = next(iter(lmi_conditionings(P, 1, 1))).Ps

        def via_cvxpy():
            prob, _, _, g = gamma_problem_cvxpy(Pc, 1, 1)
            with warnings.catch_warnings():
                warnings.simplefilter("ignore")
                try:
                    prob.solve(solver="CLARABEL")
                except Exception:  # the solver's failure: reported as no γ
                    return float("nan")
            return float(g.value) if g.value is not None else float("nan")

        def direct():
            lp, _, _, g = hinf_lmi._rs_program(Pc, 1, 1)
            sol = lp.solve(minimize=g)
            return sol.values[g] if sol.solved else float("nan")

        tc, gc = _best(via_cvxpy, args.repeat)
        td, gd = _best(direct, args.repeat)
        ratios.append(td / tc)
        print(f"| {label} | {Pc.nstates} | {tc:.3f} s | {td:.3f} s | {td / tc:.2f} | {gc:.6g} | {gd:.6g} |", flush=True)
    r = np.array(ratios)
    print(f"\ntime ratio direct / cvxpy: median {np.median(r):.2f}, worst {r.max():.2f} over {r.size} problems")


if __name__ == "__main__":
    main()
