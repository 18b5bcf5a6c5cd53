"""Figures of the paper's Sec. IV-A from ``results/`` (the merged files of :mod:`dualgraph.experiments`).

Every ``fig_*`` function takes an experiment directory and returns a :class:`matplotlib.figure.Figure`, or
None when its results are missing; figures are built without pyplot (rendered by Agg on save, shown by
``display`` in a notebook). :func:`plot_all` merges every experiment and writes each figure as PNG and PDF.
Bands are 95 % confidence intervals over episodes (test scenarios x training seeds); paired differences are
per test scenario, each side averaged over its training seeds first (:func:`dualgraph.evaluation.paired`).
Training curves have no band: a thick median over training seeds and one thin line per seed. Method labels
come from the results (a new label is drawn too, after those of :data:`METHOD_ORDER`). A panel draws at most
six methods, one group of :data:`~dualgraph.experiments.plot_style.METHOD_GROUPS` (plus any label no group
knows); every method keeps its colour, marker and line style
(:data:`~dualgraph.experiments.plot_style.STYLES`) in every figure, and legends sit outside the panels.
"""

from __future__ import annotations

import csv
import json
import math
import textwrap
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import NullFormatter

from dualgraph.evaluation import mean_ci, paired
from dualgraph.experiments.merging import merge_experiment
from dualgraph.experiments.plot_style import (
    LABELS,
    METHOD_GROUPS,
    METHOD_ORDER,
    ROUND_COLORS,
    _close,
    _color,
    _legend,
    _panel,
    _rows,
    band,
    series,
    style,
)


# ---------------------------------------------------------------------------------------------- figures
def seed_curves(rows: Iterable[Mapping[str, Any]], metric: str = "reward", window: int = 10) -> dict:
    """``{label: {train_seed: (step, value)}}``: per training seed, a trailing moving average over ``window``
    updates of ``metric`` in stages 2-3."""
    per: dict[str, dict[Any, list[tuple[float, float]]]] = {}
    for r in rows:
        if r["stage"] in ("assign_rl", "joint_rl") and math.isfinite(float(r[metric])):
            per.setdefault(str(r["label"]), {}).setdefault(r["train_seed"], []).append((r["step"], r[metric]))
    out: dict[str, dict[Any, tuple[np.ndarray, np.ndarray]]] = {}
    for label, seeds in per.items():
        for seed, pts in seeds.items():
            pts.sort()
            v = np.array([p[1] for p in pts], dtype=float)
            c = np.cumsum(np.insert(v, 0, 0.0))
            n = np.minimum(np.arange(1, len(v) + 1), window)
            avg = (c[1:] - c[np.arange(1, len(v) + 1) - n]) / n
            out.setdefault(label, {})[seed] = (np.array([float(p[0]) for p in pts]), avg)
    return out


def _by_step(seeds: Mapping[Any, tuple[np.ndarray, np.ndarray]]) -> dict[float, list[float]]:
    at: dict[float, list[float]] = {}
    for steps, vals in seeds.values():
        for st, v in zip(steps, vals, strict=True):
            at.setdefault(float(st), []).append(float(v))
    return at


def smoothed_curves(rows: Iterable[Mapping[str, Any]], metric: str = "reward", window: int = 10) -> dict:
    """``{label: (step, mean, lo, hi)}``: the :func:`seed_curves` moving averages, then the mean and 95 % CI
    over training seeds at each step."""
    out = {}
    for label, seeds in seed_curves(rows, metric, window).items():
        at = _by_step(seeds)
        steps = sorted(at)
        stats = [mean_ci(at[st]) for st in steps]
        m = np.array([x[0] for x in stats])
        h = np.array([x[1] for x in stats])
        out[label] = (np.array(steps), m, m - h, m + h)
    return out


def median_curves(rows: Iterable[Mapping[str, Any]], metric: str = "reward", window: int = 10) -> dict:
    """``{label: (step, median, seeds)}``: the median over training seeds of the :func:`seed_curves` moving
    averages at each step (steps every seed reached), and the per-seed curves themselves."""
    out = {}
    for label, seeds in seed_curves(rows, metric, window).items():
        at = _by_step(seeds)
        steps = sorted(st for st, v in at.items() if len(v) == len(seeds))
        out[label] = (np.array(steps), np.array([float(np.median(at[st])) for st in steps]), seeds)
    return out


def _side_legend(ax: Axes, fontsize: float = 8) -> None:
    """A panel's own legend, beside it on the right (constrained layout makes room: it covers no axis)."""
    if ax.get_legend_handles_labels()[0]:
        ax.legend(loc="upper left", bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, frameon=False,
                  fontsize=fontsize)  # fmt: skip


def members(names: Iterable[str], group: str | Sequence[str]) -> list[str]:
    """The labels of ``names`` to draw for a method group (a key of :data:`METHOD_GROUPS` or the labels
    themselves): those in the group, then, for the ``"main"`` group, any label no group knows (a new result
    row), in :data:`METHOD_ORDER` order."""
    wanted = METHOD_GROUPS[group] if isinstance(group, str) else tuple(group)
    known = {n for g in METHOD_GROUPS.values() for n in g}
    names = set(names)
    new = sorted(n for n in names if n not in known) if group == "main" else []
    return (
        [n for n in METHOD_ORDER if n in names and n in wanted]
        + sorted(n for n in names if n in wanted and n not in METHOD_ORDER)
        + [n for n in new if n not in wanted]
    )


