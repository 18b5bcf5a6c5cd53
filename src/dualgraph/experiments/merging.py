"""Merging the finished jobs of an experiment into its summary files (docs/design.md#evaluation).

:func:`merge_experiment` reads ``results/<experiment>/<job>/`` (see :mod:`dualgraph.experiments`) and writes
``episodes.csv`` (all jobs, with ``job``, ``variant``, ``train_seed``, ``tags``), ``summary.csv`` (mean and
95 % CI over episodes, i.e. test scenarios x training seeds, by :func:`dualgraph.evaluation.aggregate`),
``table.md``, ``curves.csv`` / ``curve_summary.csv`` (CI over training seeds), ``prediction.csv`` /
``prediction_summary.csv`` and ``oracle_gap.csv`` (paired by scenario). :func:`read_rows` reads any of them.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
from collections.abc import Iterable, Mapping, Sequence
from pathlib import Path
from typing import Any

from dualgraph.evaluation import GROUP_BY, aggregate, mean_ci, read_records, write_csv
from dualgraph.experiments import CURVE_METRICS, METADATA, accuracy_summary


def read_rows(path: str | os.PathLike) -> list[dict[str, Any]]:
    """CSV rows as dicts, numbers converted (``int`` / ``float``; empty → NaN; ``True``/``False`` kept)."""

    def conv(v: str) -> Any:
        if v == "":
            return math.nan
        for t in (int, float):
            try:
                return t(v)
            except ValueError:
                pass
        return v

    with open(path, newline="", encoding="utf-8") as fh:
        return [{k: conv(v) for k, v in row.items()} for row in csv.DictReader(fh)]


def finished_jobs(exp_dir: str | os.PathLike) -> list[tuple[Path, dict[str, Any]]]:
    """``(job_dir, metadata)`` of each finished job of an experiment, by name."""
    d = Path(exp_dir)
    jobs = sorted(p.parent for p in d.glob(f"*/{METADATA}"))
    return [(j, json.loads((j / METADATA).read_text())) for j in jobs]


def _tagged(rows: Iterable[Mapping[str, Any]], meta: Mapping[str, Any]) -> list[dict[str, Any]]:
    extra = {"job": meta["job"], "variant": meta["variant"], "train_seed": meta["seed"],
             "tags": ";".join(meta.get("tags", []))}  # fmt: skip
    return [{**r, **extra} for r in rows]


def curve_summary(rows: Iterable[Mapping[str, Any]], confidence: float = 0.95) -> list[dict[str, Any]]:
    """Mean and CI over training seeds of :data:`CURVE_METRICS` per (variant, label, stage, step)."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        groups.setdefault((r["variant"], r["label"], r["tags"], r["stage"], r["step"]), []).append(r)
    out = []
    for (variant, label, tags, stage, step), rs in groups.items():
        row: dict[str, Any] = {"variant": variant, "label": label, "tags": tags, "stage": stage, "step": step}
        row["n"] = len(rs)
        for m in CURVE_METRICS:
            vals = [float(r[m]) for r in rs if math.isfinite(float(r[m]))]
            mean, half = mean_ci(vals, confidence)
            row.update({f"{m}_mean": mean, f"{m}_ci": half, f"{m}_lo": mean - half, f"{m}_hi": mean + half})
        out.append(row)
    return out


def oracle_gap(
    episodes: Iterable[Mapping[str, Any]],
    reference: str = "Oracle",
    confidence: float = 0.95,
    pooled: bool = False,
) -> list[dict[str, Any]]:
    """Paired gap to ``reference`` per (method, n_uavs, n_tasks, complexity), on the scenarios both ran:
    relative makespan gap ``(T - T_ref) / T_ref`` and completed-task difference ``N_succ - N_succ,ref``.
    ``pooled``: one row per method over all its paired episodes (cell columns empty)."""
    eps = list(episodes)
    ref = {
        (e["seed"], e["n_uavs"], e["n_tasks"], e["complexity"]): e for e in eps if e["method"] == reference
    }
    groups: dict[tuple, list[tuple[float, float]]] = {}
    for e in eps:
        r = ref.get((e["seed"], e["n_uavs"], e["n_tasks"], e["complexity"]))
        if r is None or e["method"] == reference:
            continue
        gap = (float(e["makespan"]) - float(r["makespan"])) / max(float(r["makespan"]), 1e-9)
        key = (
            (e["method"], "", "", "") if pooled else (e["method"], e["n_uavs"], e["n_tasks"], e["complexity"])
        )
        groups.setdefault(key, []).append((gap, float(e["n_success"]) - float(r["n_success"])))
    out = []
    for (method, n, m, c), vals in groups.items():
        g_mean, g_ci = mean_ci([v[0] for v in vals], confidence)
        s_mean, s_ci = mean_ci([v[1] for v in vals], confidence)
        out.append({"method": method, "n_uavs": n, "n_tasks": m, "complexity": c, "n": len(vals),
                    "makespan_gap_mean": g_mean, "makespan_gap_ci": g_ci,
                    "success_diff_mean": s_mean, "success_diff_ci": s_ci})  # fmt: skip
    return out


