"""C99 header generation from the templates in ``templates/`` (string.Template, no string glue)."""

from __future__ import annotations

import hashlib
import re
from importlib import resources
from pathlib import Path
from string import Template

import numpy as np

from .. import __version__
from ..errors import ConfigError
from ..io.c_names import NAME_MAX, PART_SEP, check_name, name_from_path
from ..laws.bouc_wen import INVERSE_MAX_ITER, INVERSE_MAX_SUBSTEPS, INVERSE_TOL, RK4_STEP
from ..sim.composite import is_delay_line
from .discretize import DiscreteController

__all__ = ["render_sos", "render_ss", "render_pi", "render_lssvm", "render_cascade", "render_composite", "c_literal", "check_name",
           "comment_text", "source_hash", "name_from_path", "saturated_integrator_problem"]

def saturated_integrator_problem(kp: float, ki: float, fs: float, antiwindup: bool = True) -> str | None:
    """Why a PI's back-calculation anti-windup makes its integrator diverge in saturation, or None.

    Saturated, the integrator obeys x ← (1 − kaw)·x + …, kaw = T·ki/kp: it diverges (alternating) when kaw > 2.

    Examples
    --------
    >>> saturated_integrator_problem(0.0052, 23.0, 1e4) is None
    True
    >>> saturated_integrator_problem(1e-4, 10.0, 1e3)[:40]
    'anti-windup gain T*ki/kp = 100 > 2: the '
    """
    if not (antiwindup and kp > 0 and ki > 0):
        return None
    kaw = ki / (kp * fs)
    if kaw <= 2.0:
        return None
    return (f"anti-windup gain T*ki/kp = {kaw:.4g} > 2: the saturated integrator would diverge (x <- (1 - kaw) x); export "
            "without anti-windup, at a higher --fs, or with a smaller ki/kp")


def comment_text(text) -> str:
    """Any text made safe inside a C block comment: printable ASCII only, no comment delimiters, no line
    splices or trigraphs (what reaches a header from a path or an artefact is data, never code).

    Examples
    --------
    >>> comment_text("x*/int f(void){return 7;}/*.json")
    'x* /int f(void){return 7;}/ *.json'
    """
    out = "".join(ch if " " <= ch <= "~" else "_" for ch in str(text))
    out = re.sub(r"\?(?=\?)", "?_", out.replace("\\", "/"))
    while "*/" in out or "/*" in out:
        out = out.replace("*/", "* /").replace("/*", "/ *")
    return out


