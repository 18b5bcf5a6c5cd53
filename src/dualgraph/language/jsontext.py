"""Bounded JSON decoding for untrusted text (a language model's reply): stdlib only.

:func:`loads` is :func:`json.loads` with two limits checked before or while decoding, so that hostile input
ends in a :class:`ValueError` subclass instead of a crash:

- nesting deeper than :data:`MAX_DEPTH` arrays / objects (``json`` itself would raise ``RecursionError``
  near the interpreter's recursion limit, e.g. at 100,000 nested brackets);
- an integer literal beyond the float range (``json`` raises ``ValueError`` from 4,301 digits on, and a
  400-digit integer decodes but overflows when it is converted to a float).

Syntax errors stay :class:`json.JSONDecodeError`; the limits raise :class:`JSONLimitError`.
"""

from __future__ import annotations

import json
import re
import sys
from typing import Any

MAX_DEPTH = 32
_FLOAT_MAX_DIGITS = len(str(int(sys.float_info.max)))  # 309: a longer integer literal cannot be a float
_SCAN = re.compile(r'\\.|["\[\]{}]')  # an escape pair, a quote or a bracket: one pass, each char once


class JSONLimitError(ValueError):
    """Valid-looking JSON beyond the decoder's limits (too deep, or a number out of range)."""


def nesting_depth(text: str, limit: int = MAX_DEPTH) -> int:
    """The deepest bracket nesting of ``text`` outside strings, scanning stops once it exceeds ``limit``."""
    depth = deepest = 0
    in_string = False
    for m in _SCAN.finditer(text):
        c = m.group()
        if c == '"':
            in_string = not in_string
        elif in_string or len(c) > 1:
            continue
        elif c in "[{":
            depth += 1
            if depth > deepest:
                deepest = depth
                if deepest > limit:
                    break
        elif c in "]}":
            depth -= 1
    return deepest


def _parse_int(s: str) -> int:
    digits = len(s) - s.startswith("-")
    v = int(s) if digits <= _FLOAT_MAX_DIGITS else None
    if v is not None:
        try:
            float(v)
        except OverflowError:
            v = None
    if v is None:
        raise JSONLimitError(f"an integer literal of {digits} digits is out of range (at most about 1e308)")
    return v


def loads(text: str, max_depth: int = MAX_DEPTH) -> Any:
    """Decode ``text`` like :func:`json.loads`, refusing nesting deeper than ``max_depth`` and integers
    beyond the float range (:class:`JSONLimitError`)."""
    depth = nesting_depth(text, max_depth)
    if depth > max_depth:
        raise JSONLimitError(f"nested deeper than {max_depth} levels of arrays / objects")
    return json.loads(text, parse_int=_parse_int)
