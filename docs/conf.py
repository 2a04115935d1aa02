"""Sphinx configuration of the apt-design documentation (``make docs`` builds it, warnings as errors)."""

from __future__ import annotations

import re

import apt_design

project = "apt-design"
author = "the apt-design developers"
copyright = "2026, the apt-design developers"
release = version = apt_design.__version__

extensions = [
    "myst_parser",  # the pages are Markdown (CommonMark with MyST's extensions)
    "sphinx.ext.autodoc",
    "sphinx.ext.autosummary",
    "numpydoc",
    "sphinx.ext.mathjax",
]
source_suffix = {".md": "markdown", ".rst": "restructuredtext"}
exclude_patterns = ["_build", "api/generated/*.rst.txt"]
myst_heading_anchors = 3
myst_enable_extensions = ["colon_fence"]

autosummary_generate = True
autodoc_default_options = {"members": False}
autodoc_typehints = "none"  # numpydoc's parameter sections state the types
numpydoc_show_class_members = False
numpydoc_class_members_toctree = False
numpydoc_xref_param_type = False
suppress_warnings = ["myst.header"]

html_theme = "pydata_sphinx_theme"
html_title = f"apt-design {release}"
html_theme_options = {"navigation_depth": 2, "show_toc_level": 2, "header_links_before_dropdown": 4,
                      "footer_start": ["copyright"], "footer_end": ["sphinx-version"]}
html_static_path: list[str] = []

_ABS = re.compile(r"\|(?=[^|\s])([^|`]*?[^|\s])\|")  # |x|: an absolute value or a norm, not a substitution
_LITERAL = re.compile(r"(``.*?``)")


def _escape_bars(app, what, name, obj, options, lines):
    """Docstrings write |T(jω)| for a magnitude; reStructuredText would read a substitution."""
    in_doctest = False
    for i, line in enumerate(lines):
        s = line.strip()
        in_doctest = (in_doctest and bool(s)) or s.startswith(">>>")
        if in_doctest or s.startswith("|"):
            continue
        parts = _LITERAL.split(line)
        lines[i] = "".join(p if k % 2 else _ABS.sub(r"\\|\1\\|", p) for k, p in enumerate(parts))


def setup(app):
    app.connect("autodoc-process-docstring", _escape_bars)
