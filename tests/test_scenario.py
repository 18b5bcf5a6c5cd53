from __future__ import annotations

import copy
import math

import networkx as nx
import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from dualgraph import Decision, Scenario, ValidationError, generate_scenario
from dualgraph.physics.channel import equivalent_gain, los_probability, path_gain, pmin, rate
from dualgraph.physics.generator import candidate_pairs, n_dag_edges, random_dag

# ---------------------------------------------------------------- generator


@settings(max_examples=200, deadline=None)
@given(m=st.integers(1, 50), c=st.floats(0.0, 1.0), seed=st.integers(0, 2**32 - 1))
def test_dag_exact_edge_count_and_acyclic(m, c, seed):
    edges = random_dag(m, c, np.random.default_rng(seed))
    expected = math.floor(c * m * (m - 1) / 2 + 0.5 + 1e-9)
    assert len(edges) == expected
    assert len(set(edges)) == len(edges)
    g = nx.DiGraph()
    g.add_nodes_from(range(m))
    g.add_edges_from(edges)
    assert nx.is_directed_acyclic_graph(g)
    if m == 1:
        assert edges == ()


def test_dag_edge_count_examples():
    """round(C M (M-1)/2), half up: M=6 has 15 pairs; C=0.5 -> 7.5 -> 8; C=0.05 -> 0.75 -> 1; C=1 -> 15."""
    assert n_dag_edges(6, 0.5) == 8
    assert n_dag_edges(6, 0.05) == 1
    assert n_dag_edges(6, 1.0) == 15
    assert n_dag_edges(1, 1.0) == 0
    assert n_dag_edges(36, 0.95) == 599  # 0.95 * 630 = 598.5 (598.4999... in floats) rounds up
    with pytest.raises(ValueError, match="complexity"):
        n_dag_edges(3, 1.5)


@settings(max_examples=100, deadline=None)
@given(n=st.integers(1, 12), seed=st.integers(0, 2**32 - 1))
def test_candidate_graph_connected(n, seed):
    pos = np.random.default_rng(seed).uniform(0, 300, size=(n, 2))  # a large area forces repairs
    pairs = candidate_pairs(pos)
    lap = np.zeros((n, n))
    for i, j in pairs:
        lap[i, j] = lap[j, i] = -1
    lap[np.diag_indices(n)] = -lap.sum(1)
    if n > 1:
        assert np.linalg.eigvalsh(lap)[1] > 1e-9  # lambda_2 > 0
    d = np.linalg.norm(pos[:, None] - pos[None], axis=-1)
    for i in range(n):
        for j in range(i + 1, n):
            if d[i, j] <= 60:
                assert (i, j) in pairs


def test_generator_seeded_and_in_ranges():
    a = generate_scenario(np.random.default_rng(3), 5, 6, 0.4)
    b = generate_scenario(np.random.default_rng(3), 5, 6, 0.4)
    c = generate_scenario(np.random.default_rng(4), 5, 6, 0.4)
    assert a == b and a != c
    for u in a.uavs:
        assert (
            7 <= u.v_max <= 14 and 6 <= u.cpu_freq <= 14 and 18 <= u.b_max <= 42 and 0.65 <= u.p_max <= 1.65
        )
        assert u.sense_rate == 8.0 and u.vel == (0.0, 0.0)
    for t in a.tasks:
        assert (
            5 <= t.data <= 16
            and 3 <= t.cycles_per_bit <= 10
            and 24 <= t.deadline <= 58
            and 2 <= t.radius <= 6
        )
    assert a.params.N0 == 0.018 and a.params.R_min == 0.10


def test_channel_hand_worked():
    """d = 50 m: g = 1e4 / 50^2 = 4; rho = exp(-50/150) = 0.716531; g_bar = 2.866125.
    d = 0.5 m is clamped to 1 m: g = 1e4. With b = 1 MHz, R_min = 1 Mbit/s, N0 = 1, g_bar = 1:
    pmin = (2^1 - 1) * 1 * 1 / 1 = 1 W, and the rate at p = 1 W is 1 * log2(1 + 1) = 1 Mbit/s."""
    assert path_gain(50.0) == pytest.approx(4.0)
    assert path_gain(0.5) == pytest.approx(1e4)
    assert los_probability(50.0) == pytest.approx(0.7165313106)
    assert equivalent_gain(4.0, 0.7165313106) == pytest.approx(2.8661252424)
    assert pmin(1.0, 1.0, 1.0, 1.0) == pytest.approx(1.0)
    assert rate(1.0, 1.0, 1.0, 1.0) == pytest.approx(1.0)


