"""What reaches generated C from names, paths and artefact fields is data, never code (fuzzed, compiled)."""

import json
import shutil
import subprocess

import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from apt_design.errors import ConfigError
from apt_design.export.c_header import check_name, comment_text, render_pi
from apt_design.stages.export import export_artefact

CC = shutil.which("cc")


@pytest.mark.parametrize("bad", ["abc\n", "1x", "x-y", "int", "while", "__x", "é", "a" * 41, "", "x y", "x*/"])
def test_bad_names_are_refused(bad):
    with pytest.raises(ConfigError):
        check_name(bad)


@given(st.text(max_size=80))
@settings(max_examples=400)
def test_comment_text_cannot_close_a_comment_or_splice_a_line(text):
    out = comment_text(text)
    assert "*/" not in out and "/*" not in out and "??" not in out and "\\" not in out
    assert all(" " <= ch <= "~" for ch in out)


@pytest.mark.parametrize("umin,umax", [(float("nan"), 1.0), (-1.0, float("nan")), (1.0, -1.0), (0.0, 0.0)])
def test_pi_limits_must_be_ordered_numbers(umin, umax):
    with pytest.raises(ConfigError, match="ordered pair"):
        render_pi("ctrl", 1.0, 10.0, 1e4, "double", umin, umax)


def _symbols(tmp_path, header: str, name: str) -> set:
    h = tmp_path / f"{name}.h"
    h.write_text(header)
    c = tmp_path / "use.c"
    c.write_text(f'#include "{name}.h"\n')
    o = tmp_path / "use.o"
    subprocess.run([CC, "-std=c99", "-Wall", "-Wextra", "-Werror", "-pedantic", "-c", str(c), "-o", str(o)],
                   check=True, capture_output=True)
    nm = subprocess.run(["nm", str(o)], check=True, capture_output=True, text=True).stdout
    return {line.split()[-1] for line in nm.splitlines() if line.strip()}


@pytest.mark.skipif(CC is None or shutil.which("nm") is None, reason="needs a C compiler and nm")
@given(src=st.text(alphabet=st.characters(blacklist_categories=("Cs",), blacklist_characters="\x00/"), min_size=1,
                   max_size=40),
       name=st.one_of(st.just("ctrl"), st.text(max_size=12)))
@settings(max_examples=500, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
def test_hostile_source_paths_and_names_define_no_symbol(tmp_path_factory, src, name):
    # a controller file whose name is hostile text; the header it exports defines no symbol of its own
    # (header-only: static inline functions only, so an object file including it has an empty table)
    tmp = tmp_path_factory.mktemp("c")
    ctrl = {"schema": "apt-design/controller/1", "kind": "pi", "kp": 0.01, "ki": 20.0, "fs": 10000.0}
    try:
        path = tmp / (src[:40] + ".json")
        path.write_text(json.dumps(ctrl))
    except (OSError, ValueError):
        return  # not a file name this file system takes
    try:
        check_name(name)
    except ConfigError:
        with pytest.raises(ConfigError):
            export_artefact(path, fs=1e4, name=name, out=tmp / "x.h")
        assert not (tmp / "x.h").exists()
        return
    res = export_artefact(path, fs=1e4, name=name, out=tmp / f"{name}.h")
    header = (tmp / f"{name}.h").read_text()
    assert res is not None
    assert _symbols(tmp, header, name) == set()
    assert all(" " <= ch <= "~" or ch == "\n" for ch in header)
