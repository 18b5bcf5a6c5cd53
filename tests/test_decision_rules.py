"""The decision's rules (physics.decision), pinned with hand-worked cases: the §9 parser's normal forms and
its exact errors, the array constructor, validation's messages, and the rule-built decisions (local, mean
split, the allocator's pending-load view).

The scenario: ``generate_scenario(default_rng(0), 4, 3, 0.5)``, whose candidate links are (0, 1), (0, 3),
(1, 2), (1, 3), (2, 3) — (0, 2) is not one (checked below)."""

from __future__ import annotations

import numpy as np
import pytest
from conftest import error_of

from dualgraph import generate_scenario
from dualgraph.physics.decision import (
    Decision,
    local_decision,
    mean_split_decision,
    pending_loads,
)

PAIRS = ((0, 1), (0, 3), (1, 2), (1, 3), (2, 3))


@pytest.fixture(scope="module")
def sc():
    s = generate_scenario(np.random.default_rng(0), 4, 3, 0.5)
    assert s.candidate_pairs == PAIRS
    return s


def _doc(**kw):
    d = {
        "assign": [0, 1, 3],
        "topology": [[0, 1], [3, 1]],
        "split": [{"0": 1.0}, {"1": 0.5, "0": 0.5}, {"3": 1}],
    }
    d.update(kw)
    return d


# ---------------------------------------------------------------------------------------------- parsing
def test_from_dict_normal_form_sorts_pairs_and_rows_and_round_trips(sc):
    dec = Decision.from_dict(_doc(), sc)
    assert dec.assign == (0, 1, 3) and dec.topology == ((0, 1), (1, 3))  # [3, 1] -> (1, 3)
    assert dec.split == (((0, 1.0),), ((0, 0.5), (1, 0.5)), ((3, 1.0),))  # rows sorted by UAV
    split = [{"0": 1.0}, {"0": 0.5, "1": 0.5}, {"3": 1.0}]
    assert dec.to_dict() == {"assign": [0, 1, 3], "topology": [[0, 1], [1, 3]], "split": split}
    assert Decision.from_dict(dec.to_dict(), sc) == dec
    assert Decision.from_dict(_doc(split=[{0: 1.0}, {1: 1.0}, {3: 1.0}])).split[2] == ((3, 1.0),)  # int keys


def test_from_dict_without_scenario_keeps_a_self_pair_for_validate_to_name(sc):
    dec = Decision.from_dict(_doc(topology=[[2, 2]]))
    assert dec.topology == ((2, 2),)
    assert error_of(dec.validate, sc) == ("topology[0]", "self-link of UAV 2")


@pytest.mark.parametrize(
    "doc, field, reason",
    [([1], "decision", "must be an object, got list"),
     ({"assign": [], "topology": [], "split": [], "x": 1}, "decision.x",
      "unknown key (allowed: assign, topology, split)"),
     ({"assign": [], "split": []}, "decision.topology", "is required"),
     (_doc(assign=(0, "1", 2)), "assign[1]", "must be an integer, got '1'"),
     (_doc(assign=[0, -1, 2]), "assign[1]", "must be >= 0, got -1"),
     (_doc(assign=5), "assign", "must be a list, got int"),
     (_doc(topology={"a": 1}), "topology", "must be a list, got dict"),
     (_doc(topology=[[0, 1], [1]]), "topology[1]", "must be a pair [i, j], got [1]"),
     (_doc(topology=[[0, 1], 3]), "topology[1]", "must be a pair [i, j], got 3"),
     (_doc(topology=[[0.5, 1]]), "topology[0][0]", "must be an integer, got 0.5"),
     (_doc(topology=[[0, -2]]), "topology[0][1]", "must be >= 0, got -2"),
     (_doc(topology=[[-1, 0]]), "topology[0][0]", "must be >= 0, got -1"),
     (_doc(split="x"), "split", "must be a list, got str"),
     (_doc(split=[{"0": 1.0}, [1]]), "split[1]", "must be an object {uav: fraction}, got [1]"),
     (_doc(split=[{"00": 1.0}]), "split[0]", "key '00' is not a UAV index (0, 1, 2, ...)"),
     (_doc(split=[{"+1": 1.0}]), "split[0]", "key '+1' is not a UAV index (0, 1, 2, ...)"),
     (_doc(split=[{True: 1.0}]), "split[0]", "key True is not a UAV index (0, 1, 2, ...)"),
     (_doc(split=[{-1: 1.0}]), "split[0]", "key -1 is not a UAV index (0, 1, 2, ...)"),
     (_doc(split=[{"0": -0.5}]), "split[0].0", "must be >= 0, got -0.5"),
     (_doc(split=[{"0": 1.0}, {"1": "a"}]), "split[1].1", "must be a number, got 'a'")],
)  # fmt: skip
def test_from_dict_errors_name_the_field_and_reason(doc, field, reason):
    assert error_of(Decision.from_dict, doc) == (field, reason)


