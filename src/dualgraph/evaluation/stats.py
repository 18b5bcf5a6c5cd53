"""Aggregation: mean and two-sided confidence interval (Student t), per-group summaries of episode records."""

from __future__ import annotations

import dataclasses
import math
import statistics
from collections import defaultdict
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

import numpy as np

from dualgraph.evaluation.records import GROUP_BY, METRICS, EpisodeRecord


# ---------------------------------------------------------------------------------------------- aggregation
def mean_ci(values: Sequence[float], confidence: float = 0.95) -> tuple[float, float]:
    """``(mean, half width)`` of the two-sided Student-t interval; half width NaN for fewer than 2 values."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return math.nan, math.nan
    mean = float(x.mean())
    if len(x) < 2:
        return mean, math.nan
    t = float(stats.t.ppf(0.5 + confidence / 2.0, len(x) - 1))
    return mean, t * float(x.std(ddof=1)) / math.sqrt(len(x))


def _rows(
    records: Iterable[EpisodeRecord | Mapping[str, Any]], fields: Sequence[str], what: str
) -> list[dict[str, Any]]:
    """Records (what :func:`~dualgraph.evaluation.evaluate` returns) or tidy dicts (CSV rows) as dicts, each
    checked to hold ``fields``; a missing one raises ``ValueError`` naming it and ``what`` asked for it."""
    rows = []
    for k, r in enumerate(records):
        if dataclasses.is_dataclass(r) and not isinstance(r, type):
            d = dataclasses.asdict(r)
        elif isinstance(r, Mapping):
            d = dict(r)
        else:
            raise TypeError(f"records[{k}]: expected an EpisodeRecord or a dict, got {type(r).__name__}")
        missing = [f for f in fields if f not in d]
        if missing:
            raise ValueError(
                f"records[{k}]: has no field {', '.join(map(repr, missing))} (asked for by {what}; fields: "
                f"{', '.join(d)})"
            )
        rows.append(d)
    return rows


def aggregate(
    records: Iterable[EpisodeRecord | Mapping[str, Any]],
    by: Sequence[str] = GROUP_BY,
    metrics: Sequence[str] = METRICS,
    confidence: float = 0.95,
) -> list[dict[str, Any]]:
    """One row per group: the ``by`` keys, ``n``, and per metric ``<metric>_mean``, ``<metric>_ci`` (half
    width), ``<metric>_lo``, ``<metric>_hi``. Groups in first-seen order.

    ``records``: what :func:`~dualgraph.evaluation.evaluate` returns (:class:`EpisodeRecord` s) or dicts
    with the same fields (e.g. CSV rows); a ``by`` key or metric that a record lacks raises ``ValueError``
    naming it.
    """
    if isinstance(by, str) or isinstance(metrics, str):
        raise TypeError("by / metrics: expected a sequence of field names, e.g. by=('method',), got a str")
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for d in _rows(records, [*by, *metrics], "aggregate(by=..., metrics=...)"):
        groups.setdefault(tuple(d[k] for k in by), []).append(d)
    rows = []
    for key, rs in groups.items():
        row: dict[str, Any] = dict(zip(by, key, strict=True))
        row["n"] = len(rs)
        for m in metrics:
            mean, half = mean_ci([float(r[m]) for r in rs], confidence)
            row.update({f"{m}_mean": mean, f"{m}_ci": half, f"{m}_lo": mean - half, f"{m}_hi": mean + half})
        rows.append(row)
    return rows


def ci(values: Iterable[float]) -> tuple[float, float]:
    """:func:`mean_ci` of the finite values (NaN, NaN when there are none)."""
    vals = [float(v) for v in values if math.isfinite(float(v))]
    return mean_ci(vals) if vals else (math.nan, math.nan)


def paired(
    records: Iterable[EpisodeRecord | Mapping[str, Any]],
    a: str,
    b: str,
    metric: str,
    relative: bool = False,
    allow_missing: bool = False,
) -> tuple[float, float, int]:
    """Paired difference of methods ``a`` and ``b`` on ``metric``: mean and CI of ``a - b`` (``(a - b) / b``
    if ``relative``) over the scenarios both ran, each side averaged over its training seeds first.

    Args:
        records: what :func:`~dualgraph.evaluation.evaluate` returns (:class:`EpisodeRecord` s), or tidy dicts
            with ``method``, ``seed``, ``n_uavs``, ``n_tasks``, ``complexity`` and ``metric`` (CSV rows).
        a, b: method labels (the ``method`` field).
        metric: a numeric field, e.g. ``"makespan"`` (:data:`~dualgraph.evaluation.METRICS`).
        allow_missing: a method absent from ``records`` gives ``(nan, nan, 0)`` instead of raising (for
            callers that pair per cell, where a method may not have run).

    Returns:
        ``(mean, half width, number of paired scenarios)``.

    Raises:
        ValueError: ``a`` or ``b`` is not a method of the records (the message lists those present), or a
            record lacks ``metric`` / a scenario field.
    """
    rows = _rows(records, ["method", "seed", "n_uavs", "n_tasks", "complexity", metric], "paired(metric=...)")
    present = sorted({str(r["method"]) for r in rows})
    unknown = [m for m in (a, b) if m not in present]
    if unknown and not allow_missing:
        raise ValueError(
            f"paired: method {', '.join(map(repr, unknown))} not in the records (methods: "
            f"{', '.join(present) or 'none, the records are empty'})"
        )
    per: dict[str, dict[tuple, list[float]]] = {a: defaultdict(list), b: defaultdict(list)}
    for r in rows:
        if r["method"] in per:
            per[r["method"]][(r["seed"], r["n_uavs"], r["n_tasks"], r["complexity"])].append(float(r[metric]))
    common = sorted(set(per[a]) & set(per[b]))
    diffs = [statistics.fmean(per[a][k]) - statistics.fmean(per[b][k]) for k in common]
    if relative:
        diffs = [d / statistics.fmean(per[b][k]) for d, k in zip(diffs, common, strict=True)]
    mean, half = ci(diffs)
    return mean, half, len(common)
