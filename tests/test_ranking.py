"""The one ranking of decisions held to the end (:func:`dualgraph.physics.objective.rank_key`)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from dualgraph.physics.objective import best_index, objective, rank_key


def _out(n_success: int, makespan: float) -> SimpleNamespace:
    return SimpleNamespace(n_success=n_success, makespan=makespan)


def test_rank_key_orders_by_objective_then_makespan():
    better_objective = _out(3, 20.0)  # 3 - 1.0 = 2.0
    worse_objective = _out(2, 10.0)  # 2 - 0.5 = 1.5
    assert rank_key(better_objective) < rank_key(worse_objective)
    # equal objectives (w_time = 0): the shorter makespan ranks first
    a, b = _out(2, 10.0), _out(2, 12.0)
    assert rank_key(a, 1.0, 0.0) < rank_key(b, 1.0, 0.0)
    assert rank_key(a) == (-objective(a), 10.0)


def test_best_index_takes_the_first_of_equal_keys():
    keys = [(0.5, 3.0), (-1.0, 4.0), (-1.0, 2.0), (-1.0, 2.0)]
    assert best_index(keys) == 2
    assert best_index(iter([(1.0, 1.0)])) == 0
    with pytest.raises(ValueError, match="keys"):
        best_index([])


def test_oracle_decision_is_the_best_ranked_assignment():
    """The oracle's pick is :func:`best_index` over every assignment's :func:`rank_key`, recomputed here by
    simulating each assignment of the rule with :func:`~dualgraph.physics.timeline.simulate`."""
    import itertools

    from dualgraph import generate_scenario
    from dualgraph.baselines.oracle import STRONG_RULE, Oracle, assignment_values
    from dualgraph.physics.timeline import simulate

    sc = generate_scenario(np.random.default_rng(3), n_uavs=3, n_tasks=3, complexity=0.5)
    assigns = list(itertools.product(range(sc.n_uavs), repeat=sc.n_tasks))
    keys = [rank_key(simulate(sc, STRONG_RULE.build(sc, a))) for a in assigns]
    best = list(assigns[best_index(keys)])
    assert list(Oracle(rule=STRONG_RULE).decide(sc).assign) == best
    assert assignment_values(sc)[0] == best


def test_rank_key_uses_both_weights_and_best_index_refuses_no_keys():
    out = _out(3, 10.0)
    assert rank_key(out, 2.0, 0.5) == (-(2.0 * 3 - 0.5 * 10.0), 10.0)  # -omega_1 n + omega_2 T, T
    assert rank_key(out, 1.0, 0.2) == (-objective(out, 1.0, 0.2), 10.0) != rank_key(out, 1.0)
    with pytest.raises(ValueError, match=r"^keys: need at least one key to rank$"):
        best_index([])
    assert best_index(iter([(0.0, 1.0)])) == 0