def _round_label(r: Mapping[str, Any]) -> str:
    base = f"R = {r['rounds']}" if r.get("rounds", "") != "" else str(r["label"])
    return base if str(r["label"]).startswith("R = ") else f"{base} ({r['label']})"


def fig_reward_convergence(exp_dir: str | Path, window: int = 10) -> Figure | None:
    """Fig. figRewardConvergence: (a) R = 1..6, (b) Proposed vs the learned ablations. Each variant: a thick
    line, the median over its training seeds of a moving average over ``window`` updates, and one thin line
    per training seed (no band: with 3 seeds a CI band is dominated by one collapsed seed)."""
    rows = _rows(Path(exp_dir) / "curves.csv")
    if not rows:
        return None
    fig = Figure(figsize=(14, 4.6), layout="constrained")
    axes = fig.subplots(1, 2)
    boundary = [r["step"] for r in rows if r["stage"] == "assign_rl"]
    n_seeds = 0
    for ax, tag, title in (
        (axes[0], "rounds", "(a) message-passing rounds"),
        (axes[1], "baselines", "(b) ablations"),
    ):
        sel = [r for r in rows if tag in str(r["tags"]).split(";")]
        if tag == "rounds":  # label by R; the proposed policy is one of them
            sel = [{**r, "label": _round_label(r)} for r in sel]
        curves = median_curves(sel, "reward", window)
        order = sorted(curves, key=lambda s: (METHOD_ORDER.index(s) if s in METHOD_ORDER else 99, s))
        for i, label in enumerate(order):
            color = (
                ROUND_COLORS[int(label[4]) - 1] if label[4:5].isdigit() and label[5:6] in ("", " ") else None
            )
            color = color or _color(label, i)
            steps, med, seeds = curves[label]
            n_seeds = max(n_seeds, len(seeds))
            for st, v in seeds.values():
                ax.plot(st, v, color=color, lw=0.6, alpha=0.45)
            ax.plot(steps, med, color=color, lw=2.0, label=f"{label}, {len(seeds)} seeds")
        if boundary:
            ax.axvline(max(boundary), color="0.5", ls="--", lw=1)
            ax.text(
                max(boundary), ax.get_ylim()[0], " stage 3 (joint RL) →", fontsize=7, color="0.4", va="bottom"
            )
        ax.set_xlabel(LABELS["step"])
        ax.set_ylabel(LABELS["reward"])
        ax.set_title(title)
        ax.grid(alpha=0.3)
        _side_legend(ax)
    key = [
        Line2D(
            [],
            [],
            color="0.2",
            lw=2.0,
            label=f"thick: median over the training seeds (moving average of {window} updates)",
        ),  # fmt: skip
        Line2D([], [], color="0.2", lw=0.6, alpha=0.6, label="thin: one training seed"),
    ]
    fig.legend(handles=key, loc="outside lower center", ncol=2, frameon=False, fontsize=8)
    return fig


STRONG_WITHIN = 0.25
"""Zoomed panels (paired differences, the oracle gap) show the methods whose pooled makespan is at most this
fraction above the reference's; the others are named in the panel title as left out."""


def _cells(episodes: Iterable[Mapping[str, Any]]) -> dict[tuple, list[Mapping[str, Any]]]:
    out: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in episodes:
        out.setdefault((r["n_uavs"], r["n_tasks"], float(r["complexity"])), []).append(r)
    return out


def split_by_gap(
    episodes: Sequence[Mapping[str, Any]], ref: str, within: float = STRONG_WITHIN
) -> tuple[list[str], list[str]]:
    """``(kept, left_out)`` method labels (without ``ref``): kept when the paired relative makespan gap to
    ``ref`` over every shared scenario is at most ``within``; both lists in :data:`METHOD_ORDER` order."""
    names = {str(r["method"]) for r in episodes} - {ref}
    names_sorted = [n for n in METHOD_ORDER if n in names] + sorted(n for n in names if n not in METHOD_ORDER)
    kept, out = [], []
    for name in names_sorted:
        gap, _, n = paired(list(episodes), name, ref, "makespan", relative=True, allow_missing=True)
        (kept if n and gap <= within else out).append(name)
    return kept, out


def paired_rows(
    episodes: Sequence[Mapping[str, Any]], ref: str, methods: Sequence[str], metrics: Sequence[str]
) -> list[dict[str, Any]]:
    """Summary-like rows (``method``, cell columns, ``d_<metric>_mean/_lo/_hi``) of the paired difference
    ``method - ref`` per cell (mean and 95 % CI over the cell's test scenarios)."""
    rows = []
    for (n_uavs, n_tasks, c), cell in sorted(_cells(episodes).items()):
        for name in methods:
            row: dict[str, Any] = {"method": name, "n_uavs": n_uavs, "n_tasks": n_tasks, "complexity": c}
            for metric in metrics:
                m, h, n = paired(cell, name, ref, metric, allow_missing=True)
                if not n:
                    break
                row |= {f"d_{metric}_mean": m, f"d_{metric}_lo": m - h, f"d_{metric}_hi": m + h}
            else:
                rows.append(row)
    return rows


