"""The guarded JSON reader every input file (and every language-model reply) goes through.

:func:`read_json` (files) and :func:`parse_json` (text) are the one way user JSON is read: the file must
be a readable regular file of UTF-8 text (a BOM is allowed) of at most :data:`MAX_JSON_BYTES`; the JSON
must be strict (no ``NaN`` / ``Infinity``, no number beyond the float range), nest at most
:data:`MAX_JSON_DEPTH` levels, hold no integer literal longer than :data:`MAX_JSON_INT_DIGITS` digits and no
object with a duplicate key. Every failure is a :class:`~dualgraph.physics.errors.ValidationError` naming
the file (or ``source``) and the reason; an error in the text also names its line and column (1-based, as
:class:`json.JSONDecodeError` counts them).
"""

from __future__ import annotations

import json
import math
import os
import re
from typing import Any

from dualgraph.physics.errors import ValidationError

MAX_JSON_BYTES = 64 * 2**20
MAX_JSON_DEPTH = 64
MAX_JSON_INT_DIGITS = 400

_STRING = json.JSONDecoder()  # reads one string token (raw_decode at its opening quote)
_SCAN = re.compile(r'\\.|["\[\]{}]')  # an escape pair, a quote or a bracket
# the tokens outside strings: a string's opening quote, punctuation, a constant or a number as the decoder
# reads them (json.scanner.NUMBER_RE with ASCII digits only, as its C scanner), or any other bare word
_TOKEN = re.compile(
    r'"|[{}\[\]:,]|NaN|-?Infinity|-?(?:0|[1-9][0-9]*)(?:\.[0-9]+)?(?:[eE][-+]?[0-9]+)?|[^\s"{}\[\]:,]+'
)


class _JSONLimit(Exception):
    """Raised inside the decoder's hooks; turned into a :class:`ValidationError` by :func:`parse_json`.

    ``literal`` is the bare word that broke the limit (a number or a constant), or ``None`` for a duplicate
    key; :func:`_locate` finds where it is."""

    def __init__(self, reason: str, literal: str | None = None):
        super().__init__(reason)
        self.literal = literal


def _parse_int(text: str) -> int:
    digits = len(text) - text.startswith("-")
    if digits > MAX_JSON_INT_DIGITS:
        raise _JSONLimit(f"an integer of {digits} digits (limit {MAX_JSON_INT_DIGITS})", text)
    return int(text)


def _parse_float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise _JSONLimit(f"the number {text[:20]}{'...' if len(text) > 20 else ''} overflows a float", text)
    return x


def _parse_constant(name: str) -> Any:
    raise _JSONLimit(f"{name} is not JSON (numbers must be finite)", name)


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _JSONLimit(f"duplicate key {k!r} in an object")
        out[k] = v
    return out


def _locate(text: str, literal: str | None) -> int | None:
    """Where the decoder's hook fired: the offset of the first bare word equal to ``literal`` outside
    strings, or (``literal=None``) of the repeated key of the first object to close that repeats a key (the
    object the decoder's pairs hook rejects first: it sees each object when it closes). ``None`` if not found.

    The decoder reads left to right and stops at the first error, so the text before the hook's position is
    valid JSON and its first match is the one the decoder saw."""
    stack: list[tuple[set[str] | None, list[int | None]]] = []  # per open bracket: its keys (None: an array)
    expect_key = False
    pos = 0
    while True:
        m = _TOKEN.search(text, pos)
        if m is None:
            return None
        tok, pos = m.group(), m.end()
        if tok == '"':
            try:
                value, end = _STRING.raw_decode(text, m.start())
            except ValueError:
                return None
            if expect_key and stack and stack[-1][0] is not None:
                keys, dup = stack[-1]
                assert keys is not None
                if value in keys and dup[0] is None:
                    dup[0] = m.start()
                keys.add(value)
            pos = end
            expect_key = False
        elif tok in "{[":
            stack.append((set() if tok == "{" else None, [None]))
            expect_key = tok == "{"
        elif tok in "}]":
            if not stack:
                return None
            keys, dup = stack.pop()
            if literal is None and dup[0] is not None:
                return dup[0]
        elif tok == ",":
            expect_key = bool(stack) and stack[-1][0] is not None
        elif tok != ":" and tok == literal:
            return m.start()


def _line_column(text: str, pos: int) -> tuple[int, int]:
    """1-based line and column of offset ``pos`` (as :class:`json.JSONDecodeError` counts them)."""
    line = text.count("\n", 0, pos) + 1
    return line, pos - text.rfind("\n", 0, pos)


def nesting_depth(text: str, limit: int = MAX_JSON_DEPTH) -> int:
    """The deepest bracket nesting of ``text`` outside strings, in one linear scan (each character once;
    escape pairs skipped); the scan stops once the depth exceeds ``limit``."""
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


def parse_json(text: str, source: str) -> Any:
    """Strict JSON from ``text`` within the limits of this module; errors are named by ``source`` and, for
    an error in the text, its line and column."""
    if nesting_depth(text) > MAX_JSON_DEPTH:
        raise ValidationError(source, f"JSON nested deeper than {MAX_JSON_DEPTH} levels")
    try:
        return json.loads(
            text,
            object_pairs_hook=_no_duplicates,
            parse_int=_parse_int,
            parse_float=_parse_float,
            parse_constant=_parse_constant,
        )
    except json.JSONDecodeError as e:
        raise ValidationError(source, f"invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    except _JSONLimit as e:
        pos = _locate(text, e.literal)
        where = "" if pos is None else " at line {} column {}".format(*_line_column(text, pos))
        raise ValidationError(source, f"invalid JSON{where}: {e}") from None
    except RecursionError:  # pragma: no cover - the depth limit comes first
        raise ValidationError(source, "JSON nested too deeply") from None


def read_text(path: str | os.PathLike, max_bytes: int = MAX_JSON_BYTES) -> str:
    """The UTF-8 text of a regular file (a leading BOM dropped), or a :class:`ValidationError` naming it."""
    name = os.fspath(path)
    try:
        if os.path.isdir(name):
            raise IsADirectoryError
        if os.path.exists(name) and not os.path.isfile(name):  # a FIFO or a device would block or never end
            raise OSError("not a regular file")
        with open(name, "rb") as fh:
            data = fh.read(max_bytes + 1)
    except FileNotFoundError:
        raise ValidationError(name, "no such file") from None
    except IsADirectoryError:
        raise ValidationError(name, "is a directory, not a file") from None
    except PermissionError:
        raise ValidationError(name, "permission denied") from None
    except OSError as e:
        raise ValidationError(name, f"cannot be read ({e.strerror or e})") from None
    if len(data) > max_bytes:
        raise ValidationError(name, f"larger than {max_bytes} bytes")
    if data.startswith((b"\xff\xfe", b"\xfe\xff")):
        raise ValidationError(name, "is UTF-16 text; save it as UTF-8")
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as e:
        raise ValidationError(
            name, f"is not UTF-8 text (byte 0x{data[e.start]:02x} at offset {e.start})"
        ) from None


def read_json(path: str | os.PathLike) -> Any:
    """:func:`read_text` then :func:`parse_json`; every failure names the file."""
    return parse_json(read_text(path), os.fspath(path))
