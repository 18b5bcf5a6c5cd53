"""The improved recipe's pieces: shared-baseline advantages, acting rows, the aware split prior, features."""

from __future__ import annotations

import numpy as np
import torch

from dualgraph import generate_scenario
from dualgraph.baselines.rules import DecisionRule
from dualgraph.env.observation import build_observation, obs_static
from dualgraph.nn.layers import masked_softmax
from dualgraph.nn.policy import DualGraphPolicy, obs_to_batch
from dualgraph.physics.timeline import Timeline
from dualgraph.rl.groups import acting_rows, collect_groups, group_advantages
from dualgraph.rl.stages import make_plain_envs


def test_group_advantages_zero_mean_per_group():
    rng = np.random.default_rng(0)
    ret = rng.normal(size=12) * 5 + np.repeat([0.0, 10.0, -7.0], 4)
    grp = np.repeat(np.arange(3), 4)
    adv = group_advantages(ret, grp)
    for g in range(3):
        assert abs(adv[grp == g].mean()) < 1e-12
    # the scenario offset (10, -7) cancels: same advantages as without it
    np.testing.assert_allclose(adv, group_advantages(ret - np.repeat([0.0, 10.0, -7.0], 4), grp))


def test_acting_rows():
    pend = np.array([1, 1, 0, 1], dtype=np.float32)
    nxt = np.array([0, 1, 0, 0], dtype=np.float32)
    assert acting_rows(pend, nxt).tolist() == [True, False, False, True]
    assert acting_rows(pend, None).tolist() == [True, True, False, True]


def _obs(seed: int, m: int = 6):
    sc = generate_scenario(np.random.default_rng(seed), n_uavs=5, n_tasks=m, complexity=0.5)
    return sc, build_observation(obs_static(sc, m, 5), Timeline(sc))


def test_masked_rows_get_no_gradient():
    torch.manual_seed(0)
    pol = DualGraphPolicy(features="heft", split_prior="aware")
    _, obs = _obs(1)
    g = obs_to_batch(obs)
    act, _ = pol.act(g, mode="sample", k=1, generator=torch.Generator().manual_seed(0))
    rows = torch.zeros_like(g.pending)
    rows[0, 2] = True
    lp, _ = pol.log_prob_entropy(g, pol.encode(g), act, rows)
    assert torch.isfinite(lp).all()
    # the gradient of the Y term w.r.t. the Y logits is zero off the acting row
    from dualgraph.nn.heads import categorical_logp_entropy

    ly = pol.assign_head(pol.encode(g), g).detach().requires_grad_(True)
    lpy, _ = categorical_logp_entropy(ly, act.assign, (rows & g.pending).float())
    lpy.sum().backward()
    grad = ly.grad[0].abs().sum(-1)
    assert grad[2] > 0
    assert torch.all(grad[torch.arange(6) != 2] == 0)
    # the rows mask changes the joint log-prob: all-pending rows give another value
    lp_all, _ = pol.log_prob_entropy(g, pol.encode(g), act)
    assert not torch.allclose(lp, lp_all)


def test_aware_prior_is_the_aware_rule():
    pol = DualGraphPolicy(features="heft", split_prior="aware", topology="all")
    for seed in range(3):
        sc, obs = _obs(seed)
        g = obs_to_batch(obs)
        assign = torch.tensor([[0, 1, 2, 3, 4, 0]])
        logits, support = pol.split_head(pol.encode(g), g, assign, g.cand_adj)
        p = masked_softmax(logits, support)[0].detach().numpy()
        _, rows = DecisionRule("all", "aware").table(sc)
        for m in range(6):
            ref = np.zeros(5)
            for j, v in rows[m][int(assign[0, m])]:
                ref[j] = v
            np.testing.assert_allclose(p[m], ref, atol=1e-6)


def test_collect_groups_shares_scenarios():
    pol = DualGraphPolicy(features="heft", split_prior="aware")
    envs = make_plain_envs(4, {"n_uavs": 5, "n_tasks": [2, 4]})
    out = collect_groups(pol, envs, 2, [11, 12], torch.Generator().manual_seed(0))
    assert len(out["episodes"]) == 4
    assert envs[0].scenario == envs[1].scenario and envs[2].scenario == envs[3].scenario
    assert envs[0].scenario != envs[2].scenario
    n = out["log_prob"].shape[0]
    assert out["rows"].shape[0] == n == out["advantages"].shape[0]
    # groups of two: each group's episodes get R - mean R = +d and -d, so the advantages are symmetric
    adv = {round(float(a), 9) for a in out["advantages"]}
    assert adv == {-a for a in adv}
    envs.close()


def test_method_names_of_the_references():
    from dualgraph.baselines import make_method
    from dualgraph.baselines.oracle import STRONG_RULE

    sc = generate_scenario(np.random.default_rng(3), n_uavs=5, n_tasks=3, complexity=0.5)
    assert make_method("oracle").rule == STRONG_RULE and make_method("oracle").name == "oracle"
    assert (
        make_method("oracle_greedy").rule == DecisionRule()
        and make_method("oracle_greedy").name == "oracle_greedy"
    )
    heft_all = make_method("heft_all")
    assert heft_all.name == "heft_all" and heft_all.decide(sc).topology == sc.candidate_pairs


def test_assignment_values_agree_with_the_oracle():
    from dualgraph.baselines import make_method
    from dualgraph.baselines.oracle import assignment_values

    for seed in range(3):
        sc = generate_scenario(np.random.default_rng(seed), n_uavs=4, n_tasks=4, complexity=0.5)
        best, q = assignment_values(sc)
        assert list(best) == list(make_method("oracle").decide(sc).assign)
        top = np.nanmax(q, axis=1)
        np.testing.assert_allclose(top, top[0])  # every row's best is the global best
        for m, i in enumerate(best):
            assert q[m, i] == top[0]