def _dodged(ax: Axes, rows, x: str, metric: str, where, names: Sequence[str], width: float) -> None:
    """Mean ± CI error bars per method, each method shifted by a fraction of ``width`` so they do not hide
    each other (x is discrete: M or the complexity grid)."""
    data = series(rows, x, metric, where)
    names = [n for n in names if n in data]
    for k, name in enumerate(names):
        xs, m, lo, hi = data[name]
        dx = (k - (len(names) - 1) / 2) * width / max(len(names), 1)
        color, marker, ls = style(name)
        ax.errorbar(xs + dx, m, yerr=(m - lo, hi - m), marker=marker, ls=ls, ms=4, lw=0.9, elinewidth=1.0,
                    capsize=1.5, color=color, label=name)  # fmt: skip


def _not_drawn(names: Iterable[str], drawn: Iterable[str], width: int = 120) -> str:
    """``"not drawn here: A, B"`` for the labels of ``names`` missing from ``drawn`` (empty when none),
    wrapped at ``width`` characters."""
    rest = [n for n in METHOD_ORDER if n in set(names) - set(drawn)]
    rest += sorted(set(names) - set(drawn) - set(rest))
    text = f"not drawn here (appendix figures, results tables): {', '.join(rest)}" if rest else ""
    return "\n".join(textwrap.wrap(text, width)) if text else ""


def fig_completion(
    exp_dir: str | Path, ref: str = "HEFT", group: str | Sequence[str] = "main"
) -> Figure | None:
    """Fig. figCompletionPerformance for the main methods
    (:data:`~dualgraph.experiments.plot_style.MAIN_METHODS` and any new label): (a) makespan vs M (C = 0.5),
    (b) makespan and (c) completed tasks vs C (M = 6); below, when the episodes and ``ref`` are there, the
    paired differences to ``ref`` (mean ± 95 % CI over the cell's test scenarios) of the drawn methods within
    :data:`STRONG_WITHIN` of it. Completed tasks vs M is in the appendix figures
    (:func:`fig_completion_group`):
    at C = 0.5 the main methods differ there by at most 0.05 tasks. The other methods are named in the title.
    """
    d = Path(exp_dir)
    rows = _rows(d / "summary.csv")
    if not rows:
        return None
    episodes = _rows(d / "episodes.csv") or []
    has_ref = any(r["method"] == ref for r in episodes)
    names = members({str(r["method"]) for r in rows}, group)
    fig = Figure(figsize=(13, 8.4 if has_ref else 4.4), layout="constrained")
    subs = fig.subfigures(2, 1, height_ratios=(1.0, 1.0)) if has_ref else [fig]
    top = subs[0].subplots(1, 3)
    c_ref, m_ref = reference_cell(rows)
    vs_m = lambda r: _close(r["complexity"], c_ref) and r["n_uavs"] == 5  # noqa: E731
    vs_c = lambda r: r["n_tasks"] == m_ref and r["n_uavs"] == 5  # noqa: E731
    cm, mm = f"($C_T$ = {c_ref:.2f})", f"(M = {m_ref})"
    for ax, x, metric, where, title in (
        (top[0], "n_tasks", "makespan", vs_m, f"(a) makespan vs M {cm}"),
        (top[1], "complexity", "makespan", vs_c, f"(b) makespan vs $C_T$ {mm}"),
        (top[2], "complexity", "n_success", vs_c, f"(c) completed vs $C_T$ {mm}"),
    ):
        _panel(ax, rows, x, metric, where, title, order=METHOD_ORDER, only=names)
    rest = _not_drawn({str(r["method"]) for r in rows}, names)
    if has_ref:
        every = "mean ± 95 % CI over episodes (test scenarios × training seeds)"
        subs[0].suptitle(every + (f"\n{rest}" if rest else ""), fontsize=9)
        kept, out = split_by_gap([r for r in episodes if str(r["method"]) in names], ref)
        diff = paired_rows(episodes, ref, kept, ("makespan", "n_success"))
        bottom = subs[1].subplots(1, 3)
        for ax, x, metric, where, title, width in (
            (bottom[0], "n_tasks", "makespan", vs_m, f"(d) makespan − {ref}'s vs M {cm}", 0.6),
            (bottom[1], "complexity", "makespan", vs_c, f"(e) makespan − {ref}'s vs $C_T$ {mm}", 0.06),
            (bottom[2], "complexity", "n_success", vs_c, f"(f) completed − {ref}'s vs $C_T$ {mm}", 0.06),
        ):
            _dodged(ax, diff, x, f"d_{metric}", where, kept, width)
            ax.axhline(0.0, color=_color(ref), lw=1.2, ls="--")
            ax.set_title(title, fontsize=10)
            ax.set_xlabel(LABELS[x])
            ax.set_ylabel(f"{'Makespan' if metric == 'makespan' else 'Completed'} − {ref}'s, paired"
                          + (" (s)" if metric == "makespan" else ""))  # fmt: skip
            ax.grid(alpha=0.3)
        note = f"paired differences to {ref} (dashed line) per test scenario, mean ± 95 % CI"
        if out:
            note += f"; left out (makespan > {STRONG_WITHIN:.0%} above {ref}'s overall): {', '.join(out)}"
        subs[1].suptitle(note, fontsize=9)
    elif rest:
        fig.suptitle(rest, fontsize=9)
    _legend(fig, list(top), ncol=len(names))
    return fig


