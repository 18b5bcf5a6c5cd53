"""The three training stages of Sec. IV-A-1, as one resumable :class:`Trainer` (plain Python, no Hydra).

1. ``pretrain``: the completion-time predictor on simulated labels of sampled decisions (supervised).
2. ``assign_rl``: PPO on the assignment Y only (A = all candidate links, X = mean split).
3. ``joint_rl``: PPO on Y, A, X, value and predictor (``c_p L_pred`` in the loss).
"""

from __future__ import annotations

import os
from dataclasses import asdict, dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from dualgraph.evaluation import TRAIN_SEED_LIMIT
from dualgraph.nn.policy import DualGraphPolicy, PolicyConfig
from dualgraph.nn.predictor import prediction_loss
from dualgraph.rl.checkpoint import load_checkpoint, restore, save_checkpoint
from dualgraph.rl.ppo import PPO, PPOConfig

STAGES = ("pretrain", "assign_rl", "joint_rl")


@dataclass
class TrainConfig:
    """Budgets and switches of the three stages (updates are PPO collect+update rounds)."""

    seed: int = 0
    pretrain_rollouts: int = 8
    pretrain_epochs: int = 20
    pretrain_lr: float = 1e-3
    assign_updates: int = 60
    joint_updates: int = 120
    final_topology: str = "learn"  # stage-3 topology head: "learn" | "all"
    final_split: str = "learn"  # stage-3 split head: "learn" | "mean" | "none"
    checkpoint_every: int = 20
    validate_seeds: int = 0  # > 0: after each checkpoint of stage 3, score the greedy policy on this many
    #   validation scenarios per (n_tasks, complexity) cell and keep the best weights (model selection)
    validate_n_tasks: tuple[int, ...] = (2, 4, 6)
    validate_complexity: tuple[float, ...] = (0.3, 0.7)
    out_dir: str = "."
    env: dict[str, Any] = field(default_factory=dict)


def make_vector_env(n_envs: int, env_kwargs: dict[str, Any]) -> SyncVectorEnv:
    """``n_envs`` copies of ``dualgraph/UAVTaskAllocation-v0`` with predictor labels, same-step autoreset."""
    import dualgraph.env  # noqa: F401  (registers the env id)

    kw = {**env_kwargs, "predictor_labels": True}
    return SyncVectorEnv(
        [lambda: gym.make("dualgraph/UAVTaskAllocation-v0", **kw) for _ in range(n_envs)],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )


