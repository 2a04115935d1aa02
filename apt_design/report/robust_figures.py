"""Figures of the recipe report: controllers compared, hysteresis compensation, the whole terminal."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from ..paper import RIG_FS_HZ

from matplotlib.figure import Figure

from .figures import save_figure, subplots

LINESTYLES = ("-", "--", "-.", ":")
"""Line styles cycled with the colours, so that two controllers with the same response both show."""

DIGITAL_LOOP = "10 kHz digital loop, with the 1.5-sample delay"
"""How every figure names the loop it simulates: the controller at 10 kHz with one sample of computation and
the ZOH's half sample (the 1.5-sample delay the margins are computed with)."""

__all__ = ["comparison_figure", "step_figure", "compensation_figure", "terminal_figures", "mu_iterations_figure", "dscale_figure",
           "weighted_loop_figure"]


def comparison_figure(runs: dict, path=None) -> Figure:
    """Step response, scanning error and pointing error of every controller compared.

    ``runs`` maps a label to a mapping with ``t`` and ``step_y``, ``scan_e``, ``point_e`` arrays
    (µrad), as the simulate stage stores them.
    """
    fig, (a1, a2, a3) = subplots(3, 1, figsize=(9.5, 9))
    for k, (label, r) in enumerate(runs.items()):
        t = np.asarray(r["t"])
        m = (t >= 0.009) & (t <= 0.016)
        style = {"color": f"C{k % 10}", "ls": LINESTYLES[k % len(LINESTYLES)]}  # equal runs stay told apart
        a1.plot((t[m] - 0.01) * 1e3, np.asarray(r["step_y"])[m], lw=1.4, label=label, **style)
        a2.plot(t, np.asarray(r["scan_e"]), lw=0.8, **style)
        a3.plot(t, np.asarray(r["point_e"]), lw=0.8, **style)
    a1.axhline(100.0, color="k", lw=0.5)
    a1.set_xlabel("time after the 100 µrad step (ms)")
    a1.set_ylabel("angle (µrad)")
    a1.set_title(f"step response on the nonlinear FSM ({DIGITAL_LOOP})")
    a2.set_ylabel("scanning error (µrad)")
    a2.set_title("scanning, ±200 µrad triangle at 1 Hz")
    a3.set_ylabel("pointing error (µrad)")
    a3.set_xlabel("time (s)")
    a3.set_title("pointing, target moving 300 µrad at 0.5 Hz")
    for a in (a2, a3):
        a.set_ylim(*np.percentile(np.concatenate([np.asarray(r[k])[np.asarray(r["t"]) > 0.3] for r in runs.values()
                                                  for k in (("scan_e",) if a is a2 else ("point_e",))]),
                                  [0.1, 99.9]) * 1.3)
    for a in (a1, a2, a3):
        a.grid(True, alpha=0.3)
    fig.legend(loc="outside right upper", fontsize=8)  # beside the panels, never on the data
    if path is not None:
        save_figure(fig, Path(path))
    return fig


def compensation_figure(inv, true_hysteresis, path=None, amplitude_V: float = 40.0, freq: float = 1.0,
                        fs: float = RIG_FS_HZ, gain_ratio: float = 1.0) -> Figure:
    """Hysteresis output against the desired one, without and with the LS-SVM inverse (open loop).

    ``gain_ratio`` (true plant's DC gain / the model's) puts the true output in the model's
    normalisation, in which the inverse was trained (they differ by a constant, docs/formats.md, model file)."""
    from ..sim.excitation import excitation

    t = np.arange(int(round(3.0 / freq * fs))) / fs
    h_des = inv.d_nominal * excitation("sine", t, amplitude_V, freq=freq)
    last = t >= 1.0 / freq
    fig, ax = subplots(1, 2, figsize=(10, 4.2))
    for a, (u, title) in zip(ax, ((h_des / inv.d_nominal, "before: u = h_desired / d"),
                                  (inv.run(h_des), "after: u from the LS-SVM inverse"))):
        v = gain_ratio * true_hysteresis.apply(u)
        a.plot(h_des[last], v[last], lw=1.0)
        a.plot(h_des[last], h_des[last], "k--", lw=0.6)
        width = true_hysteresis.loop_width(h_des[last], v[last]) / np.ptp(v[last]) * 100
        a.set_title(f"{title}\nloop width {width:.2f} % of range")
        a.set_xlabel("desired hysteresis output (V)")
        a.set_ylabel("actual (V, the model's normalisation)")
        a.grid(True, alpha=0.3)
    fig.suptitle(f"hysteresis compensation on the true Bouc-Wen plant, {freq:g} Hz sine")
    if path is not None:
        save_figure(fig, Path(path))
    return fig