def test_generated_links_match_channel_model(scenario56):
    for lk in scenario56.links:
        d = math.dist(scenario56.uavs[lk.i].pos, scenario56.uavs[lk.j].pos)
        assert lk.gain == pytest.approx(1e4 / max(d, 1.0) ** 2)
        assert lk.los == pytest.approx(math.exp(-d / 150))


# ---------------------------------------------------------------- JSON round trip and validation


def test_json_round_trip(scenario56):
    d = scenario56.to_dict()
    assert Scenario.from_dict(d) == scenario56
    assert Scenario.from_dict(copy.deepcopy(d)).to_dict() == d


def _mutate(d, path, value):
    d = copy.deepcopy(d)
    cur = d
    for k in path[:-1]:
        cur = cur[k]
    if value is _DELETE:
        del cur[path[-1]]
    else:
        cur[path[-1]] = value
    return d


_DELETE = object()

SCENARIO_ERRORS = [
    (("version",), 2, "version"),
    (("uavs",), [], "uavs"),
    (("uavs",), "x", "uavs"),
    (("uavs", 0, "pos"), [1.0], "uavs[0].pos"),
    (("uavs", 0, "pos"), [1.0, float("nan")], "uavs[0].pos[1]"),
    (("uavs", 1, "vel"), _DELETE, "uavs[1].vel"),
    (("uavs", 2, "p_max"), -1.0, "uavs[2].p_max"),
    (("uavs", 2, "b_max"), 0.0, "uavs[2].b_max"),
    (("uavs", 2, "cpu_freq"), "fast", "uavs[2].cpu_freq"),
    (("uavs", 2, "kappa"), float("inf"), "uavs[2].kappa"),
    (("uavs", 2, "v_max"), True, "uavs[2].v_max"),
    (("uavs", 2, "a_max"), -4, "uavs[2].a_max"),
    (("uavs", 2, "sense_rate"), 0, "uavs[2].sense_rate"),
    (("tasks",), [], "tasks"),
    (("tasks", 1, "data"), -3.0, "tasks[1].data"),
    (("tasks", 1, "radius"), -1.0, "tasks[1].radius"),
    (("tasks", 1, "cycles_per_bit"), 0.0, "tasks[1].cycles_per_bit"),
    (("tasks", 1, "weight"), -1.0, "tasks[1].weight"),
    (("tasks", 1, "deadline"), 0.0, "tasks[1].deadline"),
    (("tasks", 1, "center"), _DELETE, "tasks[1].center"),
    (("deps",), [[0, 9]], "deps[0][1]"),
    (("deps",), [[0, 0]], "deps[0]"),
    (("deps",), [[0, 1], [0, 1]], "deps[1]"),
    (("deps",), [[0, 1], [1, 2], [2, 0]], "deps"),
    (("deps",), [[0]], "deps[0]"),
    (("deps",), [[0.5, 1]], "deps[0][0]"),
    (("links", 0, "i"), 99, "links[0].i"),
    (("links", 0, "j"), -1, "links[0].j"),
    (("links", 0, "gain"), 0.0, "links[0].gain"),
    (("links", 0, "los"), 1.5, "links[0].los"),
    (("links", 0, "los"), _DELETE, "links[0].los"),
    (("params", "N0"), 0.0, "params.N0"),
    (("params", "R_min"), -0.1, "params.R_min"),
    (("params",), _DELETE, "params"),
]


@pytest.mark.parametrize(("path", "value", "field"), SCENARIO_ERRORS)
def test_scenario_validation_names_field(scenario56, path, value, field):
    d = scenario56.to_dict()
    d["deps"] = [[0, 1]]
    with pytest.raises(ValidationError) as e:
        Scenario.from_dict(_mutate(d, path, value))
    assert e.value.field == field
    assert str(e.value).startswith(f"{field}: ")


def test_error_message_format(scenario56):
    d = _mutate(scenario56.to_dict(), ("tasks", 1, "data"), -3.0)
    with pytest.raises(ValueError, match=r"^tasks\[1\]\.data: must be > 0, got -3\.0$"):
        Scenario.from_dict(d)


def test_cycle_is_named(scenario56):
    d = scenario56.to_dict()
    d["deps"] = [[0, 1], [1, 2], [2, 0]]
    with pytest.raises(ValidationError, match=r"cycle 0 -> 1 -> 2 -> 0"):
        Scenario.from_dict(d)


def test_duplicate_link_rejected(scenario56):
    d = scenario56.to_dict()
    lk = d["links"][0]
    d["links"].append({"i": lk["j"], "j": lk["i"], "gain": 1.0, "los": 0.5})
    with pytest.raises(ValidationError, match="duplicate link"):
        Scenario.from_dict(d)


