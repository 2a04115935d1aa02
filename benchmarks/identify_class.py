"""apt-identify fsm across the FSM class: seeded generated FSMs, each identified from its own logs.

Run: .venv/bin/python benchmarks/identify_class.py [--n 100] [--seed 0] [--jobs CORES] [--compare]
     [--variant foh|zoh|smooth|offset|latency|rate|units] [--assume foh|zoh|bl] [--fs 10000]
     [--delay-known | --delay-auto]

Each draw (:func:`apt_design.sim.fsm_class.draw_fsm`: 1-2 lags, 1-4 modes 100 Hz-4.5 kHz with
ζ 0.01-0.6, up to two zero pairs, Bouc-Wen with n = 1 or not, noise 0.01-0.2 µrad) is simulated
at 100 kHz and sampled at 10 kHz: a 1-2000 Hz chirp and multisine at 0.5 V, sines at 1 and 10 Hz
at 50 V for identification; a 2 Hz triangle and 0-10 Hz random log at 30 V held out. Printed:
the distribution (median, 95th percentile, worst) of the held-out NRMSE, of its ratio to the
noise floor (the NRMSE of the noise-free truth), of the K·d·GL shape error over the band where
the chirp's coherence exceeds 0.99, of that error in units of the model's own 1σ band, and of
the CPU time per plant. ``--compare`` identifies every plant a second time with the output-error
fit's previous Jacobian (finite differences of the whole residual, ``jac="2-point"``) and prints
both distributions and the ratio of CPU times, plant by plant, measured in the same run.
``--oracle`` refits every plant whose shape error exceeds 1 % from its truth (the true poles and
Bouc-Wen as the start, the true noise as the weights): the error that the maximum-likelihood fit of
the right structure leaves on these logs, i.e. what the logs allow at all.
``--variant`` says how the logs' input moved between samples (:mod:`apt_design.sim.hold`): ``foh``
straight lines (the default), ``zoh`` a DAC's staircase, ``smooth`` the excitation itself evaluated
ten times finer (band-limited, ``bl``); the logs state it and the identification uses it, unless
``--assume`` makes it take another (what ignoring the hold costs); ``offset`` adds a 2.5 µrad sensor
offset and a 0.3 µrad drift at 0.05 Hz to every zoh log, and ``--trend 2`` fits them (held-out logs
scored with their own offset and drift fitted, the truth's floor alike). The table adds the K·d·GL
error from 1 Hz to 1 kHz against the truth without the hold. ``latency`` delays every zoh log's response by
0-3 samples (seeded per plant, a multiple of 1/16: :func:`latency_of`); ``--delay-known`` states that delay
to the identification (``delay_samples``), ``--delay-auto`` has it estimated (``delay_samples="auto"``), otherwise
it is not told. The K·d·GL errors are the mirror's alone: the delay is stated apart from GL; with a latency or an
estimated delay the table adds the error of K·d·GL·e^(−sτ) with the model's delay against the logs' (what the loop
sees) and how far the model's delay is from the latency. ``rate`` logs the zoh campaign at 20 kHz (the same
excitation); ``units`` writes the zoh training logs with their output in mrad and reads them back as files
(``apt_design.io.logs.load_log`` converts them), the held-out logs scored in µrad as always.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import os
import tempfile
import time
from concurrent.futures import ProcessPoolExecutor
from dataclasses import replace
from pathlib import Path

import numpy as np

from apt_design.errors import LogError
from apt_design.identify import output_error
from apt_design.identify.fsm import identify_fsm
from apt_design.io.logs import load_log, make_log, save_log
from apt_design.models import FSMModel
from apt_design.sim.hold import with_intersample
from apt_design.sim.fsm_class import draw_fsm, held_out_scores, kdgl, shape_error, standard_logs


VARIANTS = {"foh": "foh", "zoh": "zoh", "smooth": "bl", "offset": "zoh", "latency": "zoh", "rate": "zoh",
            "units": "zoh"}
RATE_FS = 2e4  # Hz: the rate variant's logs


def in_mrad(logs, folder) -> list:
    """The logs written with their output in mrad and read back as a user's files are (the units variant)."""
    out = []
    for i, lg in enumerate(logs):
        written = make_log(lg.t, u=lg.u[:, 0], y=lg.y[:, 0] * 1e-3, meta=lg.meta, units={"t": "s", "u": "V", "y": "mrad"})
        out.append(load_log(save_log(Path(folder) / f"log{i}.npz", written)))
    return out
OFFSET = {"offset_y": 2.5, "drift_y": 0.3}  # µrad: a sensor offset and a 0.05 Hz drift on every log


def latency_of(seed: int) -> float:
    """The latency variant's delay for a plant (samples): 0 to 3 in steps of 1/16, seeded."""
    return int(np.random.default_rng(seed + 777).integers(0, 49)) / 16