def markdown_table(
    rows: Sequence[Mapping[str, Any]], metrics: Mapping[str, tuple[str, float]], key: str = "method"
) -> str:
    """A Markdown table ``key × metrics`` of ``mean ± ci`` (``metrics``: column → (header, scale))."""
    head = f"| {key} | " + " | ".join(h for h, _ in metrics.values()) + " |"
    lines = [head, "|" + "---|" * (len(metrics) + 1)]
    for r in rows:
        cells = [f"{s * r[f'{m}_mean']:.3g} ± {s * r[f'{m}_ci']:.2g}" for m, (_, s) in metrics.items()]
        lines.append(f"| {r[key]} | " + " | ".join(cells) + " |")
    return "\n".join(lines) + "\n"


TABLE_METRICS = {
    "makespan": ("makespan (s)", 1.0),
    "n_success": ("completed tasks", 1.0),
    "mean_completion": ("mean completion (s)", 1.0),
    "comm_utilisation": ("comm. utilisation", 1.0),
    "queue_length": ("max queue", 1.0),
    "split_ratio": ("split ratio", 1.0),
    "plan_changes": ("plan changes", 1.0),
    "decision_time": ("decision time (ms)", 1e3),
}
GAP_METRICS = {
    "makespan_gap": ("makespan gap to the oracle (%)", 100.0),
    "success_diff": ("completed − oracle", 1.0),
}


def merge_experiment(exp_dir: str | os.PathLike) -> dict[str, Path]:
    """Merge the finished jobs of one experiment into its summary files (see the module docstring).

    Returns:
        ``{name: path}`` of the files written.
    """
    d = Path(exp_dir)
    jobs = finished_jobs(d)
    written: dict[str, Path] = {}

    def out(name: str, rows: list[dict[str, Any]]) -> None:
        if rows:
            write_csv(rows, str(d / name))
            written[name] = d / name

    episodes, curves, preds = [], [], []
    model = {}  # variant -> (rounds, encoder) of learned variants (the x axis of the rounds figure)
    trained: dict[str, set] = {}  # variant -> its training seeds (learned variants)
    for job, meta in jobs:
        if meta.get("model_key"):
            trained.setdefault(meta["variant"], set()).add(meta["seed"])
            m = meta.get("variant_config", {}).get("model", {})
            model[meta["variant"]] = (m.get("rounds", ""), m.get("encoder", ""))
        if (job / "episodes.csv").exists():
            recs = [dataclasses.asdict(r) for r in read_records(str(job / "episodes.csv"))]
            episodes += _tagged(recs, meta)
        if (job / "curve.csv").exists():
            rounds = meta.get("variant_config", {}).get("model", {}).get("rounds", "")
            rows = ({**r, "label": meta["label"], "rounds": rounds} for r in read_rows(job / "curve.csv"))
            curves += _tagged(rows, meta)
        if (job / "prediction.csv").exists():
            preds += _tagged(read_rows(job / "prediction.csv"), meta)
        for name in ("task_graphs.json", "task_graph_stats.csv"):
            if (job / name).exists():
                (d / name).write_bytes((job / name).read_bytes())
                written[name] = d / name
    out("episodes.csv", episodes)
    if episodes:
        tags = {e["variant"]: e["tags"] for e in episodes}
        summary = aggregate(episodes, by=("variant", *GROUP_BY))
        for r in summary:
            r["tags"] = tags[r["variant"]]
            r["rounds"], r["encoder"] = model.get(r["variant"], ("", ""))
            r["n_train_seeds"] = len(trained.get(r["variant"], ()))
        out("summary.csv", summary)
        table = markdown_table(
            aggregate(episodes, by=("method",), metrics=tuple(TABLE_METRICS)), TABLE_METRICS
        )
        gap = oracle_gap(episodes, pooled=True)
        if gap:
            table += "\nPaired with the oracle on the same scenarios (M <= 6):\n\n" + markdown_table(
                gap, GAP_METRICS
            )
        (d / "table.md").write_text(table)
        written["table.md"] = d / "table.md"
        out("oracle_gap.csv", oracle_gap(episodes))
    out("curves.csv", curves)
    out("curve_summary.csv", curve_summary(curves))
    out("prediction.csv", preds)
    acc = accuracy_summary(preds)
    for r in acc:
        r["rounds"], r["encoder"] = model.get(r["variant"], ("", ""))
    out("prediction_summary.csv", acc)
    return written
