"""Figures for reports and notebooks: each function returns a ``matplotlib.figure.Figure``.

Figures are built with matplotlib's object-oriented API (``Figure`` and its axes, never pyplot), so
calling them leaves the caller's backend and pyplot state alone: in a notebook they display like
any Figure, in a recipe they are written as PNG atomically (``path=`` or :func:`save_figure`).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.figure import Figure

from ..io.atomic import atomic_path
from ..paper import RIG_FS_HZ
from .figure_check import record_figure_check

__all__ = ["paper_check_figures", "loop_figure", "cascade_figure", "identification_bode_figure",
           "identification_figures", "subplots", "save_figure", "typeset_unit"]


UNIT_TYPESET = {"urad": "µrad", "um": "µm", "mrad": "mrad", "deg": "°", "V": "V", "mV": "mV"}
"""How a log's unit name (ASCII, as files write it) is printed on a figure."""


def typeset_unit(unit: str) -> str:
    """A unit as a figure prints it: ``urad`` as µrad, ``um`` as µm.

    Examples
    --------
    >>> typeset_unit("urad"), typeset_unit("V")
    ('µrad', 'V')
    """
    return UNIT_TYPESET.get(unit, unit)


def subplots(nrows: int = 1, ncols: int = 1, *, figsize=None, **kw):
    """A new Figure and its axes (as ``pyplot.subplots``, without pyplot or a backend), laid out by
    matplotlib's constrained layout so that no label, title or tick of one panel runs into another's.

    Examples
    --------
    >>> fig, ax = subplots(figsize=(3, 2))
    >>> isinstance(fig, Figure)
    True
    """
    fig = Figure(figsize=figsize, layout="constrained")
    return fig, fig.subplots(nrows, ncols, **kw)


def save_figure(fig, path: Path) -> Path:
    """Write ``fig`` as PNG atomically; returns the path."""
    with atomic_path(path, suffix=".png") as tmp:
        fig.savefig(tmp, dpi=150, bbox_inches="tight", format="png")
    record_figure_check(fig, path)
    return path


def paper_check_figures(pc, out_dir: str | Path, progress=None) -> dict[str, str]:
    """Bode of GL, PI step responses and Bouc-Wen loops; returns {title: file name}. ``progress`` is called with
    a line as each figure is written (each takes seconds on a busy machine)."""
    say = progress or (lambda msg: None)
    out_dir = Path(out_dir)
    out = {}
    fig, (a1, a2) = subplots(2, 1, figsize=(7, 5), sharex=True)
    f = pc.bode["w"] / (2 * np.pi)
    a1.loglog(f, np.abs(pc.bode["G"]))
    a1.set_ylabel("|GL| (µrad/V)")
    a2.semilogx(f, np.degrees(np.unwrap(np.angle(pc.bode["G"]))))
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (Hz)")
    a1.set_title("Paper simulation FSM, linear part GL")
    for a in (a1, a2):
        a.grid(True, which="both", alpha=0.3)
    out["Bode of GL"] = save_figure(fig, out_dir / "bode_gl.png").name
    say(f"figure {out['Bode of GL']}")

    fig, ax = subplots(figsize=(7, 3.5))
    for label, (t, y) in pc.step.items():
        ax.plot(t * 1e3, y, label=f"L = {label}")
    ax.set_xlim(0, 15)
    ax.set_xlabel("time (ms)")
    ax.set_ylabel("y / r")
    ax.set_title("Paper PI baseline KPI = 0.0052 + 23/s, linear step")
    ax.legend()
    ax.grid(alpha=0.3)
    out["PI step responses"] = save_figure(fig, out_dir / "pi_step.png").name
    say(f"figure {out['PI step responses']}")

    fig, ax = subplots(figsize=(5, 4))
    for amp, (u, v) in pc.loops.items():
        ax.plot(u, v, label=f"{amp:g} V, 1 Hz")
    ax.set_xlabel("u (V)")
    ax.set_ylabel("v = d·u + h (V)")
    ax.set_title("Bouc-Wen hysteresis (paper simulation)")
    ax.legend()
    ax.grid(alpha=0.3)
    out["Bouc-Wen loops"] = save_figure(fig, out_dir / "bouc_wen_loops.png").name
    say(f"figure {out['Bouc-Wen loops']}")
    return out


