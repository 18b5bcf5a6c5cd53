"""The error every bad input raises: :class:`ValidationError`, naming the offending field and the reason.

The checks that raise it live in :mod:`dualgraph.physics.validation` (``require_number``, ``require_int``,
...) and the strict JSON reader in :mod:`dualgraph.physics.jsonio` (``read_json``, ``parse_json``, ...); their
names are still importable from here (an import of them from this module is resolved on first use, so this
module imports neither and the two do not form an import circle with it).
"""

from __future__ import annotations

import importlib
from typing import Any


class ValidationError(ValueError):
    """Bad input. The message is ``"<field path>: <reason>"``, e.g. ``tasks[1].data: must be > 0, got -3.0``.

    Attributes:
        field: the dotted / indexed path of the offending field.
        reason: what is wrong with it.
    """

    def __init__(self, field: str, reason: str):
        self.field = field
        self.reason = reason
        super().__init__(f"{field}: {reason}")


_MOVED = {
    **dict.fromkeys(
        ("require_number", "require_int", "require_range", "require_vec2", "require_mapping", "require_list"),
        "dualgraph.physics.validation",
    ),
    **dict.fromkeys(
        (
            "MAX_JSON_BYTES",
            "MAX_JSON_DEPTH",
            "MAX_JSON_INT_DIGITS",
            "nesting_depth",
            "parse_json",
            "read_text",
            "read_json",
        ),
        "dualgraph.physics.jsonio",
    ),
}


def __getattr__(name: str) -> Any:
    """The names that moved to :mod:`~dualgraph.physics.validation` and :mod:`~dualgraph.physics.jsonio`."""
    if name in _MOVED:
        return getattr(importlib.import_module(_MOVED[name]), name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
