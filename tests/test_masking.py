"""The one action-masking rule (:func:`dualgraph.physics.decision.restrict`), used by the env's action codec
and by the policy's decisions."""

from __future__ import annotations

import numpy as np
import pytest

from dualgraph import generate_scenario
from dualgraph.baselines import make_method
from dualgraph.physics.decision import restrict
from dualgraph.physics.timeline import Timeline, allocate_and_apply


@pytest.fixture(scope="module")
def sc():
    s = generate_scenario(np.random.default_rng(11), n_uavs=4, n_tasks=4, complexity=0.5)
    assert not all(s.candidate_adj[i, j] for i in range(4) for j in range(i + 1, 4))  # some non-candidate
    return s


def test_restrict_masks_links_assignments_and_splits(sc):
    non = next((i, j) for i in range(4) for j in range(i + 1, 4) if not sc.candidate_adj[i, j])
    cand = sc.candidate_pairs[0]
    links = [cand, non, (1, 5)]  # (1, 5): a padded UAV
    i0 = cand[0]
    split = [
        [0.0] * 6,  # all zero -> local
        [0.2 if j in cand else 0.0 for j in range(6)],  # within C_{i,m} of cand[0]: renormalised
        [0.0, 0.0, 0.0, 0.0, 0.0, 0.7],  # only a padded UAV -> local, reported
        [0.5] * 6,
    ]
    dec, masked = restrict(sc, None, [i0, i0, 6, i0 + 4], links, split)
    assert dec.topology == (cand,)
    assert masked["topology"] == (non, (1, 5))
    assert masked["assign"] == ((2, 6, 6 % 4), (3, i0 + 4, i0))
    assert dec.assign == (i0, i0, 2, i0)
    assert dec.split[0] == ((i0, 1.0),)
    assert dec.split[1] == tuple((j, 0.5) for j in cand)
    assert dec.split[2] == ((2, 1.0),) and (2, 5) in masked["split"]
    c3 = {i0, cand[1]}
    assert [j for j, _ in dec.split[3]] == sorted(c3)
    assert sum(x for _, x in dec.split[3]) == pytest.approx(1.0)
    assert {j for m, j in masked["split"] if m == 3} == set(range(6)) - c3
    dec.validate(sc)


def test_restrict_freezes_started_tasks(sc):
    tl = Timeline(sc)
    allocate_and_apply(sc, tl, make_method("heft").decide(sc))
    assert not tl.run(stop_at_epoch=True)
    started = [m for m in range(sc.n_tasks) if m not in tl.unstarted]
    assert started
    dec, masked = restrict(sc, tl, [0] * 4, [], [[1.0, 0.0, 0.0, 0.0]] * 4)
    for m in started:
        assert dec.assign[m] == tl.assign[m] and dec.split[m] == tuple(tl.split[m])
    for m in tl.unstarted:
        assert dec.assign[m] == 0 and dec.split[m] == ((0, 1.0),)
    assert masked == {"assign": (), "topology": (), "split": ()}


def test_env_codec_and_policy_decisions_are_restrict(sc):
    from dualgraph.env import UAVTaskAllocationEnv

    env = UAVTaskAllocationEnv(scenarios=[sc], max_uavs=6, max_tasks=5)
    env.reset(seed=0)
    env.action_space.seed(0)
    u = env.unwrapped
    for _ in range(5):
        a = env.action_space.sample()
        links = [u._static.pairs[k] for k, bit in enumerate(a["topology"]) if bit]
        expected = restrict(sc, u.timeline, a["assign"].tolist(), links, a["split"].tolist())
        assert u.action_to_decision(a) == expected


def test_policy_actions_to_decision_is_restrict(sc):
    import torch

    from dualgraph.env.observation import build_observation, obs_static
    from dualgraph.nn.method import actions_to_decision
    from dualgraph.nn.policy import DualGraphPolicy, PolicyConfig

    pol = DualGraphPolicy(PolicyConfig()).eval()
    obs = build_observation(obs_static(sc, sc.n_tasks, sc.n_uavs), Timeline(sc))
    act, _ = pol.act(obs, mode="sample", k=1, generator=torch.Generator().manual_seed(1))
    n, m = sc.n_uavs, sc.n_tasks
    adj = act.adj[0, :n, :n].numpy()
    links = [(i, j) for i in range(n) for j in range(i + 1, n) if adj[i, j]]
    x = act.split[0, :m, :n].numpy().astype(float).tolist()
    expected, _ = restrict(sc, None, act.assign[0, :m].tolist(), links, x)
    assert actions_to_decision(act, sc, None) == expected
    expected.validate(sc)
