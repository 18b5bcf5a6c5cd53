"""Task graphs drawn by the generator: layered DAG examples per complexity and their statistics."""

from __future__ import annotations

import os
from collections.abc import Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from dualgraph.evaluation import write_csv
from dualgraph.experiments.provenance import write_json
from dualgraph.physics.generator import random_dag


# ---------------------------------------------------------------------------------------------- task graphs
def dag_layers(n_tasks: int, edges: Iterable[Sequence[int]]) -> list[int]:
    """Layer of each task: the length of the longest predecessor chain ending at it (sources: 0)."""
    preds: dict[int, list[int]] = {m: [] for m in range(n_tasks)}
    for u, v in edges:
        preds[int(v)].append(int(u))
    layer: dict[int, int] = {}

    def depth(m: int) -> int:
        if m not in layer:
            layer[m] = 1 + max((depth(p) for p in preds[m]), default=-1)
        return layer[m]

    return [depth(m) for m in range(n_tasks)]


def task_graph_examples(complexities: Sequence[float], n_tasks: int, seed: int) -> list[dict[str, Any]]:
    """One DAG per complexity from :func:`dualgraph.physics.generator.random_dag` (Fig.
    figTaskGraphExamples)."""
    rng = np.random.default_rng(seed)
    out = []
    for c in complexities:
        edges = random_dag(n_tasks, float(c), rng)
        layers = dag_layers(n_tasks, edges)
        sources = sorted(set(range(n_tasks)) - {v for _, v in edges})
        out.append({"complexity": float(c), "n_tasks": n_tasks, "edges": [list(e) for e in edges],
                    "sources": sources, "layers": layers, "depth": max(layers) + 1})  # fmt: skip
    return out


def task_graph_stats(
    complexities: Sequence[float], n_tasks: Sequence[int], n_draws: int, seed: int
) -> list[dict[str, Any]]:
    """Mean edges, depth (tasks on the longest chain) and source fraction over ``n_draws`` DAGs per cell."""
    rng = np.random.default_rng(seed)
    out = []
    for m in n_tasks:
        for c in complexities:
            e, dep, src = [], [], []
            for _ in range(n_draws):
                edges = random_dag(m, float(c), rng)
                e.append(len(edges))
                dep.append(max(dag_layers(m, edges)) + 1)
                src.append(1.0 - len({v for _, v in edges}) / m)
            out.append({"n_tasks": m, "complexity": float(c), "n_draws": n_draws, "edges_mean": np.mean(e),
                        "depth_mean": np.mean(dep), "source_fraction_mean": np.mean(src)})  # fmt: skip
    return out


def write_task_graphs(
    out: str | os.PathLike,
    complexities: Sequence[float],
    n_tasks: int,
    stats_complexities: Sequence[float],
    stats_n_tasks: Sequence[int],
    n_draws: int,
    seed: int,
) -> None:
    """The ``task_graphs`` job: ``task_graphs.json`` (:func:`task_graph_examples`) and
    ``task_graph_stats.csv`` (:func:`task_graph_stats`) in the job directory ``out``."""
    out = Path(out)
    write_json(out / "task_graphs.json", task_graph_examples(list(complexities), n_tasks, seed))
    stats = task_graph_stats(list(stats_complexities), list(stats_n_tasks), n_draws, seed)
    write_csv(stats, str(out / "task_graph_stats.csv"))