def fig_completion_group(exp_dir: str | Path, group: str | Sequence[str]) -> Figure | None:
    """Appendix to Fig. figCompletionPerformance: makespan and completed tasks vs M (C = 0.5) and vs C
    (M = 6) for one method group of :data:`METHOD_GROUPS` (``"ablations"``, ``"baselines"``)."""
    rows = _rows(Path(exp_dir) / "summary.csv")
    if not rows:
        return None
    names = members({str(r["method"]) for r in rows}, group)
    if not names:
        return None
    fig = Figure(figsize=(14, 4.4), layout="constrained")
    axes = fig.subplots(1, 4)
    c_ref, m_ref = reference_cell(rows)
    vs_m = lambda r: _close(r["complexity"], c_ref) and r["n_uavs"] == 5  # noqa: E731
    vs_c = lambda r: r["n_tasks"] == m_ref and r["n_uavs"] == 5  # noqa: E731
    cm, mm = f"($C_T$ = {c_ref:.2f})", f"(M = {m_ref})"
    for ax, x, metric, where, title in (
        (axes[0], "n_tasks", "makespan", vs_m, f"(a) makespan vs M {cm}"),
        (axes[1], "n_tasks", "n_success", vs_m, f"(b) completed vs M {cm}"),
        (axes[2], "complexity", "makespan", vs_c, f"(c) makespan vs $C_T$ {mm}"),
        (axes[3], "complexity", "n_success", vs_c, f"(d) completed vs $C_T$ {mm}"),
    ):
        _panel(ax, rows, x, metric, where, title, order=METHOD_ORDER, only=names)
    label = group if isinstance(group, str) else "selected methods"
    fig.suptitle(f"{label}: mean ± 95 % CI over episodes (test scenarios × training seeds)", fontsize=9)
    _legend(fig, list(axes), ncol=len(names))
    return fig


def reference_cell(rows: Sequence[Mapping[str, Any]]) -> tuple[float, int]:
    """``(C, M)`` of the "vs M" and "vs C" slices at N = 5: C = 0.5 when evaluated (else the smallest C),
    M = the largest M evaluated."""
    cs = sorted({float(r["complexity"]) for r in rows if r["n_uavs"] == 5}) or [0.5]
    c_ref = 0.5 if any(_close(c, 0.5) for c in cs) else cs[0]
    return c_ref, max([int(r["n_tasks"]) for r in rows if r["n_uavs"] == 5] or [6])


def fig_decision_time(exp_dir: str | Path, group: str | Sequence[str] = "main") -> Figure | None:
    """Decision time per method vs M (log scale) at N = 5 and the reference complexity, for one method group
    (default the main methods; the others are named in the title)."""
    rows = _rows(Path(exp_dir) / "summary.csv")
    if not rows:
        return None
    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.subplots()
    c_ref, _ = reference_cell(rows)
    where = lambda r: _close(r["complexity"], c_ref) and r["n_uavs"] == 5  # noqa: E731
    names = members({str(r["method"]) for r in rows if where(r)}, group)
    _panel(ax, rows, "n_tasks", "decision_time", where, f"decision time (N = 5, $C_T$ = {c_ref:.2f})", 1e3,
           METHOD_ORDER, only=names)  # fmt: skip
    ax.set_yscale("log")
    rest = _not_drawn({str(r["method"]) for r in rows if where(r)}, names)
    if rest:
        fig.suptitle(_not_drawn({str(r["method"]) for r in rows if where(r)}, names, 80), fontsize=8)
    _legend(fig, ax, where="right center")
    return fig


def fig_oracle_gap(
    exp_dir: str | Path, within: float = STRONG_WITHIN, group: str | Sequence[str] = "main"
) -> Figure | None:
    """Paired relative makespan gap to the oracle, (a) vs M at C = 0.5 and (b) vs C at the largest M, for
    the methods of ``group`` whose mean gap over the cells of (a) is at most ``within`` (the others, e.g.
    Random and No Split, would set the scale; they are named in the title with their gap)."""
    rows = _rows(Path(exp_dir) / "oracle_gap.csv")
    if not rows:
        return None
    fig = Figure(figsize=(11, 4.4), layout="constrained")
    axes = fig.subplots(1, 2)
    c_ref, m_ref = reference_cell(rows)
    sel = [r for r in rows if _close(r["complexity"], c_ref)]
    by_c = [r for r in rows if r["n_tasks"] == m_ref and r["n_uavs"] == 5]
    labels = {str(r["method"]) for r in sel}
    names = [n for n in METHOD_ORDER if n in labels] + sorted(labels - set(METHOD_ORDER))
    mean_gap = {n: float(np.mean([r["makespan_gap_mean"] for r in sel if r["method"] == n])) for n in names}
    drawn = set(members(names, group))
    kept = [n for n in names if mean_gap[n] <= within and n in drawn]
    out = [n for n in names if n not in kept]
    for ax, data, x, title in (
        (axes[0], sel, "n_tasks", f"(a) vs M ($C_T$ = {c_ref:.2f})"),
        (axes[1], by_c, "complexity", f"(b) vs $C_T$ (M = {m_ref})"),
    ):
        for name in kept:
            pts = sorted(
                (r[x], r["makespan_gap_mean"], r["makespan_gap_ci"]) for r in data if r["method"] == name
            )
            if not pts:
                continue
            xs, m, h = (np.array(c, dtype=float) for c in zip(*pts, strict=True))
            color, marker, ls = style(name)
            band(ax, xs, 100 * m, 100 * (m - h), 100 * (m + h), name, color, marker, ls)
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel(LABELS[x])
        ax.set_ylabel("Makespan gap to the oracle (%)")
        ax.set_title(title, fontsize=10)
        ax.grid(alpha=0.3)
    title = "paired with the oracle per test scenario, mean ± 95 % CI"
    if out:
        gaps = ", ".join(f"{n} ({100 * mean_gap[n]:.0f} %)" for n in out)
        title += "\n" + "\n".join(textwrap.wrap(f"not drawn (mean gap in (a)): {gaps}", 140))
    fig.suptitle(title, fontsize=9)
    _legend(fig, list(axes), where="right center")
    return fig


