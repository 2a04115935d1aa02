"""The ``report`` stage: ``report.md`` with the figures beside the paper's, and ``results.json`` (docs/api.md)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .. import __version__
from ..paper import PAPER_COUPLING_LOSS, PAPER_FIGURES, PAPER_FIGURES_PROTOTYPE, TABLE2_PAPER, TABLE3_PAPER
from ..io.atomic import write_json_atomic, write_text_atomic
from ..report.html import Provenance, file_sha256, git_commit, markdown_to_html, md_escape
from .report_images import image_lines as _img
from .report_mimo import mimo_sections
from .report_sweep import sweep_section
from .report_verdict import feedback_stage, verdict, verdict_lines

__all__ = ["write_report", "markdown_to_html"]

FIELDS = (("gain_margin_db", "gain margin", "dB", 1.0), ("phase_margin_deg", "phase margin", "°", 1.0),
          ("rise_time_s", "step rise time", "ms", 1e3), ("overshoot_pct", "step overshoot", "%", 1.0),
          ("settling_time_s", "step settling (2 %)", "ms", 1e3), ("peak_u_V", "step peak voltage", "V", 1.0),
          ("scanning_rms_urad", "scanning error RMS", "µrad", 1.0),
          ("pointing_rms_urad", "pointing error RMS", "µrad", 1.0))


def _fmt(v, scale=1.0):
    return "–" if v is None else f"{v * scale:.4g}"


def _structures_text(results: dict) -> list[str]:
    """Why the default composite structure: the composite laws' measured figures, ranked (from the runs)."""
    laws = {k: r for k, r in results.items() if str(r.get("controller", "")).startswith("composite (")}
    if len(laws) < 2:
        return []
    ok = {k: r for k, r in laws.items() if r.get("overshoot_pct") is not None and r.get("settling_time_s") is not None}
    L = ["", "Composite laws (apt_design.sim.composite) side by side, designed around the same feedback with the same "
         "voltage limits: " + "; ".join(
             f"**{k}** overshoot {_fmt(r.get('overshoot_pct'))} %, settling "
             f"{'not settled' if r.get('settling_time_s') is None else _fmt(r['settling_time_s'], 1e3) + ' ms'}, "
             f"scanning {_fmt(r.get('scanning_rms_urad'))} µrad, pointing {_fmt(r.get('pointing_rms_urad'))} µrad"
             for k, r in laws.items()) + "."]
    if ok:
        best = min(ok, key=lambda k: (ok[k]["overshoot_pct"], ok[k]["settling_time_s"]))
        L.append(f"The default structure (`apt_design.synth.composite.DEFAULTS`) is the one with the least overshoot, "
                 f"then the shortest settling, of those run: here "
                 f"**{best}** ({ok[best]['controller']}).")
    return L


def _plant_name(which) -> str:
    """How the report names the plant a simulation ran on."""
    return {"paper-fsm": "the paper's simulation FSM", "prototype-fsm": "the paper's prototype FSM",
            "model": "the identified model"}.get(which, f"`{which}`")


