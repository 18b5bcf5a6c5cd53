from __future__ import annotations

import numpy as np
import pytest
import torch

from dualgraph import Scenario, generate_scenario
from dualgraph.env import UAVTaskAllocationEnv
from dualgraph.nn import Actions, DualGraphPolicy, obs_to_batch
from dualgraph.nn.heads import dirichlet_logp_entropy, dirichlet_params, sample_dirichlet
from dualgraph.nn.layers import masked_softmax
from dualgraph.nn.predictor import prediction_loss
from dualgraph.rl.ppo import gae

torch.set_num_threads(1)


def obs_for(sc: Scenario, max_tasks=None, max_uavs=None):
    env = UAVTaskAllocationEnv([sc], max_tasks=max_tasks, max_uavs=max_uavs)
    obs, _ = env.reset(seed=0)
    return obs


def permute_scenario(sc: Scenario, pu: np.ndarray, pt: np.ndarray) -> Scenario:
    """Relabel UAVs by ``pu`` and tasks by ``pt`` (new index k holds old index p[k])."""
    inv_u, inv_t = np.argsort(pu), np.argsort(pt)
    links = tuple(
        type(lk)(i=min(inv_u[lk.i], inv_u[lk.j]), j=max(inv_u[lk.i], inv_u[lk.j]), gain=lk.gain, los=lk.los)
        for lk in sc.links
    )
    deps = tuple((int(inv_t[p]), int(inv_t[m])) for p, m in sc.deps)
    return Scenario(
        uavs=tuple(sc.uavs[k] for k in pu), tasks=tuple(sc.tasks[k] for k in pt), deps=deps, links=links
    )


@pytest.fixture(scope="module")
def policy():
    torch.manual_seed(0)
    return DualGraphPolicy().eval()