def one(seed: int, jac: str = "varpro", variant: str = "foh", assume: str | None = None, fs: float = 1e4,
        trend: int | None = None, delay: str = "none") -> dict:
    output_error.JACOBIAN = jac  # this worker process's default
    d = draw_fsm(seed)
    lat = latency_of(seed) if variant == "latency" else 0.0
    fs = RATE_FS if variant == "rate" else fs
    logs = standard_logs(d, intersample=VARIANTS[variant], fs=fs, delay=lat / fs,
                         **(OFFSET if variant == "offset" else {}))
    if variant == "units":
        with tempfile.TemporaryDirectory() as folder:
            logs = replace(logs, train=in_mrad(logs.train, folder))
    t0 = time.process_time()
    try:
        res = identify_fsm(logs.train, intersample=assume, trend=trend,
                           delay_samples={"known": lat, "auto": "auto"}.get(delay, 0.0))
    except LogError as exc:  # a refusal is a result: counted, its line kept
        nan = float("nan")
        return {"seed": seed, "held": nan, "ratio": nan, "shape": nan, "band": nan, "z": nan, "ok_shape": False,
                "cpu": time.process_time() - t0, "zeros": d.n_zero_pairs > 0, "n1": d.model.hysteresis[0].n == 1,
                "form": f"refused: {exc.message[:90]}", "states": (0, d.model.linear.nstates), "lat": lat,
                "loop": nan, "delay": nan}
    cpu = time.process_time() - t0
    se, (f_lo, f_hi) = shape_error(res.model, d.model, logs.train[0])
    fb = np.logspace(0, 3, 200)
    band_err = float(np.max(np.abs(kdgl(res.model, fb) / kdgl(d.model, fb) - 1)))
    lag = np.exp(-2j * np.pi * fb * (res.model.delay - lat / fs))  # the model's delay against the logs'
    loop_err = float(np.max(np.abs(kdgl(res.model, fb) * lag / kdgl(d.model, fb) - 1)))
    f = np.logspace(np.log10(f_lo), np.log10(f_hi), 100)
    err = np.abs(kdgl(res.model, f) / kdgl(d.model, f) - 1)
    rel = np.interp(np.log(f), np.log(res.band.f), res.band.rel)
    if assume:  # held out as that user would predict them: under the hold the model was fitted with
        logs = replace(logs, held=with_intersample(logs.held, assume))
    sc = held_out_scores(res.model, logs, trend)
    return {"seed": seed, "held": max(a for a, _ in sc), "ratio": max(a / b for a, b in sc), "shape": se,
            "band": band_err,
            "z": float(np.max(err / rel)), "ok_shape": bool(np.all(err <= np.maximum(0.01, 3 * rel))), "cpu": cpu, "zeros": d.n_zero_pairs > 0,
            "n1": d.model.hysteresis[0].n == 1, "form": res.linear_form,
            "states": (res.model.linear.nstates, d.model.linear.nstates), "lat": lat, "loop": loop_err,
            "delay": res.model.delay * fs}


def oracle(seed: int) -> float:
    """Shape error of the output-error fit started at the truth and weighted by the true noise."""
    d = draw_fsm(seed)
    logs = standard_logs(d)
    fit = output_error.fit_output_error(logs.train, np.linalg.eigvals(d.model.linear.A), d.model.hysteresis[0],
                                        fit_n=False, f_lo=1.0, max_nfev=200, sigma=[d.noise] * len(logs.train))
    return shape_error(FSMModel(fit.linear, (fit.hysteresis,)), d.model, logs.train[0])[0]


def _row(name, x, fmt):
    x = np.asarray(x, float)
    x = x[np.isfinite(x)] if np.any(np.isfinite(x)) else np.array([np.nan])  # refused plants are counted apart
    return f"| {name} | {fmt(np.median(x))} | {fmt(np.percentile(x, 95))} | {fmt(x.max())} |"


