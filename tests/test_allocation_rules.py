"""Pinned rules of the ``kkt`` allocator (docs/design.md#allocation): its fast paths converge, and the budget
binds.

Each test states one rule with numbers and fails if that rule is changed in
``dualgraph.physics.allocation`` (the mutants of the mutation run, ``make mutation``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dualgraph.physics import allocation as al
from dualgraph.physics.allocation import allocate
from dualgraph.physics.allocation import arrays as ala
from dualgraph.physics.allocation import kkt as alk
from dualgraph.physics.channel import LN2, pmin_derivative
from dualgraph.physics.decision import Decision, mean_split_decision
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.generator import generate_scenario
from dualgraph.physics.scenario import TaskCol

EPS = np.finfo(float).eps
N0, R_MIN = 0.018, 0.1


def _links(seed: int) -> tuple[np.ndarray, float]:
    """2-6 out-links of one transmitter: gains 1e-3..1e4, a budget 0.01..40 MHz (``u`` up to ~100)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    g = np.exp(rng.uniform(np.log(1e-3), np.log(1e4), n))
    return g, float(np.exp(rng.uniform(np.log(0.01), np.log(40.0))))


def _scalar(g: np.ndarray, budget: float, r_min: float = R_MIN) -> list[float] | None:
    c = N0 / g
    return alk.kkt_scalar(np.log(c).tolist(), np.sqrt(c).tolist(), budget, LN2 * r_min)


def _joint(g: np.ndarray, budget: float) -> np.ndarray | None:
    sg = alk.Segments(np.zeros(len(g), dtype=int), np.array([budget]), np.array([1.0]))
    return alk.kkt_joint(g, sg, N0, R_MIN)


def _nested(g: np.ndarray, budget: float, monkeypatch) -> np.ndarray:
    monkeypatch.setattr(alk, "kkt_joint", lambda *a: None)  # the safeguarded nested search
    sg = alk.Segments(np.zeros(len(g), dtype=int), np.array([budget]), np.array([1.0]))
    b, messages = alk.kkt_bandwidth(g, sg, N0, R_MIN)
    assert messages == []
    return b


# ---------------------------------------------------------------- the fast paths converge


def test_kkt_scalar_hand_worked_closed_form():
    """For ``R_min << b`` the optimum is ``b_j = B sqrt(c_j) / sum_k sqrt(c_k)`` (``c = N0 / g_bar``).
    c = (1, 4), B = 30 MHz: roots (1, 2) -> b = (10, 20) MHz (R_min = 1e-6 Mbit/s: to ~1e-7 relative).
    Two equal links split any budget in half: B = 7 -> (3.5, 3.5)."""
    b = alk.kkt_scalar([0.0, math.log(4.0)], [1.0, 2.0], 30.0, LN2 * 1e-6)
    assert b is not None and b == pytest.approx([10.0, 20.0], rel=1e-6)
    b = alk.kkt_scalar([math.log(0.5)] * 2, [math.sqrt(0.5)] * 2, 7.0, LN2 * R_MIN)
    assert b == pytest.approx([3.5, 3.5], rel=1e-15)


@pytest.mark.parametrize("seed", range(40))
def test_kkt_scalar_converges_to_the_stationary_point(seed):
    """The plain-float Newton iteration (eq. eqPowerLowerBound under the budget) converges on every
    transmitter of this range (it returns ``None`` only when 40 steps do not get there) to the point of equal
    marginal power ``pmin'(b_j) = -mu`` on all links, with ``sum_j b_j = B``."""
    g, budget = _links(seed)
    b = _scalar(g, budget)
    assert b is not None
    slope = pmin_derivative(np.asarray(b), g, N0, R_MIN)
    np.testing.assert_allclose(slope, slope[0], rtol=1e-9)
    assert sum(b) == pytest.approx(budget, rel=1e-14)


def test_allocate_stays_on_the_plain_float_path_for_ordinary_instances(monkeypatch):
    """Up to ``_SMALL_LINKS`` directed links ``allocate(method="kkt")`` is solved in plain floats; the numpy
    path is only a fallback for non-convergence or unusual input. On 30 generator scenarios (N = 3..8 UAVs,
    every candidate link retained, the mean split) it must never be taken: a silent fallback gives the same
    rates, only slower, so only this test sees it."""

    def no_fallback(*args, **kwargs):
        raise AssertionError("allocate fell back to the numpy path")

    monkeypatch.setattr(al, "allocate_arrays", no_fallback)
    for seed in range(30):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(3, 9))
        sc = generate_scenario(rng, n, 6, 0.5)
        dec = mean_split_decision(sc, rng.integers(0, n, 6), sc.candidate_pairs)
        assert 2 * len(dec.topology) <= ala._SMALL_LINKS
        a = allocate(sc, dec)
        assert a.method == "kkt" and a.feasible_by_uav and all(r > 0 for r in a.rates.values())


