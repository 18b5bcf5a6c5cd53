from __future__ import annotations

import math
from dataclasses import fields

import numpy as np
import pytest
from conftest import load_cases
from hypothesis import given, settings
from hypothesis import strategies as st

from dualgraph import UAV, Decision, Link, Params, Scenario, Task, Timeline, generate_scenario, simulate
from dualgraph.physics.timeline import TimelineState, flight_time, waypoint
from dualgraph.physics.timeline.reference import simulate_reference
from dualgraph.physics.timeline.simulate import check_rates, parse_rates

# ---------------------------------------------------------------- golden cases


@pytest.mark.parametrize("k", range(len(load_cases("timeline_cases.json"))))
def test_golden_timeline_cases(k):
    case = load_cases("timeline_cases.json")[k]
    sc = Scenario.from_dict(case["scenario"])
    dec = Decision.from_dict(case["decision"], sc)
    out = simulate(sc, dec, rates=parse_rates(case["rates"], sc.n_uavs))
    exp = case["expected"]
    for key in ("start", "sensing_done", "finish"):
        np.testing.assert_allclose(getattr(out, key), exp[key], rtol=1e-9, atol=0)
    assert list(out.on_time) == exp["on_time"]
    assert out.makespan == pytest.approx(exp["makespan"], rel=1e-9)
    assert out.n_success == exp["n_success"]


# ---------------------------------------------------------------- hand-worked cases


def _uav(x, y, v=10.0, f=10.0):
    return UAV(
        pos=(x, y), vel=(0.0, 0.0), sense_rate=8.0, p_max=1.0, b_max=20.0, cpu_freq=f, kappa=1.0, v_max=v
    )


def test_hand_worked_split_and_precedence():
    """UAV0 at (0,0), UAV1 at (100,0); v = 10 m/s, rho = 8 Mbit/s, f0 = 10, f1 = 5 GHz, kappa = 1.

    Task 0: centre (30, 0), radius 0, L = 8, c = 1, deadline 5, sensed by UAV0, split 0.5/0.5, R_01 = 4.
      S0 = 0; fly 30/10 = 3; sense 8/8 = 1; C0 = 4.
      block j=0: D = 4, arrives 4, computes 4*1/10 = 0.4 -> [4, 4.4].
      block j=1: D = 4, arrives 4 + 4/4 = 5, computes 4*1/5 = 0.8 -> [5, 5.8].  F0 = 5.8 > 5: late.
    Task 1 (after 0): centre (30, 40), radius 10, L = 16, c = 2, deadline 20, UAV0, local.
      ready 5.8; UAV0 free at 4 -> S1 = 5.8; from (30, 0) the circle is 40 - 10 = 30 m away: fly 3,
      waypoint (30, 30); sense 16/8 = 2; C1 = 10.8; compute 16*2/10 = 3.2 -> F1 = 14.0 <= 20.
    makespan 14.0, one success."""
    sc = Scenario(
        uavs=(_uav(0, 0), _uav(100, 0, f=5.0)),
        tasks=(
            Task(center=(30, 0), radius=0.0, data=8, cycles_per_bit=1, weight=1, deadline=5),
            Task(center=(30, 40), radius=10.0, data=16, cycles_per_bit=2, weight=1, deadline=20),
        ),
        deps=((0, 1),),
        links=(Link(0, 1, 1.0, 1.0),),
        params=Params(),
    )
    dec = Decision(assign=(0, 0), topology=((0, 1),), split=(((0, 0.5), (1, 0.5)), ((0, 1.0),)))
    out = simulate(sc, dec, rates={(0, 1): 4.0, (1, 0): 4.0})
    assert out.start == pytest.approx((0.0, 5.8))
    assert out.sensing_done == pytest.approx((4.0, 10.8))
    assert out.finish == pytest.approx((5.8, 14.0))
    assert out.on_time == (False, True)
    assert out.waypoint[1] == pytest.approx((30.0, 30.0))
    np.testing.assert_allclose(np.array(out.blocks[0]), [(0, 4, 4, 4, 4.4), (1, 4, 5, 5, 5.8)])
    assert out.makespan == pytest.approx(14.0) and out.n_success == 1 and out.weighted_success == 1.0
    assert out.mean_completion == pytest.approx(9.9)
    assert out.split_ratio == pytest.approx(4 / 24)