def _controllers_section(L: list, arts: list, results: dict, sims: list, done: dict, out, PAPER: dict,
                         paper: str, recipe) -> None:
    """The controllers compared: the table beside the paper's, Table II, the structures, the figures."""
    from ..report.robust_figures import comparison_figure, step_figure

    if not results:
        return
    labels = list(results)
    L += ["## Controllers compared", "",
          "Closed loop at the control rate on the true nonlinear FSM (Bouc-Wen), the controllers discretised "
          "(Tustin), zero-order hold and one sample of computation delay; margins of d·GL·K with that 1.5-sample "
          f"delay. Paper: Li et al. 2018 ({paper}, Sec. {'V' if paper == 'simulation' else 'VI'}).", ""]
    head = ["figure"]
    for k in labels:
        head += [k] + ([f"{k} (paper)"] if k in PAPER else [])
    L += ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    for f, name, unit, scale in FIELDS:
        row = [f"{name} ({unit})"]
        for k in labels:
            row.append(_fmt(results[k][f], scale))
            if k in PAPER:
                row.append(_fmt(PAPER[k].get(f), scale))
        L.append("| " + " | ".join(row) + " |")
    L += [""] + [f"- **{k}**: {r['controller']}, simulated on {_plant_name(r.get('plant'))}. "
                 f"{r.get('description', '')}".rstrip() for k, r in results.items()]
    L += ["", "Table II signals (100 µrad), RMS error (µrad); the paper's were measured on the prototype:", "",
          "| signal | " + " | ".join(labels) + " | pi (paper, prototype) | composite (paper, prototype) |",
          "|---|" + "---|" * (len(labels) + 2)]
    for sig in next(iter(results.values()))["table2_rms_urad"]:
        vals = [_fmt(results[k]["table2_rms_urad"][sig]) for k in labels]
        L.append(f"| {sig} | " + " | ".join(vals) + f" | {TABLE2_PAPER['pi'][sig]} | "
                 f"{TABLE2_PAPER['composite'][sig]} |")
    runs = {}
    for s in sims:
        p = out / f"{s}_runs.npz"
        if p.is_file():
            with np.load(p) as z:
                runs[done[s]["summary"].get("label", s)] = {k: z[k] for k in z.files}
    L += _structures_text(results)
    if runs:
        comparison_figure(runs, out / "report_compare.png")
        arts.append("report_compare.png")
        _img(L, "report_compare.png", "step and tracking errors")
        step_figure(runs, out / "report_steps.png")
        arts.append("report_steps.png")
        _img(L, "report_steps.png", "100 µrad step of every controller: rise, overshoot, 2 % settling, voltage")
    loops: dict = {}  # one loop figure per feedback: the composite laws around it close the same loop
    for s in sims:
        fig = next((a for a in done[s]["artefacts"] if a.endswith("_loop.png")), None)
        if fig is not None:
            loops.setdefault(feedback_stage(recipe, s) or s, []).append((fig, done[s]["summary"].get("label", s)))
    if loops:
        L += ["### Loops: Bode and margins", ""]
        for shown in loops.values():
            fig, first = shown[0]
            also = [lab for _, lab in shown[1:]]
            _img(L, fig, f"loop d·GL·K of {first} with the 1.5-sample delay: Bode with the margins, and the "
                         "closed-loop step" + (f"; the same feedback as {', '.join(also)}" if also else ""))
    comp = [a for s in sims for a in done[s]["artefacts"] if a.endswith("_compensation.png")]
    if comp:
        L += ["### Hysteresis before and after the LS-SVM compensation", ""]
        _img(L, comp[0])


def _robust_section(L: list, done: dict) -> None:
    """The robust syntheses: γ, μ per D-K iteration, orders, margins with and without the delay."""
    robust = [(n, d) for n, d in done.items() if d["kind"] in ("synth-hinf", "synth-mu", "synth-fleet")
              and "trials" not in d]  # a sweep's per-trial designs are summarised by its summary stages
    if robust:
        L += ["## Robust synthesis", ""]
        for n, d in robust:
            s = d["summary"]
            txt = f"- **{n}** ({s.get('kind')}): verified γ {_fmt(s.get('gamma'))}"
            if "mu_history" in s:
                txt += ("; μ per D-K iteration " + ", ".join(f"{h:.4f}" for h in s["mu_history"])
                        + f"; controller order {s.get('order_full')} → {s.get('order_reduced')} (μ re-checked "
                        f"{_fmt(s.get('mu_peak_reduced'))})")
            with_d = (f"GM {_fmt(s.get('gain_margin_db_with_delay'))} dB, "
                      f"PM {_fmt(s.get('phase_margin_deg_with_delay'))}° with the 1.5-sample delay")
            without = f"GM {_fmt(s.get('gain_margin_db'))} dB, PM {_fmt(s.get('phase_margin_deg'))}° without it"
            if s.get("design_delay"):
                txt += f"; designed with the sampling delay: {with_d} ({without}, which this design never runs)"
            else:
                txt += f"; {without} (the design's loop), {with_d}"
            if d["kind"] == "synth-fleet":
                txt = (f"- **{n}** (one μ controller for {s.get('fleet_units')} units, designed on "
                       f"{s.get('nominal_trial')}): identified relative spread peak {_fmt(s.get('fleet_spread_peak'))}, "
                       f"covered {s.get('fleet_cover')}×; μ {_fmt(s.get('mu_peak'))}; {with_d} on that unit")
            else:
                txt += f"; design scale {s.get('design_scale')}"
            L.append(txt)
            for a in d["artefacts"]:
                if a.endswith(".png"):
                    cap = ("D-scales and their fits" if a.endswith("_dscales.png") else
                           "closed loop against the weights" if a.endswith("_weighted.png") else
                           "the units' spread and the weight covering it" if a.endswith("_spread.png") else
                           "μ per iteration")
                    _img(L, a, cap)


