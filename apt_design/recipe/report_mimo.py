"""The report's sections for a multi-level MIMO mirror: identification, the μ controller and its loops."""

from __future__ import annotations

from .report_images import image_lines as _img

__all__ = ["mimo_sections"]


def _identification(L: list, done: dict) -> None:
    ids = {n: d for n, d in done.items() if d["kind"] == "identify-scheduled" and "trials" not in d}
    if not ids:
        return
    L += ["## Identification: one model for every excitation level", "",
          "| stage | form | states | modes (moving with the level) | median NRMSE over its logs | worst |",
          "|---|---|---|---|---|---|"]
    for n, d in ids.items():
        s = d["summary"]
        e = sorted(s["per_log_nrmse"].values())
        mv = f" ({s['moving_modes']})" if "moving_modes" in s else ""
        L.append(f"| {n} | {s['form']} | {s['states']} | {s['modes']}{mv} | {100 * e[len(e) // 2]:.2f} % | "
                 f"{100 * e[-1]:.2f} % |")
    L.append("")
    for n, d in ids.items():
        tab = d["summary"].get("structure_table") or []
        if tab:
            L += [f"{n}: structure chosen by the simulation NRMSE on the last log of each level, fitted on the "
                  "others: " + ", ".join(f"{p} poles / {s} states{' (' + t + ')' if t else ''} {100 * e:.2f} %"
                                          for p, s, e, t, *_ in tab), ""]
        pr = d["summary"].get("pole_refinement") or {}
        if pr.get("evaluations"):
            moved = (f"its spare modes (at {', '.join(f'{v:g}' for v in pr['spare_hz'])} Hz) first moved to "
                     f"{', '.join(f'{v:g}' for v in pr['relocated_hz'])} Hz, then " if pr.get("relocated_hz") else "")
            L += [f"{n}: the chosen pole schedule: {moved}refined by output error on every level's FRF "
                  f"({pr['evaluations']} evaluations): relative FRF error {100 * pr['rel_error_start']:.2f} % -> "
                  f"{100 * pr['rel_error']:.2f} %.", ""]


def _controller(L: list, done: dict) -> None:
    for n, d in done.items():
        if d["kind"] != "synth-mimo" or "trials" in d:
            continue
        s = d["summary"]
        L += [f"## MIMO controller `{n}`", "",
              f"μ-synthesis on the identified model at its reference level: robust-performance μ = "
              f"{s['mu_peak']:.3f} (history {', '.join(f'{x:.3f}' for x in s['mu_history'])}), "
              f"{s['controller_states']} states, designed on {s['design_states']} states; bandwidth target "
              f"{s['bandwidth_target_hz']:g} Hz, peak sensitivity {s['peak_sensitivity']:g}, "
              f"control rate {s['control_rate_hz']:g} Hz with one sample of computation delay "
              f"(exported by {s['export']}). The input uncertainty covers the identified spread between the "
              f"levels and the design model's reduction error ({100 * s['uncertainty_at_bandwidth']:.2f} % at "
              "the bandwidth).", ""]
        trials = s.get("bandwidth_trials") or []
        if trials:
            L += [f"Bandwidth chosen by search: {s['bandwidth_target_hz']:.4g} Hz, the largest of {len(trials)} "
                  "tried whose verified design keeps the disk-margin floor and μ < 1 on the model at every level.",
                  "", "| bandwidth | μ | worst disk GM / PM | kept |", "|---|---|---|---|"]
            L += [f"| {t['bandwidth_hz']:.4g} Hz | {t['mu']:.3f} | {t['worst_disk_gm_db']:.2f} dB / "
                  f"{t['worst_disk_pm_deg']:.1f}° | {'yes' if t['passed'] else 'no: ' + t['reason']} |" for t in trials]
            L.append("")
        for a in d["artefacts"]:
            if a.endswith("_bandwidth.png"):
                _img(L, a, "the bandwidth search: μ and the worst disk gain margin of each trial's design")
            elif a.endswith(".png"):
                _img(L, a, "relative spread of the identified levels and the design model, against |W_I|")


def _loops(L: list, done: dict) -> None:
    sims = {n: d for n, d in done.items() if d["kind"] == "simulate-mimo" and "trials" not in d}
    for n, d in sims.items():
        loops = d["summary"]["loops"]
        L += [f"## Closed loops `{n}`", "",
              "Multi-loop disk margins (every channel perturbed at once) at the plant input and output, the "
              "digital loop with one sample of delay; bandwidth where the smallest diagonal |T_ii| falls below "
              "−3 dB; coupling the largest off-diagonal |T_ij| below that frequency; steps of 1 on each axis.", "",
              "| plant | stable | input GM / PM | output GM / PM | bandwidth | coupling | step overshoot | "
              "rise (10–90 %) | largest cross step |", "|---|---|---|---|---|---|---|---|---|"]
        for k, v in loops.items():
            L.append(f"| {k} | {'yes' if v['stable'] else '**no**'} | {v['input_disk_gm_db']:.2f} dB / "
                     f"{v['input_disk_pm_deg']:.1f}° | {v['output_disk_gm_db']:.2f} dB / {v['output_disk_pm_deg']:.1f}° | "
                     f"{v['bandwidth_hz']:.1f} Hz | {v['coupling_peak']:.3f} | {v['step_overshoot_pct']:.1f} % | "
                     f"{v['step_rise_ms']:.2f} ms | {v['step_cross_peak']:.3f} |")
        L.append("")
        if d["summary"].get("refusal"):
            L += [f"**Not accepted:** {d['summary']['refusal']} (simulated because `allow_unstable` is set).", ""]
        for a in d["artefacts"]:
            if a.endswith("_loop_shapes.png"):
                _img(L, a, "singular values of L, S and T at the plant output on every plant")
            elif a.endswith("_steps.png"):
                _img(L, a, "step on each reference (columns), every output (rows), every plant")


def mimo_sections(L: list, done: dict) -> None:
    """Append the sections for the stages of kinds identify-scheduled, synth-mimo and simulate-mimo."""
    _identification(L, done)
    _controller(L, done)
    _loops(L, done)
