from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import torch

from dualgraph import UAV, Link, Scenario, Task
from dualgraph.nn import DualGraphPolicy, obs_to_batch
from dualgraph.rl.checkpoint import load_checkpoint
from dualgraph.rl.ppo import PPO, PPOConfig
from dualgraph.rl.stages import TrainConfig, Trainer, make_vector_env

ROOT = Path(__file__).resolve().parents[1]


def trivial_scenario() -> Scenario:
    """UAV 0 hovers over the task with a fast CPU; UAV 1 is 90 m away with a slow one. Sensing by UAV 0
    finishes the task in 10/8 + 10*3/14 = 3.4 s; UAV 1 needs 90/7 s of flight more."""
    fast = UAV(pos=(10, 10), sense_rate=8, p_max=1, b_max=30, cpu_freq=14, kappa=1, v_max=7)
    slow = UAV(pos=(100, 10), sense_rate=8, p_max=1, b_max=30, cpu_freq=6, kappa=1, v_max=7)
    task = Task(center=(10, 10), radius=3, data=10, cycles_per_bit=3, weight=1, deadline=10)
    return Scenario(uavs=(fast, slow), tasks=(task,), deps=(), links=(Link(0, 1, 1.0, 0.5),))


def test_ppo_learns_trivial_instance():
    torch.manual_seed(0)
    pol = DualGraphPolicy(hidden=32, rounds=1, layers=1, topology="all", split="none")
    cfg = PPOConfig(n_envs=8, n_steps=4, lr=3e-3, ent_coef=0.0, pred_coef=0.0, target_kl=None)
    envs = make_vector_env(cfg.n_envs, {"scenarios": [trivial_scenario()], "reconfigure": False})
    ppo = PPO(pol, envs, cfg, torch.Generator().manual_seed(0))
    ppo.reset(seed=0)
    g = obs_to_batch({k: v[:1] for k, v in ppo.obs.items()})

    def p_best() -> float:
        with torch.no_grad():
            return torch.softmax(pol.assign_head(pol.encode(g), g)[0, 0], -1)[0].item()

    before = p_best()
    ppo.train(8)
    after = p_best()
    envs.close()
    assert after > 0.9 and after > before + 0.2, (before, after)


def _trainer(tmp_path, seed=0) -> Trainer:
    tc = TrainConfig(
        seed=seed,
        pretrain_rollouts=1,
        pretrain_epochs=2,
        assign_updates=1,
        joint_updates=1,
        out_dir=str(tmp_path),
        env={"n_uavs": 4, "n_tasks": [1, 3]},
    )
    from dualgraph.nn.policy import PolicyConfig

    return Trainer(
        tc, PolicyConfig(hidden=16, rounds=1, layers=1), PPOConfig(n_envs=2, n_steps=2), progress=False
    )


def test_same_seed_same_first_losses(tmp_path):
    a, b = _trainer(tmp_path / "a"), _trainer(tmp_path / "b")
    la, lb = a.pretrain(), b.pretrain()
    assert la == lb
    ha = a.rl("assign_rl", 1, "all", "mean")
    hb = b.rl("assign_rl", 1, "all", "mean")
    assert ha[0]["policy_loss"] == hb[0]["policy_loss"] and ha[0]["value_loss"] == hb[0]["value_loss"]
    c = _trainer(tmp_path / "c", seed=1)
    assert c.pretrain() != la


def test_stage_two_drops_the_predictor_loss_without_changing_the_config(tmp_path):
    tr = _trainer(tmp_path)
    tr.pretrain()
    hist = tr.rl("assign_rl", 1, "all", "mean", pred_coef=0.0)
    assert hist[0]["pred"] == 0.0 and tr.ppo.cfg.pred_coef == PPOConfig().pred_coef > 0
    assert tr.rl("joint_rl", 1, "learn", "learn")[0]["pred"] > 0.0


def test_checkpoint_round_trip_and_resume(tmp_path):
    tr = _trainer(tmp_path)
    pol = tr.run()
    ck = load_checkpoint(str(tmp_path / "checkpoint.pt"))  # weights_only=True inside
    assert ck["extra"]["done_stages"] == ["pretrain", "assign_rl", "joint_rl"]
    assert set(ck) >= {"model", "optimizer", "torch_rng", "numpy_rng", "config", "policy_config", "step"}
    loaded = DualGraphPolicy.from_checkpoint(str(tmp_path / "checkpoint.pt"))
    for (k, v), (k2, v2) in zip(pol.state_dict().items(), loaded.state_dict().items(), strict=True):
        assert k == k2 and torch.equal(v, v2)
    # resuming a finished run does no more updates and keeps the weights
    tr2 = Trainer(tr.tc, tr.pc, tr.ppo_cfg, resume=str(tmp_path / "checkpoint.pt"), progress=False)
    assert tr2.step == tr.step and tr2.done_stages == tr.done_stages
    pol2 = tr2.run()
    assert all(torch.equal(v, pol2.state_dict()[k]) for k, v in loaded.state_dict().items())


def test_quick_run_writes_tags_and_checkpoint(tmp_path):
    run_dir = tmp_path / "run"
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    p = subprocess.run(
        [
            sys.executable,
            str(ROOT / "scripts" / "train.py"),
            "train=quick",
            "eval.n_seeds=1",
            "eval.n_tasks=[2]",
            "eval.complexity=[0.5]",
            "env.n_tasks=[1,3]",
            "progress=false",
            f"hydra.run.dir={run_dir}",
            f"save_to={tmp_path / 'ckpt'}",
        ],
        capture_output=True,
        text=True,
        timeout=300,
        env=env,
        cwd=ROOT,
    )
    assert p.returncode == 0, p.stderr[-3000:]
    assert "policy" in p.stdout and "greedy" in p.stdout
    from tensorboard.backend.event_processing.event_accumulator import EventAccumulator

    ev = EventAccumulator(str(run_dir))
    ev.Reload()
    tags = set(ev.Tags()["scalars"])
    for stage in ("assign_rl", "joint_rl"):
        for t in (
            "charts/episodic_return",
            "charts/episodic_length",
            "charts/episodic_makespan",
            "charts/episodic_n_success",
            "charts/SPS",
            "charts/learning_rate",
            "losses/policy_loss",
            "losses/old_approx_kl",
            "losses/value_loss",
            "losses/entropy",
            "losses/approx_kl",
            "losses/clipfrac",
            "losses/explained_variance",
        ):
            assert f"{stage}/{t}" in tags, (stage, t, sorted(tags))
    assert "joint_rl/losses/pred" in tags and "pretrain/losses/pred" in tags
    assert {"eval/policy/makespan", "eval/greedy/n_success"} <= tags  # add_hparams' metrics, in this run
    assert (tmp_path / "ckpt" / "default.pt").exists() and (tmp_path / "ckpt" / "default.yaml").exists()
    DualGraphPolicy.from_checkpoint(str(tmp_path / "ckpt" / "default.pt"))
