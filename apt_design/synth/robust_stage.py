"""The ``apt-synth hinf`` and ``apt-synth mu`` stages: model + weights in, verified controller file out."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import control
import numpy as np

from ..analysis.margins import closed_loop_bandwidth, disk_margin, loop_margins
from ..errors import ConfigError
from ..models.modelfile import load_fsm_model, read_json
from .controller_file import save_controller
from .dk import dk_iteration
from .hinf import hinf_fsm
from .weights import PAPER_WEIGHTS_PROTO, PAPER_WEIGHTS_SIM, FSMWeights, fsm_generalized_plant, tf_from_spec

__all__ = ["RobustStageResult", "load_weights", "design_fsm_robust", "FSM_BLOCKS"]

FSM_BLOCKS = [[1, 1], [1, 2]]
"""Δu (complex scalar at the plant input) and the performance block (z1, z2 → r)."""


@dataclass(frozen=True)
class RobustStageResult:
    path: Path
    figures: dict
    figure: Path | None


def load_weights(spec) -> FSMWeights:
    """``paper-sim``, ``paper-prototype``, a YAML/JSON file, or a dict with w1, w2, wr, wu entries."""
    if spec in (None, "paper-sim"):
        return PAPER_WEIGHTS_SIM
    if spec == "paper-prototype":
        return PAPER_WEIGHTS_PROTO
    if isinstance(spec, (str, Path)):
        p = Path(spec)
        if p.suffix.lower() in (".yaml", ".yml"):
            import yaml

            if not p.is_file():
                raise ConfigError("file not found", path=p)
            try:
                d = yaml.safe_load(p.read_text())
            except yaml.YAMLError as exc:
                raise ConfigError(f"invalid YAML ({exc.__class__.__name__})", path=p) from None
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


def _loop_figures(G, K) -> dict:
    L = control.series(control.ss(K), control.ss(G))
    m = loop_margins(L)
    T = control.feedback(L, 1)
    return {"gain_margin_db": m.gain_margin_db, "phase_margin_deg": m.phase_margin_deg,
            "crossover_hz": m.crossover_hz, "disk_margin_alpha": disk_margin(L).alpha,
            "bandwidth_hz": closed_loop_bandwidth(T) / (2 * np.pi),
            "closed_loop_stable": bool(np.all(np.real(control.poles(T)) < 0))}


def design_fsm_robust(model_path, out_path, *, weights="paper-sim", mu: bool = False, method: str = "riccati",
                      eps: float | None = None, max_iter: int = 6, figure: bool = True, progress=None) -> RobustStageResult:
    """H∞ (or, with ``mu``, D-K μ-synthesis) on the paper's weighted problem for d·GL of the model file."""
    m = load_fsm_model(model_path)
    if m.ninputs != 1 or m.noutputs != 1:
        raise ConfigError("the paper's weighted structure is per axis (SISO model)", path=model_path, field="inputs")
    G = m.nominal_slope[0] * control.ss(m.linear)
    W = load_weights(weights)
    res = hinf_fsm(G, W, method, eps=eps)
    K = res.K
    figs = {"gamma": res.gamma, "gamma_solver": res.gamma_solver,
            "gamma_original_weights": res.info["gamma_original_weights"], "weight_eps": res.info["weight_eps"],
            "conditioning": res.info["conditioning"], "method": method, "loop": "d*GL*K"}
    fig = None
    if mu:
        Ws = W.shifted(res.info["weight_eps"])[0] if res.info["weight_eps"] else W
        P = fsm_generalized_plant(G, Ws)
        lam = np.abs(np.linalg.eigvals(P.A))
        omega = np.logspace(np.log10(max(lam.min(), 1e-6)) - 1, np.log10(lam.max()) + 1, 160)
        dk = dk_iteration(P, 1, 1, FSM_BLOCKS, omega=omega, max_iter=max_iter, progress=progress)
        K = dk.K
        figs.update({"mu_peak": dk.mu_peak, "mu_history": list(dk.history), "mu_lower_peak": dk.info["mu_lower_peak"],
                     "d_orders": [list(o) for o in dk.d_orders], "gamma_history": list(dk.gammas)})
        if figure:
            from ..analysis.figures import _fig, _save

            plt = _fig()
            f, ax = plt.subplots(figsize=(7, 4))
            ax.semilogx(dk.omega / (2 * np.pi), dk.mu_curve, label=f"upper bound (peak {dk.mu_peak:.3f})")
            ax.semilogx(dk.omega / (2 * np.pi), dk.mu_lower_curve, "--", label="lower bound")
            ax.set_xlabel("frequency (Hz)")
            ax.set_ylabel("μ")
            ax.set_title("robust performance μ of the returned controller; history " +
                         ", ".join(f"{h:.3f}" for h in dk.history))
            ax.legend()
            ax.grid(True, which="both", alpha=0.3)
            fig = _save(f, Path(out_path).with_suffix(".png"))
            plt.close(f)
    figs.update(_loop_figures(G, K))
    path = save_controller(out_path, K, kind="mu" if mu else "hinf", figures=figs,
                           provenance={"model": str(model_path), "weights": str(weights)})
    return RobustStageResult(path, figs, fig)
