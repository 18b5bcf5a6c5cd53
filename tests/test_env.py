"""Tests of the gymnasium environment (docs/design.md#environment): API, determinism, epochs, reward,
masking, vectors."""

from __future__ import annotations

import json
import warnings
from collections import defaultdict

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env, data_equivalence

import dualgraph.env.environment as env_mod
from dualgraph import Decision, Scenario, generate_scenario, simulate
from dualgraph.env import ENV_ID, UAVTaskAllocationEnv
from dualgraph.physics.decision import local_decision, mean_split_decision
from dualgraph.physics.objective import algebraic_connectivity


def scenario(seed: int = 0, n_uavs: int = 5, n_tasks: int = 6, complexity: float = 0.5) -> Scenario:
    return generate_scenario(np.random.default_rng(seed), n_uavs, n_tasks, complexity)


def random_episode(env: UAVTaskAllocationEnv, seed: int, options: dict | None = None):
    """Run one episode with sampled actions; returns (observations, rewards, infos)."""
    obs, info = env.reset(seed=seed, options=options)
    env.action_space.seed(seed)
    observations, rewards, infos = [obs], [], [info]
    done = False
    while not done:
        obs, reward, done, truncated, info = env.step(env.action_space.sample())
        assert not truncated
        observations.append(obs)
        rewards.append(reward)
        infos.append(info)
    return observations, rewards, infos


# ---------------------------------------------------------------------------------------------- API
CHECK_CONFIGS = [
    {"scenarios": [scenario(0), scenario(1, n_tasks=3)]},
    {"n_tasks": (1, 6), "complexity": (0.05, 0.95)},
    {"n_tasks": (1, 6), "reconfigure": False},
    {"n_uavs": 3, "n_tasks": 4, "max_uavs": 6, "max_tasks": 8, "scenario_order": "sample"},
    {"scenarios": [scenario(2), scenario(3)], "scenario_order": "cycle", "render_mode": "ansi"},
    {"n_uavs": 1, "n_tasks": (1, 3)},
]


@pytest.mark.parametrize("kwargs", CHECK_CONFIGS)
def test_check_env(kwargs):
    env = gym.make(ENV_ID, **kwargs)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        check_env(env.unwrapped)
    env.close()


def test_registration_is_idempotent():
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        env_mod.register()  # registering again must neither raise nor warn
        env_mod.register()
    assert ENV_ID in gym.registry
    env = gym.make(ENV_ID)
    assert isinstance(env.unwrapped, UAVTaskAllocationEnv)


def test_spaces_shapes():
    env = UAVTaskAllocationEnv(n_uavs=5, n_tasks=(1, 6))
    assert env.max_tasks == 6 and env.max_uavs == 5
    assert env.action_space["assign"].shape == (6,)
    assert env.action_space["topology"].n == 10
    assert env.action_space["split"].shape == (6, 5)
    obs, _ = env.reset(seed=3)
    for key, space in env.observation_space.items():
        assert obs[key].dtype == np.float32 and obs[key].shape == space.shape, key
    m = env.scenario.n_tasks
    assert obs["task_mask"].sum() == m and obs["pending"].sum() == m and obs["uav_mask"].sum() == 5
    np.testing.assert_array_equal(obs["task_adj"][:m, :m], env.scenario.task_adj)


def test_same_seed_same_episode():
    a, b = UAVTaskAllocationEnv(n_tasks=(1, 6)), UAVTaskAllocationEnv(n_tasks=(1, 6))
    for seed in range(5):
        ea, eb = random_episode(a, seed), random_episode(b, seed)
        assert data_equivalence(ea, eb, exact=True)
    other = random_episode(a, 99)
    assert not data_equivalence(random_episode(a, 0)[0][0], other[0][0])