def source_hash(path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest() if path else "none"


def _template(name: str) -> Template:
    return Template(resources.files("apt_design.export").joinpath("templates", name).read_text())


def c_literal(x: float, precision: str) -> str:
    """A C literal that round-trips at the precision (float literals carry the f suffix)."""
    x = float(x)
    if not np.isfinite(x):
        raise ConfigError(f"non-finite coefficient {x}", field="coefficients")
    if precision == "float":
        if abs(x) > float(np.finfo(np.float32).max):
            raise ConfigError(f"coefficient {x:.6g} overflows a float (largest {np.finfo(np.float32).max:.4g}); "
                              "export with --precision double or rescale the controller", field="--precision")
        s = f"{np.float32(x):.9g}"
        if "e" not in s and "." not in s:
            s += ".0"
        return s + "f"
    s = repr(x)
    return s if ("e" in s or "." in s) else s + ".0"


def _rows(M, precision: str, indent: str = "    ") -> str:
    M = np.atleast_2d(np.asarray(M, float))
    return ",\n".join(indent + "{ " + ", ".join(c_literal(v, precision) for v in row) + " }" for row in M)


def _vec(v, precision: str) -> str:
    return ", ".join(c_literal(x, precision) for x in np.ravel(v))


def _common(name: str, precision: str, fs: float, source, what: str) -> dict:
    if precision not in ("float", "double"):
        raise ConfigError(f"precision '{precision}' is not float or double", field="--precision")
    file = f"{name}.h"
    if not (np.isfinite(fs) and fs > 0):
        raise ConfigError(f"sample rate {fs!r} is not a positive number", field="fs")
    banner = _template("banner.in").substitute(file=file, version=__version__,
                                               source=comment_text(source or "(in memory)"),
                                               sha=source_hash(source), what=comment_text(what), fs=f"{fs:g}",
                                               dt=f"{1 / fs:.9g}", ctype=precision)
    return {"banner": banner.rstrip(), "GUARD": _GUARD_SLOT, "name": name,
            "NAME": name.upper(), "ctype": precision, "fs": f"{fs:g}"}


_GUARD_SLOT = "APT_DESIGN_GUARD_SLOT_"


def _guarded(name: str, text: str) -> str:
    """``text`` with its include guard: the name and a hash of the header, so two different headers never share
    one (a second header of the same name is a compile error, not silently skipped)."""
    digest = hashlib.sha256(text.encode()).hexdigest()[:8].upper()
    return text.replace(_GUARD_SLOT, f"APT_DESIGN_{name.upper()}_{digest}_H")


def render_sos(name: str, kd: DiscreteController, precision: str, source=None) -> str:
    """Transposed direct form II biquad cascade (CMSIS order {b0, b1, b2, −a1, −a2})."""
    check_name(name)
    sos = np.atleast_2d(kd.sos)
    coeffs = np.column_stack([sos[:, 0], sos[:, 1], sos[:, 2], -sos[:, 4], -sos[:, 5]])
    what = f"SISO controller, {sos.shape[0]} second-order sections, {kd.method}" + (
        f" prewarped at {kd.prewarp_hz:g} Hz" if kd.prewarp_hz else "")
    v = _common(name, precision, 1 / kd.dt, source, what)
    return _guarded(name, _template("sos.h.in").substitute(v, nsec=sos.shape[0], coeffs=_rows(coeffs, precision)))


def render_ss(name: str, kd: DiscreteController, precision: str, source=None) -> str:
    """Dense state space; SISO controllers also get the scalar ``NAME_step``."""
    check_name(name)
    A, B, C, D = kd.Ad, kd.Bd, kd.Cd, kd.Dd
    if A.shape[0] == 0:  # static gain: one dummy state keeps every array non-empty (C forbids size 0)
        A, B, C = np.zeros((1, 1)), np.zeros((1, D.shape[1])), np.zeros((D.shape[0], 1))
    nx, nin, nout = A.shape[0], B.shape[1], C.shape[0]
    what = f"controller state space, {nx} states, {nin} in, {nout} out, {kd.method}"
    v = _common(name, precision, 1 / kd.dt, source, what)
    siso = ""
    if nin == 1 and nout == 1:
        siso = (f"\n/* SISO convenience form. */\n"
                f"static inline {name}_real_t {name}_step({name}_state_t *s, {name}_real_t e)\n"
                f"{{\n    {name}_real_t u;\n    {name}_step_vec(s, &e, &u);\n    return u;\n}}\n")
    return _guarded(name, _template("ss.h.in").substitute(v, nx=nx, nin=nin, nout=nout, A=_rows(A, precision),
                                                          B=_rows(B, precision), C=_rows(C, precision),
                                                          D=_rows(D, precision), siso_step=siso))


def render_pi(name: str, kp: float, ki: float, fs: float, precision: str, umin: float, umax: float,
              antiwindup: bool = True, source=None) -> str:
    """PI with output limits and back-calculation anti-windup (Tustin integral)."""
    check_name(name)
    if np.isnan(umin) or np.isnan(umax) or not umin < umax:
        raise ConfigError(f"output limits [{umin!r}, {umax!r}] are not an ordered pair of numbers", field="--umin")
    T = 1.0 / fs
    kaw = (T * ki / kp) if (antiwindup and kp > 0 and ki > 0) else 0.0
    what = f"PI kp={kp:.9g} ki={ki:.9g}, limits [{umin:g}, {umax:g}], anti-windup {'on' if kaw else 'off'}"
    v = _common(name, precision, fs, source, what)
    big = "HUGE_VAL" if precision == "double" else "HUGE_VALF"
    lim = lambda x: c_literal(x, precision) if np.isfinite(x) else ("-" if x < 0 else "") + big
    text = _template("pi.h.in").substitute(v, b0=c_literal(kp + ki * T / 2, precision),
                                           kit=c_literal(ki * T, precision), kaw=c_literal(kaw, precision),
                                           umin=lim(umin), umax=lim(umax))
    if not (np.isfinite(umin) and np.isfinite(umax)):
        text = text.replace(f"typedef {precision} {name}_real_t;", f"#include <math.h>\n\ntypedef {precision} {name}_real_t;")
    return _guarded(name, text)


def render_lssvm(name: str, inv, fs: float, precision: str, source=None) -> str:
    """The LS-SVM inverse-hysteresis feedforward with its own regressor memory."""
    return _render_lssvm(check_name(name), inv, fs, precision, source)


def _render_lssvm(name: str, inv, fs: float, precision: str, source=None) -> str:
    m = inv.model
    what = (f"LS-SVM inverse hysteresis, {m.n_support} support vectors, nh={inv.nh}, regressor {inv.mode}, "
            f"sigma={m.sigma:g}")
    v = _common(name, precision, fs, source, what)
    return _guarded(name, _template("lssvm.h.in").substitute(
        v, nsv=m.n_support, nh=inv.nh, time_mode=1 if inv.mode == "time" else 0, lag=int(inv.lag),
        delta=c_literal(inv.delta, precision), rev=c_literal(inv.rev, precision), b=c_literal(m.b, precision),
        inv_s2=c_literal(1.0 / m.sigma ** 2, precision), sv=_rows(m.X_support, precision),
        alpha="    " + _vec(m.alpha, precision), mean=_vec(inv.mean, precision),
        inv_std=_vec(1.0 / inv.std, precision), exp="exp" if precision == "double" else "expf"))


def render_cascade(name: str, c, precision: str, antiwindup: bool = True, source=None) -> str:
    """Both axes' position/velocity/current PI chains with limits, anti-windup and LuGre feedforward."""
    check_name(name)
    lit = lambda x: c_literal(x, precision)
    T = 1.0 / c.fs
    blocks = []
    for ax_name, ax in c.axes.items():
        mot = c.params.motor_az if ax_name == "az" else c.params.motor_el
        fr = c.params.friction_az if ax_name == "az" else c.params.friction_el
        gains = {}
        for key, ld in (("p", ax.position), ("w", ax.velocity), ("i", ax.current)):
            gains[f"kp_{key}"] = lit(ld.kp)
            gains[f"kit_{key}"] = lit(T * ld.ki)
            gains[f"kaw_{key}"] = lit(T * ld.ki / ld.kp if (antiwindup and ld.kp > 0 and ld.ki > 0) else 0.0)
        blocks.append(_template("cascade_axis.in").substitute(
            name=name, ax=ax_name, J=f"{ax.J:.6g}", fcs=" / ".join(f"{ld.crossover_hz:.4g}" for ld in ax.loops),
            dt=lit(T), sigma0=lit(fr.sigma0), sigma1=lit(fr.sigma1), sigma2=lit(fr.sigma2), Tc=lit(fr.Tc),
            Ts=lit(fr.Ts), ws=lit(fr.ws), kt=lit(mot.kt), ff_on=1 if c.friction_ff and fr.sigma0 else 0,
            exp="exp" if precision == "double" else "expf", fabs="fabs" if precision == "double" else "fabsf",
            lim_rate=lit(c.limits.rate), lim_current=lit(c.limits.current), lim_voltage=lit(c.limits.voltage),
            **gains))
    what = (f"gimbal cascade (az, el): limits {c.limits.voltage:g} V, {c.limits.current:g} A, {c.limits.rate:g} rad/s; "
            f"friction feedforward {'on' if c.friction_ff else 'off'}")
    v = _common(name, precision, c.fs, source, what)
    return _guarded(name, _template("cascade.h.in").substitute(v, axes="".join(blocks)))


_STRUCTURE_TEXT = {"series": "u = H^-1(w_v + GAIN v), the inverse linearises the actuator",
                   "two-dof": "u = H^-1(w_v) + v", "additive": "u = H^-1(w_v) + v, no reference model"}


def render_composite(name: str, law, precision: str, source=None) -> str:
    """The whole composite law (:class:`apt_design.sim.composite.CompositeLaw`) as ``NAME_step(state, r, y)``.

    An LS-SVM inverse is embedded as its own header section (``NAME__ff_*``); the Bouc-Wen inverse runs the
    same safeguarded Newton as :func:`apt_design.laws.bouc_wen.bw_inverse_step`.
    """
    check_name(name)
    if len(name) + len(PART_SEP) + 2 > NAME_MAX:  # its LS-SVM part is NAME__ff
        raise ConfigError(f"name of {len(name)} characters; a composite law takes at most {NAME_MAX - 4}",
                          field="--name")
    lit = lambda x: c_literal(x, precision)
    big = "HUGE_VAL" if precision == "double" else "HUGE_VALF"
    lim = lambda x: lit(x) if np.isfinite(x) else ("-" if x < 0 else "") + big
    vec = lambda v: _vec(v, precision) if np.size(v) else lit(0.0)
    blocks = {}
    for key, sys in (("K", law.K), ("F", law.F), ("M", law.M)):
        A, B, C, D = sys if sys is not None else (np.zeros((0, 0)), np.zeros(0), np.zeros(0), 0.0)
        n = int(np.size(B))
        blocks.update({f"{key}A": vec(np.ravel(A)), f"{key}B": vec(B), f"{key}C": vec(C), f"{key}D": lit(D),
                       f"{key.lower()}aa": max(1, n * n), f"{key.lower()}bb": max(1, n), f"n{key.lower()}": n})
    T = 1.0 / law.fs
    bw = (tuple(law.bouc_wen) + (1.0,))[:5] if law.bouc_wen else (1.0, 0.0, 0.0, 0.0, 1.0)
    what = (f"composite FSM law: {law.structure}, {law.inverse} inverse, feedback {blocks['nk']} states, "
            f"F {blocks['nf']}, M {blocks['nm']}; limits [{law.u_min:g}, {law.u_max:g}] V")
    v = _common(name, precision, law.fs, source, what)
    ls, ls_state, ls_init = "", "", ""
    if law.inverse == "lssvm":
        ff = f"{name}{PART_SEP}ff"
        ls = "\n" + _render_lssvm(ff, law.lssvm, law.fs, precision, source) + "\n"
        ls_state, ls_init = f"    {ff}_state_t ff;\n", f"    {ff}_init(&s->ff);\n"
        call = f"    u = {ff}_step(&s->ff, target);"
    else:
        call = f"    u = {name}_bw_inv_(s->h, s->u, target);"
    tol = INVERSE_TOL if precision == "double" else 1e-6
    math_fns = {k: k if precision == "double" else k + "f" for k in ("exp", "log", "fabs", "pow", "ceil")}
    if is_delay_line(law.F):  # an FIR: F's state update is a shift, A and B need no table
        f_arrays = f"/* F is a delay line of {blocks['nf']} taps: its state update is a shift */\n"
        f_update = f"    {name}_shift_(s->xf, {name.upper()}_NF, s->rs);"
    else:
        f_arrays = (f"static const {name}_real_t {name}_FA[{blocks['faa']}] = {{ {blocks['FA']} }};\n"
                    f"static const {name}_real_t {name}_FB[{blocks['fbb']}] = {{ {blocks['FB']} }};\n")
        f_update = f"    {name}_ss_x_({name}_FA, {name}_FB, s->xf, {name.upper()}_NF, s->rs);"
    return _guarded(name, _template("composite.h.in").substitute(
        v, **blocks, **math_fns, f_arrays=f_arrays, f_update=f_update, lssvm=ls, lssvm_state=ls_state, lssvm_init=ls_init, inverse_call=call,
        structure=law.structure, structure_text=_STRUCTURE_TEXT[law.structure],
        structure_code=("series", "two-dof", "additive").index(law.structure),
        inverse_code=("bouc-wen", "lssvm").index(law.inverse), has_m=0 if law.M is None else 1,
        k_dc=lit(law.k_dc), gain=lit(law.gain), lim=lim(law.rate * T), step_lim=lim(law.step_rate * T),
        hold=int(law.hold), blend=lit(law.blend), u_min=lim(law.u_min), u_max=lim(law.u_max), w_max=lim(law.w_max),
        bw_d=lit(bw[0]), bw_alpha=lit(bw[1]), bw_beta=lit(bw[2]), bw_gamma=lit(bw[3]), bw_n=lit(bw[4]),
        rk4_step=lit(RK4_STEP), max_sub=INVERSE_MAX_SUBSTEPS, inv_tol=lit(tol),
        inv_iter=INVERSE_MAX_ITER, huge=big, nmax=max(1, blocks["nk"], blocks["nf"], blocks["nm"])))
