"""The ``apt-synth hinf`` and ``apt-synth mu`` stages: model + weights in, verified controller file out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np

from ..paper import RIG_FS_HZ
from ..analysis.margins import closed_loop_bandwidth, digital_loop, disk_margin, loop_delay, loop_margins
from ..export.discretize import automatic_prewarp, discretize
from ..errors import ConfigError, SynthesisError, check_option
from ..io.files import check_outputs, not_a_file
from ..io.limits import check_rate
from ..io.yaml_safe import load_yaml
from ..models.modelfile import SYNTH_MAX_STATES, check_states, load_fsm_or_builtin, read_json
from ..models.fsm import unstable_poles
from ..synth.controller_file import save_controller
from ..analysis.mu import mu_upper
from ..report.robust_figures import dscale_figure, mu_iterations_figure, weighted_loop_figure
from ..synth.dk import closed_loop_frf, dk_iteration
from ..synth.reduction import reduce_with_mu
from ..synth.auto_weights import DesignTargets, design_plant, search_bandwidth, target_weights
from ..synth.hinf import hinf_fsm, hinf_norm, lft_lower
from ..synth.weights import PAPER_WEIGHTS_PROTO, PAPER_WEIGHTS_SIM, FSMWeights, fsm_generalized_plant, tf_from_spec

__all__ = ["figure_paths", "RobustStageResult", "load_weights", "design_fsm_robust", "FSM_BLOCKS", "is_auto",
           "targets_from_options"]

FSM_BLOCKS = [[1, 1], [1, 2]]
"""Δu (complex scalar at the plant input) and the performance block (z1, z2 → r)."""


@dataclass(frozen=True)
class RobustStageResult:
    """The controller file written, its figures (numbers: γ, μ, margins), and the paths of the figures drawn:
    the loop figure, then the μ, D-scale and weighted-loop figures (``extra_figure_paths``)."""

    path: Path
    figures: dict
    figure_path: Path | None
    extra_figure_paths: tuple = ()

    @property
    def figure_paths(self) -> tuple[Path, ...]:
        return ((self.figure_path,) if self.figure_path else ()) + tuple(self.extra_figure_paths)


def load_weights(spec) -> FSMWeights:
    """``paper-sim``, ``paper-prototype``, a YAML/JSON file, or a dict with w1, w2, wr, wu entries."""
    if isinstance(spec, FSMWeights):
        return spec
    if spec in (None, "paper-sim"):
        return PAPER_WEIGHTS_SIM
    if spec == "paper-prototype":
        return PAPER_WEIGHTS_PROTO
    if isinstance(spec, (str, Path)):
        p = Path(spec)
        if p.suffix.lower() in (".yaml", ".yml"):
            if not p.is_file():
                raise ConfigError(not_a_file(p, "weights file"), path=p)
            try:
                d = load_yaml(p.read_text(encoding="utf-8"), p)  # duplicate keys and alias bombs refused
            except UnicodeDecodeError as exc:
                raise ConfigError(f"not UTF-8 text (byte {exc.start})", path=p) from None
        else:
            d = read_json(p)
        try:
            return load_weights(d)
        except ConfigError as exc:
            raise ConfigError(exc.message, path=p, field=exc.field) from None
    if isinstance(spec, dict):
        unknown = set(spec) - {"w1", "w2", "wr", "wu"}
        if unknown:
            raise ConfigError(f"unknown weight keys {sorted(unknown)} (w1, w2, wr, wu)", field=sorted(unknown)[0])
        missing = {"w1", "w2"} - set(spec)
        if missing:
            raise ConfigError("missing weight", field=sorted(missing)[0])
        return FSMWeights(tf_from_spec(spec["w1"], "w1"), tf_from_spec(spec["w2"], "w2"),
                          tf_from_spec(spec.get("wr", 1.0), "wr"), tf_from_spec(spec.get("wu", 0.05), "wu"))
    raise ConfigError("weights must be paper-sim, paper-prototype, a file or a mapping", field="--weights")


def _loop_figures(G, K, fs: float | None = None) -> dict:
    L = control.series(control.ss(K), control.ss(G))
    m = loop_margins(L)
    T = control.feedback(L, 1)
    extra = {}
    if fs:  # the loop as it runs: K as apt-export discretises it, G by ZOH, one sample of computation
        pw = automatic_prewarp(control.ss(K), fs, m.crossover_hz if np.isfinite(m.crossover_hz) else None)
        Ld = digital_loop(discretize(control.ss(K), fs, "tustin", pw).ss, G, 1)
        md = loop_margins(Ld, npts=100_000)
        extra = {"gain_margin_db_with_delay": md.gain_margin_db, "phase_margin_deg_with_delay": md.phase_margin_deg,
                 "delay_fs_hz": fs, "prewarp_hz": pw,
                 "closed_loop_stable_with_delay": bool(np.all(np.abs(control.poles(control.feedback(Ld, 1))) < 1)),
                 "digital_loop": "K by Tustin (apt-export's prewarp), G by ZOH, one sample of computation"}
    return extra | {"gain_margin_db": m.gain_margin_db, "phase_margin_deg": m.phase_margin_deg,
            "crossover_hz": m.crossover_hz, "disk_margin_alpha": disk_margin(L).alpha,
            "bandwidth_hz": closed_loop_bandwidth(T) / (2 * np.pi),
            "closed_loop_stable": bool(np.all(np.real(control.poles(T)) < 0)),
            "controller_stable": bool(unstable_poles(control.ss(K).A).size == 0)}


MAX_EPS = 1e3  # rad/s: the weights' near-axis poles moved further than this no longer weigh the low frequencies

DIGITAL_MIN_GM_DB = 3.0
DIGITAL_MIN_PM_DEG = 30.0
"""Margins below which a controller is refused for its digital loop (with the 1.5-sample delay)."""


def digital_loop_problem(figs: dict) -> str | None:
    """Why the loop at the control rate is unacceptable (unstable, or margins below 3 dB / 30°), or None."""
    if "delay_fs_hz" not in figs:
        return None
    gm, pm = figs["gain_margin_db_with_delay"], figs["phase_margin_deg_with_delay"]
    what = None
    if not figs["closed_loop_stable_with_delay"]:
        what = f"unstable (GM {gm:.2f} dB, PM {pm:.1f} deg)"
    elif gm < DIGITAL_MIN_GM_DB or abs(pm) < DIGITAL_MIN_PM_DEG:  # a PM signed as MATLAB's: its distance counts
        what = f"stable with GM {gm:.2f} dB, PM {pm:.1f} deg, below {DIGITAL_MIN_GM_DB:g} dB / {DIGITAL_MIN_PM_DEG:g} deg"
    if what is None:
        return None
    return (f"the controller's loop at {figs['delay_fs_hz']:g} Hz (Tustin controller, hold and one sample of "
            f"computation) is {what}: design with the delay (design_delay / --design-delay), lower the bandwidth the "
            "weights ask for, or accept it explicitly (allow_unstable_digital / --allow-unstable-digital)")


MU_FALLBACK = (0.7, 0.5)
"""Bandwidths (relative to the automatic choice) at which D-K is run again when its controller misses the floor."""


def _mu_stage(G, Gs, W, res, design_scale, auto, fs, targets, out_path, **kw):
    """D-K from the H∞ design; with the automatic weights, again at :data:`MU_FALLBACK`'s lower bandwidths while
    the μ controller misses the digital loop's floor or is itself unstable (a law that clamps or opens the loop
    would diverge). Returns (K, μ figures, figure paths, W, H∞ result, auto)."""
    bw0 = auto.get("design_bandwidth_hz")
    for factor in (1.0, *MU_FALLBACK):
        if factor != 1.0:
            bw = factor * bw0
            if kw.get("progress"):
                kw["progress"](f"the mu controller is unstable or misses {DIGITAL_MIN_GM_DB:g} dB / "
                               f"{DIGITAL_MIN_PM_DEG:g} deg on the digital loop: D-K again at {bw:.4g} Hz")
            W = target_weights(bw, fs, targets or DesignTargets(), auto.get("resonance_peak", 1.0))
            res = hinf_fsm(Gs, W)
            auto = auto | {"design_bandwidth_hz": bw, "mu_bandwidth_fallback": factor}
        K, mu_figs, fig, extra = _mu_synthesis(Gs, W, res, out_path, **kw)
        if bw0 is None or factor == MU_FALLBACK[-1] or (unstable_poles(K.A).size == 0 and digital_loop_problem(
                _loop_figures(G, design_scale * control.ss(K), fs)) is None):
            break
        for f in [fig, *extra]:
            if f is not None:
                Path(f).unlink(missing_ok=True)
    return K, mu_figs, fig, extra, W, res, auto


def figure_paths(out_path) -> dict:
    """The figures written beside a robust controller file: the μ per iteration, the D scales, the weighted loop."""
    p = Path(out_path)
    return {"mu": p.with_suffix(".png"), "dscales": p.with_name(p.stem + "_dscales.png"),
            "weighted": p.with_name(p.stem + "_weighted.png")}


def _mu_synthesis(Gs, W, res, out_path, *, max_iter: int, reduce: bool, figure: bool, progress):
    """D-K μ-synthesis from the H∞ design (and balanced truncation, μ re-checked per order).

    Returns the controller (for ``Gs``), its figures, and the μ and D-scale figure paths written.
    """
    figs = {}
    fig = None
    extra_figs = []
    Ws = W.shifted(res.info["weight_eps"])[0] if res.info["weight_eps"] else W
    P = fsm_generalized_plant(Gs, Ws)
    lam = np.abs(np.linalg.eigvals(P.A))
    omega = np.logspace(np.log10(max(lam.min(), 1e-6)) - 1, np.log10(lam.max()) + 1, 160)
    dk = dk_iteration(P, 1, 1, FSM_BLOCKS, omega=omega, max_iter=max_iter, progress=progress)
    K = dk.K
    figs.update({"mu_peak": dk.mu_peak, "mu_history": list(dk.history), "mu_lower_peak": dk.info["mu_lower_peak"],
                 "d_orders": [list(o) for o in dk.d_orders], "gamma_history": list(dk.gammas),
                 "order_full": K.nstates})
    mu_curve_red = None
    if reduce:
        if progress:
            progress(f"balanced truncation of the {K.nstates}-state controller, μ re-checked per order")
        red = reduce_with_mu(P, K, 1, 1, FSM_BLOCKS, omega, mu_full=dk.mu_peak)
        K = red.K
        figs.update({"order_reduced": red.order, "mu_peak_reduced": red.mu_peak,
                     "reduction_tried": [list(t) for t in red.tried]})
        if red.order < red.order_full:
            mu_curve_red = mu_upper(closed_loop_frf(P, K, 1, 1, omega), FSM_BLOCKS)
    if figure:
        fig = figure_paths(out_path)["mu"]
        mu_iterations_figure(dk.info["mu_curve_grids"], dk.info["mu_curves"], fig,
                             mu_curve_red, figs.get("order_reduced"), omega_reduced=omega)
        if dk.info.get("d_scales"):
            extra_figs.append(figure_paths(out_path)["dscales"])
            dscale_figure(dk.info["mu_curve_grids"][:len(dk.info["d_scales"])], dk.info["d_scales"], extra_figs[-1])
    return K, figs, fig, extra_figs


def _problem(G, weights, method, eps, fs, design_scale, design_delay, targets, progress):
    """The plant designed on, its weights, the H∞ design, the scale back to G, and the automatic choice's figures."""
    if not (np.isfinite(design_scale) and design_scale > 0):
        raise ConfigError(f"design_scale must be a positive number, got {design_scale!r}", field="design_scale")
    if is_auto(weights):
        if design_scale != 1.0:
            raise ConfigError("design_scale calibrates given weights (the paper's); the automatic weights are posed "
                              "on the plant normalised to unit gain: drop design_scale or give weights",
                              field="design_scale")
        if not fs:
            raise ConfigError("the automatic weights need the control rate fs", field="fs")
        c = search_bandwidth(G, fs, targets or DesignTargets(), progress=progress)
        if progress:
            progress(f"bandwidth {c.bandwidth_hz:.4g} Hz chosen: the largest whose verified design keeps GM "
                     f"{c.targets.gain_margin_db:g} dB / PM {c.targets.phase_margin_deg:g} deg with the delay")
        return design_plant(G, fs), c.weights, c.result, 1.0 / c.scale, c.figures()
    if targets is not None:
        raise ConfigError("design targets apply to the automatic weights (weights auto)", field="targets")
    W = load_weights(weights)
    Gs = design_scale * G
    if design_delay:
        if not fs:
            raise ConfigError("design_delay needs the control rate fs", field="fs")
        Gs = control.series(loop_delay(fs, order=2), Gs)
    return Gs, W, hinf_fsm(Gs, W, method, eps=eps), design_scale, {"weights": str(weights)}


