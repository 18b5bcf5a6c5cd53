"""Predictor accuracy: per decision epoch, the policy's predicted makespan against the makespan of holding
the decision to the end (see :mod:`dualgraph.experiments`)."""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence
from typing import Any

from dualgraph.evaluation import mean_ci


# ---------------------------------------------------------------------------------------------- prediction
def prediction_rows(
    policy: Any,
    label: str,
    seeds: Iterable[int],
    n_uavs: Sequence[int],
    n_tasks: Sequence[int],
    complexity: Sequence[float],
    reconfigure: bool = True,
    mode: str = "greedy",
    k: int = 4,
    torch_seed: int = 0,
    allocator: str = "kkt",
) -> list[dict[str, Any]]:
    """Predicted vs realised ``T_total`` at every decision epoch of the test scenarios.

    The policy acts through :class:`~dualgraph.env.UAVTaskAllocationEnv` with ``predictor_labels=True`` (as
    in training); ``t_true`` is the env's ``label_makespan`` for the decision executed at that epoch.

    Returns:
        Rows ``method, seed, n_uavs, n_tasks, complexity, epoch, time, t_pred, t_true, rel_error``.
    """
    import torch

    from dualgraph.env import UAVTaskAllocationEnv
    from dualgraph.evaluation import scenario_for_seed

    gen = torch.Generator().manual_seed(int(torch_seed))
    seeds = list(seeds)
    rows = []
    for n in n_uavs:
        for m in n_tasks:
            env = UAVTaskAllocationEnv(
                n_uavs=n, n_tasks=m, reconfigure=reconfigure, allocator=allocator, predictor_labels=True
            )
            for c in complexity:
                for s in seeds:
                    obs, _ = env.reset(seed=s, options={"scenario": scenario_for_seed(s, n, m, c)})
                    done, epoch = False, 0
                    while not done:
                        now = float(env.unwrapped.timeline.now)
                        act, info = policy.act(obs, mode=mode, k=k, generator=gen)
                        obs, _, done, _, step_info = env.step(act.to_env()[0])
                        t_pred, t_true = float(info["t_pred"][0]), float(step_info["label_makespan"])
                        err = abs(t_pred - t_true) / t_true if t_true > 0 else math.nan
                        rows.append(
                            {"method": label, "seed": int(s), "n_uavs": n, "n_tasks": m, "complexity": c,
                             "epoch": epoch, "time": now, "t_pred": t_pred, "t_true": t_true,
                             "rel_error": err}
                        )  # fmt: skip
                        epoch += 1
    return rows


def accuracy_summary(rows: Iterable[Mapping[str, Any]], confidence: float = 0.95) -> list[dict[str, Any]]:
    """Accuracy ``1 - mean relative error`` per (variant, method, n_uavs, n_tasks, complexity), over all
    epochs (``epochs = "all"``) and over the t = 0 decision only (``"first"``), with its 95 % CI."""
    by = ("variant", "method", "n_uavs", "n_tasks", "complexity")
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        key = tuple(r.get(k, "") for k in by)
        groups.setdefault(key + ("all",), []).append(r)
        if int(r["epoch"]) == 0:
            groups.setdefault(key + ("first",), []).append(r)
    out = []
    for key, rs in groups.items():
        acc = [1.0 - float(r["rel_error"]) for r in rs if math.isfinite(float(r["rel_error"]))]
        mean, half = mean_ci(acc, confidence)
        out.append(
            dict(zip(by + ("epochs",), key, strict=True))
            | {"n": len(acc), "accuracy_mean": mean, "accuracy_ci": half,
               "accuracy_lo": mean - half, "accuracy_hi": mean + half}
        )  # fmt: skip
    return out