def terminal_figures(study, stem) -> list[Path]:
    """Line-of-sight errors of every target (most targets run) and their spots on the CCD."""
    from ..models.terminal import CCD_PIXEL_M, LENS_FOCAL_M

    stem = Path(stem)
    out = []
    n = max(study.n_fsm)
    scen = [s for s in ("scanning", "pointing") if (s, n) in study.runs]
    if not scen:
        return out
    fig, axes = subplots(len(scen), 1, figsize=(8, 3.2 * len(scen)), squeeze=False)
    for a, s in zip(axes[:, 0], scen):
        run = study.runs[(s, n)]
        m = run.t >= study.info["settle_s"]
        for k in range(n):
            e = run.los_error_urad[:, k, :]
            a.plot(run.t[m], e[m, 0], lw=0.6, label=f"target {k + 1} az (RMS {study.rms_urad[s][n][k]:.3f} µrad)")
        a.set_title(f"{s}: {n} targets, coupling {study.coupling:.3g}; line-of-sight error (azimuth)")
        a.set_ylabel("µrad")
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7)
    axes[-1, 0].set_xlabel("time (s)")
    out.append(save_figure(fig, stem.with_name(stem.name + "_los.png")))
    fig, axes = subplots(1, len(scen), figsize=(5 * len(scen), 4.6), squeeze=False)
    for a, s in zip(axes[0], scen):
        run = study.runs[(s, n)]
        m = run.t >= study.info["settle_s"]
        px = run.spot_px()[m]
        for k in range(n):
            a.plot(px[::10, k, 0], px[::10, k, 1], ".", ms=1.5, alpha=0.5,
                   label=f"target {k + 1} (RMS {study.spot_rms_px[s][n][k]:.3f} px)")
        a.set_aspect("equal")
        a.set_xlabel("spot x (pixels)")
        a.set_ylabel("spot y (pixels)")
        a.set_title(f"{s}: spot displacement on the CCD\nε = 2χϑ/σ, χ = {LENS_FOCAL_M} m, σ = {CCD_PIXEL_M * 1e6} µm",
                    fontsize=9)
        a.grid(True, alpha=0.3)
        a.legend(fontsize=7, markerscale=6)
    out.append(save_figure(fig, stem.with_name(stem.name + "_spots.png")))
    return out


def _grids(omega, n):
    """One frequency grid per curve: ``omega`` is one grid for all, or a list of them (D-K refines its grid)."""
    if isinstance(omega, (list, tuple)):
        return [np.asarray(w) for w in omega]
    return [np.asarray(omega)] * n


def mu_iterations_figure(omega, curves, path=None, reduced=None, order_reduced=None, omega_reduced=None) -> Figure:
    """μ upper bound per frequency after every D-K iteration (and with the reduced controller).

    ``omega`` is the grid of every curve, or a list with each curve's grid."""
    fig, ax = subplots(figsize=(7.5, 4.2))
    grids = _grids(omega, len(curves))
    for i, (w, c) in enumerate(zip(grids, curves)):
        ax.semilogx(w / (2 * np.pi), c, lw=1.0, label=f"iteration {i}: peak {np.max(c):.3f}")
    if reduced is not None:
        f = np.asarray(omega_reduced if omega_reduced is not None else grids[-1]) / (2 * np.pi)
        ax.semilogx(f, reduced, "k:", lw=1.5, label=f"reduced to {order_reduced} states: peak {np.max(reduced):.3f}")
    ax.axhline(1.0, color="k", lw=0.5)
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("μ (upper bound)")
    ax.set_title("robust performance μ per D-K iteration")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=8)
    if path is not None:
        save_figure(fig, Path(path))
    return fig