def test_from_dict_with_a_scenario_names_root_fields_without_a_prefix(sc):
    assert error_of(Decision.from_dict, [1], sc) == ("<root>", "must be an object, got list")
    assert error_of(Decision.from_dict, {"assign": [], "split": []}, sc) == ("topology", "is required")
    assert error_of(Decision.from_dict, _doc(assign=[0, 1]), sc) == (
        "assign", "must have one entry per task (3), got 2"
    )  # fmt: skip


# ---------------------------------------------------------------------------------------------- arrays
def test_from_arrays_keeps_upper_pairs_and_positive_fractions_only():
    adj = np.array([[1, 1, 0], [1, 0, 1], [0, 1, 1]])  # diagonal entries are no links
    x = np.array([[0.25, 0.75, 0.0], [-0.5, 1.5, 0.0], [0.0, 0.0, 1.0]])
    dec = Decision.from_arrays(np.array([0, 1, 2]), adj, x)
    assert dec.topology == ((0, 1), (1, 2))
    assert dec.split == (((0, 0.25), (1, 0.75)), ((1, 1.5),), ((2, 1.0),))
    assert all(type(i) is int for i in dec.assign) and all(type(j) is int for r in dec.split for j, _ in r)
    assert dec.adjacency(3).tolist() == [[False, True, False], [True, False, True], [False, True, False]]


def test_split_matrix_adds_repeated_entries():
    dec = Decision((0,), (), (((0, 0.25), (1, 0.5), (0, 0.25)),))
    assert dec.split_matrix(3).tolist() == [[0.5, 0.5, 0.0]]


# ---------------------------------------------------------------------------------------------- validate
@pytest.mark.parametrize(
    "dec, field, reason",
    [(Decision((0, 1, 4), (), ()), "assign[2]", "must be < 4, got 4"),
     (Decision((0, 1, 2), ((0, 4),), ()), "topology[0][1]", "must be < 4, got 4"),
     (Decision((0, 1, 2), ((0, 2),), ()), "topology[0]", "(0, 2) is not a candidate link"),
     (Decision((0, 1, 2), ((0, 1), (0, 1)), ()), "topology[1]", "duplicate link (0, 1)"),
     (Decision((0, 1, 2), ((0, 1),), (((0, 1.0),),)), "split", "must have one row per task (3), got 1"),
     (Decision((0, 1, 2), ((0, 1),), (((0, 1.0),), ((7, 1.0),), ((2, 1.0),))), "split[1].7",
      "must be < 4, got 7"),
     (Decision((0, 1, 2), ((0, 1),), (((0, 1.0),), ((1, -0.0), (0, 1.0)), ((1, 1.0),))), "split[2].1",
      "UAV 1 is not in C_(i,m) of sensing UAV 2 under the topology"),
     (Decision((0, 1, 2), ((0, 1),), (((0, 0.5),), ((1, 1.0),), ((2, 1.0),))), "split[0]",
      "fractions must sum to 1, got 0.5"),
     (Decision((0, 1, 2), ((0, 1),), (((0, 1.0),), ((1, 1.0),), ((2, 1.0 + 2e-6),))), "split[2]",
      "fractions must sum to 1, got 1.000002"),
     # every index is checked from below too (UAV indices are in [0, N)), each under its own field name
     (Decision((0, -1, 2), (), ()), "assign[1]", "must be >= 0, got -1"),
     (Decision((0, 1, 2), ((-1, 1),), ()), "topology[0][0]", "must be >= 0, got -1"),
     (Decision((0, 1, 2), ((4, 1),), ()), "topology[0][0]", "must be < 4, got 4"),
     (Decision((0, 1, 2), ((0, -1),), ()), "topology[0][1]", "must be >= 0, got -1"),
     (Decision((0, 1, 2), ((0, 1),), (((0, 1.0),), ((-1, 1.0),), ((2, 1.0),))), "split[1].-1",
      "must be >= 0, got -1"),
     (Decision((0, 1, 2), ((0, 1),), (((0, 1.0),), ((1, -0.5), (0, 1.5)), ((2, 1.0),))), "split[1].1",
      "must be >= 0, got -0.5")],
)  # fmt: skip
def test_validate_names_the_field_and_reason(sc, dec, field, reason):
    assert error_of(dec.validate, sc) == (field, reason)


