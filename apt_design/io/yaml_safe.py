"""YAML as untrusted data: PyYAML's safe loader, refusing duplicate keys and alias bombs.

A recipe is a few dozen lines; anything that needs more than :data:`MAX_ALIASES` aliases or
:data:`MAX_NODES` nodes is refused before it is expanded, and a key given twice in one mapping is
an error (YAML itself says keys are unique; PyYAML keeps the last silently).
"""

from __future__ import annotations

import yaml

from ..errors import ConfigError

__all__ = ["load_yaml", "MAX_ALIASES", "MAX_NODES"]

MAX_ALIASES = 32
MAX_NODES = 20_000


class _Loader(yaml.SafeLoader):
    def __init__(self, stream):
        super().__init__(stream)
        self._aliases = 0
        self._nodes = 0

    def compose_node(self, parent, index):
        if self.check_event(yaml.AliasEvent):
            self._aliases += 1
            if self._aliases > MAX_ALIASES:
                mark = self.peek_event().start_mark
                raise ConfigError(f"more than {MAX_ALIASES} YAML aliases (an alias bomb?)", row=mark.line + 1)
        self._nodes += 1
        if self._nodes > MAX_NODES:
            raise ConfigError(f"more than {MAX_NODES} YAML nodes", row=self.peek_event().start_mark.line + 1)
        return super().compose_node(parent, index)

    def construct_mapping(self, node, deep=False):
        seen = {}
        for k, _ in node.value:
            key = self.construct_object(k, deep=True)
            try:
                hash(key)
            except TypeError:
                raise ConfigError("a mapping key must be a plain value", row=k.start_mark.line + 1) from None
            if key in seen:
                raise ConfigError(f"key '{key}' given twice (first on line {seen[key]})", field=str(key),
                                  row=k.start_mark.line + 1)
            seen[key] = k.start_mark.line + 1
        return super().construct_mapping(node, deep=deep)


def load_yaml(text: str, path=None):
    """Parse YAML text safely; every refusal is a ConfigError naming the file and the line.

    Examples
    --------
    >>> load_yaml("a: 1\\nb: [2, 3]\\n")
    {'a': 1, 'b': [2, 3]}
    """
    try:
        return yaml.load(text, Loader=_Loader)
    except ConfigError as exc:
        raise ConfigError(exc.message, path=path, field=exc.field, row=exc.row) from None
    except RecursionError:
        raise ConfigError("YAML nested too deeply", path=path) from None
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        raise ConfigError(f"invalid YAML: {getattr(exc, 'problem', exc)}", path=path,
                          row=None if mark is None else mark.line + 1) from None
