"""Shared style of the figures: method colours and labels, confidence bands, panels and legends."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from dualgraph.experiments.merging import read_rows

COLORS = {
    "Proposed": "#d62728",
    "No Split": "#1f77b4",
    "Mean Split": "#2ca02c",
    "GNN PPO": "#9467bd",
    "GNN": "#9467bd",
    "MLP PPO": "#8c564b",
    "MLP": "#8c564b",
    "No reconfiguration": "#ff7f0e",
    "Greedy": "#17becf",
    "Nearest": "#7f7f7f",
    "Resource priority": "#bcbd22",
    "Random": "#e377c2",
    "HEFT": "#393b79",
    "Oracle": "#000000",
    "Proposed (paper recipe)": "#f4a6a6",  # the paper recipe's policy: a light red beside Proposed
    "Oracle (Greedy rule)": "#969696",
}


ROUND_COLORS = ("#c6dbef", "#9ecae1", "#6baed6", "#3182bd", "#d62728", "#08306b")


LABELS = {
    "makespan": "Makespan $T_{total}$ (s)",
    "n_success": "Completed tasks (on time)",
    "decision_time": "Decision time (ms per decision)",
    "accuracy": "Prediction accuracy $1-$MRE",
    "n_tasks": "Number of tasks $M$",
    "n_uavs": "Number of UAVs $N$",
    "complexity": "Task-graph complexity $C_T$",
    "rounds": "Message-passing rounds $R$",
    "step": "Environment steps (decisions)",
    "reward": "Episode reward (dimensionless)",
}


def _rows(path: Path) -> list[dict[str, Any]] | None:
    return read_rows(path) if path.exists() else None


def _close(a: Any, b: float) -> bool:
    return isinstance(a, (int, float)) and math.isclose(float(a), b, abs_tol=1e-9)


EXTRA_COLORS = ("#e6550d", "#31a354", "#756bb1", "#636363", "#fd8d3c", "#74c476", "#9e9ac8", "#de9ed6")
"""Colours of method labels not in :data:`COLORS` (a new result row), handed out in order of first use."""
_ASSIGNED: dict[str, str] = {}


def _color(label: str, i: int = 0) -> str:
    """The colour of a method label: :data:`COLORS`, else the next free :data:`EXTRA_COLORS` entry on first
    use, kept for that label afterwards (so every panel and figure draws a new label alike). ``i`` is
    unused (kept for callers)."""
    if label in COLORS:
        return COLORS[label]
    if label not in _ASSIGNED:
        _ASSIGNED[label] = EXTRA_COLORS[len(_ASSIGNED) % len(EXTRA_COLORS)]
    return _ASSIGNED[label]


def band(ax: Axes, x, mean, lo, hi, label: str, color: str, marker: str | None = "o") -> None:
    """A line with a shaded band ``[lo, hi]`` (no band where the CI is undefined)."""
    x, mean, lo, hi = (np.asarray(v, dtype=float) for v in (x, mean, lo, hi))
    ax.plot(x, mean, marker=marker, ms=4, lw=1.5, label=label, color=color)
    ok = np.isfinite(lo) & np.isfinite(hi)
    if ok.any():
        ax.fill_between(x[ok], lo[ok], hi[ok], color=color, alpha=0.18, lw=0)


def series(
    rows: Iterable[Mapping[str, Any]], x: str, metric: str, where: Callable[[Mapping[str, Any]], bool]
) -> dict[str, tuple[np.ndarray, ...]]:
    """``{method: (x, mean, lo, hi)}`` of ``metric`` over rows selected by ``where``, sorted by ``x``."""
    out: dict[str, list[tuple[float, float, float, float]]] = {}
    for r in rows:
        if where(r):
            out.setdefault(str(r["method"]), []).append(
                (float(r[x]), float(r[f"{metric}_mean"]), float(r[f"{metric}_lo"]), float(r[f"{metric}_hi"]))
            )
    return {k: tuple(np.array(c) for c in zip(*sorted(v), strict=True)) for k, v in out.items()}


def _panel(
    ax: Axes,
    rows,
    x: str,
    metric: str,
    where,
    title: str,
    scale: float = 1.0,
    order: Sequence[str] = (),
    index_colors: bool = False,
) -> None:
    """One panel of ``metric`` vs ``x`` per method (``order`` first, then any other label, sorted); colours
    by method label (:func:`_color`), or ``C0, C1, ...`` by position when ``index_colors``."""
    data = series(rows, x, metric, where)
    names = [n for n in order if n in data] + sorted(n for n in data if n not in order)
    for i, name in enumerate(names):
        xs, m, lo, hi = data[name]
        color = f"C{i % 10}" if index_colors else _color(name, i)
        band(ax, xs, m * scale, lo * scale, hi * scale, name, color)
    ax.set_xlabel(LABELS[x])
    ax.set_ylabel(LABELS.get(metric, metric))
    ax.set_title(title)
    ax.grid(alpha=0.3)


def _legend(fig: Figure, ax: Axes, ncol: int = 6) -> None:
    """One legend for the figure, below the panels."""
    h, lab = ax.get_legend_handles_labels()
    if h:
        fig.legend(h, lab, loc="lower center", ncol=min(ncol, len(h)), frameon=False, fontsize=8)


def _ax_legend(ax: Axes, **kw: Any) -> None:
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


METHOD_ORDER = (
    "Proposed", "Proposed (paper recipe)", "No Split", "Mean Split", "GNN PPO", "MLP PPO",
    "No reconfiguration", "Greedy", "HEFT", "Nearest", "Resource priority", "Random", "Oracle",
    "Oracle (Greedy rule)",
)  # fmt: skip