def fig_prediction_accuracy(exp_dir: str | Path) -> Figure | None:
    """Fig. figPredictionAccuracyComplexity: accuracy vs complexity (all decision epochs)."""
    rows = _rows(Path(exp_dir) / "prediction_summary.csv")
    if not rows:
        return None
    fig = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = fig.subplots()
    where = lambda r: r["epochs"] == "all"  # noqa: E731
    _panel(
        ax,
        rows,
        "complexity",
        "accuracy",
        where,
        "completion-time prediction (M = 6)",
        order=("Proposed", "Proposed (paper recipe)", "GNN", "MLP"),
    )
    _legend(fig, ax, where="right center")
    return fig


def fig_rounds(exp_dir: str | Path) -> Figure | None:
    """Fig. figMessagePassingRounds: makespan, completed tasks and accuracy vs R, one line per complexity."""
    d = Path(exp_dir)
    rows, pred = _rows(d / "summary.csv"), _rows(d / "prediction_summary.csv") or []
    if not rows:
        return None
    fig = Figure(figsize=(13, 4.2), layout="constrained")
    axes = fig.subplots(1, 3)
    pred = [r for r in pred if r["epochs"] == "all"]
    for ax, data, metric, title in (
        (axes[0], rows, "makespan", "(a) makespan"),
        (axes[1], rows, "n_success", "(b) completed tasks"),
        (axes[2], pred, "accuracy", "(c) prediction accuracy"),
    ):
        # the paper recipe's R sweep ("R = k") per complexity; other recipes' rows ("Proposed, R = k") as the
        # mean over complexities only
        paper = [r for r in data if r["rounds"] != "" and str(r["method"]).startswith("R = ")]
        other = [r for r in data if r["rounds"] != "" and not str(r["method"]).startswith("R = ")]
        byc = [{**r, "method": f"$C_T$ = {float(r['complexity']):.2f}"} for r in paper]
        _panel(ax, byc, "rounds", metric, lambda r: True, title, index_colors=True)
        for rows_, fmt, label in (
            (paper, "k--s", "paper recipe, mean over $C_T$"),
            (other, "-^", "default recipe, mean over $C_T$"),
        ):
            cells: dict[float, list[float]] = {}  # the mean over complexities (cells have equal sizes)
            for r in rows_:
                cells.setdefault(float(r["rounds"]), []).append(float(r[f"{metric}_mean"]))
            if cells:
                xs = sorted(cells)
                color = "k" if fmt.startswith("k") else _color("Proposed")
                ax.plot(
                    xs,
                    [np.mean(cells[x]) for x in xs],
                    fmt.lstrip("k"),
                    color=color,
                    ms=5,
                    lw=1.5,
                    label=label,
                )
        ax.set_xticks(range(1, 7))
    _legend(fig, list(axes))
    return fig


def draw_dag(ax: Axes, n_tasks: int, edges: Sequence[Sequence[int]], layers: Sequence[int]) -> None:
    """Draw a task DAG left to right by layer; sources yellow, tasks with predecessors white."""
    pos = {}
    for layer in sorted(set(layers)):
        nodes = [m for m in range(n_tasks) if layers[m] == layer]
        for k, m in enumerate(nodes):
            pos[m] = (layer, (k - (len(nodes) - 1) / 2) * 1.0)
    has_pred = {int(v) for _, v in edges}
    for u, v in edges:
        skip = layers[int(v)] - layers[int(u)] > 1  # bend edges that jump layers so they miss the nodes
        arrow = {"arrowstyle": "-|>", "color": "0.3", "lw": 0.9, "shrinkA": 9, "shrinkB": 9,
                 "connectionstyle": f"arc3,rad={0.3 if skip else 0.0}"}  # fmt: skip
        ax.annotate("", xy=pos[int(v)], xytext=pos[int(u)], arrowprops=arrow)
    for m, (x, y) in pos.items():
        ax.scatter([x], [y], s=260, c="white" if m in has_pred else "#f7d53b", edgecolors="k", zorder=3)
        ax.text(x, y, str(m + 1), ha="center", va="center", fontsize=8, zorder=4)
    ax.set_xlim(-0.6, max(layers) + 0.6)
    ax.set_ylim(-(n_tasks / 2) - 0.2, n_tasks / 2 + 0.2)
    ax.set_axis_off()