def targets_from_options(gain_margin_db: float = 6.0, phase_margin_deg: float = 45.0, min_hz: float | None = None,
                         max_hz: float | None = None) -> DesignTargets:
    """The automatic weights' targets from the command's options (each named when refused)."""
    check_option(gain_margin_db, "--target-gm", minimum=0, maximum=40)
    check_option(phase_margin_deg, "--target-pm", minimum=0, maximum=89)
    for v, name in ((min_hz, "--min-hz"), (max_hz, "--max-hz")):
        if v is not None:
            check_option(v, name, minimum=0, maximum=1e7)
    return DesignTargets(gain_margin_db=gain_margin_db, phase_margin_deg=phase_margin_deg, min_hz=min_hz,
                         max_hz=max_hz)


def _check_options(weights, fs, mu: bool, max_iter, eps) -> None:
    if fs is not None:
        check_rate(fs)
    if mu:
        check_option(max_iter, "--max-iter", minimum=1, exclusive=False, integer=True, maximum=100)
    if eps is not None:
        check_option(eps, "--eps", minimum=0, maximum=MAX_EPS)
    if isinstance(weights, str) and not is_auto(weights) and weights not in ("paper-sim", "paper-prototype") \
            and Path(weights).suffix.lower() not in (".yaml", ".yml", ".json"):
        raise ConfigError(f"weights '{weights}' are not auto, paper-sim, paper-prototype or a .yaml/.json file",
                          field="--weights")


