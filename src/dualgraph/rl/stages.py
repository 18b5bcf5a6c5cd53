"""The training stages, as one resumable :class:`Trainer` (plain Python, no Hydra).

The paper's three stages (Sec. IV-A-1), preceded by an optional imitation stage (beyond the paper):

0. ``imitate`` (``imitation_episodes > 0``, the default recipe): behaviour cloning of the strong oracle,
   DAgger-style (:mod:`dualgraph.rl.imitation`).
1. ``pretrain``: the completion-time predictor on simulated labels of sampled decisions (supervised; with
   ``pretrain_encoder=False`` the encoder is frozen, so the imitation weights are kept).
2. ``assign_rl``: PPO on the assignment Y only (A = all candidate links, X = ``assign_split``, the paper's
   mean split by default).
3. ``joint_rl``: PPO on Y, A, X, value and predictor (``c_p L_pred`` in the loss).

TensorBoard (``log(tag, value, step)``): tags are ``<stage>/charts/*`` and ``<stage>/losses/*``, with one
step (x-axis) per stage: ``imitation/*`` at the fitting epoch counted over the rounds (``round * epochs +
epoch``), ``pretrain/*`` at the fitting epoch, ``assign_rl/*`` and ``joint_rl/*`` at the global step of
CleanRL, the env decisions collected by PPO since stage 2 began (continued from stage 2 into stage 3 and
over a resume); the RL names are CleanRL's (:meth:`dualgraph.rl.ppo.PPO.train`). Each long step shows a
progress bar (:mod:`dualgraph.rl.progress`; off with ``progress=False``, in CI and without a terminal).
"""

from __future__ import annotations

import logging
import os
from dataclasses import asdict, dataclass, field, replace
from typing import Any

import gymnasium as gym
import numpy as np
import torch
from gymnasium.vector import AutoresetMode, SyncVectorEnv

from dualgraph.evaluation import TRAIN_SEED_LIMIT
from dualgraph.nn.policy import DualGraphPolicy, PolicyConfig, resolve_device
from dualgraph.nn.predictor import prediction_loss
from dualgraph.physics.objective import DEFAULT_WEIGHTS
from dualgraph.rl.checkpoint import load_checkpoint, restore, save_checkpoint
from dualgraph.rl.ppo import PPO, PPOConfig
from dualgraph.rl.progress import progress_bar

STAGES = ("imitate", "pretrain", "assign_rl", "joint_rl")

log = logging.getLogger(__name__)


@dataclass
class TrainConfig:
    """Budgets and switches of the three stages (updates are PPO collect+update rounds)."""

    seed: int = 0
    pretrain_rollouts: int = 8
    pretrain_epochs: int = 20
    pretrain_lr: float = 1e-3
    pretrain_encoder: bool = True  # stage 1 also fits the encoder (the paper); False: the predictor only
    imitation_episodes: int = 0  # stage 0 (0: skipped, the paper): episodes per round, see ImitationConfig
    imitation_rounds: int = 1
    imitation_val_episodes: int = 100
    imitation_epochs: int = 30
    imitation_jobs: int = 2
    imitation_dagger_epochs: int | None = None  # fitting epochs of each DAgger round (None: imitation_epochs)
    imitation_threads: int | None = None  # torch threads while fitting (None: the run's torch_threads)
    imitation_lr: float = 1e-3  # AdamW learning rate of the imitation fits
    imitation_labels: str = "exhaustive"  # "exhaustive" | "local" (ImitationConfig.labels)
    imitation_data: tuple[str, ...] = ()  # label shards on disk (dirs / files / globs, rl.dataset), fitted
    #   in every imitation round beside the collected states; their val shards join the held-out states
    init_weights: str | None = None  # start from this checkpoint's weights (fine-tuning; not a resume)
    assign_updates: int = 60
    joint_updates: int = 120
    final_topology: str = "learn"  # stage-3 topology head: "learn" | "all"
    final_split: str = "learn"  # stage-3 split head: "learn" | "mean" | "none"
    assign_split: str = "mean"  # stage-2 split (the paper: mean); "learn": Y is trained under the policy's X
    select_initial: bool = False  # model selection in stage 3 also scores the weights it starts from
    device: str = "cpu"  # "auto" | "cpu" | "cuda" (networks and losses; envs run on the CPU)
    checkpoint_every: int = 20
    validate_seeds: int = 0  # > 0: after each checkpoint of stage 3, score the greedy policy on this many
    #   validation scenarios per (n_tasks, complexity) cell and keep the best weights (model selection)
    validate_n_tasks: tuple[int, ...] = (2, 4, 6)
    validate_complexity: tuple[float, ...] = (0.3, 0.7)
    out_dir: str = "."
    env: dict[str, Any] = field(default_factory=dict)

    @property
    def runs_imitation(self) -> bool:
        """Whether stage 0 runs: episodes to collect, or label shards on disk to fit."""
        return self.imitation_episodes > 0 or bool(self.imitation_data)


