"""The checks of input fields: each returns the value in its checked type or raises a
:class:`~dualgraph.physics.errors.ValidationError` naming the field and the reason."""

from __future__ import annotations

import math
from typing import Any

from dualgraph.physics.errors import ValidationError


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