# ---------------------------------------------------------------- the bandwidth budget binds, to rounding


@pytest.mark.parametrize("path", ["scalar", "joint", "nested"])
def test_bandwidth_budget_is_met_to_rounding(path, monkeypatch):
    """``pmin`` is decreasing, so the optimum spends the whole budget: ``sum_j b_j = B``. Every path ends by
    rescaling its Newton iterate to the budget, so the exact sum of the returned floats (``math.fsum``) is B
    up to the rounding of that rescale, ``(n + 2) eps / 2`` relative for n links (n = 2..6: at most 4 eps).
    The Newton iterate alone meets the budget only to its stopping tolerance (up to ~15 eps here)."""
    for seed in range(60):
        g, budget = _links(seed)
        if path == "scalar":
            b = _scalar(g, budget)
        elif path == "joint":
            b = _joint(g, budget)
        else:
            b = _nested(g, budget, monkeypatch)
        assert b is not None
        bound = (len(g) + 2) * EPS / 2 * budget
        assert abs(math.fsum(b) - budget) <= bound, (seed, (math.fsum(b) - budget) / (EPS * budget))


# ---------------------------------------------------------------- records


def test_allocation_json_form():
    """``Allocation.to_dict``: rates as the §9 list sorted by ``(i, j)``, per-UAV maps with string keys in
    UAV order, ``feasible`` = every transmitter feasible."""
    a = al.Allocation(
        rates={(1, 0): 2.0, (0, 1): 3.0},
        bandwidth={(1, 0): 10.0, (0, 1): 20.0},
        power={(1, 0): 0.5, (0, 1): 0.25},
        min_power={1: 0.5, 0: 0.25},
        feasible_by_uav={1: False, 0: True},
        method="kkt",
        messages=("UAV 1: infeasible",),
        iterations=3,
    )
    assert a.to_dict() == {
        "rates": [{"i": 0, "j": 1, "rate": 3.0}, {"i": 1, "j": 0, "rate": 2.0}],
        "min_power": {"0": 0.25, "1": 0.5},
        "feasible": False,
        "feasible_by_uav": {"0": True, "1": False},
        "method": "kkt",
        "messages": ["UAV 1: infeasible"],
        "iterations": 3,
    }
    assert list(a.to_dict()["min_power"]) == ["0", "1"] and list(a.to_dict()["feasible_by_uav"]) == ["0", "1"]


def test_split_matrix_adds_repeated_entries():
    """``Decision.split_matrix``: ``X[m, j]`` is the sum of task m's entries for UAV j (as the allocator's
    ``np.add.at`` path sums them): ((0, 0.25), (1, 0.5), (0, 0.25)) -> X[0] = (0.5, 0.5, 0)."""
    from dualgraph.physics.decision import Decision

    dec = Decision(assign=(0, 2), topology=((0, 1),), split=(((0, 0.25), (1, 0.5), (0, 0.25)), ((2, 1.0),)))
    assert dec.split_matrix(3).tolist() == [[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]]
    assert al._split_matrix(dec, 3).tolist() == [[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]]


_OK = ((0, 1.0),)


@pytest.mark.parametrize(
    "assign, topology, split, field, reason",
    [((0, 1), (), (_OK, _OK), "decision", "needs 3 assign entries and split rows, got 2 / 2"),
     ((0, 1, 2), (), (_OK, _OK), "decision", "needs 3 assign entries and split rows, got 3 / 2"),
     ((0, 1, -1), (), (_OK,) * 3, "decision.assign[2]", "must be >= 0, got -1"),
     ((0, 1, 4), (), (_OK,) * 3, "decision.assign[2]", "must be < 4, got 4"),
     ((0, 1, 2), ((0, 1, 2),), (_OK,) * 3, "decision.topology[0]", "must be a pair (i, j), got (0, 1, 2)"),
     ((0, 1, 2), ((0, 1), 1), (_OK,) * 3, "decision.topology[1]", "must be a pair (i, j), got 1"),
     ((0, 1, 2), ((-1, 1),), (_OK,) * 3, "decision.topology[0][0]", "must be >= 0, got -1"),
     ((0, 1, 2), ((4, 1),), (_OK,) * 3, "decision.topology[0][0]", "must be < 4, got 4"),
     ((0, 1, 2), ((0, -1),), (_OK,) * 3, "decision.topology[0][1]", "must be >= 0, got -1"),
     ((0, 1, 2), ((0, 4),), (_OK,) * 3, "decision.topology[0][1]", "must be < 4, got 4"),
     ((0, 1, 2), (), (_OK, _OK, 5), "decision.split[2]", "must be a sequence of (j, x) pairs, got 5"),
     ((0, 1, 2), (), (_OK, _OK, ((1,),)), "decision.split[2]", "must hold (j, x) pairs, got (1,)"),
     ((0, 1, 2), (), (_OK, _OK, (7,)), "decision.split[2]", "must hold (j, x) pairs, got 7"),
     ((0, 1, 2), (), (_OK, _OK, ((4, 1.0),)), "decision.split[2].4", "must be < 4, got 4"),
     ((0, 1, 2), (), (_OK, _OK, ((-1, 1.0),)), "decision.split[2].-1", "must be >= 0, got -1"),
     ((0, 1, 2), (), (_OK, _OK, ((2, "a"),)), "decision.split[2].2", "must be a number, got 'a'"),
     ((0, 1, 2), (), (_OK, _OK, ((2, math.nan),)), "decision.split[2].2", "must be finite, got nan")],
)  # fmt: skip
def test_allocate_names_a_bad_decision_entry(assign, topology, split, field, reason):
    """allocate's own input check (the numpy path's; a decision need not be validated first): the entry
    and the reason, exactly."""
    sc = generate_scenario(np.random.default_rng(0), 4, 3, 0.5)
    with pytest.raises(ValidationError) as e:
        allocate(sc, Decision(assign, topology, split))
    assert (e.value.field, e.value.reason) == (field, reason)