def loop_figure(G, K, delay: float, path=None, title: str = "") -> Figure:
    """Bode of the loop G·K·e^{−sτ} with its margins, and the closed-loop step response."""
    import control

    from ..analysis.margins import loop_margins, pade_delay

    w = np.logspace(0, np.log10(2 * np.pi * 5000), 600)
    L = np.asarray((control.series(K, G))(1j * w)).ravel() * np.exp(-1j * w * delay)
    Lt = control.series(control.ss(K), control.ss(G), pade_delay(delay))
    m = loop_margins(Lt)
    fig, (a1, a2, a3) = subplots(3, 1, figsize=(7, 8))
    f = w / (2 * np.pi)
    a1.semilogx(f, 20 * np.log10(np.abs(L)))
    a1.axhline(0, color="k", lw=0.5)
    a1.set_ylabel("|L| (dB)")
    a1.set_title(title or "loop")
    a2.semilogx(f, np.degrees(np.unwrap(np.angle(L))))
    a2.axhline(-180, color="k", lw=0.5)
    a2.set_ylabel("phase (deg)")
    a2.set_xlabel("frequency (Hz)")
    said = "the 1.5-sample delay" if abs(delay * RIG_FS_HZ - 1.5) < 1e-9 else f"the {delay * 1e6:.0f} µs delay"
    a2.text(0.02, 0.05, f"with {said}: PM {m.phase_margin_deg:.1f}° at {m.crossover_hz:.1f} Hz, "
            f"GM {m.gain_margin_db:.2f} dB", transform=a2.transAxes, fontsize=8,
            bbox={"facecolor": "white", "alpha": 0.8, "lw": 0})
    T = control.feedback(Lt, 1)
    t = np.linspace(0, 0.02, 2001)
    r = control.step_response(T, T=t)
    a3.plot(t * 1e3, np.asarray(r.outputs).ravel())
    a3.set_xlabel("time (ms)")
    a3.set_ylabel("y / r (linear)")
    for a in (a1, a2, a3):
        a.grid(True, which="both", alpha=0.3)
    if path is not None:
        save_figure(fig, Path(path))
    return fig


def cascade_figure(design, path=None, axis: str = "el", step_rad: float = 1e-4, torque_nm: float = 0.02) -> Figure:
    """Closed-loop runs of one axis on the nonlinear gimbal: a small position step and a torque step."""
    from ..synth.cascade import simulate_cascade

    fs = design.fs
    t = np.arange(int(0.25 * fs)) / fs
    ref = np.where(t >= 0.01, step_rad, 0.0)
    r_step = simulate_cascade(design, t, ref, axis=axis, friction_ff=False)
    td = np.zeros((t.size, 2))
    td[t >= 0.01, 0 if axis == "az" else 1] = torque_nm
    r_dist = simulate_cascade(design, t, None, axis=axis, torque_dist=td)
    fig, (a1, a2, a3) = subplots(3, 1, figsize=(7, 8), sharex=True)
    a1.plot(t * 1e3, r_step.theta * 1e6, label="θ")
    a1.plot(t * 1e3, ref * 1e6, "k--", lw=0.8, label="reference")
    a1.set_ylabel("θ (µrad)")
    a1.set_title(f"{axis} axis cascade: {step_rad * 1e6:g} µrad step (LuGre plant)")
    a1.legend()
    a2.plot(t * 1e3, r_step.omega, label="ω")
    a2.plot(t * 1e3, r_step.omega_ref, "--", lw=0.8, label="rate reference")
    a2.set_ylabel("rad/s")
    a2.legend()
    a3.plot(t * 1e3, r_dist.theta * 1e6)
    a3.set_ylabel("θ (µrad)")
    a3.set_xlabel("time (ms)")
    a3.set_title(f"response to a {torque_nm:g} N·m torque step")
    for a in (a1, a2, a3):
        a.grid(alpha=0.3)
    if path is not None:
        save_figure(fig, Path(path))
    return fig


