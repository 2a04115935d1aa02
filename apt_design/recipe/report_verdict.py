"""The report's first answer: is the recommended design good? Its checks, and which controllers are baselines.

The recommended design is the report stage's ``recommend`` option (a simulation's label) or, by default,
the first simulated controller of the most complete kind: a composite law of the default structure, any
composite law, a μ or H∞ feedback, anything else, in that order. Its verdict is a handful of checks on the
simulations of the true plant: the digital loop's margins with the 1.5-sample delay, the step, the tracking
against the baseline and the paper, the robustness the design itself verified, and whether it was exported.
A PI from ``synth-pi`` is a baseline: shown for comparison, never judged.
"""

from __future__ import annotations

from dataclasses import dataclass

from ..errors import ConfigError
from ..report.html import Check

__all__ = ["Verdict", "MARGIN_TARGETS", "STEP_OVERSHOOT_PCT", "SPREAD_OVERSHOOT_PCT", "verdict", "verdict_lines", "feedback_stage"]

MARGIN_TARGETS = (3.0, 30.0)
"""Gain (dB) and phase (°) margins with the delay below which a loop fails (the floor apt-synth refuses at)."""

STEP_OVERSHOOT_PCT = 5.0
"""The largest overshoot of the 100 µrad step a recommended design may have (a beacon reacquisition is a step)."""

SPREAD_OVERSHOOT_PCT = 10.0
"""The largest worst-case overshoot on the plants around the model (Bouc-Wen ±5 %, gain and modes ±1 %): an
identification-sized error may cost overshoot, twice the nominal budget is where the law stops being step-safe."""

_RANK = {"composite:series": 0, "composite": 1, "synth-mu": 2, "synth-hinf": 2, "synth-fleet": 2}
"""Which controller kind is recommended first (lower first); every other kind ranks after these."""


@dataclass(frozen=True)
class Verdict:
    """The recommended simulation's ``label``, why it was chosen, its checks, and the baselines' labels."""

    label: str
    reason: str
    checks: tuple[Check, ...]
    baselines: tuple[str, ...]

    @property
    def passed(self) -> bool:
        """Every check passes."""
        return all(c.passed for c in self.checks)


def _spec(recipe, name: str) -> dict:
    return next((s.spec for s in recipe.stages if s.name == name), {})


def feedback_stage(recipe, sim: str) -> str | None:
    """The stage whose feedback controller the simulation ``sim`` runs (through a composite law to its feedback).

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> r = NS(stages=[NS(name="mu", spec={}), NS(name="law", spec={"controller": "mu"}),
    ...                NS(name="sim", spec={"controller": "law"})])
    >>> feedback_stage(r, "sim")
    'mu'
    """
    name = _spec(recipe, sim).get("controller")
    seen = set()
    while isinstance(name, str) and "controller" in _spec(recipe, name) and name not in seen:
        seen.add(name)
        name = _spec(recipe, name)["controller"]
    return name if isinstance(name, str) else None


def _rank(recipe, done: dict, sim: str) -> int:
    ctrl = _spec(recipe, sim).get("controller")
    rec = done.get(ctrl, {}) if isinstance(ctrl, str) else {}
    kind = rec.get("kind", "")
    if kind == "composite" and (rec.get("summary") or {}).get("structure") == "series":
        kind = "composite:series"
    return _RANK.get(kind, 9)


def _choose(recipe, sims: list, done: dict, results: dict, labels: dict, recommend: str | None):
    if recommend is not None:
        if recommend not in results:
            raise ConfigError(f"recommend '{recommend}' is not the label of a simulation ({', '.join(results)})",
                              field="options.recommend")
        return next(s for s in sims if labels[s] == recommend), "named by the report's `recommend` option"
    sim = min(sims, key=lambda s: _rank(recipe, done, s))
    kind = done.get(_spec(recipe, sim).get("controller"), {}).get("kind", "?")
    return sim, f"chosen as the most complete design simulated ({kind}; the report's `recommend` option names another)"


def _robustness(recipe, done: dict, sim: str) -> list[Check]:
    out = []
    fb = feedback_stage(recipe, sim)
    s = (done.get(fb) or {}).get("summary") or {}
    mu = s.get("mu_peak_reduced", s.get("mu_peak"))
    if mu is not None:
        out.append(Check("robust performance μ of the feedback (the design's weights)", f"{mu:.3f}", "< 1",
                         bool(mu < 1.0)))
    law = (done.get(_spec(recipe, sim).get("controller")) or {}).get("summary") or {}
    spread = law.get("check_spread_overshoot_pct")
    if spread is not None:
        out.append(Check("step overshoot on 8 plants around the model (worst)", f"{spread:.1f} %",
                         f"≤ {SPREAD_OVERSHOOT_PCT:g} %", bool(spread <= SPREAD_OVERSHOOT_PCT)))
    return out


def _export(recipe, done: dict, sim: str) -> Check:
    ctrl = _spec(recipe, sim).get("controller")
    headers = [s.name for s in recipe.stages if s.kind == "export" and s.spec.get("artefact") == ctrl
               and s.name in done]
    if not headers:
        return Check("exported and checked (apt-export)", "not exported", f"an export stage of `{ctrl}`", False)
    warned = [w for h in headers for w in (done[h].get("summary") or {}).get("warnings", [])]
    value = ", ".join(f"`{h}`" for h in headers) + (f" ({len(warned)} warning(s))" if warned else "")
    return Check("exported and checked (apt-export)", value, "poles and response within the export's bounds", True)