@pytest.mark.parametrize("encoder", ["attention", "gnn", "mlp"])
def test_permutation_equivariance(encoder):
    torch.manual_seed(1)
    pol = DualGraphPolicy(encoder=encoder).eval()
    sc = generate_scenario(np.random.default_rng(3), 5, 6, 0.5)
    pu, pt = np.array([3, 0, 4, 1, 2]), np.array([5, 2, 0, 1, 4, 3])
    g1, g2 = obs_to_batch(obs_for(sc)), obs_to_batch(obs_for(permute_scenario(sc, pu, pt)))
    with torch.no_grad():
        e1, e2 = pol.encode(g1), pol.encode(g2)
        torch.testing.assert_close(e2.z_uav[0], e1.z_uav[0][pu], atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(e2.z_task[0], e1.z_task[0][pt], atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(e2.z_graph, e1.z_graph, atol=1e-4, rtol=1e-4)
        y1, y2 = pol.assign_head(e1, g1)[0], pol.assign_head(e2, g2)[0]
        torch.testing.assert_close(y2, y1[pt][:, pu], atol=1e-4, rtol=1e-4)
        a1, a2 = pol.topology_head(e1, g1)[0], pol.topology_head(e2, g2)[0]
        torch.testing.assert_close(a2, a1[pu][:, pu], atol=1e-4, rtol=1e-4)
        torch.testing.assert_close(a1, a1.T, atol=1e-5, rtol=1e-5)  # symmetric


def test_padding_does_not_change_outputs(policy):
    sc = generate_scenario(np.random.default_rng(5), 4, 3, 0.7)
    g1 = obs_to_batch(obs_for(sc))
    g2 = obs_to_batch(obs_for(sc, max_tasks=7, max_uavs=6))
    with torch.no_grad():
        e1, e2 = policy.encode(g1), policy.encode(g2)
        torch.testing.assert_close(e2.z_uav[0, :4], e1.z_uav[0], atol=1e-5, rtol=1e-5)
        torch.testing.assert_close(e2.z_task[0, :3], e1.z_task[0], atol=1e-5, rtol=1e-5)
        assert torch.all(e2.z_uav[0, 4:] == 0) and torch.all(
            e2.z_task[0, 3:] == 0
        )  # padded rows exactly zero
        torch.testing.assert_close(e2.z_graph, e1.z_graph, atol=1e-5, rtol=1e-5)
        y1, y2 = policy.assign_head(e1, g1), policy.assign_head(e2, g2)
        torch.testing.assert_close(
            torch.softmax(y2[0, :3], -1)[:, :4], torch.softmax(y1[0], -1), atol=1e-5, rtol=1e-5
        )
        t1, _ = policy.predict(g1, e1, policy.sample(g1, e1, greedy=True))
        t2, _ = policy.predict(g2, e2, policy.sample(g2, e2, greedy=True))
        torch.testing.assert_close(t1, t2, atol=1e-4, rtol=1e-4)


def test_no_nan_with_fully_masked_rows(policy):
    assert torch.all(masked_softmax(torch.randn(2, 3), torch.zeros(2, 3, dtype=torch.bool)) == 0)
    sc = generate_scenario(np.random.default_rng(0), 1, 1, 0.0)  # one UAV: no neighbour, one pair slot padded
    g = obs_to_batch(obs_for(sc))
    g.pending[:] = False  # nothing pending: every Y / X row masked
    act, info = policy.act(g, k=4, generator=torch.Generator().manual_seed(0))
    for v in (*info.values(), act.split):
        assert torch.isfinite(v).all()
    lp, ent, val = policy.evaluate_actions(g, act)
    assert torch.isfinite(lp).all() and torch.isfinite(ent).all() and torch.isfinite(val).all()


def test_evaluate_actions_reproduces_log_prob(policy):
    rng = np.random.default_rng(2)
    obs = [obs_for(generate_scenario(rng, 5, int(m), 0.5), max_tasks=6) for m in (1, 3, 6)]
    g = obs_to_batch({k: np.stack([o[k] for o in obs]) for k in obs[0]})
    act, info = policy.act(g, k=3, generator=torch.Generator().manual_seed(0))
    lp, _, v = policy.evaluate_actions(g, act)
    torch.testing.assert_close(lp, info["log_prob"], atol=1e-4, rtol=1e-5)
    torch.testing.assert_close(v, info["value"])
    # the env round trip keeps the action
    back = Actions.from_env(act.to_env())
    torch.testing.assert_close(policy.evaluate_actions(g, back)[0], lp, atol=1e-4, rtol=1e-4)


def test_dirichlet_log_prob_matches_torch():
    torch.manual_seed(0)
    logits = torch.randn(2, 3, 4)
    support = torch.tensor([[1, 1, 1, 1], [1, 0, 1, 0], [1, 0, 0, 0]], dtype=torch.bool).expand(2, 3, 4)
    alpha = dirichlet_params(logits, support, torch.tensor(2.0))
    x = sample_dirichlet(alpha, support, torch.Generator().manual_seed(0))
    assert torch.allclose(x.sum(-1), torch.ones(2, 3)) and torch.all(x[~support] == 0)
    rows = torch.ones(2, 3, dtype=torch.bool)
    lp, ent = dirichlet_logp_entropy(alpha, x, support, rows)
    ref_lp = ref_ent = 0.0
    for r in range(3):
        s = support[0, r]
        if s.sum() < 2:
            continue
        d = torch.distributions.Dirichlet(alpha[0, r][s])
        ref_lp = ref_lp + d.log_prob(x[0, r][s])
        ref_ent = ref_ent + d.entropy()
    torch.testing.assert_close(lp[0], ref_lp, atol=1e-4, rtol=1e-4)
    torch.testing.assert_close(ent[0], ref_ent, atol=1e-4, rtol=1e-4)


def test_gae_matches_naive_loop():
    g = torch.Generator().manual_seed(0)
    t_len, e = 7, 3
    r, v = torch.randn(t_len, e, generator=g), torch.randn(t_len, e, generator=g)
    d = torch.rand(t_len, e, generator=g) < 0.3
    nv = torch.randn(e, generator=g)
    for gamma, lam in ((1.0, 1.0), (0.9, 0.8)):
        adv, ret = gae(r, v, d, nv, gamma, lam)
        for k in range(e):
            for t in range(t_len):  # naive: sum of discounted TD errors until the episode ends
                acc, w = 0.0, 1.0
                for u in range(t, t_len):
                    nxt = nv[k] if u == t_len - 1 else v[u + 1, k]
                    delta = r[u, k] + gamma * nxt * (1 - float(d[u, k])) - v[u, k]
                    acc += w * delta
                    if d[u, k]:
                        break
                    w *= gamma * lam
                assert adv[t, k].item() == pytest.approx(float(acc), abs=1e-5)
        torch.testing.assert_close(ret, adv + v)
    adv, _ = gae(r, v, torch.ones_like(d), nv, 1.0, 1.0)  # every step terminal: A = r - V
    torch.testing.assert_close(adv, r - v)


def test_predictor_loss_falls_on_fixed_dataset():
    torch.manual_seed(0)
    pol = DualGraphPolicy(hidden=32, rounds=2)
    rng = np.random.default_rng(0)
    obs = [obs_for(generate_scenario(rng, 5, 4, 0.5), max_tasks=4) for _ in range(16)]
    g = obs_to_batch({k: np.stack([o[k] for o in obs]) for k in obs[0]})
    with torch.no_grad():
        act = pol.sample(g, pol.encode(g), gen=torch.Generator().manual_seed(0))
    t_true = 20 + 10 * torch.rand(16, generator=torch.Generator().manual_seed(1))
    f_true = t_true[:, None] * torch.linspace(0.5, 1.0, 4)
    opt = torch.optim.Adam(pol.parameters(), lr=3e-3)
    losses = []
    for _ in range(60):
        t_hat, f_hat = pol.predict(g, pol.encode(g), act)
        loss = prediction_loss(t_hat, f_hat, t_true, f_true, g.pending.float())
        opt.zero_grad()
        loss.backward()
        opt.step()
        losses.append(loss.item())
    assert losses[-1] < 0.2 * losses[0]
