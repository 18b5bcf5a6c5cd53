"""The env and the policy in other people's code: gymnasium's checkers and vector envs, TorchRL (GymEnv,
GymWrapper, SerialEnv / ParallelEnv, check_env_specs, a PPO update), Stable-Baselines3 (check_env on the
flat wrappers, a PPO run), and the evaluation API used by a new method."""

from __future__ import annotations

import warnings
from pathlib import Path

import gymnasium as gym
import numpy as np
import pytest
import torch

import dualgraph.env  # noqa: F401  (registers the env id)
from dualgraph.env import ENV_ID, FINAL_INFO_KEYS, RESET_INFO_KEYS, STEP_INFO_KEYS, STEP_INFO_OBJECTS
from dualgraph.env.wrappers import FlatAction, flat_env

ROOT = Path(__file__).resolve().parents[1]
# torchrl 0.15 warns about its own weight-updater classes when torchrl.collectors is imported
pytestmark = pytest.mark.filterwarnings("ignore:Creating .*WeightUpdater.*:DeprecationWarning")
SMALL = {"n_uavs": 3, "n_tasks": (2, 3)}
RESERVED = {"done", "terminated", "truncated", "reward", "action", "next", "observation", "info"}


def make_small(**kw) -> gym.Env:
    return gym.make(ENV_ID, **{**SMALL, **kw})


@pytest.fixture(autouse=True)
def one_thread():
    old = torch.get_num_threads()
    torch.set_num_threads(1)
    yield
    torch.set_num_threads(old)


# ---------------------------------------------------------------------------------------------- gymnasium
def test_gymnasium_checker_passes_on_the_env_and_the_flat_wrappers():
    from gymnasium.utils.env_checker import check_env

    raw = make_small().unwrapped
    for env in (raw, flat_env(raw), flat_env(raw, mode="multidiscrete")):
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            # a wrapped env always gets this one note from gymnasium's checker, nothing else may warn
            warnings.filterwarnings("ignore", message=".*is different from the unwrapped version")
            check_env(env, skip_render_check=True)


def test_observation_keys_avoid_the_names_rl_libraries_reserve():
    keys = set(make_small().observation_space.spaces)
    assert not keys & RESERVED
    assert "finished" in keys  # the finished-tasks mask


def test_info_holds_the_documented_keys_as_numpy_scalars_at_every_step():
    env = make_small(predictor_labels=True)
    _, info = env.reset(seed=1)
    assert set(info) == set(RESET_INFO_KEYS)
    assert all(isinstance(v, np.generic) for v in info.values())
    done, steps = False, 0
    while not done:
        _, _, done, _, info = env.step(env.action_space.sample())
        steps += 1
        for k, t in STEP_INFO_KEYS.items():
            assert type(info[k]) is t, (k, type(info[k]))
        assert set(STEP_INFO_OBJECTS) <= set(info)
        assert isinstance(info["label_makespan"], np.float64)
        assert set(FINAL_INFO_KEYS) <= set(info) or not done
        assert not set(FINAL_INFO_KEYS) & set(info) or done
    assert steps >= 1 and info["makespan"] == info["outcome"].makespan
    assert isinstance(info["n_success"], np.int64) and isinstance(info["weighted_success"], np.float64)


# ---------------------------------------------------------------------------------------------- FlatAction
def test_flat_box_action_maps_as_documented():
    env = FlatAction(make_small(n_tasks=3))
    env.reset(seed=0)
    mt, nu, p = 3, 3, 3
    assert env.action_space.shape == (2 * mt * nu + p,) and env.action_space.low.min() == -1.0
    scores = np.full((mt, nu), -1.0)
    scores[0, 2] = scores[1, 0] = scores[2, 1] = 0.5
    topo = np.array([0.3, -0.2, 0.0])
    split = np.linspace(-1.0, 1.0, mt * nu)
    d = env.action(np.concatenate([scores.ravel(), topo, split]).astype(np.float32))
    assert d["assign"].tolist() == [2, 0, 1]
    assert d["topology"].tolist() == [1, 0, 0]  # value > 0
    np.testing.assert_allclose(d["split"].ravel(), (split + 1.0) / 2.0, atol=1e-6)
    assert env.action_space.contains(env.reverse_action(d))
    assert env.action(np.full(env.action_space.shape, 7.0))["split"].max() == 1.0  # clipped