# ---------------------------------------------------------------- decision validation


def _decision(sc):
    pairs = sc.candidate_pairs
    return {
        "assign": [0] * sc.n_tasks,
        "topology": [list(p) for p in pairs],
        "split": [{"0": 1.0} for _ in range(sc.n_tasks)],
    }


def _non_candidate(sc):
    for i in range(sc.n_uavs):
        for j in range(i + 1, sc.n_uavs):
            if not sc.candidate_adj[i, j]:
                return [i, j]
    return None


DECISION_ERRORS = [
    (lambda d, sc: d.update(assign=[0] * (sc.n_tasks - 1)), "assign"),
    (lambda d, sc: d["assign"].__setitem__(2, 99), "assign[2]"),
    (lambda d, sc: d["assign"].__setitem__(2, -1), "assign[2]"),
    (lambda d, sc: d["assign"].__setitem__(2, 1.5), "assign[2]"),
    (lambda d, sc: d["topology"].append([1, 1]), "topology[{n}]"),
    (lambda d, sc: d["topology"].append(list(d["topology"][0])), "topology[{n}]"),
    (lambda d, sc: d["topology"].append([0, 99]), "topology[{n}][1]"),
    (lambda d, sc: d["topology"].append([0]), "topology[{n}]"),
    (lambda d, sc: d.update(split=d["split"][:-1]), "split"),
    (lambda d, sc: d["split"].__setitem__(1, {"0": 0.5}), "split[1]"),
    (lambda d, sc: d["split"].__setitem__(1, {"0": 1.5, "1": -0.5}), "split[1].1"),
    (lambda d, sc: d["split"].__setitem__(1, {"x": 1.0}), "split[1]"),
    (lambda d, sc: d["split"].__setitem__(1, {"0": float("nan")}), "split[1].0"),
    (lambda d, sc: d["split"].__setitem__(1, [1.0]), "split[1]"),
    (lambda d, sc: d.pop("assign"), "assign"),
]


@pytest.mark.parametrize(("mutate", "field"), DECISION_ERRORS)
def test_decision_validation_names_field(scenario56, mutate, field):
    d = _decision(scenario56)
    n_topo = len(d["topology"])
    mutate(d, scenario56)
    with pytest.raises(ValidationError) as e:
        Decision.from_dict(d, scenario56)
    assert e.value.field == field.format(n=n_topo)


def test_decision_non_candidate_link_and_split_outside_c(scenario56):
    d = _decision(scenario56)
    bad = _non_candidate(scenario56)
    assert bad is not None
    d2 = copy.deepcopy(d)
    d2["topology"].append(bad)
    with pytest.raises(ValidationError, match="not a candidate link"):
        Decision.from_dict(d2, scenario56)
    # UAV 0 senses; a split to a UAV that is not its retained neighbour is rejected
    d3 = copy.deepcopy(d)
    d3["topology"] = []
    d3["split"][0] = {"0": 0.5, "1": 0.5}
    with pytest.raises(ValidationError, match=r"split\[0\]\.1: UAV 1 is not in C_\(i,m\)"):
        Decision.from_dict(d3, scenario56)
    # a zero weight outside C is harmless
    d3["split"][0] = {"0": 1.0, "1": 0.0}
    Decision.from_dict(d3, scenario56)


def test_decision_round_trip(scenario56):
    d = _decision(scenario56)
    dec = Decision.from_dict(d, scenario56)
    assert Decision.from_dict(dec.to_dict(), scenario56) == dec
    x = dec.split_matrix(scenario56.n_uavs)
    assert x.shape == (scenario56.n_tasks, scenario56.n_uavs) and np.allclose(x.sum(1), 1)


def test_load_scenario_reads_a_scenario_or_a_case_file_and_names_the_path(tmp_path):
    """load_scenario: a §9 file, or a case file holding one under "scenario" (and only the case keys); every
    error names the file, then the field."""
    import json

    from dualgraph.physics.scenario import load_scenario

    sc = generate_scenario(np.random.default_rng(2), 3, 2, 0.5)
    doc = sc.to_dict()
    plain, case, extra, listed, mixed = (tmp_path / f"{k}.json" for k in ("p", "c", "e", "l", "m"))
    plain.write_text(json.dumps(doc))
    case.write_text(json.dumps({"scenario": doc, "decision": None, "rates": None}))
    extra.write_text(json.dumps({"scenario": doc, "notes": 1}))
    listed.write_text("[1]")
    mixed.write_text(json.dumps({**doc, "scenario": doc}))  # a scenario with a stray key is not a case file
    assert load_scenario(plain).to_dict() == doc and load_scenario(case).to_dict() == doc

    def error(path):
        with pytest.raises(ValidationError) as e:
            load_scenario(path)
        return e.value.field, e.value.reason

    assert error(extra) == (f"{extra}: notes", "unknown key (allowed: scenario, decision, rates)")
    assert error(listed) == (str(listed), "must be an object, got list")
    field, reason = error(mixed)
    assert field == f"{mixed}: scenario" and reason.startswith("unknown key (allowed: version, uavs")


