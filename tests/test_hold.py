"""Holding a decision to the end (:func:`dualgraph.physics.timeline.hold`): the one "fork → allocate the
pending loads → apply → run → outcome" that the env, the policy's plans, the oracles and evaluation use."""

from __future__ import annotations

import numpy as np

from dualgraph import generate_scenario
from dualgraph.baselines import make_method
from dualgraph.physics.allocation import allocate
from dualgraph.physics.decision import pending_loads
from dualgraph.physics.timeline import (
    Timeline,
    allocate_and_apply,
    hold,
    pending_allocation,
    simulate,
)


def _mid_episode(seed: int = 2):
    """A scenario, its timeline after HEFT's first epoch (some tasks started) and HEFT's next decision."""
    sc = generate_scenario(np.random.default_rng(seed), n_uavs=4, n_tasks=6, complexity=0.5)
    heft = make_method("heft")
    tl = Timeline(sc)
    allocate_and_apply(sc, tl, heft.decide(sc))
    assert not tl.run(stop_at_epoch=True)
    assert 0 < len(tl.unstarted) < sc.n_tasks
    return sc, tl, heft.decide(sc, tl)


def test_hold_from_t0_is_simulate():
    sc = generate_scenario(np.random.default_rng(0), n_uavs=5, n_tasks=5, complexity=0.6)
    dec = make_method("greedy").decide(sc)
    assert hold(sc, None, dec) == simulate(sc, dec)
    assert hold(sc, None, dec, flight_model="trapezoid") == simulate(sc, dec, flight_model="trapezoid")
    rates = {k: 0.5 * r for k, r in allocate(sc, dec).rates.items()}
    slow = hold(sc, None, dec, rates=rates)
    assert slow == simulate(sc, dec, rates=rates)
    assert slow.makespan >= hold(sc, None, dec).makespan


def test_hold_mid_episode_leaves_the_timeline_and_allocates_the_pending_loads():
    sc, tl, dec = _mid_episode()
    before = (tl.now, list(tl.unstarted), list(tl.start), list(tl.finish))
    out = hold(sc, tl, dec)
    assert (tl.now, list(tl.unstarted), list(tl.start), list(tl.finish)) == before
    # the definition, written out
    twin = tl.fork()
    alloc = allocate(sc, pending_loads(dec, twin.unstarted))
    assert pending_allocation(sc, tl, dec) == alloc
    twin.apply(dec.assign, dec.split, alloc.rates)
    twin.run()
    assert out == twin.outcome()
    # started tasks keep their frozen decision
    started = [m for m in range(sc.n_tasks) if m not in before[1]]
    assert all(out.sensing_uav[m] == tl.assign[m] for m in started)


def test_allocate_and_apply_then_run_is_hold():
    sc, tl, dec = _mid_episode(5)
    expected = hold(sc, tl, dec)
    alloc = allocate_and_apply(sc, tl, dec, "kkt")
    assert alloc == pending_allocation(sc, tl, dec)
    tl.run()
    assert tl.outcome() == expected


def test_env_predictor_label_is_the_step_decision_held():
    from dualgraph.env import UAVTaskAllocationEnv

    env = UAVTaskAllocationEnv(n_uavs=4, n_tasks=5, predictor_labels=True)
    env.reset(seed=3)
    heft, done = make_method("heft"), False
    while not done:
        tl = env.unwrapped.timeline.fork()
        dec, _ = env.unwrapped.action_to_decision(heft.act(env))
        _, _, done, _, info = env.step(env.unwrapped.decision_to_action(dec))
        label = hold(env.unwrapped.scenario, tl, dec)
        assert info["label_makespan"] == label.makespan
        assert list(info["label_finish"][: len(label.finish)]) == [np.float32(f) for f in label.finish]


def test_solve_replan_is_the_harness_episode(tmp_path):
    """``solve_files(replan=True)`` reports :func:`play_episode`'s episode (first decision, rates, outcome)"""
    import json

    from dualgraph.evaluation import play_episode, solve_files

    sc = generate_scenario(np.random.default_rng(4), n_uavs=5, n_tasks=5, complexity=0.5)
    path = tmp_path / "s.json"
    path.write_text(json.dumps(sc.to_dict()))
    (res,) = solve_files([str(path)], "heft", replan=True)
    ep = play_episode(make_method("heft"), sc, reconfigure=True)
    assert res["decision"] == ep.decisions[0].to_dict()
    assert res["rates"] == ep.allocations[0].rates_list()
    assert res["outcome"]["makespan"] == ep.outcome.makespan == ep.record.makespan
    assert res["outcome"]["reconfigurations"] == ep.record.reconfigurations == len(ep.decisions) - 1
    assert res["feasible"] == (ep.record.infeasible_allocations == 0)
