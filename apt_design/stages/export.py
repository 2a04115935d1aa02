"""The ``apt-export`` stage: an artefact file in, a discrete JSON system or a C99 header out (the numerics and the
C templates are :mod:`apt_design.export`'s, which take and return objects).

Reads controller files (docs/formats.md, controller file, PI or any LTI) and LS-SVM inverse-hysteresis artefacts.
Every export verifies itself before writing: coefficient sensitivity at the target
precision, the discrete response against the continuous one below a tenth of the
sampling rate, and (given the plant) the discrete loop's margins with the sampling and
computation delay.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import control
import numpy as np

from .. import __version__
from ..errors import ConfigError, check_option
from ..analysis.margins import digital_loop, loop_margins
from ..io.atomic import json_safe, write_json_atomic, write_text_atomic
from ..io.limits import check_rate
from ..io.matlab import save_mat
from ..models.fsm import UNSTABLE_TOL, unstable_poles
from ..models.modelfile import MAX_STATES, load_fsm_model, read_json
from ..synth.composite_file import COMPOSITE_SCHEMA, composite_from_dict, composite_to_dict
from ..synth.controller_file import CONTROLLER_SCHEMA, controller_from_dict
from ..export.c_header import (check_name, name_from_path, saturated_integrator_problem, render_cascade, render_composite, render_lssvm, render_pi,
                                render_sos, render_ss, source_hash)
from ..sim.composite import is_delay_line
from ..export.discretize import (PREWARP_BOUND, automatic_prewarp, check_sensitivity, discrete_frequency_error,
                                 discretize, ops_per_sample)

__all__ = ["artefact_rate", "ExportResult", "export_artefact", "discrete_loop_margins", "DISCRETE_SCHEMA", "FREQ_ERROR_WARN",
           "MARGIN_DROP_WARN_DEG", "MARGIN_DROP_WARN_DB", "export_format", "unstable_controller_problem", "FORMAT_OF_SUFFIX"]

DISCRETE_SCHEMA = "apt-design/discrete-controller/1"
FREQ_ERROR_WARN = PREWARP_BOUND  # relative, below fs/50
MARGIN_DROP_WARN_DEG = 5.0
MARGIN_DROP_WARN_DB = 1.0


@dataclass(frozen=True)
class ExportResult:
    path: Path
    kind: str
    info: dict = field(default_factory=dict)
    warnings: tuple[str, ...] = ()


def discrete_loop_margins(G, kd, delay_samples: int = 1, npts: int = 100_000) -> dict:
    """Margins of the discrete loop: ZOH plant, the discrete controller, ``delay_samples`` of computation delay.

    Evaluated on a dense grid of the unit circle up to Nyquist.
    """
    return loop_margins(digital_loop(kd.ss, G, delay_samples), npts=npts).figures()


def _discretize_for_export(c, fs: float, method: str, prewarp_hz, realization, src):
    """The discrete controller as exported: the PI form, or the method's, with the automatic prewarp."""
    figs = c.figures
    auto_prewarp = prewarp_hz is None
    rate = figs.get("bilinear_rate_hz")
    if rate is not None:  # designed in discrete time: the file is the bilinear image at that rate
        if abs(float(rate) - fs) > 1e-9 * fs or method != "tustin" or prewarp_hz is not None:
            raise ConfigError(f"this controller was designed at {float(rate):g} Hz as a bilinear image: export it "
                              f"with --fs {float(rate):g}, method tustin and no prewarping", path=src, field="--fs")
        auto_prewarp = False
    if prewarp_hz is None and method == "tustin" and figs.get("crossover_hz"):
        prewarp_hz = float(figs["crossover_hz"])
        if not (0 < prewarp_hz < 0.5 * fs):
            prewarp_hz = None
    pi_form = c.is_pi and realization in (None, "pi")
    if realization == "pi" and not c.is_pi:
        raise ConfigError("--realization pi needs a PI controller file (kp, ki)", path=src, field="--realization")
    if pi_form:
        # the PI form is the Tustin integral itself; prewarping does not apply to it
        kd = discretize(c.K, fs, "tustin", None, "sos")
        method_used, prewarp_used = "tustin (PI form)", None
    else:
        real = None if realization in (None, "pi") else realization
        if auto_prewarp and method == "tustin":
            prewarp_hz = automatic_prewarp(c.K, fs, prewarp_hz, real)
        kd = discretize(c.K, fs, method, prewarp_hz, real)
        method_used, prewarp_used = method, prewarp_hz
    return kd, pi_form, method_used, prewarp_used