def identification_bode_figure(ident) -> Figure:
    """The measured FRF against the identified model (with its ±3σ band and the coherence).

    ``ident`` is what :func:`apt_design.identify.fsm.identify_fsm` returns."""
    from ..identify.vectfit import frf_of_ss

    frf, model = ident.frf, ident.model
    G = model.linear
    Gm = frf_of_ss(np.asarray(G.A), np.asarray(G.B), np.asarray(G.C), np.asarray(G.D), frf.f)
    p, m = frf.G.shape[1:]
    band = getattr(ident, "band", None) if p * m == 1 else None
    rows = 2 + (frf.coherence is not None) + (band is not None)
    fig, axes = subplots(rows, 1, figsize=(7, 2.4 * rows + 0.6), sharex=True)
    for i in range(p):
        for j in range(m):
            lab = f"y{i + 1}/u{j + 1}" if p * m > 1 else "measured"
            axes[0].loglog(frf.f, np.abs(frf.G[:, i, j]), ".", ms=3, label=lab)
            axes[0].loglog(frf.f, np.abs(Gm[:, i, j]), "-", lw=1, label="model" if p * m == 1 else None)
            axes[1].semilogx(frf.f, np.degrees(np.unwrap(np.angle(frf.G[:, i, j]))), ".", ms=3)
            axes[1].semilogx(frf.f, np.degrees(np.unwrap(np.angle(Gm[:, i, j]))), "-", lw=1)
    unit = f"{typeset_unit(model.units.get('y', 'y'))}/{typeset_unit(model.units.get('u', 'u'))}"
    axes[0].set_ylabel(f"|G| ({unit})")
    axes[0].set_title(f"FRF (dots) and identified model (lines): {ident.linear_form}, {G.nstates} states",
                      fontsize=9)
    axes[1].set_ylabel("phase (deg)")
    if band is not None:  # the band is a fraction of a percent: drawn on the error's own scale, not on |G|
        a = axes[2]
        err = 100 * np.abs(frf.G[:, 0, 0] - Gm[:, 0, 0]) / np.abs(Gm[:, 0, 0])
        rel = 100 * np.interp(np.log(frf.f), np.log(band.f), band.rel)
        a.fill_between(frf.f, 1e-4, 3 * rel, color="#4c72b0", alpha=0.3, label="model 3σ (output-error covariance)")
        a.loglog(frf.f, np.maximum(err, 1e-4), ".", ms=3, color="#c44e52", label="|FRF − model| / |model|")
        a.set_ylabel("relative error (%)")
        a.legend(fontsize=7, loc="upper left")
    if frf.coherence is not None:
        ok = np.isfinite(frf.coherence[:, 0, 0])
        axes[-1].semilogx(frf.f[ok], frf.coherence[ok, 0, 0], ".", ms=3)
        axes[-1].axhline(0.99, color="k", lw=0.6, ls="--")
        axes[-1].set_ylabel("coherence (H1)")
    axes[-1].set_xlabel("frequency (Hz)")
    for a in axes:
        a.grid(True, which="both", alpha=0.3)
    if p * m <= 4:
        axes[0].legend(fontsize=7, loc="lower left")
    return fig


def identification_figures(ident, logs, stem) -> list[Path]:
    """Beside the model file: Bode of FRF vs model (with coherence), hysteresis loops, residuals per log."""
    from ..sim.predict import predict

    stem = Path(stem)
    model = ident.model
    out = [save_figure(identification_bode_figure(ident), stem.with_name(stem.name + "_bode.png"))]
    if ident.hysteresis_records and model.hysteresis:
        fig, ax = subplots(figsize=(5.5, 4.5))
        bw = model.hysteresis[0]
        for k, (u, v) in enumerate(ident.hysteresis_records):
            ax.plot(u, v, ".", ms=1, alpha=0.4, label=f"measured (GL⁻¹ y), log {k + 1}")
            ax.plot(u, bw.apply(u), "-", lw=0.8, label=f"Bouc-Wen, log {k + 1}")
        ax.set_xlabel("u (V)")
        ax.set_ylabel("h = d·u + hysteresis (V)")
        ax.set_title("hysteresis: measured vs identified")
        ax.legend(fontsize=7)
        ax.grid(alpha=0.3)
        out.append(save_figure(fig, stem.with_name(stem.name + "_hysteresis.png")))
    fig, axes = subplots(len(logs), 1, figsize=(7, 2.2 * len(logs)), squeeze=False)
    for a, lg in zip(axes[:, 0], logs):
        y = predict(model, lg.t, lg.u).y
        a.plot(lg.t, lg.y[:, 0] - y[:, 0], lw=0.6)
        a.set_ylabel(f"residual ({typeset_unit(model.units.get('y', 'y'))})")
        a.set_title(lg.name, fontsize=8)
        a.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("time (s)")
    out.append(save_figure(fig, stem.with_name(stem.name + "_residuals.png")))
    return out