def test_random_actions_finish_within_m_plus_one_steps():
    env = UAVTaskAllocationEnv(n_tasks=(1, 6))
    for seed in range(60):
        observations, rewards, infos = random_episode(env, seed)
        m = env.scenario.n_tasks
        assert 1 <= len(rewards) <= m  # at most M - 1 epochs after t = 0 (within the M + 1 asked)
        assert all(env.observation_space.contains(o) for o in observations)
        out = infos[-1]["outcome"]
        assert infos[-1]["n_success"] == out.n_success and infos[-1]["makespan"] == out.makespan
        assert [i["epoch"] for i in infos[1:]] == list(range(len(rewards)))
        assert infos[-1]["reconfigurations"] == len(rewards) - 1
        assert observations[-1]["finished"][:m].all() and not observations[-1]["pending"].any()


# ---------------------------------------------------------------------------------------------- semantics
def test_no_reconfiguration_equals_one_shot_simulation():
    for seed in range(20):
        env = UAVTaskAllocationEnv(n_tasks=(1, 6), reconfigure=False)
        _, rewards, infos = random_episode(env, seed)
        assert len(rewards) == 1
        out = infos[-1]["outcome"]
        ref = simulate(env.scenario, infos[-1]["decision"])
        assert out.finish == ref.finish and out.start == ref.start and out.blocks == ref.blocks
        assert out == ref
        penalty = 0.0 if infos[-1]["connected"] else 2.0
        assert rewards[0] == pytest.approx(out.n_success - 0.05 * out.makespan - penalty, abs=1e-12)


def test_step_decision_matches_simulate():
    sc = scenario(4)
    dec = mean_split_decision(sc, [0, 1, 2, 3, 4, 0])
    env = UAVTaskAllocationEnv(scenarios=[sc], reconfigure=False)
    env.reset(seed=0)
    _, _, done, _, info = env.step_decision(dec)
    assert done and info["outcome"] == simulate(sc, dec)


def _record_allocations(monkeypatch) -> list:
    """Record the env's allocations (it allocates through ``physics.timeline.holding.pending_allocation``)."""
    import dualgraph.physics.timeline.holding as alloc_mod

    calls = []
    real = alloc_mod.allocate

    def wrapper(scenario, decision, method="kkt"):
        alloc = real(scenario, decision, method=method)
        calls.append((decision, alloc))
        return alloc

    monkeypatch.setattr(alloc_mod, "allocate", wrapper)
    return calls


def check_timeline_invariants(sc: Scenario, out, decisions, allocations, times) -> None:
    """Invariants of docs/design.md#timeline, docs/design.md#environment on a finished episode with per-epoch
    decisions / allocations / times."""
    m_count = sc.n_tasks
    for p, m in sc.deps:  # precedence
        assert out.start[m] >= out.finish[p]
    by_uav = defaultdict(list)
    for m in range(m_count):
        by_uav[out.sensing_uav[m]].append((out.start[m], out.sensing_done[m]))
    for intervals in by_uav.values():  # one sensing job at a time
        intervals.sort()
        for (_, c0), (s1, _) in zip(intervals, intervals[1:], strict=False):
            assert s1 >= c0
    queues = defaultdict(list)
    for m, blocks in enumerate(out.blocks):
        assert out.finish[m] == max(b.finish for b in blocks)  # F_m = last block finish
        total = sum(b.data for b in blocks)
        assert total == pytest.approx(sc.tasks[m].data, rel=1e-9)  # split fractions sum to 1
        for b in blocks:
            queues[b.j].append((b.arrival, m, b))
    for q in queues.values():  # FCFS in arrival order, no overlap
        q.sort(key=lambda e: (e[0], e[1]))
        free = 0.0
        for arrival, _, b in q:
            assert b.start == max(arrival, free)
            free = b.finish
    assert out.makespan == max(out.finish)
    for m in range(m_count):  # a task keeps the decision and rates of the epoch in which it started
        k = out.epoch[m]
        dec, alloc = decisions[k], allocations[k]
        i = dec.assign[m]
        assert out.sensing_uav[m] == i
        assert out.start[m] >= times[k]
        assert sorted((b.j, b.data) for b in out.blocks[m]) == sorted(
            (j, x * sc.tasks[m].data) for j, x in dec.split[m]
        )
        for b in out.blocks[m]:
            expected = out.sensing_done[m] + (0.0 if b.j == i else b.data / alloc.rates[(i, b.j)])
            assert b.arrival == expected