def test_hand_worked_fcfs_queue():
    """Two sensing UAVs send everything to UAV2 (f = 10 GHz); c = 5 Gcycles/Mbit.

    Task 0 by UAV0 (already inside its circle): sense 8/8 = 1, arrives 1 + 8/8 = 2, computes 8*5/10 = 4 ->
      [2, 6].
    Task 1 by UAV1 (inside): sense 4/8 = 0.5, arrives 0.5 + 4/2 = 2.5, waits for UAV2 until 6,
      computes 4*5/10 = 2 -> [6, 8]. FCFS by arrival: task 0 first although task 1 was sensed first."""
    sc = Scenario(
        uavs=(_uav(0, 0), _uav(10, 0), _uav(50, 50)),
        tasks=(
            Task(center=(0, 0), radius=1.0, data=8, cycles_per_bit=5, weight=1, deadline=7),
            Task(center=(10, 0), radius=1.0, data=4, cycles_per_bit=5, weight=2, deadline=9),
        ),
        deps=(),
        links=(Link(0, 2, 1.0, 1.0), Link(1, 2, 1.0, 1.0)),
    )
    dec = Decision(assign=(0, 1), topology=((0, 2), (1, 2)), split=(((2, 1.0),), ((2, 1.0),)))
    out = simulate(sc, dec, rates={(0, 2): 8.0, (1, 2): 2.0})
    assert out.finish == pytest.approx((6.0, 8.0))
    assert out.blocks[1][0].start == pytest.approx(6.0)
    assert out.max_queue == (0, 0, 2)
    assert out.compute_busy == pytest.approx((0.0, 0.0, 6.0))
    assert out.weighted_success == 3.0


def test_sensing_order_follows_ready_time():
    """One UAV, three independent tasks at its position (fly 0), L = 8 -> 1 s sensing each, local compute
    of 8*1/10 = 0.8 s. Task 2 depends on task 0, so the order is 0, 1 (ready 0, index tie-break), then 2
    (ready at F0 = 1.8): starts 0, 1, 2; task 2 waits for the UAV until 2."""
    t = Task(center=(0, 0), radius=1.0, data=8, cycles_per_bit=1, weight=1, deadline=50)
    sc = Scenario(uavs=(_uav(0, 0),), tasks=(t, t, t), deps=((0, 2),), links=())
    dec = Decision(assign=(0, 0, 0), topology=(), split=(((0, 1.0),),) * 3)
    out = simulate(sc, dec, rates={})
    assert out.start == pytest.approx((0.0, 1.0, 2.0))


def test_waypoint_and_flight_models():
    """From (0,0) to a circle at (10, 0) of radius 4: waypoint (6, 0), 6 m. Trapezoid with v = 10, a = 4:
    6 m < v^2/a = 25 m, so it never reaches v: t = 2 sqrt(6/4) = 2.449; 100 m: 100/10 + 10/4 = 12.5."""
    assert waypoint(0, 0, 10, 0, 4) == pytest.approx((6.0, 0.0, 6.0))
    assert waypoint(9, 0, 10, 0, 4) == (9, 0, 0.0)
    assert flight_time(6.0, 10, 4, "constant") == pytest.approx(0.6)
    assert flight_time(6.0, 10, 4, "trapezoid") == pytest.approx(2 * np.sqrt(1.5))
    assert flight_time(100.0, 10, 4, "trapezoid") == pytest.approx(12.5)
    with pytest.raises(ValueError, match="flight_model"):
        Timeline(generate_scenario(np.random.default_rng(0), 2, 2), flight_model="warp")


# ---------------------------------------------------------------- properties


