"""Seeds (docs/design.md#evaluation): test seeds ``10_000_000 + k``, validation seeds ``9_000_000 + k``,
training seeds
below ``10_000_000``; the scenario of a seed."""

from __future__ import annotations

import numpy as np

from dualgraph.physics.generator import generate_scenario
from dualgraph.physics.scenario import Scenario

TRAIN_SEED_LIMIT = 10_000_000


TEST_SEED_BASE = 10_000_000


def eval_seeds(n: int = 100, start: int = 0) -> tuple[int, ...]:
    """``n`` test seeds ``10_000_000 + k``, ``k = start .. start + n - 1`` (disjoint from training seeds)."""
    return tuple(TEST_SEED_BASE + k for k in range(start, start + n))


TEST_SEEDS = eval_seeds(100)


VALIDATION_SEED_BASE = 9_000_000  # model selection during training; never used for reported results


def validation_seeds(n: int = 20) -> tuple[int, ...]:
    """``n`` validation seeds ``9_000_000 + k``: disjoint from the test seeds; their scenarios are built by
    :func:`scenario_for_seed`, not drawn from a training env's stream."""
    return tuple(VALIDATION_SEED_BASE + k for k in range(n))


def scenario_for_seed(seed: int, n_uavs: int = 5, n_tasks: int = 6, complexity: float = 0.5) -> Scenario:
    """The test scenario of ``seed`` (the generator's draw order fixes it)."""
    return generate_scenario(np.random.default_rng(seed), n_uavs, n_tasks, complexity)