def _terminal_section(L: list, term_res: dict, terms: list, done: dict) -> None:
    """The whole terminal: LOS errors per target, CCD spots, the coupling loss, beside Table III."""
    if not term_res:
        return
    L += ["## Whole terminal: gimbal + FSMs, base motion, coupling", "",
          "The gimbal (LuGre, coupled axes, its cascade) holds the cluster while the base moves; each FSM "
          "tracks its target's residual from its fine sensor; line-of-sight error RMS per target over the "
          "settled part, both axes (µrad), and its spot on the CCD (pixels, ε = 2χϑ/σ).", ""]
    first = next(iter(term_res.values()))
    d = first["disturbances"]
    L += [f"Disturbances (ours; the paper gives none): attitude {d['attitude_urad']} µrad at {d['attitude_hz']} Hz, "
          f"vibration {d['vibration_rms_urad']} µrad RMS in {d['vibration_band_hz']} Hz, IMU noise "
          f"{d['imu_noise_urad']} µrad, fine-sensor noise {d['ccd_noise_urad']} µrad.", ""]
    L += ["| controller | scenario | targets | LOS error RMS per target (µrad) | spot RMS (px) |",
          "|---|---|---|---|---|"]
    for k, r in term_res.items():
        for scen, per_n in r["rms_urad"].items():
            for n, v in per_n.items():
                px = r["spot_rms_px"][scen][n]
                L.append(f"| {k} | {scen} | {n} | " + ", ".join(f"{x:.3f}" for x in v) + " | "
                         + ", ".join(f"{x:.3f}" for x in px) + " |")
    L += ["", "| controller | coupling c | coupling loss (scanning, against the same run without coupling) |",
          "|---|---|---|"]
    for k, r in term_res.items():
        L.append(f"| {k} | {r['coupling']:.4g} | " + ", ".join(f"{n} targets: {100 * v:+.2f} %"
                                                                  for n, v in r["coupling_loss"].items())
                 + " |")
    L += ["", "Beside Table III (the paper's whole system, measured on the prototype; ours simulated, with our "
          "disturbances; the coupling c is calibrated to the paper's loss):", "",
          "| figure | " + " | ".join(term_res) + " | paper (Table III) |", "|---|" + "---|" * (len(term_res) + 1)]

    def _mean(r, scen, n):
        v = r["rms_urad"].get(scen, {}).get(str(n)) or r["rms_urad"].get(scen, {}).get(n)
        return "–" if not v else f"{float(np.mean(v)):.3f}"

    for name, scen, n, paper_v in (("scanning, one target (µrad)", "scanning", 1, TABLE3_PAPER["scanning_1"]),
                                   ("pointing, one target (µrad)", "pointing", 1, TABLE3_PAPER["pointing_1"]),
                                   ("scanning, two targets, mean (µrad)", "scanning", 2,
                                    TABLE3_PAPER["scanning_2"])):
        L.append(f"| {name} | " + " | ".join(_mean(r, scen, n) for r in term_res.values()) + f" | {paper_v} |")
    L.append("| two-target coupling loss | " + " | ".join(
        (f"{100 * float(r['coupling_loss'].get('2', r['coupling_loss'].get(2, 0.0))):+.2f} %"
         if r["coupling_loss"] else "–") for r in term_res.values()) + f" | {100 * PAPER_COUPLING_LOSS:+.2f} % |")
    L.append("")
    for s in terms:
        for a in done[s]["artefacts"]:
            if a.endswith(".png"):
                _img(L, a)


def _identification_section(L: list, done: dict) -> None:
    """The identification figures (with the comparison to a named reference model) and the other designs' figures."""
    done = {n: d for n, d in done.items() if "trials" not in d}  # per-trial figures stay in trials/<id>/
    idents = [a for n, d in done.items() if d["kind"] in ("identify-fsm",) for a in d["artefacts"] if a.endswith(".png")]
    if idents:
        L += ["## Identification", ""]
        comps = {n: d["summary"]["comparison"] for n, d in done.items()
                 if d["kind"] == "identify-fsm" and d.get("summary", {}).get("comparison")}
        if comps:
            L += ["The identified model against the reference model, K·d·GL (the product the Bouc-Wen scale "
                  "leaves invariant) over the FRF's band:", "",
                  "| stage | reference | band (Hz) | median error | largest error | in the fit's 1σ |",
                  "|---|---|---|---|---|---|"]
            for n, c in comps.items():
                sig = f"{c['max_err_in_sigma']:.2f}" if "max_err_in_sigma" in c else "–"
                L.append(f"| {n} | {c['reference']} ({c['reference_states']} states) | {c['f_lo_hz']:.3g}–"
                         f"{c['f_hi_hz']:.4g} | {100 * c['kdgl_median_err']:.3f} % | {100 * c['kdgl_max_err']:.3f} % "
                         f"at {c['kdgl_max_err_f_hz']:.4g} Hz | {sig} |")
            L.append("")
        for a in idents:
            _img(L, a)
    others = [a for n, d in done.items() if d["kind"] in ("synth-pi", "synth-cascade")
              for a in d["artefacts"] if a.endswith(".png")]
    if others:
        L += ["## Other designs", ""]
        for a in others:
            _img(L, a)


