"""Evaluation of decision methods on fixed test seeds (docs/design.md#evaluation): episodes, metrics, 95 %
CI, CSV, and
the scenario files of the ``solve`` command.

- **Test seeds**: :data:`TEST_SEEDS` = ``10_000_000 + k``, ``k = 0..99`` (:func:`eval_seeds` for more);
  training uses seeds in ``[0, 10_000_000)`` (:data:`TRAIN_SEED_LIMIT`), so the two never overlap. The
  scenario of a seed is ``generate_scenario(np.random.default_rng(seed), n_uavs, n_tasks, complexity)``, the
  same for every method and for both modes.
- **Modes**: ``through_env=True`` (default) runs the episode in :class:`dualgraph.env.UAVTaskAllocationEnv`
  (``options={"scenario": ...}``), so the decision epochs and reconfiguration are the env's
  (``reconfigure`` True / False); ``through_env=False`` decides once at t = 0 and calls
  :func:`dualgraph.physics.timeline.simulate` (the same result as the env with ``reconfigure=False``).
- **Metrics** of one episode (:class:`EpisodeRecord`): ``n_success``, ``weighted_success``, ``makespan``,
  ``mean_completion`` (mean task finish time), ``comm_utilisation``, ``queue_length`` (mean over UAVs of
  ``Outcome.max_queue``), ``split_ratio`` (``Outcome.split_ratio``), ``reconfigurations`` (decisions after the
  first, the env's count), ``plan_changes`` (epochs after the first at which the decision for the pending
  tasks differed from the previous decision's), ``n_decisions``, ``infeasible_allocations``, ``objective``
  (``omega1 N_succ - omega2 T_total``), ``reward`` (episode return incl. connectivity penalties) and
  ``decision_time`` (mean wall-clock seconds per decision: the only non-deterministic field).
- **Communication resource utilisation**: for one allocation, the mean over transmitters (UAVs with a retained
  out-link) of ``sum_j p_ij / P_max,i`` (final powers after the residual distribution, the allocation of the
  pending tasks' loads as the env computes it); per episode, the mean over its decisions (0 without links).
- **Aggregation**: mean and a two-sided 95 % confidence interval ``mean ± t_{0.975, n-1} s / sqrt(n)`` (sample
  standard deviation, Student t from scipy.stats); the half width is NaN for n < 2.
"""

from __future__ import annotations

from dualgraph.evaluation.episodes import Episode, evaluate, play_episode, run_episode, utilisation
from dualgraph.evaluation.records import GROUP_BY, METRICS, EpisodeRecord, read_records, write_csv
from dualgraph.evaluation.seeds import (
    TEST_SEED_BASE,
    TEST_SEEDS,
    TRAIN_SEED_LIMIT,
    VALIDATION_SEED_BASE,
    eval_seeds,
    scenario_for_seed,
    validation_seeds,
)
from dualgraph.evaluation.solve import solve_files
from dualgraph.evaluation.stats import aggregate, ci, mean_ci, paired

__all__ = [
    "GROUP_BY",
    "METRICS",
    "TEST_SEEDS",
    "TEST_SEED_BASE",
    "TRAIN_SEED_LIMIT",
    "VALIDATION_SEED_BASE",
    "Episode",
    "EpisodeRecord",
    "aggregate",
    "ci",
    "eval_seeds",
    "evaluate",
    "mean_ci",
    "paired",
    "play_episode",
    "read_records",
    "run_episode",
    "scenario_for_seed",
    "solve_files",
    "utilisation",
    "validation_seeds",
    "write_csv",
]