def test_recipes_compose(tmp_path):
    from pathlib import Path

    from hydra import compose, initialize_config_dir
    from hydra.utils import instantiate

    configs = str(Path(__file__).resolve().parent.parent / "configs")
    with initialize_config_dir(config_dir=configs, version_base="1.3"):
        default = compose("config")
        paper = compose("config", overrides=["recipe=paper"])
        quick = compose("config", overrides=["train=quick"])
        sweep = compose("config", overrides=["experiment=completion"])
    pc = instantiate(default.model)
    assert (pc.features, pc.split_prior, pc.split_entropy) == ("heft", "aware", False)
    assert (
        instantiate(default.algo).baseline == "shared" and instantiate(default.train).imitation_episodes > 0
    )
    pp = instantiate(paper.model)
    assert (pp.features, pp.split_prior, pp.concentration) == ("paper", "none", 20.0)
    assert instantiate(paper.algo).baseline == "critic"
    tp = instantiate(paper.train)
    assert (tp.imitation_episodes, tp.assign_updates, tp.joint_updates, tp.assign_split) == (
        0,
        200,
        600,
        "mean",
    )
    assert instantiate(quick.train).imitation_episodes == 0  # the smoke budget wins over the recipe's
    assert sweep.recipe_name == "paper"  # the committed sweeps are the paper recipe's


def test_imitation_stage_runs_and_keeps_the_best_weights():
    from dualgraph.rl.imitation import ImitationConfig, collect, fit, regret

    env = {"n_uavs": 4, "n_tasks": [1, 3]}
    data = collect(env, [1, 2, 3, 4], None, jobs=1, torch_seed=0)
    local = collect(env, [1, 2, 3, 4], None, jobs=1, torch_seed=0, labels=("local", 1, 1))
    assert len(local) == len(data)  # the expert plays the labels' argmax: same episodes at M <= 3 here
    val = collect(env, [5, 6], None, jobs=1, torch_seed=1)
    assert len(data) >= 4 and all(np.isnan(q).all(-1).sum() < q.shape[0] for q in data.q)
    torch.manual_seed(0)
    pol = DualGraphPolicy(features="heft", split_prior="aware")
    before = regret(pol, *val.tensors())
    stats = fit(pol, data, val, ImitationConfig(epochs=3, batch=8), torch.Generator().manual_seed(0))
    after = regret(pol, *val.tensors())
    assert after[1] == stats["val_regret"] and after[1] <= before[1] + 1e-12


def test_local_labels_bound_the_exhaustive_ones():
    """Local-search values are a max over a subset of the exhaustive one's assignments: never above it,
    every pending row filled, started rows NaN; the local argmax's objective is its table's best; started
    from the exhaustive optimum it keeps it."""
    from dualgraph.baselines.oracle import assignment_values, local_assignment_values

    for seed in range(4):
        sc = generate_scenario(np.random.default_rng(seed), n_uavs=4, n_tasks=5, complexity=0.5)
        tl = Timeline(sc)
        best, q = assignment_values(sc, tl)
        for refine in (0, 1):
            arg, ql, sims = local_assignment_values(sc, tl, refine=refine)
            assert sims < 4**5
            assert not np.isnan(ql).any() and (ql <= q + 1e-12).all()
            assert ql[np.arange(5), arg].min() == ql.max()
        _, ql, _ = local_assignment_values(sc, tl, starts=[best], refine=0)
        assert ql.max() == q.max()
    # mid-episode: started tasks are not relabelled
    from dualgraph.env import UAVTaskAllocationEnv
    from dualgraph.rl.imitation import label_state

    env = UAVTaskAllocationEnv(n_uavs=5, n_tasks=6)
    env.reset(seed=3)
    env.step(env.decision_to_action(DecisionRule("all", "aware").build(env.scenario, [0, 1, 2, 3, 4, 0])))
    started = [m for m in range(6) if m not in env.timeline.unstarted]
    w = (env.omega1, env.omega2)
    _, ql = label_state(env.scenario, env.timeline, w, ("local", 0, 1))
    _, q = label_state(env.scenario, env.timeline, w, ("exhaustive", 0, 0))
    assert started and np.isnan(ql[started]).all() and np.isnan(q[started]).all()
    pend = list(env.timeline.unstarted)
    assert (ql[pend] <= q[pend] + 1e-12).all()
    # at most exhaustive_upto pending tasks: the exhaustive values themselves
    _, qe = label_state(env.scenario, env.timeline, w, ("local", len(pend), 1))
    np.testing.assert_array_equal(qe, q)


def test_local_labels_reject_bad_settings():
    import pytest

    from dualgraph.baselines.oracle import local_assignment_values
    from dualgraph.rl.imitation import ImitationConfig

    sc = generate_scenario(np.random.default_rng(0), n_uavs=3, n_tasks=2, complexity=0.5)
    with pytest.raises(ValueError, match="max_sweeps"):
        local_assignment_values(sc, max_sweeps=0)
    with pytest.raises(ValueError, match="refine"):
        local_assignment_values(sc, refine=-1)
    with pytest.raises(ValueError, match="starts"):
        local_assignment_values(sc, starts=[[0, 7]])
    with pytest.raises(ValueError, match="starts: each start assigns all 2 tasks"):
        local_assignment_values(sc, starts=[[0]])
    with pytest.raises(ValueError, match="starts"):
        local_assignment_values(sc, heft_start=False)
    with pytest.raises(ValueError, match="labels"):
        ImitationConfig(labels="greedy")
    with pytest.raises(ValueError, match="exhaustive_upto"):
        ImitationConfig(labels="local", exhaustive_upto=-1)