def run_invariant_episodes(monkeypatch, env: UAVTaskAllocationEnv, seeds) -> int:
    """Random episodes with the epoch / allocation checks; returns how many had more than one decision."""
    calls = _record_allocations(monkeypatch)
    n_multi = 0
    for seed in seeds:
        calls.clear()
        _, rewards, infos = random_episode(env, seed)
        sc, out = env.scenario, infos[-1]["outcome"]
        decisions = [i["decision"] for i in infos[1:]]
        times = [i["time"] for i in infos[1:]]
        assert times == sorted(times) and times[0] == 0.0
        assert all(t in out.finish for t in times[1:])  # epochs are task completions
        for (alloc_dec, _), dec, info in zip(calls, decisions, infos[1:], strict=True):
            assert alloc_dec.topology == dec.topology
            n_started = sc.n_tasks - info["n_pending"]
            started = [m for m in range(sc.n_tasks) if alloc_dec.split[m] != dec.split[m]]
            assert len(started) <= n_started
            for m in range(sc.n_tasks):  # started tasks carry no load in the allocation
                if out.epoch[m] < info["epoch"]:
                    assert alloc_dec.split[m] == ((out.sensing_uav[m], 1.0),)
                else:
                    assert alloc_dec.split[m] == dec.split[m]
        check_timeline_invariants(sc, out, decisions, [a for _, a in calls], times)
        n_multi += len(rewards) > 1
    return n_multi


def test_reconfiguration_invariants(monkeypatch):
    env = UAVTaskAllocationEnv(n_tasks=(2, 6), complexity=(0.05, 0.95))
    assert run_invariant_episodes(monkeypatch, env, range(150)) > 50  # reconfiguration was exercised


@pytest.mark.slow
def test_reconfiguration_invariants_large(monkeypatch):
    env = UAVTaskAllocationEnv(n_uavs=8, n_tasks=(1, 20), complexity=(0.0, 1.0), max_uavs=10)
    assert run_invariant_episodes(monkeypatch, env, range(1000)) > 500


def test_started_tasks_ignore_new_decisions():
    sc = scenario(5, complexity=0.6)
    env = UAVTaskAllocationEnv(scenarios=[sc])
    env.reset(seed=0)
    first = local_decision(sc, [0, 1, 2, 3, 4, 0])
    _, _, done, _, info = env.step_decision(first)
    assert not done
    started = [m for m in range(sc.n_tasks) if env.timeline.start[m] is not None]
    assert started
    other = local_decision(sc, [(a + 1) % 5 for a in first.assign])
    while not done:
        _, _, done, _, info = env.step_decision(other)
    out = info["outcome"]
    for m in started:
        assert out.sensing_uav[m] == first.assign[m]


def test_connectivity_penalty():
    sc = scenario(6)
    assign = [0, 1, 2, 3, 4, 0]
    rewards = {}
    for name, topo in (("none", ()), ("all", sc.candidate_pairs)):
        env = UAVTaskAllocationEnv(scenarios=[sc], reconfigure=False)
        env.reset(seed=0)
        _, reward, done, _, info = env.step_decision(local_decision(sc, assign, topo))
        assert done
        rewards[name] = (reward, info)
    (r_none, i_none), (r_all, i_all) = rewards["none"], rewards["all"]
    assert i_none["lambda2"] <= 1e-9 and not i_none["connected"]
    assert i_all["lambda2"] > 1e-9 and i_all["connected"]
    assert i_none["outcome"] == i_all["outcome"]  # local computing: the topology does not change the timeline
    assert r_none == pytest.approx(r_all - 2.0, abs=1e-12)


