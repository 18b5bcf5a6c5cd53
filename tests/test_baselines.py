from __future__ import annotations

import itertools

import numpy as np
import pytest

from dualgraph.baselines import (
    HEFT,
    METHOD_NAMES,
    DecisionRule,
    Greedy,
    Oracle,
    RandomBaseline,
    make_method,
    objective,
)
from dualgraph.baselines.rules import (
    SPLIT_RULES,
    TOPOLOGY_RULES,
    computing_set,
    estimate_rates,
    fork_timeline,
    hold_back,
    make_topology,
    neighbours,
    pending_order,
    resource_scores,
    scored_topology,
    split_row,
    split_rows,
)
from dualgraph.physics.allocation import allocate
from dualgraph.physics.decision import Decision, mean_split_decision
from dualgraph.physics.generator import generate_scenario
from dualgraph.physics.objective import is_connected
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline
from dualgraph.physics.timeline.simulate import simulate


def _scenario(seed: int, n_tasks: int | None = None, n_uavs: int = 5) -> Scenario:
    rng = np.random.default_rng(seed)
    m = int(rng.integers(1, 7)) if n_tasks is None else n_tasks
    return generate_scenario(rng, n_uavs, m, float(rng.uniform(0.0, 1.0)))


def _mid_episode(sc: Scenario) -> Timeline:
    """A timeline at its first decision epoch after t = 0 (a nearest-distance plan with mean split)."""
    tl = Timeline(sc)
    dec = make_method("nearest").decide(sc)
    tl.apply(dec.assign, dec.split, allocate(sc, dec).rates)
    tl.run(stop_at_epoch=True)
    return tl


def _fast(name: str):
    kw = {"rates": "estimate"} if name in ("greedy", "heft") else {}
    return make_method(name, **kw)


@pytest.mark.parametrize("name", METHOD_NAMES)
def test_every_method_gives_a_valid_decision_at_t0(name):
    for seed in range(12):
        sc = _scenario(seed, n_tasks=min(seed % 6 + 1, 4) if name == "oracle" else seed % 6 + 1)
        dec = _fast(name).decide(sc)
        dec.validate(sc)
        assert is_connected(sc.n_uavs, dec.topology)
        simulate(sc, dec)


@pytest.mark.parametrize("name", METHOD_NAMES)
def test_every_method_gives_a_valid_decision_mid_episode(name):
    checked = 0
    for seed in range(40):
        sc = _scenario(100 + seed, n_tasks=4 if name == "oracle" else 6)
        tl = _mid_episode(sc)
        if tl.done or not tl.unstarted:
            continue
        before = (list(tl.assign), list(tl.unstarted), tl.now, list(tl.omega_sen))
        dec = _fast(name).decide(sc, tl)
        dec.validate(sc)
        assert (list(tl.assign), list(tl.unstarted), tl.now, list(tl.omega_sen)) == before  # state untouched
        started = [m for m in range(sc.n_tasks) if m not in tl.unstarted]
        assert started and all(dec.assign[m] == tl.assign[m] for m in started)
        tl.apply(dec.assign, dec.split, allocate(sc, dec).rates)
        assert tl.run()
        checked += 1
        if checked == 4:
            break
    assert checked == 4


def test_oracle_never_worse_than_greedy_under_its_rule():
    rules = (DecisionRule(), DecisionRule("all", "local"), DecisionRule("scored", "aware"))
    for k in range(24):
        sc = _scenario(1000 + k, n_tasks=k % 4 + 1, n_uavs=3 + k % 3)
        rule = rules[k % 3]
        best = objective(simulate(sc, Oracle(rule=rule).decide(sc)))
        for meth in (Greedy(rule=rule), Greedy(rule=rule, rates="estimate")):
            assert objective(simulate(sc, meth.decide(sc))) <= best + 1e-12


def test_greedy_beats_random_on_mean_makespan():
    greedy, rnd = Greedy(), RandomBaseline(0)
    mk_g, mk_r = [], []
    for seed in range(100):
        sc = generate_scenario(np.random.default_rng(5000 + seed), 5, 6, 0.5)
        mk_g.append(simulate(sc, greedy.decide(sc)).makespan)
        mk_r.append(simulate(sc, rnd.decide(sc)).makespan)
    assert np.mean(mk_g) < np.mean(mk_r)