def test_link_loads_of_a_decision_without_split_entries_are_zero():
    """eq. eqLinkDataAmount with empty split rows (nothing computed anywhere): no data on any pair."""
    from dualgraph.physics.allocation import link_loads

    sc = generate_scenario(np.random.default_rng(0), 4, 3, 0.5)
    assert not link_loads(sc, Decision((0, 1, 2), sc.candidate_pairs, ((), (), ()))).any()
    split = (((1, 0.25), (0, 0.75)), ((2, 1.0),), ((0, 0.5),))
    d = link_loads(sc, Decision((0, 1, 1), sc.candidate_pairs, split))
    data = sc.task_array[:, TaskCol.DATA]
    want = np.zeros((4, 4))
    want[0, 1], want[1, 2], want[1, 0] = 0.25 * data[0], data[1], 0.5 * data[2]
    assert np.allclose(d, want, rtol=1e-12)


def _stress(seed: int) -> tuple[np.ndarray, alk.Segments]:
    """1-4 transmitters with 1-6 out-links each: gains 1e-3..1e4, budgets 0.01..40 MHz (``u`` up to ~100)."""
    rng = np.random.default_rng(seed)
    n_tx = int(rng.integers(1, 5))
    seg = np.repeat(np.arange(n_tx), rng.integers(1, 7, n_tx))
    g = np.exp(rng.uniform(np.log(1e-3), np.log(1e4), len(seg)))
    return g, alk.Segments(seg, np.exp(rng.uniform(np.log(0.01), np.log(40.0), n_tx)), np.ones(n_tx))


def test_kkt_iterations_converge_in_few_steps(monkeypatch):
    """Newton converges quadratically from the documented starts: on 300 stress instances the joint
    iteration needs at most 12 evaluations of ``stationarity`` (measured: 11) and the safeguarded nested
    search at most 45 (measured: 40); in the usual regime ``R_min << b`` (``u`` < 0.01 on every link) the
    joint one needs at most 3 (its docstring: 2-3). A start or step that is off still converges, but slowly:
    this is what tells it apart. Both give the same optimum (1e-12)."""
    calls, depth, orig = [0], [0], alk.stationarity

    def counted(ell):
        calls[0] += depth[0] == 0  # top-level calls: stationarity recurses on its small entries
        depth[0] += 1
        try:
            return orig(ell)
        finally:
            depth[0] -= 1

    monkeypatch.setattr(alk, "stationarity", counted)
    joint = alk.kkt_joint
    worst = {"joint": 0, "nested": 0}
    for seed in range(300):
        g, sg = _stress(seed)
        calls[0] = 0
        b = joint(g, sg, N0, R_MIN)
        assert b is not None
        worst["joint"] = max(worst["joint"], calls[0])
        calls[0] = 0
        full, messages = alk.kkt_bandwidth(g, sg, N0, R_MIN)  # the joint iteration, not the nested search
        assert messages == [] and calls[0] <= 12 and np.array_equal(full, b)
        with monkeypatch.context() as mp:
            mp.setattr(alk, "kkt_joint", lambda *a: None)
            calls[0] = 0
            nested, messages = alk.kkt_bandwidth(g, sg, N0, R_MIN)
        worst["nested"] = max(worst["nested"], calls[0])
        assert messages == [] and np.allclose(nested, b, rtol=1e-12, atol=0)
    assert worst["joint"] <= 12 and worst["nested"] <= 45, worst
    for seed in range(50):  # R_min << b: wide budgets, strong links
        rng = np.random.default_rng(seed)
        g = np.exp(rng.uniform(np.log(10.0), np.log(1e4), 4))
        sg = alk.Segments(np.zeros(4, dtype=int), np.array([20.0]), np.ones(1))
        calls[0] = 0
        assert joint(g, sg, N0, 1e-4) is not None and calls[0] <= 3, calls[0]