def test_flat_actions_round_trip_and_bad_flat_actions_raise():
    for mode in ("box", "multidiscrete"):
        env = FlatAction(make_small(n_tasks=3), mode=mode, split_levels=4)
        env.reset(seed=0)
        for _ in range(5):
            a = env.unwrapped.action_space.sample()
            back = env.action(env.reverse_action(a))
            assert all(np.array_equal(back[k], a[k]) for k in ("assign", "topology"))
            tol = 1e-6 if mode == "box" else 1 / 8 + 1e-6
            assert np.abs(back["split"] - a["split"]).max() <= tol
            assert env.unwrapped.action_space.contains(back)
        with pytest.raises(ValueError, match="shape"):
            env.step(np.zeros(3))
        with pytest.raises(ValueError, match="finite"):
            env.step(np.full(env.action_space.shape, np.nan))
    with pytest.raises(ValueError, match="mode"):
        FlatAction(make_small(), mode="onehot")
    with pytest.raises(ValueError, match="split_levels"):
        FlatAction(make_small(), mode="multidiscrete", split_levels=0)
    with pytest.raises(ValueError, match="0..nvec-1"):
        md = FlatAction(make_small(n_tasks=3), mode="multidiscrete")
        md.reset(seed=0)
        md.step(md.action_space.nvec)


def test_flat_env_runs_an_episode_as_the_dict_env_does():
    """The same decision through the flat wrappers and through the Dict env gives the same episode."""
    from dualgraph.baselines import make_method

    heft = make_method("heft")
    flat, plain = flat_env(make_small(n_tasks=3)), make_small(n_tasks=3)
    fa = flat.env  # the FlatAction below FlattenObservation
    flat.reset(seed=4)
    plain.reset(seed=4)
    done = False
    while not done:
        a = heft.act(plain)
        _, r1, done, _, i1 = plain.step(a)
        _, r2, done2, _, i2 = flat.step(fa.reverse_action(a))
        assert r1 == r2 and done == done2 and i1["decision"] == i2["decision"]


# ---------------------------------------------------------------------------------------------- vector envs
@pytest.mark.parametrize("mode", ["sync", "async"])
def test_act_env_takes_a_vector_envs_observation_and_its_action_steps_it(mode):
    from dualgraph.nn.policy import DualGraphPolicy

    policy = DualGraphPolicy.from_checkpoint(ROOT / "checkpoints" / "default.pt")
    envs = gym.make_vec(ENV_ID, num_envs=2, vectorization_mode=mode, **SMALL)
    try:
        obs, _ = envs.reset(seed=0)
        for _ in range(4):
            action = policy.act_env(obs)
            assert action["assign"].shape == (2, 3) and action["split"].shape == (2, 3, 3)
            assert envs.action_space.contains(action)
            single = policy.act_env({k: v[1] for k, v in obs.items()})
            assert all(np.array_equal(action[k][1], single[k]) for k in ("assign", "topology"))
            np.testing.assert_allclose(action["split"][1], single["split"], atol=1e-5)
            obs, rewards, term, trunc, infos = envs.step(action)
            assert rewards.shape == (2,) and infos["epoch"].dtype == np.int64  # reset and step info
    finally:
        envs.close()