def random_case(seed: int, max_uavs: int = 6, max_tasks: int = 8):
    """A random scenario with a random (Y, A, X) and random positive rates."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(1, max_uavs + 1))
    m = int(rng.integers(1, max_tasks + 1))
    sc = generate_scenario(rng, n, m, float(rng.uniform()))
    pairs = sc.candidate_pairs
    keep = [p for p in pairs if rng.uniform() < 0.7]
    adj = np.zeros((n, n), dtype=bool)
    for i, j in keep:
        adj[i, j] = adj[j, i] = True
    assign = rng.integers(0, n, m)
    split = np.zeros((m, n))
    for k, i in enumerate(assign):
        members = [int(i), *np.flatnonzero(adj[i]).tolist()]
        w = rng.dirichlet(np.ones(len(members)))
        w[rng.uniform(size=len(members)) < 0.3] = 0.0  # some blocks absent
        if w.sum() == 0:
            w[0] = 1.0
        split[k, members] = w / w.sum()
    dec = Decision.from_arrays(assign, adj, split)
    rates = {}
    for i, j in keep:
        rates[(i, j)] = float(rng.uniform(0.1, 40))
        rates[(j, i)] = float(rng.uniform(0.1, 40))
    return sc, dec, rates


def check_invariants(sc: Scenario, out, tol: float = 1e-9) -> None:
    m = sc.n_tasks
    for p, q in sc.deps:  # precedence S_m >= F_p (eq. eqDependencyConstraint)
        assert out.start[q] >= out.finish[p] - tol
    for i in range(sc.n_uavs):  # no overlapping sensing intervals per UAV
        iv = sorted((out.start[k], out.sensing_done[k]) for k in range(m) if out.sensing_uav[k] == i)
        for (_, e0), (s1, _) in zip(iv, iv[1:]):
            assert s1 >= e0 - tol
    for j in range(sc.n_uavs):  # FCFS by (arrival, task) and no overlap per computing UAV
        bl = sorted((b.arrival, k, b.start, b.finish) for k in range(m) for b in out.blocks[k] if b.j == j)
        for (_, _, _, f0), (_, _, s1, _) in zip(bl, bl[1:]):
            assert s1 >= f0 - tol
        for a, _, s, f in bl:
            assert s >= a - tol and f >= s
    for k in range(m):
        assert sum(b.data for b in out.blocks[k]) == pytest.approx(sc.tasks[k].data, rel=1e-12)
        assert all(b.arrival >= out.sensing_done[k] - tol for b in out.blocks[k])
        assert out.finish[k] == max(b.finish for b in out.blocks[k])
        assert out.on_time[k] == (out.finish[k] <= sc.tasks[k].deadline)
        assert out.sensing_done[k] > out.start[k]
    assert out.makespan == max(out.finish)
    assert out.n_success == sum(out.on_time)


@settings(max_examples=300, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_timeline_invariants_and_reference(seed):
    sc, dec, rates = random_case(seed)
    dec.validate(sc)
    check_rates(sc, dec, rates)
    out = simulate(sc, dec, rates=rates)
    check_invariants(sc, out)
    ref = simulate_reference(sc, dec, rates)
    np.testing.assert_allclose(out.start, ref["start"], rtol=1e-12)
    np.testing.assert_allclose(out.sensing_done, ref["sensing_done"], rtol=1e-12)
    np.testing.assert_allclose(out.finish, ref["finish"], rtol=1e-12)
    for bl, rb in zip(out.blocks, ref["blocks"], strict=True):
        np.testing.assert_allclose(np.array(bl, dtype=float), np.array(rb, dtype=float), rtol=1e-12)


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_trapezoid_matches_reference(seed):
    sc, dec, rates = random_case(seed)
    out = simulate(sc, dec, rates=rates, flight_model="trapezoid")
    check_invariants(sc, out)
    ref = simulate_reference(sc, dec, rates, flight_model="trapezoid")
    np.testing.assert_allclose(out.finish, ref["finish"], rtol=1e-12)


# ---------------------------------------------------------------- epochs


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_epoch_stepping_with_same_decision_equals_one_shot(seed):
    sc, dec, rates = random_case(seed)
    tl = Timeline(sc)
    tl.apply(dec.assign, dec.split, rates)
    steps = 0
    while not tl.run(stop_at_epoch=True):
        assert tl.unstarted, "an epoch only happens while some task has not started"
        assert any(f is not None and f == tl.now for f in tl.finish), "an epoch is a task completion"
        tl.apply(dec.assign, dec.split, rates)
        steps += 1
    assert steps <= sc.n_tasks
    one = simulate(sc, dec, rates=rates)
    assert tl.outcome().finish == one.finish and tl.outcome().start == one.start


@settings(max_examples=100, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_reconfiguration_keeps_started_tasks_and_invariants(seed):
    sc, dec, rates = random_case(seed)
    rng = np.random.default_rng(seed)
    tl = Timeline(sc)
    tl.apply(dec.assign, dec.split, rates)
    frozen: dict[int, int] = {}
    while not tl.run(stop_at_epoch=True):
        for m in range(sc.n_tasks):
            if tl.start[m] is not None:
                frozen.setdefault(m, tl.assign[m])
                assert tl.start[m] < tl.now or tl.start[m] == tl.now and m not in tl.unstarted
        new_assign = [int(i) if rng.uniform() < 0.5 else int(tl.assign[0]) for i in dec.assign]
        new_split = [((i, 1.0),) for i in new_assign]  # re-decide pending tasks: local compute
        tl.apply(new_assign, new_split, rates)
        for m in tl.unstarted:
            assert tl.assign[m] == new_assign[m]
    out = tl.outcome()
    for m, i in frozen.items():
        assert out.sensing_uav[m] == i
    check_invariants(sc, out)
    assert all(s >= 0 for s in out.start)


def test_outcome_before_end_and_run_before_apply_raise(scenario56):
    tl = Timeline(scenario56)
    with pytest.raises(RuntimeError, match="apply"):
        tl.run()
    with pytest.raises(RuntimeError, match="not finished"):
        tl.outcome()


def test_outcome_to_dict(scenario56):
    sc, dec, rates = random_case(5)
    d = simulate(sc, dec, rates=rates).to_dict()
    assert set(d) >= {"makespan", "n_success", "weighted_success", "mean_completion", "tasks", "uavs"}
    assert set(d["tasks"][0]) >= {"start", "sensing_done", "finish", "on_time", "blocks"}
    assert set(d["tasks"][0]["blocks"][0]) == {"j", "data", "arrival", "start", "finish"}
    assert len(d["uavs"]) == sc.n_uavs


def test_fork_is_independent():
    sc, dec, rates = random_case(11, max_tasks=6)
    tl = Timeline(sc)
    tl.apply(dec.assign, dec.split, rates)
    tl.run(stop_at_epoch=True)
    twin = tl.fork()
    local = [((i, 1.0),) for i in dec.assign]
    twin.apply(dec.assign, local, rates)
    twin.run()
    while not tl.run(stop_at_epoch=True):
        pass
    assert tl.outcome() == simulate(sc, dec, rates=rates)
    assert twin.done


def test_fork_copies_every_list_of_the_state():
    sc, dec, rates = random_case(11, max_tasks=6)
    tl = Timeline(sc)
    tl.apply(dec.assign, dec.split, rates)
    tl.run(stop_at_epoch=True)
    twin = tl.fork()
    assert type(twin) is Timeline and twin._st is tl._st
    for f in fields(TimelineState):
        value = getattr(tl, f.name)
        assert getattr(twin, f.name) == value
        if isinstance(value, list):
            assert getattr(twin, f.name) is not value, f.name
    assert all(a is not b for a, b in zip(twin.blocks, tl.blocks, strict=True))


def test_externally_timed_sensing_reuses_the_compute_stage():
    for seed in range(5):
        sc, dec, rates = random_case(seed, max_tasks=6)
        out = simulate(sc, dec, rates=rates)
        tl = Timeline(sc)
        for m in sorted(range(sc.n_tasks), key=lambda m: out.sensing_done[m]):
            blocks = [(b.arrival, b.j, b.data, b.finish - b.start) for b in out.blocks[m]]
            tl.sensed(m, out.sensing_done[m], blocks)
        tl.compute_until(math.inf)
        np.testing.assert_allclose(tl.finish, out.finish, rtol=1e-12)
        assert [len(b) for b in tl.blocks] == [len(b) for b in out.blocks]
        assert [r is not None for r in tl.ready] == [True] * sc.n_tasks