def unstable_controller_problem(K) -> str | None:
    """Why a continuous controller is unstable (its largest pole real part), or None.

    Examples
    --------
    >>> import control
    >>> unstable_controller_problem(control.tf([1], [1, -100]))[:33]
    'the controller is unstable (pole '
    """
    bad = unstable_poles(control.ss(K).A)
    if not bad.size:
        return None
    worst = bad[np.argmax(bad.real)]
    return (f"the controller is unstable (pole at {worst.real:.4g}{worst.imag:+.4g}j rad/s): it diverges if the loop "
            "opens (a saturation, a sensor fault); redesign it, or export it anyway with --allow-unstable")


def _export_controller(d: dict, src, fs, fmt, name, out, method, prewarp_hz, precision, realization, umin, umax,
                       antiwindup, model, error_resolution, pole_tol, accept_error=None,
                       max_states=MAX_STATES, allow_unstable=False) -> ExportResult:
    c = controller_from_dict(d, src, max_states)
    problem = unstable_controller_problem(c.K)
    if c.is_pi and fmt == "c" and realization in (None, "pi") and math.isfinite(umin) and math.isfinite(umax):
        problem = problem or saturated_integrator_problem(c.kp, c.ki, fs, antiwindup)
    if problem and not allow_unstable:
        raise ConfigError(problem, path=src, field="--allow-unstable")
    warnings = [problem] if problem else []
    figs = c.figures
    kd, pi_form, method_used, prewarp_used = _discretize_for_export(c, fs, method, prewarp_hz, realization, src)
    sens = check_sensitivity(kd, precision, pole_tol)
    if not sens.ok:
        alt = "ss" if kd.sos is not None else "sos"
        raise ConfigError(f"refusing to export at {precision} precision: {sens.reason}; try --precision double"
                          + (f" or --realization {alt}" if c.K.ninputs == 1 == c.K.noutputs else ""),
                          path=src, field="--precision")
    # below fs/50 (200 Hz at 10 kHz) the discrete response must stay within 2 %; up to fs/10 it is reported
    # (a Tustin integral alone errs by (ωT/2)²/3 ≈ 3.3 % at fs/10 by construction)
    f_check = 0.02 * fs
    ferr = discrete_frequency_error(c.K, kd, f_check)
    ferr10 = discrete_frequency_error(c.K, kd, 0.1 * fs)
    if ferr > (FREQ_ERROR_WARN if accept_error is None else accept_error):
        raise ConfigError(f"refusing to export: the discrete response differs from the continuous one by {ferr:.1%} "
                          f"below {f_check:g} Hz (bound {FREQ_ERROR_WARN:.0%}); prewarp at the crossover "
                          f"(--prewarp-hz), raise the sampling rate, or accept it with --accept-error "
                          f"{math.ceil(1000 * ferr) / 10:.1f}", path=src, field="--accept-error")
    if ferr > FREQ_ERROR_WARN:
        warnings.append(f"discrete response differs from the continuous one by {ferr:.1%} below {f_check:g} Hz "
                        "(accepted)")
    info = {"method": method_used, "prewarp_hz": prewarp_used, "realization": "pi" if pi_form else kd.info["realization"],
            "precision": precision, "fs": fs, "ops_per_sample": ops_per_sample(kd) if not pi_form
            else {"mul": 3, "add": 3, "form": "PI with anti-windup"},
            "sensitivity": {"max_pole_shift": sens.max_pole_shift, "max_radius": sens.max_radius_quantized},
            "frequency_error": {"max_relative": ferr, "below_hz": f_check, "max_relative_below_fs_10": ferr10}}
    if c.is_pi:
        T = 1.0 / fs
        U = max(abs(umin), abs(umax)) if math.isfinite(umin) and math.isfinite(umax) else 1.0
        e_stall = U * 2.0 ** -24 / (c.ki * T) if c.ki > 0 else math.inf
        info["float_integrator_stall_error"] = e_stall
        if precision == "float" and e_stall > error_resolution:
            warnings.append(f"float integrator stalls for errors below {e_stall:.3g} (its increment ki·T·e drops "
                            f"under the resolution of an integrator near {U:g}); export as double")
        info.update({"kp": c.kp, "ki": c.ki, "umin": umin, "umax": umax, "antiwindup": antiwindup})
    if model is not None:
        m = load_fsm_model(model)
        G = m.plant()
        dm = discrete_loop_margins(G, kd, 1)
        info["discrete_loop_margins"] = dm
        for key, lim, unit in (("phase_margin_deg", MARGIN_DROP_WARN_DEG, "deg"),
                               ("gain_margin_db", MARGIN_DROP_WARN_DB, "dB")):
            digital = figs.get(f"{key}_with_delay")  # the design's own digital loop, where it has one
            ref = digital if digital is not None else figs.get(key)
            size = abs if unit == "deg" else float  # a phase margin's distance counts, signed as MATLAB's
            if ref is not None and math.isfinite(dm[key]) and size(ref) - size(dm[key]) > lim:
                warnings.append(f"discrete loop {key.split('_')[0]} margin {dm[key]:.2f} {unit} is "
                                f"{size(ref) - size(dm[key]):.2f} {unit} below the design's {ref:.2f} {unit}"
                                + (" (its digital loop)" if digital is not None else ""))
    if fmt == "json":
        doc = {"schema": DISCRETE_SCHEMA, "name": name, "Ad": kd.Ad.tolist(), "Bd": kd.Bd.tolist(),
               "Cd": kd.Cd.tolist(), "Dd": kd.Dd.tolist(), "dt": kd.dt,
               "sos": None if kd.sos is None else kd.sos.tolist(), **info, "warnings": warnings,
               "source": str(src) if src else None, "source_sha256": source_hash(src),
               "tool": f"apt-design {__version__}", "design_figures": figs}
        path = write_json_atomic(out, json_safe(doc))
    elif fmt == "mat":  # K = ss(A, B, C, D); Kd = ss(Ad, Bd, Cd, Dd, Ts) in MATLAB
        path = save_mat(out, {"A": np.asarray(c.K.A), "B": np.asarray(c.K.B), "C": np.asarray(c.K.C),
                              "D": np.asarray(c.K.D), "Ad": kd.Ad, "Bd": kd.Bd, "Cd": kd.Cd, "Dd": kd.Dd, "Ts": kd.dt,
                              "sos": kd.sos, "kp": c.kp, "ki": c.ki, "name": name, "method": method_used,
                              "source": str(src) if src else "", "tool": f"apt-design {__version__}"})
    else:
        if pi_form:
            text = render_pi(name, c.kp, c.ki, fs, precision, umin, umax, antiwindup, src)
        elif kd.sos is not None:
            text = render_sos(name, kd, precision, src)
        else:
            text = render_ss(name, kd, precision, src)
        path = write_text_atomic(out, text)
    return ExportResult(Path(path), "pi" if c.is_pi else "lti", json_safe(info), tuple(warnings))


