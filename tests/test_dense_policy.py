"""The compiled dense forward of the assignment logits (``nn.dense``) against the torch policy (the
reference): the same logits to float32 rounding on every encoder kind, feature set, size and state, and the
same learned-search decisions."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from dualgraph import generate_scenario
from dualgraph.env.observation import build_observation, obs_static
from dualgraph.nn.dense import DTYPES, NEG, DenseAssign, dense_assign
from dualgraph.nn.method import PolicyMethod
from dualgraph.nn.policy import DualGraphPolicy, obs_to_batch
from dualgraph.nn.search import learned_search, policy_prior
from dualgraph.physics.allocation import allocate
from dualgraph.physics.decision import pending_loads
from dualgraph.physics.timeline import Timeline


def sc_of(seed: int, n: int, m: int, c: float = 0.3):
    return generate_scenario(np.random.default_rng([23, seed]), n_uavs=n, n_tasks=m, complexity=c)


def states(sc, policy):
    """t = 0 and up to two later decision epochs of the policy's own decisions."""
    out, tl = [Timeline(sc)], Timeline(sc)
    method = PolicyMethod(policy, plan="epoch")
    for _ in range(2):
        dec = method.decide(sc, tl)
        tl.apply(dec.assign, dec.split, allocate(sc, pending_loads(dec, tl.unstarted)).rates)
        if tl.run(stop_at_epoch=True):
            break
        out.append(tl.fork())
    return out


def eager_logits(policy, obs) -> np.ndarray:
    g = obs_to_batch(obs)
    with torch.no_grad():
        return policy.assign_head(policy.encode(g), g)[0].double().numpy()


def check_agree(policy, sc, tl, pad_uavs: int = 0):
    """Both kernel dtypes against the eager torch policy (float32) and each other."""
    n = sc.n_uavs
    obs = build_observation(obs_static(sc, sc.n_tasks, max(n, 2) + pad_uavs), tl)
    ref = eager_logits(policy, obs)
    got = {dt: DenseAssign(policy, dt)(obs) for dt in DTYPES}
    for dt, z in got.items():
        assert z.shape == ref.shape and z.dtype == np.float64, dt
        np.testing.assert_allclose(z[:, :n], ref[:, :n], atol=1e-4, rtol=1e-5, err_msg=dt)
        assert np.all(z[:, n:] == NEG), dt  # padded UAVs: the masked logit
    np.testing.assert_allclose(got["float32"][:, :n], got["float64"][:, :n], atol=1e-4, rtol=1e-5)


def test_dense_logits_agree_with_the_torch_policy_at_t0_and_mid_episode(shipped):
    """The shipped checkpoint (attention encoder, HEFT pair features): every task row, every real UAV
    column, at 1 to 10 UAVs (one UAV: padded to two), 1 to 16 tasks, at t = 0 and at later epochs (started
    tasks, busy UAVs, moved positions); padded columns are the masked logit."""
    for seed, (n, m) in enumerate(((1, 3), (2, 1), (5, 6), (3, 8), (10, 16))):
        sc = sc_of(seed, n, m, c=0.2 + 0.15 * seed)
        for tl in states(sc, shipped):
            check_agree(shipped, sc, tl)
        check_agree(shipped, sc, Timeline(sc), pad_uavs=2)


@pytest.mark.parametrize("kind", ["attention", "gnn", "mlp"])
@pytest.mark.parametrize("features", ["paper", "heft"])
def test_dense_logits_agree_for_every_encoder_kind_and_feature_set(kind, features):
    """Random weights (seeded) of each encoder kind (the GNN ablation: equal-weight aggregation, the MLP
    ablation: no message passing) and both pair-feature sets (3 or 7 columns)."""
    torch.manual_seed(3)
    policy = DualGraphPolicy(encoder=kind, features=features, rounds=2, layers=1, hidden=32, heads=2).eval()
    for seed, (n, m) in enumerate(((4, 5), (6, 3))):
        sc = sc_of(100 + seed, n, m)
        for tl in states(sc, policy)[:2]:
            check_agree(policy, sc, tl)


def test_dense_prior_is_the_eager_prior_and_the_search_decides_the_same(shipped):
    """``policy_prior(dense=True)`` is the eager log-softmax to float32 rounding, rows summing to one;
    the learned search on it takes the same decision as on the traced logits (a budgeted and an
    unbudgeted search)."""
    assert dense_assign(shipped) is dense_assign(shipped)  # built once per policy and dtype
    assert dense_assign(shipped).dtype == np.float32 and dense_assign(shipped, "float64").dtype == np.float64
    for seed, (n, m) in enumerate(((5, 6), (4, 3), (7, 9))):
        sc = sc_of(200 + seed, n, m)
        lp_d, dec, g = policy_prior(shipped, sc, None, own=False, dense=True)
        lp_e, _, _ = policy_prior(shipped, sc, None, own=False)
        assert dec is None and g is None
        np.testing.assert_allclose(lp_d, lp_e, atol=1e-4)
        np.testing.assert_allclose(np.exp(lp_d).sum(-1), 1.0, atol=1e-12)
        for budget in (20, None) if n * m <= 30 else (40,):
            a = learned_search(shipped, sc, max_evals=budget, own=False, dense=True)
            b = learned_search(shipped, sc, max_evals=budget, own=False, traced=True)
            assert a.decision.assign == b.decision.assign and a.evals == b.evals


def test_dense_float32_and_float64_searches_decide_the_same(shipped):
    """The float32 kernel (the default) and the float64 one give the learned search the same decisions and
    simulation counts (their logits differ by float32 rounding only, ``check_agree``)."""
    from dualgraph.nn import search

    with pytest.MonkeyPatch.context() as mp:
        res = {}
        for dt in DTYPES:
            mp.setattr(search, "dense_assign", lambda p, dt=dt: dense_assign(p, dt))
            res[dt] = [
                search.learned_search(shipped, sc_of(400 + s, n, m), max_evals=40, own=False, dense=True)
                for s, (n, m) in enumerate(((5, 4), (5, 6), (8, 10)))
            ]
        for a, b in zip(res["float32"], res["float64"], strict=True):
            assert a.decision.assign == b.decision.assign and a.evals == b.evals


def test_dense_refuses_an_unknown_dtype(shipped):
    with pytest.raises(ValueError, match=r"dtype: must be one of \('float32', 'float64'\), got 'float16'"):
        DenseAssign(shipped, "float16")


def test_dense_rejects_a_batched_observation(shipped):
    sc = sc_of(300, 3, 2)
    obs = build_observation(obs_static(sc, 2, 3), Timeline(sc))
    batched = {k: np.asarray(v)[None] for k, v in obs.items()}
    with pytest.raises(ValueError, match="obs: one observation"):
        DenseAssign(shipped)(batched)


def test_dense_refuses_a_layernorm_eps_it_does_not_compute():
    """The kernel's LayerNorm uses torch's default eps 1e-5; a policy with another eps is refused by name
    instead of giving slightly different logits."""
    torch.manual_seed(4)
    policy = DualGraphPolicy(rounds=1, layers=1, hidden=16, heads=2).eval()
    policy.encoder.uav_rounds[0].norm.eps = 1e-6
    with pytest.raises(ValueError, match=r"policy.encoder.uav_rounds.0.norm: LayerNorm eps 1e-06"):
        DenseAssign(policy)