class Trainer:
    """Runs the stages in order, logging through ``log(tag, value, step)`` and checkpointing to
    ``out_dir/checkpoint.pt``; ``resume`` continues from a checkpoint (finished stages are skipped)."""

    def __init__(
        self,
        train: TrainConfig,
        policy_cfg: PolicyConfig,
        ppo_cfg: PPOConfig,
        log=None,
        resume: str | None = None,
        progress: bool = True,
    ):
        self.tc, self.pc, self.ppo_cfg, self.log = train, policy_cfg, ppo_cfg, log or (lambda *a: None)
        self.progress = progress
        torch.manual_seed(train.seed)  # parameter initialisation
        self.gen = torch.Generator().manual_seed(train.seed)
        self.np_rng = np.random.default_rng(train.seed)
        self.done_stages: list[str] = []
        self.updates_done: dict[str, int] = {}
        self.step = 0
        opt_state = None
        if resume:
            ck = load_checkpoint(resume)
            self.policy, opt_state = restore(ck, self.gen, self.np_rng)
            self.done_stages = list(ck["extra"].get("done_stages", []))
            self.updates_done = {k: int(v) for k, v in ck["extra"].get("updates_done", {}).items()}
            self.step = int(ck["step"])
        else:
            self.policy = DualGraphPolicy(policy_cfg)
        self.envs = make_vector_env(ppo_cfg.n_envs, train.env)
        self.ppo = PPO(self.policy, self.envs, ppo_cfg, self.gen)
        if opt_state is not None:
            self.ppo.optimizer.load_state_dict(opt_state)
        # training scenarios come from env seeds in [0, TRAIN_SEED_LIMIT); test seeds start above it
        self.ppo.reset(seed=int(self.np_rng.integers(TRAIN_SEED_LIMIT - ppo_cfg.n_envs)))
        self.history: dict[str, list] = {s: [] for s in STAGES}

    @property
    def checkpoint_path(self) -> str:
        return os.path.join(self.tc.out_dir, "checkpoint.pt")

    def save(self, stage: str, path: str | None = None) -> str:
        path = path or self.checkpoint_path
        save_checkpoint(
            path,
            self.policy,
            self.ppo.optimizer,
            stage=stage,
            step=self.step,
            torch_gen=self.gen,
            np_rng=self.np_rng,
            config={
                "train": asdict(self.tc),
                "policy": asdict(self.policy.config),
                "ppo": asdict(self.ppo_cfg),
            },
            extra={"done_stages": self.done_stages, "updates_done": self.updates_done},
        )
        return path

    def _bar(self, total: int, desc: str):
        from tqdm.auto import tqdm

        return tqdm(total=total, desc=desc, disable=not self.progress, leave=True)

    def _set_modes(self, topology: str, split: str) -> None:
        self.policy.config.topology, self.policy.config.split = topology, split

    def _log_prefixed(self, prefix: str):
        return lambda tag, v, step: self.log(f"{prefix}/{tag}", v, step)

    # ------------------------------------------------------------------ stages
    def pretrain(self) -> list[float]:
        """Stage 1: collect sampled decisions with labels, then fit encoder + predictor (eq.
        eqPredictionLoss). Returns the loss per epoch."""
        tc = self.tc
        self._set_modes(tc.final_topology, tc.final_split)  # sample decisions of every head
        ros = [self.ppo.collect() for _ in range(tc.pretrain_rollouts)]
        from dualgraph.nn.encoder import GraphBatch
        from dualgraph.nn.policy import Actions

        g = GraphBatch.cat([r.obs for r in ros])
        act = Actions(*(torch.cat([getattr(r.actions, k) for r in ros]) for k in ("assign", "adj", "split")))
        lt, lf = torch.cat([r.label_total for r in ros]), torch.cat([r.label_finish for r in ros])
        params = list(self.policy.encoder.parameters()) + list(self.policy.predictor.parameters())
        opt = torch.optim.Adam(params, lr=tc.pretrain_lr, eps=1e-5)
        n = lt.shape[0]
        mb = max(32, n // 8)
        losses = []
        bar = self._bar(tc.pretrain_epochs, "stage 1: predictor pretraining")
        self.policy.train()
        for epoch in range(tc.pretrain_epochs):
            perm = torch.randperm(n, generator=self.gen)
            tot = 0.0
            for s in range(0, n, mb):
                idx = perm[s : s + mb]
                gi = g.index(idx)
                t_hat, f_hat = self.policy.predict(gi, self.policy.encode(gi), act.index(idx))
                loss = prediction_loss(t_hat, f_hat, lt[idx], lf[idx], gi.pending.float())
                opt.zero_grad()
                loss.backward()
                torch.nn.utils.clip_grad_norm_(params, 1.0)
                opt.step()
                tot += loss.item() * len(idx)
            losses.append(tot / n)
            self.log("pretrain/losses/pred", losses[-1], epoch)
            bar.update(1)
            bar.set_postfix(pred=f"{losses[-1]:.4f}")
        bar.close()
        return losses

    def validate(self) -> float:
        """Mean ``omega1 N_succ - omega2 T_total - omega3 P_conn`` (the episode reward) of the greedy policy
        (K = 1) on the validation seeds (:func:`dualgraph.evaluation.validation_seeds`)."""
        from dualgraph.evaluation import evaluate, validation_seeds
        from dualgraph.nn.method import PolicyMethod

        env = self.tc.env
        recs = evaluate(
            {"policy": PolicyMethod(self.policy, mode="greedy", k=1)},
            seeds=validation_seeds(self.tc.validate_seeds),
            n_uavs=int(env.get("n_uavs", 5)),
            n_tasks=list(self.tc.validate_n_tasks),
            complexity=list(self.tc.validate_complexity),
            reconfigure=bool(env.get("reconfigure", True)),
            omega=tuple(
                float(env.get(k, d)) for k, d in (("omega1", 1.0), ("omega2", 0.05), ("omega3", 2.0))
            ),
        )
        return float(np.mean([r.reward for r in recs]))

    def rl(self, stage: str, updates: int, topology: str, split: str) -> list[dict]:
        """Stages 2 and 3: PPO updates with the given head modes, checkpointing every few updates (a resumed
        stage continues with the updates it has left)."""
        self._set_modes(topology, split)
        bar = self._bar(updates, f"stage {'2: assignment' if stage == 'assign_rl' else '3: joint'} RL")
        bar.update(self.updates_done.get(stage, 0))
        hist: list[dict] = []
        left = updates - self.updates_done.get(stage, 0)
        select = stage == "joint_rl" and self.tc.validate_seeds > 0
        best = (-np.inf, None)
        while left > 0:
            chunk = min(left, self.tc.checkpoint_every)
            hist += self.ppo.train(chunk, log=self._log_prefixed(stage), step0=self.step, bar=bar)
            self.step = hist[-1]["step"]
            left -= chunk
            self.updates_done[stage] = updates - left
            if select:
                score = self.validate()
                self.log(f"{stage}/charts/validation_reward", score, self.step)
                if score > best[0]:
                    best = (score, {k: v.clone() for k, v in self.policy.state_dict().items()})
            self.save(stage)
        if select and best[1] is not None:
            self.policy.load_state_dict(best[1])
            self.log(f"{stage}/charts/selected_validation_reward", best[0], self.step)
        bar.close()
        return hist

    def run(self) -> DualGraphPolicy:
        tc = self.tc
        pred_coef = self.ppo.cfg.pred_coef
        for stage in STAGES:
            if stage in self.done_stages:
                continue
            if stage == "pretrain":
                self.history[stage] = self.pretrain()
            elif stage == "assign_rl":
                self.ppo.cfg.pred_coef = 0.0  # stage 2 trains Y (and V) only
                self.history[stage] = self.rl(stage, tc.assign_updates, "all", "mean")
                self.ppo.cfg.pred_coef = pred_coef
            else:
                self.history[stage] = self.rl(stage, tc.joint_updates, tc.final_topology, tc.final_split)
            self.done_stages.append(stage)
            self.save(stage)
        self._set_modes(tc.final_topology, tc.final_split)
        self.envs.close()
        return self.policy
