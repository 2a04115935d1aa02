"""Cost of the exported firmware artefacts: operations per sample and ns per step at -O2.

The paper's composite controller at 10 kHz = an 8-state feedback controller (biquads)
plus the LS-SVM inverse-hysteresis feedforward (300 support vectors, trained on the
shipped logs). Each header is compiled with cc -std=c99 -O2 and timed over 10^6 steps;
the reference measured in the same run is the 100 µs sample period's budget.
Run: .venv/bin/python benchmarks/export_step.py
"""

from __future__ import annotations

import json
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

import control
import numpy as np

from apt_design.stages.export import export_artefact
from apt_design.io import load_log
from apt_design.lssvm import save_inverse, train_inverse
from apt_design.models import paper_sim_fsm
from apt_design.synth.controller_file import save_controller

ROOT = Path(__file__).resolve().parents[1]
FS = 10_000.0
TIMER = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "%(hdr)s"
int main(void)
{
    static %(name)s_state_t s;
    volatile %(name)s_real_t sink = 0;
    struct timespec a, b;
    long k, n = %(n)ld;
    %(name)s_init(&s);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; ++k) {
        %(name)s_real_t in = (%(name)s_real_t)(%(amp)s * ((k %% 2000) < 1000 ? (k %% 1000) : 1000 - (k %% 1000)) / 1000.0);
        sink += %(name)s_step(&s, in);
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%%.3f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / (double)n);
    return sink != sink;
}
"""


TIMER_LAW = r"""
#define _POSIX_C_SOURCE 199309L
#include <stdio.h>
#include <time.h>
#include "%(hdr)s"
int main(void)
{
    static %(name)s_state_t s;
    volatile %(name)s_real_t sink = 0;
    %(name)s_real_t y = 0;
    struct timespec a, b;
    long k, n = %(n)ld;
    %(name)s_init(&s);
    clock_gettime(CLOCK_MONOTONIC, &a);
    for (k = 0; k < n; ++k) {  /* a 100 µrad triangle, the measurement one sample behind */
        %(name)s_real_t r = (%(name)s_real_t)(100.0 * ((k %% 2000) < 1000 ? (k %% 1000) : 1000 - (k %% 1000)) / 1000.0);
        sink += %(name)s_step(&s, r, y);
        y = r;
    }
    clock_gettime(CLOCK_MONOTONIC, &b);
    printf("%%.3f\n", ((b.tv_sec - a.tv_sec) * 1e9 + (b.tv_nsec - a.tv_nsec)) / (double)n);
    return sink != sink;
}
"""


def eight_state():
    s = control.tf("s")
    w = 2 * np.pi
    K = (23.0 / s * (1 + s / (w * 60)) / (1 + s / (w * 600)) * (1 + s / (w * 100)) / (1 + s / (w * 900))
         * (s ** 2 + 2 * 0.05 * w * 400 * s + (w * 400) ** 2) / (s ** 2 + 2 * 0.7 * w * 400 * s + (w * 400) ** 2)
         * (w * 2000) ** 2 / (s ** 2 + 2 * 0.6 * w * 2000 * s + (w * 2000) ** 2) / (1 + s / (w * 3000)))
    return control.ss(K)


def time_header(cc, header: Path, name: str, n: int, amp: float, timer: str = TIMER) -> float:
    d = header.parent
    (d / f"t_{name}.c").write_text(timer % {"hdr": header.name, "name": name, "n": n, "amp": repr(amp)})
    exe = d / f"t_{name}"
    subprocess.run([cc, "-std=c99", "-O2", "-I", str(d), str(d / f"t_{name}.c"), "-o", str(exe), "-lm"], check=True)
    runs = [float(subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout) for _ in range(3)]
    return float(np.median(runs))


def main() -> None:
    cc = shutil.which("cc") or shutil.which("gcc")
    if cc is None:
        sys.exit("no C compiler")
    d = Path(tempfile.mkdtemp())
    K = eight_state()
    (d / "k8.json").write_text(json.dumps({"schema": "apt-design/controller/1", "A": np.asarray(K.A).tolist(),
                                           "B": np.asarray(K.B).tolist(), "C": np.asarray(K.C).tolist(),
                                           "D": np.asarray(K.D).tolist(), "figures": {"crossover_hz": 150.0}}))
    save_controller(d / "pi.json", kind="pi", kp=0.0052, ki=23.0)
    m = paper_sim_fsm()
    logs = [load_log(ROOT / "data" / f) for f in ("fsm_sine_1hz_50V.npz", "fsm_sine_10hz_50V.npz",
                                                  "fsm_amsine_2hz_50V.npz")]
    save_inverse(d / "inv.json", train_inverse(m, logs).inverse)
    rows = []
    for art, name, real, amp in (("pi.json", "pi", None, 1.0), ("k8.json", "k8sos", "sos", 1.0),
                                 ("k8.json", "k8ss", "ss", 1.0), ("inv.json", "ff", None, 50.0)):
        for prec in ("double", "float"):
            nm = f"{name}_{prec[0]}"
            res = export_artefact(d / art, fs=FS, fmt="c", name=nm, out=d / f"{nm}.h", precision=prec,
                                  realization=real)
            n = 200_000 if name == "ff" else 5_000_000
            ns = time_header(cc, res.path, nm, n, amp)
            ops = res.info["ops_per_sample"]
            rows.append((name, prec, ops, ns))
    from apt_design.export import discretize
    from apt_design.synth.composite import design_composite
    from apt_design.synth.composite_file import save_composite

    Kpi = control.ss(control.tf([0.0052, 23.0], [1, 0]))
    law = design_composite(m, discretize(Kpi, FS)).law
    save_composite(d / "law.json", law, feedback_continuous=Kpi)
    for prec in ("double", "float"):
        nm = f"law_{prec[0]}"
        res = export_artefact(d / "law.json", fs=FS, fmt="c", name=nm, out=d / f"{nm}.h", precision=prec)
        rows.append(("law", prec, res.info["ops_per_sample"], time_header(cc, res.path, nm, 1_000_000, 1.0, TIMER_LAW)))
    print("## Exported step functions at -O2 (10 kHz: 100 µs per sample)")
    print("| artefact | precision | mul / add / exp per sample | ns per step | share of 100 µs |")
    print("|---|---|---|---|---|")
    labels = {"pi": "PI with anti-windup", "k8sos": "8-state controller, second-order sections (integrator alone)",
              "k8ss": "8-state controller, dense state space", "ff": "LS-SVM feedforward, 300 SV, nh=2",
              "law": f"composite law (series, Bouc-Wen inverse's Newton, F {law.F[0].shape[0]} + M {law.M[0].shape[0]} "
                     f"states, shaping {law.info['shaping']}, PI feedback)"}
    for name, prec, ops, ns in rows:
        print(f"| {labels[name]} | {prec} | {ops['mul']} / {ops['add']} / {ops.get('exp', 0)} | {ns:.1f} | "
              f"{ns / 1e5:.3%} |")
    comp = {p: sum(ns for nm, pp, _, ns in rows if pp == p and nm in ("k8sos", "ff")) for p in ("double", "float")}
    for p, ns in comp.items():
        print(f"\ncomposite (8-state biquads + LS-SVM feedforward), {p}: {ns:.0f} ns per sample = "
              f"{ns / 1e5:.2%} of the 100 µs period")


if __name__ == "__main__":
    main()