def make_vector_env(n_envs: int, env_kwargs: dict[str, Any]) -> SyncVectorEnv:
    """``n_envs`` copies of ``dualgraph/UAVTaskAllocation-v0`` with predictor labels, same-step autoreset."""
    import dualgraph.env  # noqa: F401  (registers the env id)

    kw = {**env_kwargs, "predictor_labels": True}
    return SyncVectorEnv(
        [lambda: gym.make("dualgraph/UAVTaskAllocation-v0", **kw) for _ in range(n_envs)],
        autoreset_mode=AutoresetMode.SAME_STEP,
    )


class _EnvList(list):
    """Plain envs for the shared-baseline collector, closed like a vector env."""

    def close(self) -> None:
        for e in self:
            e.close()


def make_plain_envs(n_envs: int, env_kwargs: dict[str, Any]) -> _EnvList:
    """``n_envs`` independent ``dualgraph/UAVTaskAllocation-v0`` envs with predictor labels (unwrapped: the
    group collector resets each with its group's seed)."""
    import dualgraph.env  # noqa: F401  (registers the env id)

    kw = {**env_kwargs, "predictor_labels": True}
    return _EnvList(gym.make("dualgraph/UAVTaskAllocation-v0", **kw).unwrapped for _ in range(n_envs))


def _copy_state(policy: torch.nn.Module) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in policy.state_dict().items()}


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
        # stage 3's model selection so far (its best weights and scores), checkpointed for an exact resume
        self._best: tuple[float, dict | None, str, list] = (-np.inf, None, "-", [])
        opt_state = None
        if resume:
            ck = load_checkpoint(resume)
            self.policy, opt_state = restore(ck, self.gen, self.np_rng)
            self.done_stages = list(ck["extra"].get("done_stages", []))
            self.updates_done = {k: int(v) for k, v in ck["extra"].get("updates_done", {}).items()}
            self.step = int(ck["step"])
            sel = ck["extra"].get("selection")
            if sel is not None:
                best = ck.get("best_model")
                self._best = (float(sel["score"]), best, str(sel["at"]), [tuple(x) for x in sel["scores"]])
        else:
            self.policy = DualGraphPolicy(policy_cfg)
            if train.init_weights:
                self._init_weights(train.init_weights)
        self.device = resolve_device(train.device)
        self.policy.to(self.device)
        if ppo_cfg.baseline == "shared":
            self.envs = make_plain_envs(ppo_cfg.n_envs, train.env)
        else:
            self.envs = make_vector_env(ppo_cfg.n_envs, train.env)
        self.ppo = PPO(self.policy, self.envs, ppo_cfg, self.gen)
        if opt_state is not None:
            self.ppo.optimizer.load_state_dict(opt_state)
        self._reseed()
        self.history: dict[str, list] = {s: [] for s in STAGES}
        self.selection: dict[str, Any] | None = None  # stage 3's model selection, once it ran (see rl())

    def _init_weights(self, path: str) -> None:
        """Load the weights of the policy checkpoint ``path`` into the new policy (same architecture; the
        configured head modes stay). Another architecture raises a ``CheckpointError`` naming the file."""
        from dualgraph.nn.checkpoint import CheckpointError

        state = DualGraphPolicy.from_checkpoint(path).state_dict()
        try:
            self.policy.load_state_dict(state)
        except RuntimeError as e:
            why = str(e).splitlines()[0]
            raise CheckpointError(path, f"init_weights: not this model's architecture ({why})") from None

    def _reseed(self) -> None:
        """Re-seed the envs (and the group collector's scenario seeds) from the trainer's numpy generator:
        at the start and right after every checkpoint. The checkpoint holds that generator's state, so a
        run resumed from it sees the same envs as the run that wrote it (an exact resume: env and rollout
        state never cross a checkpoint). Training scenarios come from env seeds in
        ``[0, TRAIN_SEED_LIMIT)``; test seeds start above it."""
        self.ppo.reset(seed=int(self.np_rng.integers(TRAIN_SEED_LIMIT - self.ppo_cfg.n_envs)))
        self.ppo.ep_return[:] = 0.0  # no episode is carried across a checkpoint

    def checkpoint(self, stage: str) -> str:
        """Save ``checkpoint.pt`` and re-seed the envs from the saved state (:meth:`_reseed`)."""
        path = self.save(stage)
        self._reseed()
        return path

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
                # the run folder by its name only: a checkpoint names no path of the machine that wrote it
                "train": {**asdict(self.tc), "out_dir": os.path.basename(os.path.normpath(self.tc.out_dir))},
                "policy": asdict(self.policy.config),
                "ppo": asdict(self.ppo_cfg),
            },
            extra={
                "done_stages": self.done_stages,
                "updates_done": self.updates_done,
                "selection": None
                if self._best[1] is None
                else {
                    "score": self._best[0],
                    "at": self._best[2],
                    "scores": [list(x) for x in self._best[3]],
                },
            },
            tensors={"best_model": self._best[1]} if self._best[1] is not None else None,
        )
        return path

    def _bar(self, total: int, desc: str, leave: bool = True, unit: str = "it"):
        return progress_bar(total, desc, self.progress, leave=leave, unit=unit)

    def _set_modes(self, topology: str, split: str) -> None:
        """The head modes of the next stage: the policy gets a copy of its config with them (the config
        object the trainer was given, and any earlier copy, stay as they are)."""
        self.policy.config = replace(self.policy.config, topology=topology, split=split)

    def _log_prefixed(self, prefix: str):
        return lambda tag, v, step: self.log(f"{prefix}/{tag}", v, step)

    # ------------------------------------------------------------------ stages
    def imitate(self) -> list[dict]:
        """Stage 0: behaviour cloning of the strong oracle (:func:`dualgraph.rl.imitation.imitate`)."""
        from dualgraph.rl.imitation import ImitationConfig, imitate

        tc = self.tc
        cfg = ImitationConfig(
            episodes=tc.imitation_episodes,
            rounds=tc.imitation_rounds,
            val_episodes=tc.imitation_val_episodes,
            epochs=tc.imitation_epochs,
            jobs=tc.imitation_jobs,
            labels=tc.imitation_labels,
            dagger_epochs=tc.imitation_dagger_epochs,
            threads=tc.imitation_threads,
            lr=tc.imitation_lr,
        )
        bar = self._bar(1 + cfg.rounds, "stage 0: imitation of the strong oracle", unit="round")

        def progress(stats: dict) -> None:
            bar.update(1)
            bar.set_postfix(states=stats["states"], val_regret=f"{stats['val_regret']:.4f}")

        def phase_bar(total: int, desc: str, unit: str):  # labelling (episodes) / fitting (epochs)
            return self._bar(total, f"stage 0: {desc}", leave=False, unit=unit)

        extra: list = []
        extra_val: list = []
        if tc.imitation_data:
            from dualgraph.rl.dataset import load_dataset

            extra, metas = load_dataset(tc.imitation_data, "train")
            extra_val, vmetas = load_dataset(tc.imitation_data, "val")
            log.info(
                "imitation data: %d train shards (%d states), %d val shards (%d states) from %s",
                len(metas),
                sum(len(e) for e in extra),
                len(vmetas),
                sum(len(e) for e in extra_val),
                ", ".join(tc.imitation_data),
            )
        self._set_modes(tc.final_topology, tc.final_split)  # DAgger rounds play the final heads
        hist = imitate(
            self.policy,
            tc.env,
            cfg,
            self.np_rng,
            self.gen,
            TRAIN_SEED_LIMIT,
            self.log,
            progress,
            phase_bar,
            extra=extra,
            extra_val=extra_val,
        )
        bar.close()
        return hist

    def pretrain(self) -> list[float]:
        """Stage 1: collect sampled decisions with labels, then fit encoder + predictor (eq.
        eqPredictionLoss). Returns the loss per epoch."""
        tc = self.tc
        self._set_modes(tc.final_topology, tc.final_split)  # sample decisions of every head
        bar = self._bar(tc.pretrain_rollouts, "stage 1: sampling decisions", leave=False, unit="rollout")
        ros = []
        for _ in range(tc.pretrain_rollouts):
            ros.append(self.ppo.collect())
            bar.update(1)
        bar.close()
        from dualgraph.nn.encoder import GraphBatch
        from dualgraph.nn.policy import Actions

        g = GraphBatch.cat([r.obs for r in ros])
        act = Actions(*(torch.cat([getattr(r.actions, k) for r in ros]) for k in ("assign", "adj", "split")))
        lt, lf = torch.cat([r.label_total for r in ros]), torch.cat([r.label_finish for r in ros])
        params = list(self.policy.predictor.parameters())
        if tc.pretrain_encoder:
            params = list(self.policy.encoder.parameters()) + params
        opt = torch.optim.Adam(params, lr=tc.pretrain_lr, eps=1e-5)
        n = lt.shape[0]
        mb = max(32, n // 8)
        losses = []
        bar = self._bar(tc.pretrain_epochs, "stage 1: predictor pretraining", unit="epoch")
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
                float(env.get(k, d))
                for k, d in zip(("omega1", "omega2", "omega3"), DEFAULT_WEIGHTS.as_tuple(), strict=True)
            ),
        )
        return float(np.mean([r.reward for r in recs]))

    def rl(
        self, stage: str, updates: int, topology: str, split: str, pred_coef: float | None = None
    ) -> list[dict]:
        """Stages 2 and 3: PPO updates with the given head modes, checkpointing every few updates (a resumed
        stage continues with the updates it has left). ``pred_coef`` overrides the PPO config's ``c_p``."""
        self._set_modes(topology, split)
        name = "2: assignment" if stage == "assign_rl" else "3: joint"
        bar = self._bar(updates, f"stage {name} RL", unit="update")
        bar.update(self.updates_done.get(stage, 0))
        hist: list[dict] = []
        left = updates - self.updates_done.get(stage, 0)
        select = stage == "joint_rl" and self.tc.validate_seeds > 0
        if select and self.tc.select_initial and left > 0 and self.updates_done.get(stage, 0) == 0:
            score = self.validate()
            self.log(f"{stage}/charts/validation_reward", score, self.step)
            at = "the weights stage 3 started from (update 0)"
            self._best = (score, _copy_state(self.policy), at, [(at, score)])
            log.info("stage 3 model selection: %s, validation reward %.4f", at, score)
        while left > 0:
            chunk = min(left, self.tc.checkpoint_every)
            hist += self.ppo.train(
                chunk, log=self._log_prefixed(stage), step0=self.step, bar=bar, pred_coef=pred_coef
            )
            self.step = hist[-1]["step"]
            left -= chunk
            self.updates_done[stage] = updates - left
            if select:
                score = self.validate()
                self.log(f"{stage}/charts/validation_reward", score, self.step)
                at = f"update {self.updates_done[stage]} of {updates} (step {self.step})"
                log.info("stage 3 model selection: %s, validation reward %.4f", at, score)
                best_score, best_w, best_at, scores = self._best
                scores = [*scores, (at, score)]
                if score > best_score:
                    best_score, best_w, best_at = score, _copy_state(self.policy), at
                self._best = (best_score, best_w, best_at, scores)
            self.checkpoint(stage)
        best_score, best_w, best_at, scores = self._best
        if select and best_w is not None:
            self.policy.load_state_dict(best_w)
            self.log(f"{stage}/charts/selected_validation_reward", best_score, self.step)
            self.selection = {"selected": best_at, "validation_reward": best_score, "candidates": scores}
            log.info(
                "stage 3 model selection kept %s (validation reward %.4f, best of %d)",
                best_at,
                best_score,
                len(scores),
            )
        bar.close()
        return hist

    def run(self) -> DualGraphPolicy:
        tc = self.tc
        for stage in STAGES:
            if stage in self.done_stages:
                continue
            if stage == "imitate":
                if not tc.runs_imitation:
                    continue  # the paper's recipe: not a stage of it (not recorded as done)
                self.history[stage] = self.imitate()
            elif stage == "pretrain":
                self.history[stage] = self.pretrain()
            elif stage == "assign_rl":
                # stage 2 trains Y (and V) only: no predictor loss
                self.history[stage] = self.rl(stage, tc.assign_updates, "all", tc.assign_split, pred_coef=0.0)
            else:
                self.history[stage] = self.rl(stage, tc.joint_updates, tc.final_topology, tc.final_split)
            self.done_stages.append(stage)
            self.checkpoint(stage)
        self._set_modes(tc.final_topology, tc.final_split)
        self.envs.close()
        return self.policy