FORMAT_OF_SUFFIX = {".h": "c", ".json": "json", ".mat": "mat"}


def export_format(fmt: str | None, out) -> str:
    """The export format: the one given, else the output's suffix's (``.json``, ``.mat``; C otherwise); a given
    format that contradicts the suffix is refused.

    Examples
    --------
    >>> export_format(None, "k.json"), export_format(None, "k.h"), export_format("c", "fsm.inc")
    ('json', 'c', 'c')
    """
    implied = FORMAT_OF_SUFFIX.get(Path(str(out)).suffix.lower())
    if fmt is None:
        return implied or "c"
    if implied is not None and implied != fmt:
        raise ConfigError(f"--format {fmt} but the output {Path(str(out)).name} is named as {implied}: name it "
                          f"*{next(k for k, v in FORMAT_OF_SUFFIX.items() if v == fmt)} or drop --format",
                          field="--format")
    return fmt


def _check_export_options(fmt, name, out, fs, precision, umin, umax, pole_tol, accept_error, error_resolution):
    """The format and the name to use, after every option is checked (one ConfigError naming the option)."""
    if fmt not in (None, "c", "json", "mat"):
        raise ConfigError(f"format '{fmt}' is not c, json or mat", field="--format")
    fmt = export_format(fmt, out)
    name = name_from_path(out) if name is None else name
    check_rate(fs)
    if precision not in ("float", "double"):
        raise ConfigError(f"precision '{precision}' is not float or double", field="--precision")
    if math.isnan(umin) or math.isnan(umax) or umin >= umax:
        raise ConfigError(f"output limits [{umin!r}, {umax!r}] are not an ordered pair of numbers",
                          field="--umax" if math.isnan(umax) or umax == -math.inf else "--umin")
    if not (math.isfinite(pole_tol) and pole_tol > 0):
        raise ConfigError(f"pole tolerance {pole_tol!r} is not a positive number", field="--pole-tol")
    if accept_error is not None and not (math.isfinite(accept_error) and accept_error > 0):
        raise ConfigError(f"accepted error {accept_error!r} is not a positive number", field="--accept-error")
    if not (math.isfinite(error_resolution) and error_resolution > 0):
        raise ConfigError(f"error resolution {error_resolution!r} is not a positive number", field="--error-resolution")
    return fmt, check_name(name)