def _report(title: str, rows: list, a) -> None:
    pct = lambda v: f"{100 * v:.3f} %"  # noqa: E731
    print(f"\n## {title} ({a.n} generated FSMs, seeds {a.seed}-{a.seed + a.n - 1}; "
          f"{sum(r['zeros'] for r in rows)} with zero pairs, {sum(not r['n1'] for r in rows)} with n != 1)\n")
    print("| figure | median | 95th percentile | worst |")
    print("|---|---|---|---|")
    print(_row("held-out NRMSE (worse of the two logs)", [r["held"] for r in rows], pct))
    print(_row("held-out NRMSE / noise floor", [r["ratio"] for r in rows], lambda v: f"{v:.2f}"))
    print(_row("K·d·GL shape error (coherence > 0.99)", [r["shape"] for r in rows], pct))
    print(_row("K·d·GL error, 1 Hz-1 kHz", [r["band"] for r in rows], pct))
    if a.variant == "latency" or a.delay_auto:
        print(_row("K·d·GL·e^(-sτ) error, 1 Hz-1 kHz (the model's delay against the logs')", [r["loop"] for r in rows],
                   pct))
        print(_row("|delay - latency| (samples)", [abs(r["delay"] - r["lat"]) for r in rows], lambda v: f"{v:.3f}"))
    print(_row("shape error / model's 1σ band", [r["z"] for r in rows], lambda v: f"{v:.2f}"))
    print(_row("CPU time per plant (s)", [r["cpu"] for r in rows], lambda v: f"{v:.1f}"))
    ok_held = sum(r["held"] <= max(0.002, 2 * r["held"] / r["ratio"]) for r in rows)
    print(f"\nheld-out NRMSE within max(0.2 %, 2x floor): {ok_held}/{a.n}; shape error <= 1 %: "
          f"{sum(r['shape'] <= 0.01 for r in rows)}/{a.n}; 1 Hz-1 kHz within 1 %: {sum(r['band'] <= 0.01 for r in rows)}/{a.n}; "
          f"within max(1 %, 3 sigma): "
          f"{sum(r['ok_shape'] for r in rows)}/{a.n} (at every frequency)"
          + "".join(f"; refused {sum(r['form'].startswith('refused') for r in rows)}/{a.n}"
                    for _ in [0] if any(r["form"].startswith("refused") for r in rows)))


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--n", type=int, default=100)
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--jobs", type=int, default=os.cpu_count() or 1)
    ap.add_argument("--compare", action="store_true", help="also identify with the previous Jacobian")
    ap.add_argument("--oracle", action="store_true", help="refit the plants over 1 %% from their truth")
    ap.add_argument("--variant", choices=sorted(VARIANTS), default="foh", help="the logs' input between samples")
    ap.add_argument("--fs", type=float, default=1e4, help="the logs' sample rate (Hz)")
    ap.add_argument("--trend", type=int, default=None, help="fit each log's offset and drift (Legendre degree)")
    ap.add_argument("--delay-known", action="store_true", help="latency: state each plant's delay")
    ap.add_argument("--delay-auto", action="store_true", help="estimate each plant's delay (delay_samples='auto')")
    ap.add_argument("--assume", choices=["zoh", "foh", "bl"], default=None,
                    help="identify as if the logs had this hold (default: what they state)")
    a = ap.parse_args()
    seeds = list(range(a.seed, a.seed + a.n))
    mode = "known" if a.delay_known else "auto" if a.delay_auto else "none"
    t0 = time.perf_counter()
    with ProcessPoolExecutor(max_workers=a.jobs, mp_context=mp.get_context("fork")) as ex:
        rows = list(ex.map(one, seeds, ["varpro"] * a.n, [a.variant] * a.n, [a.assume] * a.n, [a.fs] * a.n,
                            [a.trend] * a.n, [mode] * a.n))
        wall = time.perf_counter() - t0
        ref = list(ex.map(one, seeds, ["2-point"] * a.n, [a.variant] * a.n, [a.assume] * a.n)) if a.compare else None
        over = [s for s, r in zip(seeds, rows) if r["shape"] > 0.01] if a.oracle else []
        best = dict(zip(over, ex.map(oracle, over)))
    for s, r in zip(seeds, rows):
        print(f"seed {s}: held-out {100 * r['held']:.3f} % ({r['ratio']:.2f}x floor), shape {100 * r['shape']:.3f} % "
              f"({r['z']:.2f} sigma), {r['cpu']:.1f} s CPU, {r['form']}"
              + (f", latency {r['lat']:g} samples" if r.get("lat") else "")
              + (f", delay {r['delay']:.3f} samples" if a.delay_auto else ""), flush=True)
    how = (f"logs {a.variant} at {RATE_FS if a.variant == 'rate' else a.fs:g} Hz"
           + (", output in mrad" if a.variant == "units" else "") + (f", identified as {a.assume}" if a.assume else "")
           + (f", offset and drift fitted (degree {a.trend})" if a.trend is not None else "")
           + (", 0-3 samples of latency" + {"known": " stated", "auto": "", "none": " not stated"}[mode]
              if a.variant == "latency" else "") + (", delay estimated (--delay auto)" if a.delay_auto else ""))
    _report(f"Identification across the FSM class ({how})", rows, a)
    print(f"{a.n} plants in {wall:.0f} s wall on {a.jobs} process(es)")
    for s, e in best.items():
        r = rows[seeds.index(s)]
        print(f"seed {s}: shape {100 * r['shape']:.3f} % with {r['states'][0]} states (the truth has {r['states'][1]}); "
              f"the fit from the truth, weighted by the true noise: {100 * e:.3f} %")
    if ref is not None:
        _report("The same plants with the previous Jacobian (finite differences of the whole residual)", ref, a)
        q = np.array([r["cpu"] / max(b["cpu"], 1e-9) for r, b in zip(rows, ref)])
        print(f"\nCPU time per plant, this Jacobian / the previous one: median {np.median(q):.2f}, "
              f"95th percentile {np.percentile(q, 95):.2f}, worst {q.max():.2f} "
              f"(total {sum(r['cpu'] for r in rows):.0f} s against {sum(b['cpu'] for b in ref):.0f} s)")


if __name__ == "__main__":
    main()
