"""The trainer's stages set the policy's head modes on a copy of its config: the config it was given is
never changed (``Trainer._set_modes``)."""

from __future__ import annotations

from dataclasses import asdict


def test_stage_modes_leave_the_given_config_alone(tmp_path):
    from dualgraph.nn.policy import PolicyConfig
    from dualgraph.rl.ppo import PPOConfig
    from dualgraph.rl.stages import TrainConfig, Trainer

    pc = PolicyConfig(hidden=16, rounds=1, layers=1)
    given = asdict(pc)
    tc = TrainConfig(
        seed=0, assign_updates=1, joint_updates=1, out_dir=str(tmp_path), env={"n_uavs": 3, "n_tasks": [1, 2]}
    )
    tr = Trainer(tc, pc, PPOConfig(n_envs=2, n_steps=2), progress=False)
    first = tr.policy.config
    tr.rl("assign_rl", 1, "all", "mean")
    assert (tr.policy.config.topology, tr.policy.config.split) == ("all", "mean")
    assert asdict(pc) == given and asdict(first) == given  # neither the caller's nor the earlier config
    assert tr.policy.config.hidden == pc.hidden  # the rest is copied
    tr.envs.close()