def artefact_rate(d: dict) -> float | None:
    """The rate (Hz) an artefact was designed for: a composite law's or cascade's ``fs``, a controller's loop rate
    (``figures.fs_hz`` for a PI, ``figures.delay_fs_hz`` for H∞/μ); None when it states none."""
    f = d.get("figures") if isinstance(d.get("figures"), dict) else {}
    for v in (d.get("fs"), f.get("fs_hz"), f.get("delay_fs_hz")):
        if isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) and v > 0:
            return float(v)
    return None


def _rate(d: dict, fs: float | None, src) -> float:
    """``fs``, else the artefact's own rate; refused when neither is known."""
    fs = artefact_rate(d) if fs is None else fs
    if fs is None:
        raise ConfigError("the artefact states no sample rate: give --fs", path=src, field="--fs")
    return fs


def export_artefact(src, *, fs: float | None = None, fmt: str | None = None, name: str | None = None, out, method: str = "tustin",
                    prewarp_hz: float | None = None, precision: str = "double", realization: str | None = None,
                    umin: float = -math.inf, umax: float = math.inf, antiwindup: bool = True, model=None,
                    error_resolution: float = 1e-2, pole_tol: float = 1e-3,
                    accept_error: float | None = None, max_states: int | None = MAX_STATES,
                    allow_unstable: bool = False) -> ExportResult:
    """Export the artefact at ``src`` (controller file or LS-SVM inverse) for firmware.

    Parameters
    ----------
    src : path
        Controller file (docs/formats.md, controller file) or inverse-hysteresis artefact.
    fs : float, optional
        Sample rate (Hz); default: the rate the artefact was designed for (:func:`artefact_rate`).
    fmt : {"c", "json", "mat"}, optional
        Default: from the output's suffix (``.json``, ``.mat``), else C.
    name : str, optional
        C identifier prefix (lower case); default: the output's file name made one.
    out : path
        File to write (atomically).
    method, prewarp_hz, precision, realization
        Discretisation and realisation (see :func:`apt_design.export.discretize.discretize`);
        ``realization="pi"`` (default for PI files) emits the PI form with limits and anti-windup.
    umin, umax : float
        PI output limits.
    model : path, optional
        FSM model file: re-check the discrete loop margins with one sample of delay.
    allow_unstable : bool
        Export an unstable controller, or a PI whose anti-windup would make its saturated integrator diverge
        (refused by default; the export then carries the warning).

    Returns
    -------
    ExportResult
    """
    d = read_json(src)
    fs = _rate(d, fs, src)
    fmt, name = _check_export_options(fmt, name, out, fs, precision, umin, umax, pole_tol, accept_error,
                                      error_resolution)
    if prewarp_hz is not None:
        check_option(prewarp_hz, "--prewarp-hz", minimum=0, maximum=fs / 2, exclusive=True)
    schema = d.get("schema")
    if schema == CONTROLLER_SCHEMA:
        return _export_controller(d, src, fs, fmt, name, out, method, prewarp_hz, precision, realization, umin,
                                  umax, antiwindup, model, error_resolution, pole_tol, accept_error, max_states,
                                  allow_unstable)
    from ..lssvm.inverse_file import INVERSE_SCHEMA, inverse_from_dict

    if schema == INVERSE_SCHEMA:
        if fmt != "c":
            raise ConfigError("an LS-SVM artefact is already JSON; export it with --format c", path=src,
                              field="--format")
        inv = inverse_from_dict(d, src)
        path = write_text_atomic(out, render_lssvm(name, inv, fs, precision, src))
        dim = 2 * inv.nh + 1
        ops = {"mul": inv.model.n_support * (dim + 2) + dim, "add": inv.model.n_support * (2 * dim + 1) + dim + 2,
               "exp": inv.model.n_support, "form": "RBF LS-SVM with path memory"}
        return ExportResult(Path(path), "lssvm", {"ops_per_sample": ops, "precision": precision, "fs": fs})
    from ..synth.cascade_file import CASCADE_SCHEMA, load_cascade

    if schema == CASCADE_SCHEMA:
        if fmt != "c":
            raise ConfigError("a cascade file is already JSON (gains, limits, friction); export it with --format c",
                              path=src, field="--format")
        c = load_cascade(src)
        loops = [(f"{ax}.{ld.name}", ld) for ax, a in c.axes.items() for ld in a.loops]
        for where, ld in loops:
            problem = saturated_integrator_problem(ld.kp, ld.ki, c.fs, antiwindup)
            if problem and not allow_unstable:
                raise ConfigError(f"loop {where}: {problem}", path=src, field="--allow-unstable")
        if abs(c.fs - fs) > 1e-9 * fs:
            raise ConfigError(f"the cascade was designed for {c.fs:g} Hz, not {fs:g} Hz; redesign it at --fs",
                              path=src, field="--fs")
        path = write_text_atomic(out, render_cascade(name, c, precision, antiwindup, src))
        ops = {"mul": 18, "div": 6, "add": 25, "exp": 2, "form": "per axis: 3 PI loops + LuGre feedforward"}
        return ExportResult(Path(path), "cascade", {"ops_per_sample": ops, "precision": precision, "fs": fs})
    if schema == COMPOSITE_SCHEMA:
        return _export_composite(d, src, fs, fmt, name, out, precision, allow_unstable)
    raise ConfigError(f"schema '{schema}' is neither a controller, a composite law, an LS-SVM inverse nor a cascade",
                      path=src, field="schema")