# ---------------------------------------------------------------------------------------------- TorchRL
def _torchrl_env():
    """A TorchRL ``GymEnv`` that also reads the numeric ``info`` keys (module level: ParallelEnv pickles
    it)."""
    from torchrl.data import Unbounded
    from torchrl.envs import GymEnv
    from torchrl.envs.libs.gym import default_info_dict_reader

    env = GymEnv(ENV_ID, **SMALL)
    spec = {k: Unbounded((), dtype=getattr(torch, np.dtype(t).name)) for k, t in STEP_INFO_KEYS.items()}
    env.set_info_dict_reader(default_info_dict_reader(list(STEP_INFO_KEYS), spec=spec))
    return env


def test_torchrl_wraps_the_env_and_checks_its_specs():
    from torchrl.envs import GymWrapper, SerialEnv
    from torchrl.envs.utils import check_env_specs

    env = _torchrl_env()
    check_env_specs(env, seed=0)
    td = env.rollout(8, break_when_any_done=False)
    assert td.shape == (8,) and td["next", "done"].any()  # the episodes (2..3 steps) end and reset
    assert td["next", "lambda2"].dtype == torch.float64 and td["next", "finished"].shape == (8, 3)
    check_env_specs(GymWrapper(make_small()), seed=0)
    serial = SerialEnv(2, _torchrl_env)
    check_env_specs(serial, seed=0)
    assert serial.rollout(3, break_when_any_done=False).shape == (2, 3)
    serial.close()


def test_torchrl_parallel_env():
    from torchrl.envs import ParallelEnv
    from torchrl.envs.utils import check_env_specs

    par = ParallelEnv(2, _torchrl_env)
    try:
        check_env_specs(par, seed=0)
        td = par.rollout(3, break_when_any_done=False)
        assert td.shape == (2, 3) and td["next", "connected"].dtype == torch.bool
    finally:
        par.close()


def test_torchrl_ppo_trains_on_the_flat_env():
    from tensordict.nn import NormalParamExtractor, TensorDictModule
    from torch import nn
    from torchrl.collectors import Collector
    from torchrl.envs import GymWrapper
    from torchrl.modules import ProbabilisticActor, TanhNormal, ValueOperator
    from torchrl.objectives import ClipPPOLoss
    from torchrl.objectives.value import GAE

    torch.manual_seed(0)
    env = GymWrapper(flat_env(make_small()))
    env.set_seed(0)
    n_obs, n_act = env.observation_spec["observation"].shape[-1], env.action_spec.shape[-1]
    net = nn.Sequential(nn.Linear(n_obs, 32), nn.Tanh(), nn.Linear(32, 2 * n_act), NormalParamExtractor())
    actor = ProbabilisticActor(
        TensorDictModule(net, in_keys=["observation"], out_keys=["loc", "scale"]),
        spec=env.action_spec,
        in_keys=["loc", "scale"],
        distribution_class=TanhNormal,
        distribution_kwargs={"low": -1.0, "high": 1.0},
        return_log_prob=True,
    )
    critic = ValueOperator(nn.Sequential(nn.Linear(n_obs, 32), nn.Tanh(), nn.Linear(32, 1)), ["observation"])
    gae, loss = GAE(gamma=0.99, lmbda=0.95, value_network=critic), ClipPPOLoss(actor, critic)
    opt = torch.optim.Adam(loss.parameters(), 3e-4)
    before = [p.detach().clone() for p in loss.parameters()]
    collector = Collector(
        env, actor, frames_per_batch=32, total_frames=64, auto_register_policy_transforms=False
    )
    n_batches = 0
    for batch in collector:
        with torch.no_grad():
            gae(batch)
        out = loss(batch.reshape(-1))
        total = out["loss_objective"] + out["loss_critic"] + out["loss_entropy"]
        assert torch.isfinite(total)
        opt.zero_grad()
        total.backward()
        opt.step()
        n_batches += 1
    collector.shutdown()
    assert n_batches == 2
    assert any(not torch.equal(a, b) for a, b in zip(before, loss.parameters(), strict=True))


