"""Shared style of the figures: method colours and labels, confidence bands, panels and legends."""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib import colormaps
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from dualgraph.experiments.merging import read_rows

STYLES: dict[str, tuple[str, str, str]] = {
    # label: (colour, marker, line style); one entry per method, the same in every figure and panel
    "Proposed": ("#d62728", "o", "-"),  # red
    "Proposed (paper recipe)": ("#ff7f0e", "s", "-"),  # orange
    "Oracle": ("#000000", "*", "-"),  # black
    "HEFT": ("#1f77b4", "^", "-"),  # blue
    "Greedy": ("#2ca02c", "D", "-"),  # green
    "GNN PPO": ("#9467bd", "v", "-"),  # purple
    "No Split": ("#8c564b", "X", "-"),  # brown
    "Mean Split": ("#17becf", "P", "-"),  # cyan
    "MLP PPO": ("#e377c2", "<", "-"),  # pink
    "No reconfiguration": ("#bcbd22", ">", "-"),  # olive
    "Nearest": ("#7f7f7f", "h", "-"),  # grey
    "Resource priority": ("#8c6d31", "p", "-"),  # dark gold
    "Random": ("#843c39", "d", ":"),  # dark red, dotted
    "Oracle (Greedy rule)": ("#000000", "*", "--"),  # black, dashed
}
"""The one style map of the method labels: colour, marker and line style. Colours are distinct within every
method group of :data:`METHOD_GROUPS`; the two oracles share black and differ by line style."""
STYLES["GNN"] = STYLES["GNN PPO"]  # the predictors of the prediction-accuracy figure
STYLES["MLP"] = STYLES["MLP PPO"]
COLORS = {k: v[0] for k, v in STYLES.items()}
"""Colour per method label (from :data:`STYLES`)."""

MAIN_METHODS = ("Oracle", "Proposed", "Proposed (paper recipe)", "HEFT", "Greedy", "GNN PPO")
"""The methods of the main figures (at most six per panel); the others are drawn in the appendix figures."""

METHOD_GROUPS: dict[str, tuple[str, ...]] = {
    "main": MAIN_METHODS,
    "ablations": (
        "Proposed (paper recipe)",
        "No Split",
        "Mean Split",
        "GNN PPO",
        "MLP PPO",
        "No reconfiguration",
    ),  # fmt: skip
    "baselines": ("HEFT", "Greedy", "Nearest", "Resource priority", "Random", "Oracle (Greedy rule)"),
}
"""Method groups of at most six labels: the main figures and the two appendix figures (every method of the
completion experiment is in at least one group)."""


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


EXTRA_STYLES = (
    ("#e6550d", "o", "--"), ("#31a354", "s", "--"), ("#756bb1", "^", "--"), ("#636363", "D", "--"),
    ("#3182bd", "v", "--"), ("#de2d26", "P", "--"), ("#9e9ac8", "X", "--"), ("#bd9e39", "h", "--"),
)  # fmt: skip
"""Styles of method labels not in :data:`STYLES` (a new result row), handed out in order of first use."""
_ASSIGNED: dict[str, tuple[str, str, str]] = {}


def style(label: str) -> tuple[str, str, str]:
    """``(colour, marker, line style)`` of a method label: :data:`STYLES`, else the next free
    :data:`EXTRA_STYLES` entry on first use, kept for that label afterwards (so every panel and figure draws a
    new label alike)."""
    if label in STYLES:
        return STYLES[label]
    if label not in _ASSIGNED:
        _ASSIGNED[label] = EXTRA_STYLES[len(_ASSIGNED) % len(EXTRA_STYLES)]
    return _ASSIGNED[label]


def _color(label: str, i: int = 0) -> str:
    """The colour of a method label (:func:`style`). ``i`` is unused (kept for callers)."""
    return style(label)[0]


def band(ax: Axes, x, mean, lo, hi, label: str, color: str, marker: str | None = "o", ls: str = "-") -> None:
    """A line with a shaded band ``[lo, hi]`` (no band where the CI is undefined)."""
    x, mean, lo, hi = (np.asarray(v, dtype=float) for v in (x, mean, lo, hi))
    ax.plot(x, mean, marker=marker, ms=5, lw=1.5, ls=ls, label=label, color=color)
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
    only: Sequence[str] | None = None,
) -> None:
    """One panel of ``metric`` vs ``x`` per method (``order`` first, then any other label, sorted; only the
    labels in ``only`` when given); styles by method label (:func:`style`), or, when ``index_colors``, by
    position along a sequential colour map (for ordered non-method series such as complexities)."""
    data = series(rows, x, metric, where)
    names = [n for n in order if n in data] + sorted(n for n in data if n not in order)
    if only is not None:
        names = [n for n in names if n in only]
    for i, name in enumerate(names):
        xs, m, lo, hi = data[name]
        if index_colors:
            color = colormaps["viridis"](0.05 + 0.8 * i / max(len(names) - 1, 1))
            band(ax, xs, m * scale, lo * scale, hi * scale, name, color)
        else:
            color, marker, ls = style(name)
            band(ax, xs, m * scale, lo * scale, hi * scale, name, color, marker, ls)
    ax.set_xlabel(LABELS[x])
    ax.set_ylabel(LABELS.get(metric, metric))
    ax.set_title(title)
    ax.grid(alpha=0.3)


def _handles(axes: Iterable[Axes]) -> tuple[list[Any], list[str]]:
    """The legend entries of several panels, each label once, in order of first appearance."""
    seen: dict[str, Any] = {}
    for ax in axes:
        for h, lab in zip(*ax.get_legend_handles_labels(), strict=True):
            seen.setdefault(lab, h)
    return list(seen.values()), list(seen)


def _legend(fig: Figure, axes: Axes | Iterable[Axes], ncol: int = 6, where: str = "lower center") -> None:
    """One legend for the figure, outside the panels (constrained layout makes room for it, so it covers
    no axis): below them by default, ``where="right center"`` beside them."""
    h, lab = _handles([axes] if isinstance(axes, Axes) else axes)
    if h:
        ncol = 1 if where.startswith("right") else min(ncol, len(h))
        fig.legend(h, lab, loc=f"outside {where}", ncol=ncol, frameon=False, fontsize=8)


def _ax_legend(ax: Axes, **kw: Any) -> None:
    """A legend inside one panel (for figures whose figure legend would be ambiguous)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(**kw)


METHOD_ORDER = (
    "Proposed", "Proposed (paper recipe)", "No Split", "Mean Split", "GNN PPO", "MLP PPO",
    "No reconfiguration", "Greedy", "HEFT", "Nearest", "Resource priority", "Random", "Oracle",
    "Oracle (Greedy rule)",
)  # fmt: skip