_OUT = "must be in [-1e+06, 1e+06], got"  # the coordinate bound


def _set(path, value):
    def edit(d):
        node = d
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return edit


@pytest.mark.parametrize(
    "edit, field, reason",
    [(_set(["links"], 5), "links", "must be a list, got int"),
     (_set(["links", 0, "i"], -1), "links[0].i", "must be >= 0, got -1"),
     (_set(["links", 0, "j"], 3), "links[0].j", "must be < 3, got 3"),
     (_set(["links", 0, "j"], 0), "links[0]", "self-link of UAV 0"),
     (lambda d: d["links"].append({**d["links"][0], "i": 1, "j": 0}), "links[3]", "duplicate link (0, 1)"),
     (_set(["tasks", 0, "center"], [1e12, 0]), "tasks[0].center[0]", f"{_OUT} 1000000000000.0"),
     (_set(["uavs", 0, "pos"], [0, -1e12]), "uavs[0].pos[1]", f"{_OUT} -1000000000000.0"),
     (_set(["uavs", 0, "vel"], [1e12, 0]), "uavs[0].vel[0]", f"{_OUT} 1000000000000.0"),
     (_set(["uavs", 0, "vel"], [0]), "uavs[0].vel", "must be a list of 2 numbers, got [0]"),
     (_set(["deps"], 5), "deps", "must be a list, got int"),
     (_set(["deps"], [[0]]), "deps[0]", "must be a pair [p, m], got [0]"),
     (_set(["deps"], [[-1, 1]]), "deps[0][0]", "must be >= 0, got -1"),
     (_set(["deps"], [[3, 1]]), "deps[0][0]", "must be < 3, got 3"),
     (_set(["deps"], [[0, -1]]), "deps[0][1]", "must be >= 0, got -1"),
     (_set(["deps"], [[1, 1]]), "deps[0]", "self-dependency of task 1"),
     (_set(["deps"], [[0, 1], [0, 1]]), "deps[1]", "duplicate dependency [0, 1]"),
     (_set(["deps"], [[0, 1], [1, 2], [2, 1]]), "deps", "must be acyclic; cycle 1 -> 2 -> 1"),
     (_set(["uavs"], []), "uavs", "must hold at least one UAV"),
     (_set(["tasks"], []), "tasks", "must hold at least one task"),
     (_set(["tasks"], 3), "tasks", "must be a list, got int"),
     (_set(["x"], 3), "x", "unknown key (allowed: version, uavs, tasks, deps, links, params)")],
)  # fmt: skip
def test_scenario_errors_name_the_field_and_reason(edit, field, reason):
    """The §9 parser's refusals, exactly (a 3-UAV, 3-task scenario with links (0, 1), (0, 2), (1, 2))."""
    doc = generate_scenario(np.random.default_rng(0), 3, 3, 0.5).to_dict()
    assert [(lk["i"], lk["j"]) for lk in doc["links"]] == [(0, 1), (0, 2), (1, 2)]
    edit(doc)
    with pytest.raises(ValidationError) as e:
        Scenario.from_dict(doc)
    assert (e.value.field, e.value.reason) == (field, reason)


def test_scenario_keeps_its_params_and_find_cycle_finds_any_cycle():
    from dualgraph.physics.scenario import find_cycle

    doc = generate_scenario(np.random.default_rng(0), 3, 3, 0.5).to_dict()
    doc["params"] = {"N0": 0.5, "R_min": 0.25}
    assert Scenario.from_dict(doc).to_dict()["params"] == {"N0": 0.5, "R_min": 0.25}
    assert find_cycle(4, [(0, 1), (2, 3), (3, 2)]) == [2, 3, 2]  # in a part not reached from the first root
    assert find_cycle(3, [(0, 1), (1, 2), (2, 1)]) == [1, 2, 1]  # a cycle below the root
    assert find_cycle(3, [(0, 1), (1, 2), (0, 2)]) is None