# ---------------------------------------------------------------------------------------------- SB3
@pytest.mark.parametrize("mode", ["box", "multidiscrete"])
def test_sb3_check_env_passes_without_warnings_on_the_flat_env(mode):
    from stable_baselines3.common.env_checker import check_env

    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_env(flat_env(make_small(), mode=mode))
    assert not [str(w.message) for w in caught]


def test_sb3_ppo_trains_a_few_hundred_steps_on_the_flat_env():
    from stable_baselines3 import PPO
    from stable_baselines3.common.monitor import Monitor

    env = Monitor(flat_env(make_small()))
    model = PPO("MlpPolicy", env, n_steps=128, batch_size=64, n_epochs=2, seed=0, device="cpu")
    before = [p.detach().clone() for p in model.policy.parameters()]
    model.learn(256)
    assert model.num_timesteps == 256 and len(env.get_episode_rewards()) > 50
    assert any(not torch.equal(a, b) for a, b in zip(before, model.policy.parameters(), strict=True))
    action, _ = model.predict(env.reset(seed=0)[0], deterministic=True)
    assert env.action_space.contains(action)


# ---------------------------------------------------------------------------------------------- evaluation
def test_paired_and_aggregate_take_evaluate_records_and_name_unknown_methods():
    from dualgraph.baselines import make_method
    from dualgraph.evaluation import aggregate, eval_seeds, evaluate, paired

    recs = evaluate([make_method("heft"), make_method("nearest")], seeds=eval_seeds(3), n_uavs=3, n_tasks=2)
    d, _, n = paired(recs, "heft", "nearest", "makespan")
    by_seed = {(r.method, r.seed): r.makespan for r in recs}
    want = np.mean([by_seed["heft", s] - by_seed["nearest", s] for s in eval_seeds(3)])
    assert n == 3 and d == pytest.approx(want)
    assert [r["method"] for r in aggregate(recs, by=("method",))] == ["heft", "nearest"]
    with pytest.raises(ValueError, match=r"'hefty' not in the records \(methods: heft, nearest\)"):
        paired(recs, "hefty", "nearest", "makespan")
    with pytest.raises(ValueError, match="'makespn'"):
        paired(recs, "heft", "nearest", "makespn")
    with pytest.raises(ValueError, match="'colour'"):
        aggregate(recs, by=("colour",))
    assert paired(recs, "heft", "oracle", "makespan", allow_missing=True)[2] == 0


def test_a_duck_typed_method_without_reset_or_name_is_evaluated():
    from dualgraph.evaluation import eval_seeds, evaluate
    from dualgraph.physics.decision import Decision

    class Local:  # no reset, no name: only decide
        def decide(self, scenario, timeline=None):
            assign = [0] * scenario.n_tasks if timeline is None else list(timeline.assign)
            return Decision(tuple(assign), (), tuple(((i, 1.0),) for i in assign))

    recs = evaluate([Local()], seeds=eval_seeds(2), n_uavs=2, n_tasks=2)
    assert [r.method for r in recs] == ["Local", "Local"] and all(r.n_decisions >= 1 for r in recs)
    assert evaluate({"mine": Local()}, seeds=eval_seeds(1), n_uavs=2, n_tasks=2)[0].method == "mine"
    with pytest.raises(TypeError, match="no decide"):
        evaluate([object()], seeds=eval_seeds(1), n_uavs=2, n_tasks=2)


def test_the_custom_method_example_runs_against_heft_and_the_shipped_policy(capsys):
    import importlib.util

    spec = importlib.util.spec_from_file_location("custom_method", ROOT / "examples" / "custom_method.py")
    example = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(example)
    text = example.main(["--seeds", "2", "--n-tasks", "2"])
    assert text in capsys.readouterr().out
    assert {line.split()[0] for line in text.splitlines()[1:4]} == {"balanced", "heft", "policy"}
    assert "balanced - heft: makespan" in text and "balanced - policy: makespan" in text
    assert text.count("over 2 paired scenarios") == 2
