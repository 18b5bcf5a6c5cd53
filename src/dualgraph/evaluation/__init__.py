"""Evaluation of decision methods on fixed test seeds (DESIGN.md §8): episodes, metrics, CI, CSV."""

from __future__ import annotations

from dualgraph.evaluation.episodes import (
    GROUP_BY,
    METRICS,
    TEST_SEED_BASE,
    TEST_SEEDS,
    TRAIN_SEED_LIMIT,
    VALIDATION_SEED_BASE,
    EpisodeRecord,
    aggregate,
    eval_seeds,
    evaluate,
    mean_ci,
    read_records,
    run_episode,
    scenario_for_seed,
    solve_files,
    utilisation,
    validation_seeds,
    write_csv,
)

__all__ = [
    "EpisodeRecord",
    "GROUP_BY",
    "METRICS",
    "TEST_SEEDS",
    "TEST_SEED_BASE",
    "TRAIN_SEED_LIMIT",
    "VALIDATION_SEED_BASE",
    "aggregate",
    "eval_seeds",
    "evaluate",
    "mean_ci",
    "read_records",
    "run_episode",
    "scenario_for_seed",
    "solve_files",
    "utilisation",
    "validation_seeds",
    "write_csv",
]