def test_algebraic_connectivity():
    assert algebraic_connectivity(3, [(0, 1), (1, 2)]) == pytest.approx(1.0)
    assert algebraic_connectivity(3, [(0, 1)]) == pytest.approx(0.0, abs=1e-12)
    assert algebraic_connectivity(1, []) == 0.0


# ---------------------------------------------------------------------------------------------- actions
def test_masking_is_applied_and_reported():
    sc = scenario(7)
    env = UAVTaskAllocationEnv(scenarios=[sc], max_uavs=7)
    env.reset(seed=0)
    action = {
        "assign": np.array([6, 0, 1, 2, 3, 4]),
        "topology": np.ones(env.n_pairs, dtype=np.int8),
        "split": np.ones((6, 7), dtype=np.float32),
    }
    action["split"][1] = 0.0  # all zero -> local
    dec, masked = env.action_to_decision(action)
    assert masked["assign"] == ((0, 6, 1),) and dec.assign[0] == 1
    cand = set(sc.candidate_pairs)
    assert set(dec.topology) == cand
    assert set(masked["topology"]) == {p for p in zip(*np.triu_indices(7, 1), strict=True) if p not in cand}
    assert dec.split[1] == ((0, 1.0),)
    adj = dec.adjacency(5)
    for m, (i, row) in enumerate(zip(dec.assign, dec.split, strict=True)):
        members = {i, *np.flatnonzero(adj[i]).tolist()}
        if m != 1:
            assert {j for j, _ in row} == members
            assert all(x == pytest.approx(1.0 / len(members)) for _, x in row)
            assert {j for mm, j in masked["split"] if mm == m} == set(range(7)) - members
    dec.validate(sc)
    _, _, _, _, info = env.step(action)
    assert info["masked_assign"] == 1 and info["masked_topology"] == len(masked["topology"])
    assert info["masked_split"] == len(masked["split"])


def test_decision_action_round_trip():
    sc = scenario(8)
    env = UAVTaskAllocationEnv(scenarios=[sc])
    env.reset(seed=0)
    dec = mean_split_decision(sc, [4, 3, 2, 1, 0, 0])
    action = env.decision_to_action(dec)
    assert env.action_space.contains(action)
    back, masked = env.action_to_decision(action)
    assert not any(masked.values())
    assert back.assign == dec.assign and back.topology == dec.topology
    np.testing.assert_allclose(back.split_matrix(5), dec.split_matrix(5), rtol=1e-6)


BAD_ACTIONS = [
    (lambda a: a.pop("split"), r"action\['split'\]: missing"),
    (
        lambda a: a.update(split=np.zeros(3, dtype=np.float32)),
        r"action\['split'\]: expected shape \(6, 5\), got \(3,\)",
    ),
    (lambda a: a.update(assign=np.zeros(5, dtype=int)), r"action\['assign'\]: expected shape \(6,\)"),
    (lambda a: a.update(topology=np.zeros((2, 5))), r"action\['topology'\]: expected shape \(10,\)"),
    (lambda a: a["split"].__setitem__((0, 0), np.nan), r"action\['split'\]: entries must be finite"),
    (lambda a: a["split"].__setitem__((0, 0), -0.5), r"action\['split'\]: entries must be in \[0, 1\]"),
    (lambda a: a.update(assign=np.full(6, 1.5)), r"action\['assign'\]: entries must be integers"),
    (lambda a: a.update(assign=np.full(6, 5)), r"action\['assign'\]: entries must be in 0..4"),
    (lambda a: a.update(topology=np.full(10, 2)), r"action\['topology'\]: entries must be 0 or 1"),
    (lambda a: a.update(topology=np.array(["a"] * 10)), r"action\['topology'\]: expected a numeric array"),
    (lambda a: a.update(extra=1), r"action: unknown keys \['extra'\]"),
]


@pytest.mark.parametrize(("mutate", "message"), BAD_ACTIONS)
def test_bad_actions_raise_naming_the_field(mutate, message):
    env = UAVTaskAllocationEnv(n_uavs=5, n_tasks=6)
    env.reset(seed=0)
    action = env.action_space.sample()
    mutate(action)
    with pytest.raises(ValueError, match=message):
        env.step(action)
    with pytest.raises(ValueError, match="action: expected a dict"):
        env.step([1, 2, 3])