def _export_composite(d: dict, src, fs: float, fmt: str, name: str, out, precision: str,
                      allow_unstable: bool = False) -> ExportResult:
    """A composite law as one C header (``NAME_step(state, r, y)``) or as its discrete JSON."""
    law, extra = composite_from_dict(d, src)
    A = np.atleast_2d(np.asarray(law.K[0], float))
    radius = float(np.max(np.abs(np.linalg.eigvals(A)))) if A.size else 0.0
    if radius > 1.0 + UNSTABLE_TOL and not allow_unstable:
        raise ConfigError(f"the law's feedback is unstable (a discrete pole of radius {radius:.6g} > 1): it diverges "
                          "while the law is clamped or the loop is open; redesign it, or export it anyway with "
                          "--allow-unstable", path=src, field="--allow-unstable")
    if abs(law.fs - fs) > 1e-9 * fs:
        raise ConfigError(f"the composite law was designed for {law.fs:g} Hz, not {fs:g} Hz; redesign it at --fs",
                          path=src, field="--fs")
    if fmt == "mat":
        raise ConfigError("a composite law exports as C or JSON (its nonlinear inverse has no MAT form)", path=src,
                          field="--format")
    if fmt == "json":
        path = write_json_atomic(out, composite_to_dict(law, extra.get("feedback_continuous"), extra["figures"],
                                                        {**extra["provenance"], "exported_from": str(src),
                                                         "source_sha256": source_hash(src)}))
    else:
        path = write_text_atomic(out, render_composite(name, law, precision, src))
    nk, nf = law.K[1].size, law.F[1].size
    nm = 0 if law.M is None else law.M[1].size
    dense = (nk, nm) if is_delay_line(law.F) else (nk, nf, nm)  # a delay line's update is a shift: C x + D u only
    fir = (nf + 1, nf) if len(dense) == 2 else (0, 0)
    ops = {"mul": sum(n * n + 2 * n + 1 for n in dense) + fir[0] + 8,
           "add": sum(n * n + 2 * n for n in dense) + fir[1] + 10,
           "exp": "1-2 per Newton iteration" if law.inverse == "bouc-wen" else law.lssvm.model.n_support,
           "form": f"composite law ({law.structure}, {law.inverse} inverse): feedback, F, M, shaping, limits"}
    return ExportResult(Path(path), "composite", {"ops_per_sample": ops, "precision": precision, "fs": fs})