def _tracking(r: dict, base: dict | None, paper: dict | None) -> list[Check]:
    out = []
    for f, name in (("scanning_rms_urad", "scanning error RMS"), ("pointing_rms_urad", "pointing error RMS")):
        v = r.get(f)
        if v is None:
            continue
        refs = []
        if base is not None and base.get(f) is not None:
            refs.append((base[f], "baseline"))
        if paper is not None and paper.get(f) is not None:
            refs.append((paper[f], "paper"))
        if refs:
            ref = min(x for x, _ in refs)
            out.append(Check(name, f"{v:.3g} µrad", "≤ " + ", ".join(f"{x:.3g} µrad ({w})" for x, w in refs),
                             bool(v <= ref)))
    return out


def verdict(recipe, sims: list, done: dict, results: dict, paper: dict, recommend: str | None = None) -> Verdict:
    """The recommended simulation of a report and its checks.

    Parameters
    ----------
    recipe : Recipe
        The recipe (its stages tell which controller each simulation runs).
    sims : list of str
        The report's simulate stages, in order.
    done : dict
        The finished stages' records.
    results : dict
        ``results.json``'s mapping, by simulation label.
    paper : dict
        The paper's figures, by label (``composite`` is the paper's recommended design).
    recommend : str, optional
        The label to judge instead of the automatic choice.

    Returns
    -------
    Verdict

    Examples
    --------
    >>> from types import SimpleNamespace as NS
    >>> r = NS(stages=[NS(name="pi", kind="synth-pi", spec={}), NS(name="s", kind="simulate",
    ...                   spec={"controller": "pi"})])
    >>> v = verdict(r, ["s"], {"pi": {"kind": "synth-pi"}, "s": {"summary": {"label": "pi"}}},
    ...             {"pi": {"gain_margin_db": 6.0, "phase_margin_deg": 60.0, "overshoot_pct": 1.0,
    ...                     "settling_time_s": 0.002}}, {})
    >>> v.label, [c.passed for c in v.checks][:3]
    ('pi', [True, True, True])
    """
    labels = {s: (done[s].get("summary") or {}).get("label", s) for s in sims}
    baselines = [s for s in sims if (done.get(_spec(recipe, s).get("controller")) or {}).get("kind") == "synth-pi"]
    judged = [s for s in sims if s not in baselines] or list(sims)
    sim, reason = _choose(recipe, judged if recommend is None else list(sims), done, results, labels, recommend)
    label = labels[sim]
    r = results[label]
    gm, pm = r.get("gain_margin_db"), r.get("phase_margin_deg")
    checks = [Check("gain margin with the 1.5-sample delay", "–" if gm is None else f"{gm:.2f} dB",
                    f"≥ {MARGIN_TARGETS[0]:g} dB", gm is not None and bool(gm >= MARGIN_TARGETS[0])),
              Check("phase margin with the 1.5-sample delay", "–" if pm is None else f"{pm:.1f}°",
                    f"≥ {MARGIN_TARGETS[1]:g}°", pm is not None and bool(abs(pm) >= MARGIN_TARGETS[1]))]
    ov, st = r.get("overshoot_pct"), r.get("settling_time_s")
    checks.append(Check("100 µrad step: overshoot, 2 % settling",
                        ("–" if ov is None else f"{ov:.1f} %") + (", not settled" if st is None else f", {1e3 * st:.2f} ms"),
                        f"≤ {STEP_OVERSHOOT_PCT:g} %, settles", ov is not None and st is not None
                        and bool(ov <= STEP_OVERSHOOT_PCT)))
    base = results.get(labels[baselines[0]]) if baselines else None
    checks += _tracking(r, base, paper.get("composite") if r.get("plant") in ("paper-fsm", "prototype-fsm") else None)
    checks += _robustness(recipe, done, sim)
    checks.append(_export(recipe, done, sim))
    return Verdict(label, reason, tuple(checks), tuple(labels[s] for s in baselines))


def verdict_lines(v: Verdict, results: dict) -> list[str]:
    """The report's first section: the recommended design, its verdict and checks, the baselines named."""
    n_fail = sum(not c.passed for c in v.checks)
    head = "every check passes" if not n_fail else f"{n_fail} of {len(v.checks)} checks FAIL"
    L = ["## Verdict", "", f"**Recommended design: {v.label}**, {results[v.label].get('controller', '?')}, "
         f"{v.reason}: **{head}**. Margins are the digital loop's: Tustin controller, ZOH plant and one sample of "
         "computation, the 1.5-sample delay.", "", "| check | value | target | |", "|---|---|---|---|"]
    L += [f"| {c.name} | {c.value} | {c.target} | {'pass' if c.passed else '**FAIL**'} |" for c in v.checks]
    if v.baselines:
        L += ["", "Baselines, shown for comparison and not judged: " + ", ".join(
            f"**{b}** ({_margins(results[b])})" for b in v.baselines) + "."]
    return L + [""]


def _margins(r: dict) -> str:
    gm, pm = r.get("gain_margin_db"), r.get("phase_margin_deg")
    if gm is None or pm is None:
        return "margins –"
    return f"{gm:.2f} dB / {pm:.1f}° with the delay"
