"""Figures of the paper's Sec. IV-A from ``results/`` (the merged files of :mod:`dualgraph.experiments`).

Every ``fig_*`` function takes an experiment directory and returns a :class:`matplotlib.figure.Figure`, or
None when its results are missing; figures are built without pyplot (rendered by Agg on save, shown by
``display`` in a notebook). :func:`plot_all` merges every experiment and writes each figure as PNG and PDF.
Bands are 95 % confidence intervals over episodes (test scenarios x training seeds); paired differences are
per test scenario, each side averaged over its training seeds first (:func:`dualgraph.evaluation.paired`).
Training curves have no band: a thick median over training seeds and one thin line per seed. Method labels
come from the results (a new label is drawn too, after those of :data:`METHOD_ORDER`).
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from dualgraph.evaluation import mean_ci, paired
from dualgraph.experiments.merging import merge_experiment
from dualgraph.experiments.plot_style import (
    LABELS,
    METHOD_ORDER,
    ROUND_COLORS,
    _ax_legend,
    _close,
    _color,
    _legend,
    _panel,
    _rows,
    band,
    series,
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
    fig = Figure(figsize=(11, 4.6), layout="constrained")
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
        ax.set_title(f"{title} (moving average of {window} updates)")
        ax.grid(alpha=0.3)
        _ax_legend(ax, fontsize=8)
    key = [
        Line2D([], [], color="0.2", lw=2.0, label="thick: median over the training seeds"),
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
        ax.errorbar(xs + dx, m, yerr=(m - lo, hi - m), fmt="o-", ms=3, lw=0.9, elinewidth=1.0, capsize=1.5,
                    color=_color(name), label=name)  # fmt: skip


def fig_completion(exp_dir: str | Path, ref: str = "HEFT") -> Figure | None:
    """Fig. figCompletionPerformance: makespan and completed tasks vs M (C = 0.5) and vs C (M = 6), every
    method; below, when the episodes and ``ref`` are there, the paired differences to ``ref`` (mean ± 95 %
    CI over the cell's test scenarios) of the methods within :data:`STRONG_WITHIN` of it."""
    d = Path(exp_dir)
    rows = _rows(d / "summary.csv")
    if not rows:
        return None
    episodes = _rows(d / "episodes.csv") or []
    has_ref = any(r["method"] == ref for r in episodes)
    fig = Figure(figsize=(14, 9.0 if has_ref else 4.4), layout="constrained")
    subs = fig.subfigures(2, 1, height_ratios=(1.0, 1.0)) if has_ref else [fig]
    top = subs[0].subplots(1, 4)
    c_ref, m_ref = reference_cell(rows)
    vs_m = lambda r: _close(r["complexity"], c_ref) and r["n_uavs"] == 5  # noqa: E731
    vs_c = lambda r: r["n_tasks"] == m_ref and r["n_uavs"] == 5  # noqa: E731
    cm, mm = f"($C_T$ = {c_ref:.2f})", f"(M = {m_ref})"
    _panel(top[0], rows, "n_tasks", "makespan", vs_m, f"(a) makespan vs M {cm}", order=METHOD_ORDER)
    _panel(top[1], rows, "n_tasks", "n_success", vs_m, f"(b) completed vs M {cm}", order=METHOD_ORDER)
    _panel(top[2], rows, "complexity", "makespan", vs_c, f"(c) makespan vs $C_T$ {mm}", order=METHOD_ORDER)
    _panel(top[3], rows, "complexity", "n_success", vs_c, f"(d) completed vs $C_T$ {mm}", order=METHOD_ORDER)
    if has_ref:
        every = "every method: mean ± 95 % CI over episodes (test scenarios × training seeds)"
        subs[0].suptitle(every, fontsize=10)
        kept, out = split_by_gap(episodes, ref)
        diff = paired_rows(episodes, ref, kept, ("makespan", "n_success"))
        bottom = subs[1].subplots(1, 4)
        for ax, x, metric, where, title, width in (
            (bottom[0], "n_tasks", "makespan", vs_m, f"(e) makespan − {ref}'s vs M {cm}", 0.6),
            (bottom[1], "n_tasks", "n_success", vs_m, f"(f) completed − {ref}'s vs M {cm}", 0.6),
            (bottom[2], "complexity", "makespan", vs_c, f"(g) makespan − {ref}'s vs $C_T$ {mm}", 0.04),
            (bottom[3], "complexity", "n_success", vs_c, f"(h) completed − {ref}'s vs $C_T$ {mm}", 0.04),
        ):
            _dodged(ax, diff, x, f"d_{metric}", where, kept, width)
            ax.axhline(0.0, color=_color(ref), lw=1.2, ls="--")
            ax.set_title(title, fontsize=10)
            ax.set_xlabel(LABELS[x])
            ax.set_ylabel(f"{'Makespan' if metric == 'makespan' else 'Completed'} − {ref}'s, paired"
                          + (" (s)" if metric == "makespan" else ""))  # fmt: skip
            ax.grid(alpha=0.3)
        note = f"zoom: paired differences to {ref} (dashed) per test scenario, mean ± 95 % CI"
        if out:
            note += f"; left out (makespan > {STRONG_WITHIN:.0%} above {ref}'s overall): {', '.join(out)}"
        subs[1].suptitle(note, fontsize=10)
    fig.get_layout_engine().set(rect=(0, 0.05 if has_ref else 0.08, 1, 0.95 if has_ref else 0.92))
    _legend(fig, top[0])
    return fig


def reference_cell(rows: Sequence[Mapping[str, Any]]) -> tuple[float, int]:
    """``(C, M)`` of the "vs M" and "vs C" slices at N = 5: C = 0.5 when evaluated (else the smallest C),
    M = the largest M evaluated."""
    cs = sorted({float(r["complexity"]) for r in rows if r["n_uavs"] == 5}) or [0.5]
    c_ref = 0.5 if any(_close(c, 0.5) for c in cs) else cs[0]
    return c_ref, max([int(r["n_tasks"]) for r in rows if r["n_uavs"] == 5] or [6])


def fig_decision_time(exp_dir: str | Path) -> Figure | None:
    """Decision time per method vs M (log scale) at N = 5 and the reference complexity."""
    rows = _rows(Path(exp_dir) / "summary.csv")
    if not rows:
        return None
    fig = Figure(figsize=(6, 4.2), layout="constrained")
    ax = fig.subplots()
    c_ref, _ = reference_cell(rows)
    where = lambda r: _close(r["complexity"], c_ref) and r["n_uavs"] == 5  # noqa: E731
    _panel(ax, rows, "n_tasks", "decision_time", where, f"decision time (N = 5, $C_T$ = {c_ref:.2f})", 1e3,
           METHOD_ORDER)  # fmt: skip
    ax.set_yscale("log")
    _ax_legend(ax, fontsize=7, ncol=2)
    return fig


def fig_oracle_gap(exp_dir: str | Path, within: float = STRONG_WITHIN) -> Figure | None:
    """Paired gap to the oracle (M <= 6, C = 0.5): relative makespan gap and completed-task difference, for
    the methods whose mean gap over these cells is at most ``within`` (the others, e.g. Random and No Split,
    would set the scale; they are named in the title as left out)."""
    rows = _rows(Path(exp_dir) / "oracle_gap.csv")
    if not rows:
        return None
    fig = Figure(figsize=(10, 4.6), layout="constrained")
    axes = fig.subplots(1, 2)
    c_ref, _ = reference_cell(rows)
    sel = [r for r in rows if _close(r["complexity"], c_ref)]
    labels = {str(r["method"]) for r in sel}
    names = [n for n in METHOD_ORDER if n in labels] + sorted(labels - set(METHOD_ORDER))
    mean_gap = {n: float(np.mean([r["makespan_gap_mean"] for r in sel if r["method"] == n])) for n in names}
    kept = [n for n in names if mean_gap[n] <= within]
    out = [n for n in names if n not in kept]
    for ax, key, scale, ylabel in (
        (axes[0], "makespan_gap", 100.0, "Makespan gap to the oracle (%)"),
        (axes[1], "success_diff", 1.0, "Completed tasks minus the oracle's"),
    ):
        for i, name in enumerate(kept):
            pts = sorted((r["n_tasks"], r[f"{key}_mean"], r[f"{key}_ci"]) for r in sel if r["method"] == name)
            xs, m, h = (np.array(c, dtype=float) for c in zip(*pts, strict=True))
            band(ax, xs, m * scale, (m - h) * scale, (m + h) * scale, name, _color(name, i))
        ax.axhline(0.0, color="k", lw=0.8)
        ax.set_xlabel(LABELS["n_tasks"])
        ax.set_ylabel(ylabel)
        ax.grid(alpha=0.3)
    title = f"paired with the oracle per test scenario, mean ± 95 % CI ($C_T$ = {c_ref:.2f})"
    if out:
        title += f"\nleft out (mean gap > {within:.0%}): " + ", ".join(
            f"{n} ({100 * mean_gap[n]:.0f} %)" for n in out
        )
    fig.suptitle(title, fontsize=9)
    _ax_legend(axes[0], fontsize=7, ncol=2)
    return fig


def fig_prediction_accuracy(exp_dir: str | Path) -> Figure | None:
    """Fig. figPredictionAccuracyComplexity: accuracy vs complexity (all decision epochs)."""
    rows = _rows(Path(exp_dir) / "prediction_summary.csv")
    if not rows:
        return None
    fig = Figure(figsize=(6, 4.2), layout="constrained")
    ax = fig.subplots()
    where = lambda r: r["epochs"] == "all"  # noqa: E731
    _panel(
        ax,
        rows,
        "complexity",
        "accuracy",
        where,
        "completion-time prediction (M = 6)",
        order=("Proposed", "GNN", "MLP"),
    )
    _ax_legend(ax, fontsize=8)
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
        for rows_, style, label in (
            (paper, "k--s", "mean over $C_T$"),
            (other, "r-^", "default recipe, mean over $C_T$"),
        ):
            cells: dict[float, list[float]] = {}  # the mean over complexities (cells have equal sizes)
            for r in rows_:
                cells.setdefault(float(r["rounds"]), []).append(float(r[f"{metric}_mean"]))
            if cells:
                xs = sorted(cells)
                ax.plot(xs, [np.mean(cells[x]) for x in xs], style, ms=5, lw=1.5, label=label)
        ax.set_xticks(range(1, 7))
    _ax_legend(axes[0], fontsize=8)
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
    _ax_legend(axes[0], fontsize=8)
    return fig


def fig_generalisation(exp_dir: str | Path) -> Figure | None:
    """Size generalisation (trained on N = 5, M <= 6): vs M at N = 5 and vs N at M = 6 (C = 0.5)."""
    rows = _rows(Path(exp_dir) / "summary.csv")
    if not rows:
        return None
    fig = Figure(figsize=(14, 4.4), layout="constrained")
    axes = fig.subplots(1, 4)
    m_ref = min(int(r["n_tasks"]) for r in rows)
    vs_m = lambda r: r["n_uavs"] == 5  # noqa: E731
    vs_n = lambda r: r["n_tasks"] == m_ref  # noqa: E731
    _panel(axes[0], rows, "n_tasks", "makespan", vs_m, "(a) makespan vs M (N = 5)", order=METHOD_ORDER)
    _panel(axes[1], rows, "n_tasks", "n_success", vs_m, "(b) completed vs M (N = 5)", order=METHOD_ORDER)
    _panel(axes[2], rows, "n_uavs", "makespan", vs_n, f"(c) makespan vs N (M = {m_ref})", order=METHOD_ORDER)
    _panel(
        axes[3], rows, "n_tasks", "decision_time", vs_m, "(d) decision time vs M (N = 5)", 1e3, METHOD_ORDER
    )
    axes[3].set_yscale("log")
    for ax in axes[:2]:
        ax.axvspan(0, 6, color="0.9", zorder=0)  # the training range
    fig.get_layout_engine().set(rect=(0, 0.08, 1, 0.92))
    _legend(fig, axes[0])
    return fig


FIGURES: dict[str, tuple[str, Callable[[Path], Figure | None]]] = {
    "reward_convergence": ("reward_convergence", fig_reward_convergence),
    "completion": ("completion", fig_completion),
    "decision_time": ("completion", fig_decision_time),
    "oracle_gap": ("completion", fig_oracle_gap),
    "prediction_accuracy": ("prediction_accuracy", fig_prediction_accuracy),
    "message_passing_rounds": ("rounds", fig_rounds),
    "task_graph_examples": ("task_graphs", fig_task_graphs),
    "task_graph_stats": ("task_graphs", fig_task_graph_stats),
    "generalisation": ("generalisation", fig_generalisation),
}
"""Figure file name → (experiment directory, figure function)."""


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
        for exp in {e for e, _ in FIGURES.values()}:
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