def fig_task_graphs(exp_dir: str | Path) -> Figure | None:
    """Fig. figTaskGraphExamples: one generated DAG per complexity (yellow: no predecessor)."""
    path = Path(exp_dir) / "task_graphs.json"
    if not path.exists():
        return None
    ex = json.loads(path.read_text())
    cols = min(4, len(ex))
    rows = math.ceil(len(ex) / cols)
    fig = Figure(figsize=(3.2 * cols, 2.6 * rows), layout="constrained")
    axes = np.atleast_1d(fig.subplots(rows, cols)).ravel()
    for ax, e in zip(axes, ex, strict=False):
        draw_dag(ax, e["n_tasks"], e["edges"], e["layers"])
        ax.set_title(f"$C_T$ = {e['complexity']:.2f} ({len(e['edges'])} edges)", fontsize=9)
    for ax in axes[len(ex) :]:
        ax.set_axis_off()
    return fig


def fig_task_graph_stats(exp_dir: str | Path) -> Figure | None:
    """Edges, depth and source fraction of generated DAGs vs complexity (means over draws)."""
    rows = _rows(Path(exp_dir) / "task_graph_stats.csv")
    if not rows:
        return None
    fig = Figure(figsize=(12, 3.8), layout="constrained")
    axes = fig.subplots(1, 3)
    panels = (
        ("edges_mean", "Edges (count)"),
        ("depth_mean", "Longest chain (tasks)"),
        ("source_fraction_mean", "Tasks without predecessor (fraction)"),
    )
    for ax, (key, ylabel) in zip(axes, panels, strict=True):
        for i, m in enumerate(sorted({r["n_tasks"] for r in rows})):
            pts = sorted((r["complexity"], r[key]) for r in rows if r["n_tasks"] == m)
            ax.plot(*zip(*pts, strict=True), marker="o", ms=3, label=f"M = {m}", color=f"C{i}")
        ax.set_xlabel(LABELS["complexity"])
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    _legend(fig, list(axes))
    return fig


GENERALISATION_METHODS = ("Proposed", "Proposed (paper recipe)", "HEFT", "Greedy", "Nearest")
"""The methods of the size-generalisation figure (Random and Resource priority, far behind, would set the
scale; they are named in its title and are in the results tables)."""


def fig_generalisation(
    exp_dir: str | Path, group: str | Sequence[str] = GENERALISATION_METHODS
) -> Figure | None:
    """Size generalisation (trained on N = 5, M <= 6): vs M at N = 5 and vs N at M = 6 (C = 0.5), for the
    methods of ``group`` (the others named in the title)."""
    rows = _rows(Path(exp_dir) / "summary.csv")
    if not rows:
        return None
    fig = Figure(figsize=(14, 4.4), layout="constrained")
    axes = fig.subplots(1, 4)
    m_ref = min(int(r["n_tasks"]) for r in rows)
    vs_m = lambda r: r["n_uavs"] == 5  # noqa: E731
    vs_n = lambda r: r["n_tasks"] == m_ref  # noqa: E731
    everyone = {str(r["method"]) for r in rows}
    names = members(everyone, group)
    for ax, x, metric, where, title, scale in (
        (axes[0], "n_tasks", "makespan", vs_m, "(a) makespan vs M (N = 5)", 1.0),
        (axes[1], "n_tasks", "n_success", vs_m, "(b) completed vs M (N = 5)", 1.0),
        (axes[2], "n_uavs", "makespan", vs_n, f"(c) makespan vs N (M = {m_ref})", 1.0),
        (axes[3], "n_tasks", "decision_time", vs_m, "(d) decision time vs M (N = 5)", 1e3),
    ):
        _panel(ax, rows, x, metric, where, title, scale, METHOD_ORDER, only=names)
    axes[3].set_yscale("log")
    for ax in axes[:2]:
        ax.axvspan(0, 6, color="0.9", zorder=0)  # the training range
    rest = _not_drawn(everyone, names)
    fig.suptitle("trained on N = 5, M ≤ 6 (grey); mean ± 95 % CI" + (f"\n{rest}" if rest else ""), fontsize=9)
    _legend(fig, list(axes))
    return fig


SIM3D_LABELS = {"proposed": "Proposed", "heft": "HEFT", "greedy": "Greedy"}
"""Display labels of the 3-D experiment's method names (``results/sim3d/summary.csv``)."""


def sim3d_figure(summary: Sequence[Mapping[str, Any]]) -> Figure:
    """The 3-D application case's figure from the rows of its ``summary.csv`` (per method and complexity):
    (a) makespan in the 3-D simulation (solid, band: 95 % CI), on the timeline (dashed) and in the 2-D
    kinematic executor (dotted) vs complexity; (b) the gap simulation − timeline. Method styles are those of
    every other figure."""
    rows = [r for r in summary if str(r["complexity"]) != "all"]
    fig = Figure(figsize=(11, 4.2), layout="constrained")
    axes = fig.subplots(1, 2)
    methods = list(dict.fromkeys(str(r["method"]) for r in rows))
    for meth in methods:
        label = SIM3D_LABELS.get(meth, meth)
        color, marker, _ = style(label)
        sel = sorted((r for r in rows if str(r["method"]) == meth), key=lambda r: float(r["complexity"]))
        c = np.array([float(r["complexity"]) for r in sel])
        keys = ("sim_mean", "sim_ci", "timeline_mean", "kinematic_mean", "gap_mean", "gap_ci")
        col = {k: np.array([float(r[k]) for r in sel]) for k in keys}
        sim, ci = col["sim_mean"], col["sim_ci"]
        band(axes[0], c, sim, sim - ci, sim + ci, label, color, marker)
        axes[0].plot(c, col["timeline_mean"], marker=marker, ls="--", color=color, ms=4, lw=1.2, mfc="none")
        axes[0].plot(c, col["kinematic_mean"], ls=":", color=color, lw=1.4)
        gap, gci = col["gap_mean"], col["gap_ci"]
        axes[1].errorbar(c, gap, yerr=gci, marker=marker, color=color, capsize=3, ms=5, label=label)
    axes[0].set(xlabel=LABELS["complexity"], ylabel="Makespan (s)", title="(a) makespan")
    axes[1].set(xlabel=LABELS["complexity"], ylabel="3-D sim − timeline (s)", title="(b) sim-vs-timeline gap")
    for ax in axes:
        ax.grid(alpha=0.3)
    key = [
        Line2D([], [], color="0.2", ls="-", label="3-D simulation"),
        Line2D([], [], color="0.2", ls="--", label="timeline"),
        Line2D([], [], color="0.2", ls=":", label="2-D kinematic executor"),
    ]
    h, lab = axes[1].get_legend_handles_labels()
    fig.legend(h + key, lab + [k.get_label() for k in key], loc="outside lower center", ncol=len(h) + 3,
               frameon=False, fontsize=8)  # fmt: skip
    return fig


