"""Every kind of generated header beside every other in one translation unit: no shared include guard or
symbol, with default names and with names chosen to run into each other's (gimbal beside gimbal_az)."""

from __future__ import annotations

import itertools
import re
import subprocess
from pathlib import Path

import control
import numpy as np
import pytest

from apt_design.errors import ConfigError
from apt_design.export import discretize
from apt_design.export.c_header import (check_name, name_from_path, render_cascade, render_composite, render_lssvm,
                                        render_pi, render_sos, render_ss)
from apt_design.io import load_log
from apt_design.lssvm import train_inverse
from apt_design.models import paper_sim_fsm
from apt_design.models.gimbal import PAPER_GIMBAL
from apt_design.synth.cascade import design_cascade
from apt_design.synth.composite import design_composite

from test_export import CC, CFLAGS

ROOT = Path(__file__).resolve().parents[1]
FS = 10_000.0


@pytest.fixture(scope="module")
def renderers():
    """kind -> name -> header text, one artefact of every kind the exporter writes."""
    pi = control.tf([0.0052, 23.0], [1.0, 0.0])
    siso = discretize(control.tf([1.0, 30.0], [1.0, 300.0, 4e4]), FS, "tustin", None, "sos")
    mimo = discretize(control.ss(-np.diag([100.0, 300.0]), np.eye(2), np.eye(2), np.zeros((2, 2))), FS, "tustin")
    inv = train_inverse(paper_sim_fsm(), [load_log(ROOT / "data" / "fsm_sine_1hz_50V.npz")], n_train=300, keep=30,
                        nh=1).inverse
    cascade = design_cascade(PAPER_GIMBAL)
    kd = discretize(pi, FS, "tustin", None)
    # one of each F: the optimal profile's delay line (a shift in C) and the filter's dense update
    law_bw = design_composite(paper_sim_fsm(), kd, shaping="optimal").law
    law_ls = design_composite(paper_sim_fsm(), kd, lssvm=inv, structure="two-dof", shaping="filter").law
    return {"pi": lambda n: render_pi(n, 0.0052, 23.0, FS, "double", -10.0, 10.0),
            "sos": lambda n: render_sos(n, siso, "double"),
            "ss": lambda n: render_ss(n, mimo, "float"),
            "lssvm": lambda n: render_lssvm(n, inv, FS, "float"),
            "cascade": lambda n: render_cascade(n, cascade, "double"),
            "composite": lambda n: render_composite(n, law_bw, "double"),
            "composite-lssvm": lambda n: render_composite(n, law_ls, "float")}


def _compile(tmp_path: Path, headers: dict) -> subprocess.CompletedProcess:
    for name, text in headers.items():
        (tmp_path / f"{name}.h").write_text(text)
    src = tmp_path / "both.c"
    src.write_text("".join(f'#include "{n}.h"\n' for n in headers) + "int main(void) { return 0; }\n")
    return subprocess.run([CC, *CFLAGS, "-c", str(src), "-o", str(tmp_path / "both.o")], capture_output=True,
                          text=True)


def _defined(text: str, name: str) -> set:
    """Every identifier the header defines: all of them start with its name (or its upper-case form)."""
    ids = set(re.findall(rf"\b(?:{name}|{name.upper()})_\w*", text))
    return ids | set(re.findall(r"#define (APT_DESIGN_\w+)", text))


PAIRS = list(itertools.combinations_with_replacement(
    ["pi", "sos", "ss", "lssvm", "cascade", "composite", "composite-lssvm"], 2))


@pytest.mark.parametrize("k1,k2", PAIRS, ids=[f"{a}+{b}" for a, b in PAIRS])
def test_every_pair_of_kinds_compiles_in_one_unit_with_default_names(renderers, tmp_path, k1, k2):
    n1, n2 = name_from_path(f"out/{k1}.h"), name_from_path(f"out/{k2}-2.h")
    r = _compile(tmp_path, {n1: renderers[k1](n1), n2: renderers[k2](n2)})
    assert r.returncode == 0, r.stderr[-2000:]


@pytest.mark.parametrize("k1,k2", list(itertools.product(["pi", "sos", "ss", "lssvm", "cascade", "composite",
                                                          "composite-lssvm"], repeat=2)))
def test_a_name_that_extends_another_never_reaches_its_symbols(renderers, k1, k2):
    # header 1 is "x"; header 2 takes every name "x_<word>" that header 1's symbols start with
    text1 = renderers[k1]("x")
    ids1 = _defined(text1, "x")
    words = {re.match(r"[A-Za-z0-9]+", s[2:]).group(0).lower() for s in ids1 if re.match(r"[xX]_[A-Za-z0-9]", s)}
    assert words
    for w in sorted(words):
        name2 = f"x_{w}"
        try:
            check_name(name2)
        except ConfigError:
            continue
        clash = ids1 & _defined(renderers[k2](name2), name2)
        assert not clash, (name2, sorted(clash)[:5])


def test_a_cascade_beside_a_pi_named_after_one_of_its_axes(renderers, tmp_path):
    r = _compile(tmp_path, {"gimbal": renderers["cascade"]("gimbal"), "gimbal_az": renderers["pi"]("gimbal_az"),
                            "gimbal_el": renderers["pi"]("gimbal_el")})
    assert r.returncode == 0, r.stderr[-2000:]


def test_two_headers_of_one_name_fail_loudly_instead_of_one_vanishing(renderers, tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "b").mkdir()
    (tmp_path / "a" / "k.h").write_text(renderers["pi"]("k"))
    (tmp_path / "b" / "k.h").write_text(renderers["sos"]("k"))
    src = tmp_path / "both.c"
    src.write_text('#include "a/k.h"\n#include "b/k.h"\nint main(void) { return 0; }\n')
    r = subprocess.run([CC, *CFLAGS, "-c", str(src), "-o", str(tmp_path / "o.o")], capture_output=True, text=True)
    assert r.returncode != 0 and "k_" in r.stderr  # a redefinition, named


@pytest.mark.parametrize("name,msg", [("FSM", "upper-case"), ("fsm__x", "double underscore"), ("fsm_", "ends with")])
def test_names_that_could_clash_are_refused(name, msg):
    with pytest.raises(ConfigError, match=msg):
        check_name(name)


def test_the_default_name_is_the_file_name_made_a_c_name():
    assert name_from_path("out/fsm-mu.h") == "fsm_mu"
    assert name_from_path("out/Controller.h") == "controller"
    assert name_from_path("out/3.h") == "h_3"
    for p in ("a.h", "A b.h", "__x__.h", "é.h", "while.h", "x" * 90 + ".h"):
        check_name(name_from_path(p))