def test_step_decision_rejects_invalid_pending_rows():
    sc = scenario(9)
    env = UAVTaskAllocationEnv(scenarios=[sc])
    env.reset(seed=0)
    bad = Decision(assign=(0,) * 6, topology=(), split=(((1, 1.0),),) * 6)  # UAV 1 is not in C_(0, m)
    with pytest.raises(ValueError, match=r"split\[0\]\.1"):
        env.step_decision(bad)


def test_step_after_end_raises():
    env = UAVTaskAllocationEnv(n_tasks=2, reconfigure=False)
    random_episode(env, 0)
    with pytest.raises(RuntimeError, match="reset"):
        env.step(env.action_space.sample())


def test_scenario_and_timeline_before_reset_raise():
    env = UAVTaskAllocationEnv(n_tasks=2)
    for name in ("scenario", "timeline"):
        with pytest.raises(RuntimeError, match=r"call reset\(\) first"):
            getattr(env, name)
    assert env.render() is None
    env.reset(seed=0)
    assert env.timeline.scenario is env.scenario and env.scenario.n_tasks == 2


# ---------------------------------------------------------------------------------------------- sources
def test_scenario_sources(tmp_path):
    scs = [scenario(10, n_tasks=2), scenario(11, n_tasks=4)]
    path = tmp_path / "sc.json"
    path.write_text(json.dumps(scs[1].to_dict()))
    env = UAVTaskAllocationEnv(scenarios=[scs[0], str(path)], scenario_order="cycle")
    sizes = [env.reset(seed=0 if k == 0 else None)[1]["n_tasks"] for k in range(4)]
    assert sizes == [2, 4, 2, 4]
    assert env.reset(seed=1)[1]["scenario_index"] == 0  # a seeded reset restarts the cycle
    override = scenario(12, n_tasks=3)
    _, info = env.reset(seed=0, options={"scenario": override})
    assert env.scenario is override and info["scenario_index"] == -1
    with pytest.raises(ValueError, match="exceed"):
        env.reset(options={"scenario": scenario(13, n_tasks=6)})


def test_generator_draws_sizes_in_range():
    env = UAVTaskAllocationEnv(n_uavs=4, n_tasks=(2, 5))
    sizes = {env.reset(seed=s)[1]["n_tasks"] for s in range(40)}
    assert sizes == {2, 3, 4, 5}
    assert env.scenario.n_uavs == 4


# ---------------------------------------------------------------------------------------------- render
def test_render_modes():
    env = UAVTaskAllocationEnv(n_tasks=4, render_mode="ansi")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    text = env.render()
    assert isinstance(text, str) and "task" in text and len(text.splitlines()) == 2 + 4
    env = UAVTaskAllocationEnv(n_tasks=4, render_mode="rgb_array")
    env.reset(seed=0)
    env.step(env.action_space.sample())
    img = env.render()
    assert img.dtype == np.uint8 and img.ndim == 3 and img.shape[2] == 3 and img.std() > 0


# ---------------------------------------------------------------------------------------------- vector envs
@pytest.mark.parametrize("vector_cls", [gym.vector.SyncVectorEnv, gym.vector.AsyncVectorEnv])
def test_vector_envs(vector_cls):
    envs = vector_cls([lambda: gym.make(ENV_ID, n_tasks=(1, 6)) for _ in range(2)])
    try:
        obs, _ = envs.reset(seed=0)
        assert obs["task_features"].shape == (2, 6, 14)
        envs.action_space.seed(0)
        ends = 0
        for _ in range(12):
            obs, reward, terminated, truncated, info = envs.step(envs.action_space.sample())
            assert obs["uav_features"].shape == (2, 5, 13) and reward.shape == (2,)
            assert envs.observation_space.contains(obs)
            ends += int(terminated.sum())
        assert ends > 0
    finally:
        envs.close()