def is_auto(weights) -> bool:
    """Whether ``weights`` asks for the automatic weights (``None`` or ``"auto"``)."""
    return weights is None or (isinstance(weights, str) and weights == "auto")


def design_fsm_robust(model_path, out_path, *, weights="auto", mu: bool = False, method: str = "riccati",
                      eps: float | None = None, max_iter: int = 6, design_scale: float = 1.0, reduce: bool = True,
                      fs: float | None = RIG_FS_HZ, design_delay: bool = False, figure: bool = True,
                      progress=None, allow_unstable_digital: bool = False, force: bool = False,
                      targets: DesignTargets | None = None) -> RobustStageResult:
    """H∞ (or, with ``mu``, D-K μ-synthesis) on the weighted problem of one axis, for d·GL of the model file.

    Parameters
    ----------
    weights : str, path, dict or FSMWeights
        ``auto`` (default): weights from the model and the loop (:mod:`apt_design.synth.auto_weights`):
        the plant normalised to unit gain, the delay in the design, and the largest bandwidth whose
        verified controller keeps the ``targets`` margins. ``paper-sim``, ``paper-prototype``, a YAML or
        JSON file, or a mapping: those weights, on ``design_scale``·d·GL.
    targets : DesignTargets, optional
        The automatic weights' targets (margins, error, effort, uncertainty, bandwidth band).
    design_scale : float
        The design is done on ``design_scale``·d·GL and the controller mapped back (K·design_scale):
        the weights are unit-dependent (w2 weighs the voltage against the error in the plant's output
        unit), and the paper does not state its unit. 1 designs in µrad/V, 1e-3 in mrad/V.
    reduce : bool
        After D-K, truncate the controller (balanced) to the lowest order whose μ, recomputed on the
        grid, stays within 2 % of the full order's.
    fs : float, optional
        Control rate: the margins are also reported with its 1.5-sample delay.
    allow_unstable_digital : bool
        Write the controller even when its loop at ``fs`` (1.5 samples of delay) is unstable or has
        less than 3 dB / 30° of margin (recorded in ``figures["warnings"]``); refused by default
        with :class:`~apt_design.errors.SynthesisError`.
    design_delay : bool
        Design on d·GL with that delay (second-order Padé) in series, so the controller is robust to
        the loop as it will run (the paper designs on d·GL alone, the default). The controller is
        returned for d·GL; its margins are reported with and without the delay.
    """
    _check_options(weights, fs, mu, max_iter, eps)
    drawn = [k for k in (("mu", "dscales") if mu else ()) + ("weighted",)] if figure else []
    check_outputs([out_path, *((figure_paths(out_path)[k], f"the {k} figure") for k in drawn)],
                  [model_path, weights if isinstance(weights, (str, Path)) and not is_auto(weights) else None])
    m = load_fsm_or_builtin(model_path)
    check_states(m.linear.nstates, model_path, "linear.A", None if force else SYNTH_MAX_STATES)
    if m.ninputs != 1 or m.noutputs != 1:
        raise ConfigError("the paper's weighted structure is per axis (SISO model)", path=model_path, field="inputs")
    G = m.plant()  # d·GL, with the model's own input delay where it states one
    Gs, W, res, design_scale, auto = _problem(G, weights, method, eps, fs, design_scale, design_delay, targets,
                                              progress)
    K, mu_figs, fig, extra_figs = res.K, {}, None, []
    if mu:
        K, mu_figs, fig, extra_figs, W, res, auto = _mu_stage(G, Gs, W, res, design_scale, auto, fs, targets, out_path,
                                                              max_iter=max_iter, reduce=reduce, figure=figure,
                                                              progress=progress)
    figs = {"gamma": res.gamma, "gamma_solver": res.gamma_solver, "gamma_backoff": res.info.get("gamma_backoff", 0.0),
            "gamma_original_weights": res.info["gamma_original_weights"], "weight_eps": res.info["weight_eps"],
            "conditioning": res.info["conditioning"], "method": method, "loop": "d*GL*K",
            "design_scale": design_scale, "design_delay": bool(design_delay or auto)} | auto | mu_figs
    K = design_scale * control.ss(K)
    figs.update(_loop_figures(G, K, fs))
    problem = digital_loop_problem(figs)
    if problem and not allow_unstable_digital:
        for f in [fig, *extra_figs]:  # nothing half-written: the μ figures already drawn go too
            if f is not None:
                Path(f).unlink(missing_ok=True)
        raise SynthesisError(problem)
    figs["warnings"] = [problem] if problem else []
    if not figs["controller_stable"]:
        p = unstable_poles(K.A)
        figs["warnings"].append(
            f"the controller itself has {p.size} pole(s) in the right half-plane (largest real part "
            f"{np.max(p.real):.3g} rad/s): the loop is stable, but a composite law built on it diverges while "
            "clamped or open (apt-export refuses it); lower the bandwidth (--max-hz) or design with apt-synth hinf")
    if figure:
        Kd = control.ss(K) / design_scale
        g_cl = hinf_norm(lft_lower(fsm_generalized_plant(Gs, W), Kd, 1, 1))  # with the returned K
        figs["gamma_closed_loop"] = g_cl
        extra_figs.append(figure_paths(out_path)["weighted"])
        weighted_loop_figure(Gs, Kd, W, g_cl, extra_figs[-1])
    path = save_controller(out_path, K, kind="mu" if mu else "hinf", figures=figs,
                           provenance={"model": str(model_path), "weights": "auto" if is_auto(weights) else str(weights)})
    return RobustStageResult(path, figs, fig, tuple(extra_figs))