def test_oracle_parallel_equals_serial_and_limits_tasks():
    sc = _scenario(77, n_tasks=5)
    assert Oracle(n_jobs=2).decide(sc) == Oracle(n_jobs=1).decide(sc)
    with pytest.raises(ValueError, match="n_tasks"):
        Oracle().decide(_scenario(1, n_tasks=7))
    with pytest.raises(ValueError, match="n_tasks"):
        Oracle(max_tasks=3).decide(_scenario(1, n_tasks=4))


def test_oracle_equals_brute_force_over_public_allocate_and_simulate():
    """The oracle (with its per-link rate cache) picks the assignment that a plain enumeration with
    allocate + simulate picks: best objective, then lower makespan, then the first in lexicographic order."""
    for seed in range(4):
        sc = _scenario(300 + seed, n_tasks=3, n_uavs=4)
        topo, rows = DecisionRule().table(sc)
        best, best_dec = None, None
        for k, a in enumerate(itertools.product(range(sc.n_uavs), repeat=sc.n_tasks)):
            dec = Decision(assign=a, topology=topo, split=tuple(rows[m][i] for m, i in enumerate(a)))
            out = simulate(sc, dec, rates=allocate(sc, dec).rates)
            key = (-objective(out), out.makespan, k)
            if best is None or key < best:
                best, best_dec = key, dec
        assert Oracle().decide(sc) == best_dec


def test_split_rules_sum_to_one_within_computing_set():
    rng = np.random.default_rng(0)
    for seed in range(20):
        sc = _scenario(seed, n_tasks=3)
        for topo_rule in TOPOLOGY_RULES:
            topo = make_topology(sc, topo_rule, rng)
            nb = neighbours(sc.n_uavs, topo)
            rates = estimate_rates(sc, topo)
            for rule in SPLIT_RULES:
                for i in range(sc.n_uavs):
                    row = split_row(sc, rule, 0, i, nb, rates, rng)
                    xs = [x for _, x in row]
                    assert abs(sum(xs) - 1.0) < 1e-12 and min(xs) >= 0
                    assert {j for j, _ in row} <= set(computing_set(i, nb))
                    if rule in ("mean", "aware"):
                        assert len(row) == len(computing_set(i, nb))


@pytest.mark.parametrize("seed", range(8))
def test_split_rows_are_split_row_number_for_number(seed):
    """The whole table at once (:func:`split_rows`, used by the rule tables and HEFT's options) equals
    :func:`split_row` of every (m, i) bit for bit, computing sets of 1 to 24 UAVs (numpy's sum changes its
    order at 8 terms), missing or slow links included; HEFT's options are the rule tables' rows."""
    rng = np.random.default_rng([29, seed])
    n, m = (1, 2, 5, 9, 12, 24, 17, 3)[seed], int(rng.integers(1, 30))
    sc = generate_scenario(rng, n, m, float(rng.uniform(0.0, 1.0)))
    for topo_rule in ("all", "scored"):
        topo = make_topology(sc, topo_rule)
        nb, est = neighbours(n, topo), estimate_rates(sc, topo)
        if seed % 2 and est:
            est.pop(next(iter(est)))  # a link without an estimate: infinitely slow
        for rule in ("aware", "mean", "local"):
            want = [[split_row(sc, rule, k, i, nb, est) for i in range(n)] for k in range(m)]
            assert split_rows(sc, rule, nb, est) == want
        opts = HEFT(topology=topo_rule).options(sc)[1]
        tables = [DecisionRule(topo_rule, r).table(sc)[1] for r in ("local", "mean", "aware")]
        assert opts == [[(i, t[k][i]) for i in range(n) for t in tables] for k in range(m)]


def test_aware_split_equalises_idle_block_times():
    sc = _scenario(3, n_tasks=2)
    topo = scored_topology(sc)
    nb, rates = neighbours(sc.n_uavs, topo), estimate_rates(sc, topo)
    ua, cyc = sc.uav_array, sc.tasks[0].cycles_per_bit
    row = split_row(sc, "aware", 0, 0, nb, rates)
    t = [x * ((1 / rates[(0, j)] if j else 0.0) + ua[j, 8] * cyc / ua[j, 7]) for j, x in row]
    assert np.allclose(t, t[0], rtol=1e-12)