def fig_sim3d(exp_dir: str | Path) -> Figure | None:
    """Fig. Sim2Real_Res from ``results/sim3d/summary.csv`` (:func:`sim3d_figure`); None when missing."""
    rows = _rows(Path(exp_dir) / "summary.csv")
    return sim3d_figure(rows) if rows else None


QUALITY_LABELS = {
    "greedy": "Greedy", "heft": "HEFT", "heft_all": "HEFT (all links)", "local_search": "local_search",
    "policy_k1": "policy K = 1", "policy_k16_sim": "policy K = 16 (simulator)",
    "policy_search_local": "policy + local search (search_local)", "learned": "learned search",
    "policy_search": "plan=search (learned, own X)", "learned_random_order": "learned, random move order",
    "learned_single_move": "learned, one move per batch", "learned_traced": "learned search (traced forward)",
    "policy_k1_sizes": "policy K = 1 (trained across sizes)",
    "learned_sizes": "learned search (prior trained across sizes)",
}  # fmt: skip
"""Method name of ``scripts/bench_quality_time.py`` → legend label (methods not listed are not drawn)."""

QUALITY_COLORS = {
    "local_search": "#2ca02c", "learned": "#d62728", "policy_search": "#f4a6a6", "heft_all": "#8c564b",
    "learned_random_order": "#7f7f7f", "learned_single_move": "#ff7f0e", "policy_search_local": "#bcbd22",
    "policy_k1": "#9467bd", "policy_k16_sim": "#1f77b4", "learned_traced": "#e377c2",
    "policy_k1_sizes": "#17becf", "learned_sizes": "#800000", "greedy": "#bcbd8d", "heft": "#393b79",
}  # fmt: skip  # the searches in green / reds
_ANYTIME = ("learned", "local_search", "learned_sizes")  # budget curves; the unbudgeted search a star


def quality_time_figure(rows: Sequence[Mapping[str, Any]]) -> Figure:
    """Makespan gap against mean CPU time per decision, one panel per size group, from the rows of
    ``results/quality_time/summary.csv`` (``scripts/bench_quality_time.py``): each anytime search's budgets
    joined by a line (its unbudgeted search a star), every other method one point; bars: 95 % CI of the
    gap."""
    groups = list(dict.fromkeys(str(r["group"]) for r in rows))
    cols = min(len(groups), 2)
    nrows = math.ceil(len(groups) / cols)
    fig = Figure(figsize=(5.6 * cols, 4.2 * nrows + 1.0))
    axes = fig.subplots(nrows, cols, squeeze=False).ravel()
    for ax, group in zip(axes, groups, strict=False):
        sel = [r for r in rows if str(r["group"]) == group and r["method"] in QUALITY_LABELS]
        for method in dict.fromkeys(r["method"] for r in sel):
            mine = [r for r in sel if r["method"] == method]
            pts = sorted(
                (float(r["cpu_ms"]), float(r["gap_pct"]), float(r["gap_ci"]))
                for r in mine
                if str(r["budget"]) != "default" or method not in _ANYTIME
            )
            color = QUALITY_COLORS.get(method) or _color(QUALITY_LABELS[method])
            if pts:
                xs, ys, es = zip(*pts, strict=True)
                ax.errorbar(
                    xs, ys, yerr=es, marker="o", ms=4, lw=1.2, capsize=2, color=color,
                    label=QUALITY_LABELS[method],
                )  # fmt: skip
            for r in mine if method in _ANYTIME else ():
                if str(r["budget"]) == "default":
                    ax.plot(
                        float(r["cpu_ms"]), float(r["gap_pct"]), marker="*", ms=11, color=color, ls="none"
                    )
        ref = "strong oracle" if group.startswith("5x") else "best known"
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())  # decade labels only (the minor ones overlap)
        ax.set_xlabel("mean CPU time per decision (ms, log)")
        ax.set_ylabel(f"makespan gap to the {ref} (%)")
        ax.set_title(f"N x M = {group}")
        ax.grid(alpha=0.3)
    for ax in axes[len(groups) :]:
        ax.set_visible(False)
    h, lab = axes[0].get_legend_handles_labels()
    fig.legend(h, lab, loc="lower center", ncol=4, frameon=False, fontsize=8)
    fig.tight_layout(rect=(0, 1.0 / (4.2 * nrows + 1.0), 1, 1))
    return fig


