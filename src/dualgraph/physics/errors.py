"""Validation errors that name the offending field, and the guarded JSON reader every input file goes through.

:func:`read_json` (files) and :func:`parse_json` (text) are the one way user JSON is read: the file must
be a readable regular file of UTF-8 text (a BOM is allowed) of at most :data:`MAX_JSON_BYTES`; the JSON
must be strict (no ``NaN`` / ``Infinity``, no number beyond the float range), nest at most
:data:`MAX_JSON_DEPTH` levels, hold no integer literal longer than :data:`MAX_JSON_INT_DIGITS` digits and no
object with a duplicate key. Every failure is a :class:`ValidationError` naming the file (or ``source``) and
the reason.
"""

from __future__ import annotations

import json
import math
import os
import re
from typing import Any

MAX_JSON_BYTES = 64 * 2**20
MAX_JSON_DEPTH = 64
MAX_JSON_INT_DIGITS = 400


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


def require_number(value: Any, field: str) -> float:
    """Return ``value`` as a finite float, or raise naming ``field``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        try:
            import numpy as np

            if isinstance(value, np.generic) and np.issubdtype(type(value), np.number):
                value = float(value)
            else:
                raise TypeError
        except TypeError:
            raise ValidationError(field, f"must be a number, got {value!r}") from None
    try:
        value = float(value)
    except OverflowError:  # an int beyond the float range (str() of it may itself be refused: no digits)
        exponent = int(abs(value).bit_length() * math.log10(2))
        raise ValidationError(field, f"must be finite, got an integer of about 1e{exponent}") from None
    if not math.isfinite(value):
        raise ValidationError(field, f"must be finite, got {value!r}")
    return value


def require_int(value: Any, field: str, lo: int | None = None, hi: int | None = None) -> int:
    """Return ``value`` as an int in ``[lo, hi)``, or raise naming ``field``."""
    try:
        import numpy as np

        if isinstance(value, np.integer):
            value = int(value)
    except ImportError:  # pragma: no cover
        pass
    if isinstance(value, bool) or not isinstance(value, int):
        raise ValidationError(field, f"must be an integer, got {value!r}")
    if lo is not None and value < lo:
        raise ValidationError(field, f"must be >= {lo}, got {value}")
    if hi is not None and value >= hi:
        raise ValidationError(field, f"must be < {hi}, got {value}")
    return value


def require_range(
    value: Any,
    field: str,
    *,
    gt: float | None = None,
    ge: float | None = None,
    le: float | None = None,
) -> float:
    """Return ``value`` as a finite float satisfying the bounds, or raise naming ``field``.

    ``gt`` is checked before ``ge``, so ``gt=0, ge=1e-6`` says "must be > 0" for -3 and "must be >= 1e-06" for
    1e-9."""
    x = require_number(value, field)
    if gt is not None and not x > gt:
        raise ValidationError(field, f"must be > {gt:g}, got {x!r}")
    if ge is not None and not x >= ge:
        raise ValidationError(field, f"must be >= {ge:g}, got {x!r}")
    if le is not None and not x <= le:
        raise ValidationError(field, f"must be <= {le:g}, got {x!r}")
    return x


def require_vec2(value: Any, field: str, bound: float | None = None) -> tuple[float, float]:
    """Return ``value`` as a pair of finite floats (each of magnitude <= ``bound`` if given), or raise."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValidationError(field, f"must be a list of 2 numbers, got {_short(value)}")
    out = (require_number(value[0], f"{field}[0]"), require_number(value[1], f"{field}[1]"))
    if bound is not None:
        for k, x in enumerate(out):
            if not abs(x) <= bound:
                raise ValidationError(f"{field}[{k}]", f"must be in [-{bound:g}, {bound:g}], got {x!r}")
    return out


def require_mapping(
    d: Any, field: str, keys: tuple[str, ...], optional: tuple[str, ...] | None = None
) -> dict:
    """Check ``d`` is a dict holding every key in ``keys``; with ``optional`` given (possibly empty), also
    that it holds no key outside ``keys + optional`` (an unknown key is named)."""
    if not isinstance(d, dict):
        raise ValidationError(field or "<root>", f"must be an object, got {type(d).__name__}")
    if optional is not None:
        allowed = (*keys, *optional)
        for k in d:
            if k not in allowed:
                name = str(k) if isinstance(k, str) else repr(k)
                raise ValidationError(
                    f"{field}.{name}" if field else name, f"unknown key (allowed: {', '.join(allowed)})"
                )
    for k in keys:
        if k not in d:
            raise ValidationError(f"{field}.{k}" if field else k, "is required")
    return d


def require_list(value: Any, field: str) -> list:
    if not isinstance(value, (list, tuple)):
        raise ValidationError(field, f"must be a list, got {type(value).__name__}")
    return list(value)


def _short(value: Any, limit: int = 60) -> str:
    """``repr(value)`` cut to ``limit`` characters (error lines stay one short line)."""
    text = (
        repr(value) if not isinstance(value, (list, tuple, dict)) or len(value) < 10 else type(value).__name__
    )
    return text if len(text) <= limit else text[: limit - 3] + "..."


# ---------------------------------------------------------------------------------------------- JSON input
_SCAN = re.compile(r'\\.|["\[\]{}]')  # an escape pair, a quote or a bracket


class _JSONLimit(Exception):
    """Raised inside the decoder's hooks; turned into a :class:`ValidationError` by :func:`parse_json`."""


def _parse_int(text: str) -> int:
    digits = len(text) - text.startswith("-")
    if digits > MAX_JSON_INT_DIGITS:
        raise _JSONLimit(f"an integer of {digits} digits (limit {MAX_JSON_INT_DIGITS})")
    return int(text)


def _parse_float(text: str) -> float:
    x = float(text)
    if not math.isfinite(x):
        raise _JSONLimit(f"the number {text[:20]}{'...' if len(text) > 20 else ''} overflows a float")
    return x


def _parse_constant(name: str) -> Any:
    raise _JSONLimit(f"{name} is not JSON (numbers must be finite)")


def _no_duplicates(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for k, v in pairs:
        if k in out:
            raise _JSONLimit(f"duplicate key {k!r} in an object")
        out[k] = v
    return out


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
    """Strict JSON from ``text`` within the limits of this module; errors are named by ``source``."""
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
        raise ValidationError(source, f"invalid JSON: {e}") from None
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