def test_topology_rules_are_connected_candidate_subgraphs():
    rng = np.random.default_rng(1)
    for seed in range(40):
        sc = _scenario(seed, n_tasks=1, n_uavs=1 + seed % 7)
        for rule in TOPOLOGY_RULES:
            topo = make_topology(sc, rule, rng)
            assert is_connected(sc.n_uavs, topo)
            assert set(topo) <= set(sc.candidate_pairs) and list(topo) == sorted(set(topo))
        assert len(scored_topology(sc)) >= sc.n_uavs - 1
    assert make_topology(sc, "scored") == make_topology(sc, "scored")


def test_resource_score_and_rank_order():
    sc = _scenario(4, n_tasks=6)
    r = resource_scores(sc)
    assert r.shape == (sc.n_uavs,) and r.max() <= 1.0 and r.min() > 0
    rank = HEFT.upward_rank(sc)
    for p, m in sc.deps:
        assert rank[p] > rank[m]
    order = pending_order(sc, range(sc.n_tasks), [-x for x in rank])
    pos = {m: k for k, m in enumerate(order)}
    assert sorted(order) == list(range(sc.n_tasks)) and all(pos[p] < pos[m] for p, m in sc.deps)


def test_partial_run_matches_sub_scenario():
    """Holding back tasks (Greedy's candidate evaluation) equals simulating the sub-scenario."""
    for seed in range(10):
        sc = _scenario(50 + seed, n_tasks=6)
        order = pending_order(sc, range(6))
        keep = sorted(order[:4])  # closed under predecessors
        assign = [int(i) for i in np.random.default_rng(seed).integers(sc.n_uavs, size=6)]
        dec = mean_split_decision(sc, assign, scored_topology(sc))
        rates = estimate_rates(sc, dec.topology)
        tl = Timeline(sc)
        tl.apply(dec.assign, dec.split, rates)
        hold_back(tl, set(range(6)) - set(keep))
        tl.run()
        idx = {m: k for k, m in enumerate(keep)}
        sub = Scenario(
            uavs=sc.uavs,
            tasks=tuple(sc.tasks[m] for m in keep),
            deps=tuple((idx[p], idx[m]) for p, m in sc.deps if p in idx and m in idx),
            links=sc.links,
            params=sc.params,
        )
        sub_dec = mean_split_decision(sub, [assign[m] for m in keep], dec.topology)
        out = simulate(sub, sub_dec, rates=rates)
        assert [tl.finish[m] for m in keep] == list(out.finish)
        assert all(tl.finish[m] is None for m in range(6) if m not in idx)


def test_fork_is_independent():
    sc = _scenario(9, n_tasks=6)
    tl = _mid_episode(sc)
    snapshot = {k: repr(v) for k, v in vars(tl).items()}
    f = fork_timeline(tl)
    dec = make_method("greedy", rates="estimate").decide(sc, tl)
    f.apply(dec.assign, dec.split, allocate(sc, dec).rates)
    f.run()
    assert {k: repr(v) for k, v in vars(tl).items()} == snapshot


def test_random_is_reproducible_and_reseeded():
    sc = _scenario(2, n_tasks=5)
    a, b = RandomBaseline(3), RandomBaseline(3)
    assert a.decide(sc) == b.decide(sc)
    a.reset(10)
    b.reset(10)
    assert a.decide(sc) == b.decide(sc)
    assert RandomBaseline(0).decide(sc, rng=np.random.default_rng(1)) == RandomBaseline(5).decide(
        sc, rng=np.random.default_rng(1)
    )


def test_env_adapter_returns_actions():
    from dualgraph.env import UAVTaskAllocationEnv

    env = UAVTaskAllocationEnv(n_uavs=5, n_tasks=4)
    for name in METHOD_NAMES:
        obs, _ = env.reset(seed=3)
        meth, done = _fast(name), False
        while not done:
            action = meth(obs, env)
            assert env.action_space.contains(action)
            obs, _, done, _, info = env.step(action)
            assert info["masked_topology"] == info["masked_split"] == info["masked_assign"] == 0


def test_make_method_rejects_unknown():
    with pytest.raises(ValueError, match="method"):
        make_method("nope")
    with pytest.raises(ValueError, match="rates"):
        Oracle(rates="bad")