def fig_quality_time(exp_dir: str | Path) -> Figure | None:
    """The quality-time figure (:func:`quality_time_figure`) of ``exp_dir/summary.csv``; None when missing."""
    path = Path(exp_dir) / "summary.csv"
    if not path.exists():
        return None
    with open(path, newline="", encoding="utf-8") as fh:
        return quality_time_figure(list(csv.DictReader(fh)))


def fig_generalisation_large(exp_dir: str | Path) -> Figure | None:
    """Whole episodes at the large sizes (``configs/experiment/generalisation_large.yaml``): per (N, M) cell
    one panel of mean makespan (95 % CI) against mean decision time per epoch (log), one point per method;
    None without a summary."""
    rows = _rows(Path(exp_dir) / "summary.csv")
    if not rows:
        return None
    cells = sorted({(int(r["n_uavs"]), int(r["n_tasks"]), float(r["complexity"])) for r in rows})
    fig = Figure(figsize=(6.4 * len(cells), 4.6), layout="constrained")
    axes = np.atleast_1d(fig.subplots(1, len(cells)))
    for ax, (n, m, c) in zip(axes, cells, strict=True):
        sel = [r for r in rows if (int(r["n_uavs"]), int(r["n_tasks"]), float(r["complexity"])) == (n, m, c)]
        names = sorted({str(r["method"]) for r in sel},
                       key=lambda x: (METHOD_ORDER.index(x) if x in METHOD_ORDER else 99, x))  # fmt: skip
        for name in names:
            (r,) = [r for r in sel if r["method"] == name]
            color, marker, _ = style(name)
            ax.errorbar(
                float(r["decision_time_mean"]) * 1e3, float(r["makespan_mean"]), yerr=float(r["makespan_ci"]),
                marker=marker, ms=7, capsize=3, color=color, ls="none", label=f"{name} (n = {r['n']})",
            )  # fmt: skip
        ax.set_xscale("log")
        ax.xaxis.set_minor_formatter(NullFormatter())
        ax.set_xlabel("mean decision time per epoch (ms, log)")
        ax.set_ylabel("episode makespan (s), mean ± 95 % CI")
        ax.set_title(f"N = {n}, M = {m}, $C_T$ = {c:.2f}: whole episodes")
        ax.grid(alpha=0.3)
        _side_legend(ax)
    return fig


FIGURES: dict[str, tuple[str, Callable[[Path], Figure | None]]] = {
    "reward_convergence": ("reward_convergence", fig_reward_convergence),
    "completion": ("completion", fig_completion),
    "completion_ablations": ("completion", lambda d: fig_completion_group(d, "ablations")),
    "completion_baselines": ("completion", lambda d: fig_completion_group(d, "baselines")),
    "decision_time": ("completion", fig_decision_time),
    "oracle_gap": ("completion", fig_oracle_gap),
    "prediction_accuracy": ("prediction_accuracy", fig_prediction_accuracy),
    "message_passing_rounds": ("rounds", fig_rounds),
    "task_graph_examples": ("task_graphs", fig_task_graphs),
    "task_graph_stats": ("task_graphs", fig_task_graph_stats),
    "generalisation": ("generalisation", fig_generalisation),
    "generalisation_large": ("generalisation_large", fig_generalisation_large),
    "sim3d_makespan": ("sim3d", fig_sim3d),
    "quality_time": ("quality_time", fig_quality_time),
}
"""Figure file name → (experiment directory, figure function)."""


UNMERGED = {"sim3d", "quality_time"}
"""Experiments whose summary is written by their own script (``scripts/sim3d.py``,
``scripts/bench_quality_time.py``), not merged from jobs."""


def save(fig: Figure, figures_dir: str | Path, name: str, dpi: int = 150) -> list[Path]:
    """Write ``<name>.png`` and ``<name>.pdf`` (no creation date in the PDF, so an unchanged figure is
    byte-identical when redrawn)."""
    d = Path(figures_dir)
    d.mkdir(parents=True, exist_ok=True)
    paths = [d / f"{name}.png", d / f"{name}.pdf"]
    fig.savefig(paths[0], dpi=dpi)
    fig.savefig(paths[1], dpi=dpi, metadata={"CreationDate": None})
    return paths


def plot_all(results_dir: str | Path, figures_dir: str | Path, merge: bool = True) -> list[Path]:
    """Merge each experiment under ``results_dir`` (unless ``merge=False``) and write every figure whose
    results exist into ``figures_dir``. Returns the files written."""
    results = Path(results_dir)
    if merge:
        for exp in {e for e, _ in FIGURES.values()} - UNMERGED:
            if (results / exp).is_dir():
                merge_experiment(results / exp)
    written = []
    for name, (exp, fn) in FIGURES.items():
        fig = fn(results / exp) if (results / exp).is_dir() else None
        if fig is not None:
            written += save(fig, figures_dir, name)
    return written


def ensure_merged(exp_dir: str | Path) -> None:
    """Merge an experiment's finished jobs when none of its summary files exists yet (used by notebooks)."""
    d = Path(exp_dir)
    merged = ("summary.csv", "curves.csv", "task_graphs.json", "prediction_summary.csv")
    if d.is_dir() and not any((d / f).exists() for f in merged):
        merge_experiment(d)