def dscale_figure(omega, d_scales, path=None) -> Figure:
    """The optimal D-scales of each D-K iteration (points) and the rational fits used (lines).

    ``omega`` is the grid of every iteration, or a list with each iteration's grid."""
    fig, ax = subplots(figsize=(7.5, 4.2))
    grids = _grids(omega, len(d_scales))
    for i, (d, tfs) in enumerate(d_scales):
        omega_i = grids[i]
        f = omega_i / (2 * np.pi)
        for k, tf in enumerate(tfs):
            line = ax.loglog(f, np.asarray(d)[:, k], ".", ms=2.5)[0]
            fit = np.abs(np.asarray(tf(1j * omega_i)).ravel())
            ax.loglog(f, fit, "-", color=line.get_color(), lw=1.0,
                      label=f"iteration {i + 1}, block {k + 1}: order {len(np.atleast_1d(tf.den[0][0])) - 1}")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("|D(jω)| (relative to the performance block)")
    ax.set_title("D-scales: optimal (points) and fitted stable minimum-phase (lines)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7)
    if path is not None:
        save_figure(fig, Path(path))
    return fig


def weighted_loop_figure(G, K, weights, gamma, path=None) -> Figure:
    """|S|, |KS| and |T| of the loop against the bounds γ/|w1|, γ/|w2| and 1/|wu| the weights set."""
    import control

    w = np.logspace(-1, np.log10(2 * np.pi * 5000), 600)
    L = np.asarray(control.series(control.ss(K), control.ss(G))(1j * w)).ravel()
    k = np.asarray(control.ss(K)(1j * w)).ravel()
    S = 1 / (1 + L)
    ev = {n: np.abs(np.asarray(control.tf(getattr(weights, n))(1j * w)).ravel()) for n in ("w1", "w2", "wu")}
    fig, ax = subplots(figsize=(7.5, 4.6))
    f = w / (2 * np.pi)
    ax.loglog(f, np.abs(S), label="|S|")
    ax.loglog(f, gamma / ev["w1"], "--", label="γ/|w1|")
    ax.loglog(f, np.abs(k * S), label="|KS|")
    ax.loglog(f, gamma / ev["w2"], "--", label="γ/|w2|")
    ax.loglog(f, np.abs(L * S), label="|T|")
    ax.loglog(f, 1 / ev["wu"], "--", label="1/|wu| (robust stability)")
    ax.set_xlabel("frequency (Hz)")
    ax.set_ylabel("gain (absolute)")
    ax.set_title(f"closed loop against the weights (closed-loop H∞ norm γ = {gamma:.4g} with the returned K)")
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(fontsize=7, ncol=2)
    if path is not None:
        save_figure(fig, Path(path))
    return fig



def step_figure(runs: dict, path=None, t_step: float = 0.01, amplitude: float = 100.0,
                window_s: float = 0.012) -> Figure:
    """Every controller's step on its own axes, annotated: 10–90 % rise, overshoot, 2 % settling, peak voltage.

    ``runs`` maps a label to a mapping with ``t``, ``step_y`` and (optionally) ``step_u``, as the simulate
    stage stores them; the figures are recomputed here by :func:`apt_design.analysis.margins.step_metrics`.
    """
    from ..analysis.margins import step_metrics

    n = len(runs)
    ncol = 2 if n > 1 else 1
    nrow = (n + ncol - 1) // ncol
    fig, axes = subplots(nrow, ncol, figsize=(5.2 * ncol, 2.6 * nrow), squeeze=False)
    for ax, (label, r) in zip(axes.ravel(), runs.items()):
        t = np.asarray(r["t"])
        m = (t >= t_step) & (t <= t_step + window_s)
        tt, y = (t[m] - t_step) * 1e3, np.asarray(r["step_y"])[m]
        sm = step_metrics(tt * 1e-3, y, final_value=amplitude)
        ax.plot(tt, y, lw=1.2, label="angle")
        ax.axhspan(0.98 * amplitude, 1.02 * amplitude, color="g", alpha=0.12, lw=0)
        ax.axhline(amplitude, color="k", lw=0.5)
        for lvl in (0.1, 0.9):
            ax.axhline(lvl * amplitude, color="0.6", lw=0.5, ls=":")
        k = int(np.argmax(y))
        ax.annotate(f"overshoot {sm.overshoot_pct:.1f} %", (tt[k], y[k]), xytext=(8, -14), textcoords="offset points",
                    fontsize=7)
        if np.isfinite(sm.settling_time_s):
            ax.axvline(sm.settling_time_s * 1e3, color="g", lw=0.8, ls="--")
        txt = (f"rise {sm.rise_time_s * 1e3:.2f} ms, settling (2 %) {sm.settling_time_s * 1e3:.2f} ms"
               if np.isfinite(sm.settling_time_s) else f"rise {sm.rise_time_s * 1e3:.2f} ms, not settled")
        if "step_u" in r:
            u = np.asarray(r["step_u"])[m]
            ax2 = ax.twinx()
            ax2.plot(tt, u, color="C3", lw=0.6, alpha=0.7)
            ax2.set_ylabel("voltage (V)", color="C3", fontsize=7)
            ax2.tick_params(labelsize=7, colors="C3")
            txt += f", peak {np.max(np.abs(u)):.0f} V"
        ax.set_title(f"{label}: {txt}", fontsize=8)
        ax.set_xlabel("time after the step (ms)", fontsize=7)
        ax.set_ylabel("angle (µrad)", fontsize=7)
        ax.tick_params(labelsize=7)
        ax.grid(True, alpha=0.3)
    for ax in axes.ravel()[n:]:
        ax.set_visible(False)
    if path is not None:
        save_figure(fig, Path(path))
    return fig