def test_validate_accepts_zero_weight_off_the_computing_set_and_sums_within_tolerance(sc):
    Decision((0, 1, 2), ((0, 1),), (((0, 1.0), (2, 0.0)), ((1, 1.0),), ((2, 1.0 - 9e-7),))).validate(sc)
    Decision((0, 1, 2), ((1, 2),), (((0, 1.0),), ((1, 0.5), (2, 0.5)), ((1, 0.5), (2, 0.5)))).validate(sc)
    # UAV 0 is a valid index at every place: as a link's second end (a link in either order) and in a split
    Decision((1, 0, 2), ((1, 0),), (((1, 0.5), (0, 0.5)), ((0, 1.0),), ((2, 1.0),))).validate(sc)


def test_adjacency_is_the_symmetric_boolean_matrix_of_the_retained_links():
    """Decision.adjacency: ``A[i, j] = A[j, i] = True`` for each retained link, False elsewhere, dtype bool
    (the retained-link indicator a_ij of the paper)."""
    a = Decision((0, 0), ((0, 2), (1, 2)), ()).adjacency(3)
    assert a.dtype == np.bool_
    assert a.tolist() == [[False, False, True], [False, False, True], [True, True, False]]


# ---------------------------------------------------------------------------------------------- rules
def test_local_decision_computes_at_the_sensing_uav(sc):
    dec = local_decision(sc, np.array([2, 0, 2]))
    assert dec == Decision((2, 0, 2), PAIRS, (((2, 1.0),), ((0, 1.0),), ((2, 1.0),)))
    assert local_decision(sc, [1, 1, 1], topology=[(0, 1)]).topology == ((0, 1),)
    dec.validate(sc)


def test_mean_split_is_uniform_over_the_sensing_uav_and_its_retained_neighbours(sc):
    dec = mean_split_decision(
        sc, [0, 1, 2]
    )  # all candidate links: N_0 = {1, 3}, N_1 = {0, 2, 3}, N_2 = {1, 3}
    third, quarter = 1.0 / 3.0, 0.25
    assert dec.topology == PAIRS
    assert dec.split == (
        ((0, third), (1, third), (3, third)),
        ((0, quarter), (1, quarter), (2, quarter), (3, quarter)),
        ((1, third), (2, third), (3, third)),
    )
    dec.validate(sc)
    sub = mean_split_decision(sc, [2, 0, 3], topology=[(1, 2)])
    assert sub.split == (((1, 0.5), (2, 0.5)), ((0, 1.0),), ((3, 1.0),)) and sub.topology == ((1, 2),)


def test_pending_loads_gives_started_tasks_a_local_row(sc):
    dec = mean_split_decision(sc, [0, 1, 2])
    view = pending_loads(dec, [1])
    assert view.split == (((0, 1.0),), dec.split[1], ((2, 1.0),))
    assert view.assign == dec.assign and view.topology == dec.topology
    view.validate(sc)
    assert pending_loads(dec, [2, 0, 1]) is dec  # every task pending: the decision itself
