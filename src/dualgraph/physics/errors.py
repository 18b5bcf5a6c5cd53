"""Validation errors that name the offending field."""

from __future__ import annotations

import math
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
    value = float(value)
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
    """Return ``value`` as a finite float satisfying the bounds, or raise naming ``field``."""
    x = require_number(value, field)
    if gt is not None and not x > gt:
        raise ValidationError(field, f"must be > {gt:g}, got {x!r}")
    if ge is not None and not x >= ge:
        raise ValidationError(field, f"must be >= {ge:g}, got {x!r}")
    if le is not None and not x <= le:
        raise ValidationError(field, f"must be <= {le:g}, got {x!r}")
    return x


def require_vec2(value: Any, field: str) -> tuple[float, float]:
    """Return ``value`` as a pair of finite floats, or raise naming ``field``."""
    if not isinstance(value, (list, tuple)) or len(value) != 2:
        raise ValidationError(field, f"must be a list of 2 numbers, got {value!r}")
    return (require_number(value[0], f"{field}[0]"), require_number(value[1], f"{field}[1]"))


def require_mapping(d: Any, field: str, keys: tuple[str, ...]) -> dict:
    """Check ``d`` is a dict holding every key in ``keys``."""
    if not isinstance(d, dict):
        raise ValidationError(field or "<root>", f"must be an object, got {type(d).__name__}")
    for k in keys:
        if k not in d:
            raise ValidationError(f"{field}.{k}" if field else k, "is required")
    return d


def require_list(value: Any, field: str) -> list:
    if not isinstance(value, (list, tuple)):
        raise ValidationError(field, f"must be a list, got {type(value).__name__}")
    return list(value)