def write_report(recipe, st, done, out, paper: str = "simulation", recommend: str | None = None):
    """Collect the simulate, simulate-terminal and synthesis stages' results into the report.

    ``paper`` picks the figures compared against: ``simulation`` (Sec. V) or ``prototype`` (Sec. VI);
    ``recommend`` names the simulation (by label) whose verdict opens the report (default: chosen by
    :func:`apt_design.recipe.report_verdict.verdict`).
    """
    from ..errors import ConfigError

    if paper not in ("simulation", "prototype"):
        raise ConfigError(f"paper '{paper}' is not simulation or prototype", field=f"stages.{st.name}.options.paper")
    PAPER = PAPER_FIGURES if paper == "simulation" else PAPER_FIGURES_PROTOTYPE

    sims = st.spec.get("simulations", [])
    sims = sims if isinstance(sims, list) else [sims]
    terms = st.spec.get("terminal", [])
    terms = terms if isinstance(terms, list) else [terms]
    results = {}
    for s in sims:
        r = done[s]["summary"]
        key = md_escape(r.get("label", s))  # user text, shown in Markdown lines and table cells
        results[key] = {k: r.get(k) for k, *_ in FIELDS}
        results[key]["table2_rms_urad"] = r["table2_rms_urad"]
        law = str(r["controller"]).startswith("composite (")  # a composite law names its own feedforward
        results[key]["controller"] = md_escape(r["controller"]) + (" + LS-SVM feedforward" if r["feedforward"]
                                                                    and not law else "")
        if r.get("description"):
            results[key]["description"] = md_escape(r["description"])
        results[key]["plant"] = md_escape(str(r.get("plant", "?")))
        if key in PAPER:
            results[key]["paper"] = PAPER[key]
    term_res = {}
    for s in terms:
        r = done[s]["summary"]
        key = md_escape(r.get("label", s))
        term_res[key] = {k: r[k] for k in ("n_fsm", "coupling", "rms_urad", "spot_rms_px", "coupling_loss",
                                           "disturbances", "feedforward", "controller")}
        if key in results:
            results[key]["terminal"] = term_res[key]
    write_json_atomic(out / "results.json", results)

    arts = ["report.md", "results.json"]
    L = [f"# {md_escape(recipe.name)}: apt-design report", ""]
    v = verdict(recipe, sims, done, results, PAPER, recommend) if results else None
    if v is not None:
        L += verdict_lines(v, results)
    L += [f"Recipe `{recipe.path.name}` at {recipe.fs:g} Hz; every artefact with its SHA-256 is in `manifest.json`. "
          "Rerun with `apt-run " + _shown(recipe.path) + " --out DIR` (finished stages are reused).", ""]
    _controllers_section(L, arts, results, sims, done, out, PAPER, paper, recipe)
    _robust_section(L, done)
    _terminal_section(L, term_res, terms, done)
    _identification_section(L, done)
    sweep_section(L, recipe, st, done, out)
    mimo_sections(L, done)
    L += ["## Stages", ""]
    for name, rec in done.items():
        if "trials" in rec:  # a sweep's per-trial stage: its artefacts are in each trial's folder
            L.append(f"- **{name}** ({rec['kind']}, per trial: {rec['summary']['trials']} trials, "
                     f"{rec['summary']['failed']} failed): `trials/<id>/`")
            continue
        L.append(f"- **{name}** ({rec['kind']}, {rec.get('seconds', 0):.1f} s): "
                 + ", ".join(f"`{a}`" for a in rec["artefacts"]))
    write_text_atomic(out / "report.md", "\n".join(L) + "\n")
    html = markdown_to_html(L, f"{recipe.name}: apt-design report", base_dir=out, provenance=_provenance(recipe))
    write_text_atomic(out / "report.html", html)
    arts.append("report.html")
    return arts, {"controllers": list(results), "terminal": list(term_res)}


def _shown(path) -> str:
    """The recipe's path as a user in the current folder would type it."""
    import os

    rel = os.path.relpath(path)
    return rel if not rel.startswith("..") else str(path)


def _provenance(recipe) -> Provenance:
    """Date, version, git commit and the SHA-256 of the recipe and of every file its stages name."""
    from datetime import datetime, timezone


    files = {}

    def walk(v):
        if isinstance(v, str) and v and len(v) < 4096:
            p = recipe.resolve(v)
            try:
                if p.is_file():
                    files.setdefault(v, p)
            except OSError:
                pass
        elif isinstance(v, (list, tuple)):
            for x in v:
                walk(x)
        elif isinstance(v, dict):
            for x in v.values():
                walk(x)

    for st in recipe.stages:
        walk(st.spec)
    inputs = [(recipe.path.name, file_sha256(recipe.path))] + [(k, file_sha256(p)) for k, p in sorted(files.items())]
    return Provenance(datetime.now(timezone.utc).isoformat(timespec="seconds"), __version__,
                      git_commit(Path(recipe.path).parent), tuple(inputs))
