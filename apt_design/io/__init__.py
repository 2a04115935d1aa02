"""Reading and writing rig logs and artefacts (docs/formats.md, logs)."""

from .atomic import atomic_path, write_json_atomic, write_text_atomic
from .logs import Log, load_log, make_log, save_log

__all__ = ["Log", "load_log", "make_log", "save_log", "atomic_path", "write_json_atomic",
           "write_text_atomic"]
