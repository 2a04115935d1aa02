"""The C names a generated header may take: identifiers its symbols, macros and include guard derive from.

A header named ``fsm_mu`` defines ``fsm_mu_*`` and ``FSM_MU_*``; its embedded parts are ``fsm_mu__part``. Names are
lower case (macros are the upper-case form, so two names differing only in case would clash), hold no double
underscore and do not end with one (so no name reaches another header's parts), and are at most
:data:`NAME_MAX` characters (every derived symbol stays within C99's 63 significant characters). A light module:
the recipe checks read it without loading the numerical stack.
"""

from __future__ import annotations

import re
from pathlib import Path

from ..errors import ConfigError

__all__ = ["check_name", "name_from_path", "C_KEYWORDS", "NAME_MAX", "PART_SEP"]

_NAME_RE = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
NAME_MAX = 40  # the longest derived symbol (APT_DESIGN_NAME_<hash>_H, NAME__ff_...) stays under C99's 63
PART_SEP = "__"
"""Between a header's name and an embedded part's: no name contains it, so no clash."""
C_KEYWORDS = frozenset(
    "auto break case char const continue default do double else enum extern float for goto if inline int long "
    "register restrict return short signed sizeof static struct switch typedef union unsigned void volatile while "
    "_Bool _Complex _Imaginary".split())


def check_name(name: str) -> str:
    """A C identifier prefix (ASCII letters, digits, _; not a keyword; at most NAME_MAX long), or a ConfigError.

    Examples
    --------
    >>> check_name("fsm_mu")
    'fsm_mu'
    """
    if not isinstance(name, str) or not _NAME_RE.fullmatch(name):
        raise ConfigError(f"{name!r} is not a C identifier (ASCII letters, digits, _; not starting with a digit)",
                          field="--name")
    if name in C_KEYWORDS or name.startswith("__"):
        raise ConfigError(f"{name!r} is reserved in C (a keyword or a leading double underscore)", field="--name")
    if len(name) > NAME_MAX:
        raise ConfigError(f"name of {len(name)} characters; at most {NAME_MAX}", field="--name")
    if name != name.lower():
        raise ConfigError(f"{name!r} has upper-case letters: a header's macros are its name in upper case "
                          f"({name.upper()}_FS_HZ), so names differing only in case would clash; use "
                          f"{name.lower()!r}", field="--name")
    if PART_SEP in name or name.endswith("_"):
        raise ConfigError(f"{name!r} holds a double underscore or ends with one: headers name their embedded "
                          "parts NAME__part, which another header's name must not reach", field="--name")
    return name


def name_from_path(path) -> str:
    """The default C name of a header written to ``path``: its file name made a valid lower-case name, so two
    headers of one build (different files) get different symbols and include guards.

    Examples
    --------
    >>> name_from_path("out/fsm-mu.h"), name_from_path("2nd loop.h"), name_from_path("int.h")
    ('fsm_mu', 'h_2nd_loop', 'int_h')
    """
    stem = re.sub(r"[^a-z0-9]+", "_", Path(str(path)).name.split(".")[0].lower()).strip("_")
    stem = re.sub(r"_+", "_", stem) or "ctrl"
    if not stem[0].isalpha():
        stem = f"h_{stem}"
    stem = stem[:NAME_MAX].rstrip("_")
    return f"{stem}_h" if stem in C_KEYWORDS else stem
