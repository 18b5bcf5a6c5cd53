"""PPO for the dual-graph policy (eq. eqRewardAdvantage … eqTotalLoss), CleanRL-style: every detail named.

One environment step is one decision epoch; the reward is the connectivity penalty per epoch plus the
terminal ``ω1 N_succ − ω2 T_total``. With ``gamma = lam = 1`` GAE gives the paper's ``A = r − V``.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import torch
from torch import Tensor, nn

from dualgraph.evaluation.seeds import TRAIN_SEED_LIMIT
from dualgraph.nn.encoder import GraphBatch
from dualgraph.nn.policy import Actions, DualGraphPolicy, obs_to_batch
from dualgraph.nn.predictor import prediction_loss
from dualgraph.rl.groups import collect_groups

BASELINES = ("critic", "shared")


@dataclass
class PPOConfig:
    """PPO hyperparameters (defaults follow CleanRL's PPO where the paper is silent)."""

    n_envs: int = 16
    n_steps: int = 8  # rollout length per env (decision epochs)
    lr: float = 3e-4
    adam_eps: float = 1e-5
    anneal_lr: bool = False
    gamma: float = 1.0
    gae_lambda: float = 1.0
    epochs: int = 4
    minibatches: int = 4
    clip_coef: float = 0.2
    clip_vloss: bool = True
    norm_adv: bool = True
    ent_coef: float = 0.01
    vf_coef: float = 0.5
    pred_coef: float = 0.5  # c_p in eq. eqTotalLoss (0 disables the predictor loss)
    max_grad_norm: float = 0.5
    target_kl: float | None = 0.05
    k_candidates: int = 1  # best-of-K during rollouts (1 = plain sampling)
    baseline: str = "critic"  # "critic": GAE on V (the paper); "shared": group mean of same-scenario returns
    group_size: int = 4  # "shared": episodes per scenario (n_envs / group_size scenarios per rollout)

    def __post_init__(self) -> None:
        if self.baseline not in BASELINES:
            raise ValueError(f"baseline: must be one of {BASELINES}, got {self.baseline!r}")
        if self.baseline == "shared" and not 2 <= self.group_size <= self.n_envs:
            raise ValueError(f"group_size: must be in [2, n_envs={self.n_envs}], got {self.group_size}")


def gae(
    rewards: Tensor, values: Tensor, dones: Tensor, next_value: Tensor, gamma: float, lam: float
) -> tuple[Tensor, Tensor]:
    """Generalised advantage estimation over a rollout ``[T, E]``.

    ``dones[t]`` says the episode ended with step t (no bootstrap across it); ``next_value`` bootstraps
    after the last step. Returns ``(advantages, returns)`` with ``returns = advantages + values``; with
    ``gamma = lam = 1`` and terminal rewards this is eq. eqRewardAdvantage, ``A = r - V``.
    """
    adv = torch.zeros_like(rewards)
    last = torch.zeros_like(next_value)
    for t in reversed(range(rewards.shape[0])):
        nonterminal = 1.0 - dones[t].float()
        nv = next_value if t == rewards.shape[0] - 1 else values[t + 1]
        delta = rewards[t] + gamma * nv * nonterminal - values[t]
        last = delta + gamma * lam * nonterminal * last
        adv[t] = last
    return adv, adv + values


@dataclass
class Rollout:
    """One rollout, flattened to ``T * E`` samples."""

    obs: GraphBatch
    actions: Actions
    log_prob: Tensor
    values: Tensor
    advantages: Tensor
    returns: Tensor
    label_total: Tensor  # simulated T_total of the decision held to the end (predictor labels)
    label_finish: Tensor  # [T*E, M]
    episodes: list[dict] = field(default_factory=list)  # finished episodes: reward, makespan, n_success
    decisions_per_s: float = 0.0
    rows: Tensor | None = None  # [T*E, M] rows whose Y / X terms enter the loss (None: the pending ones)


class PPO:
    """Collects rollouts from a gymnasium vector env (same-step autoreset) and updates the policy.

    Args:
        policy: the :class:`DualGraphPolicy`.
        envs: a ``gymnasium.vector`` env created with ``autoreset_mode=SAME_STEP``; its envs must be built
            with ``predictor_labels=True`` so ``info`` carries the predictor labels.
        config: :class:`PPOConfig`.
        generator: torch generator for action sampling.
        params: the parameters to optimise (default all).
    """

    def __init__(
        self,
        policy: DualGraphPolicy,
        envs,
        config: PPOConfig,
        generator: torch.Generator,
        params: list[nn.Parameter] | None = None,
    ):
        self.policy, self.envs, self.cfg, self.gen = policy, envs, config, generator
        self.optimizer = torch.optim.Adam(
            params or list(policy.parameters()), lr=config.lr, eps=config.adam_eps
        )
        self.obs: dict[str, np.ndarray] | None = None
        self.done = torch.zeros(config.n_envs, dtype=torch.bool)
        self.ep_return = np.zeros(config.n_envs)
        self.nan_steps = 0

    def reset(self, seed: int) -> None:
        if self.cfg.baseline == "shared":  # scenario seeds of the groups come from this generator
            self.seed_rng = np.random.default_rng(seed)
            return
        self.obs, _ = self.envs.reset(seed=seed)

    @torch.no_grad()
    def collect(self) -> Rollout:
        """Run ``n_steps`` decision epochs in each env (``baseline="critic"``), or one episode per env in
        groups of ``group_size`` on the same scenario (``baseline="shared"``, :mod:`dualgraph.rl.groups`)."""
        cfg, pol = self.cfg, self.policy
        if cfg.baseline == "shared":
            pol.eval()
            n_groups = max(1, cfg.n_envs // cfg.group_size)
            seeds = self.seed_rng.integers(TRAIN_SEED_LIMIT, size=n_groups).tolist()
            return Rollout(
                **collect_groups(pol, self.envs, cfg.group_size, seeds, self.gen, cfg.k_candidates)
            )
        pol.eval()
        obs_l, act_l, lp_l, v_l, r_l, d_l, lt_l, lf_l = [], [], [], [], [], [], [], []
        episodes = []
        t0 = time.perf_counter()
        for _ in range(cfg.n_steps):
            g = obs_to_batch(self.obs, pol.device)
            act, info = pol.act(g, mode="sample", k=cfg.k_candidates, generator=self.gen)
            obs, reward, term, trunc, infos = self.envs.step(_stack_actions(act.to_env()))
            done = np.logical_or(term, trunc)
            obs_l.append(g)
            act_l.append(act)
            lp_l.append(info["log_prob"])
            v_l.append(info["value"])
            r_l.append(torch.as_tensor(reward, dtype=torch.float32, device=pol.device))
            d_l.append(torch.as_tensor(done, device=pol.device))
            lab_t, lab_f = _labels(infos, done, cfg.n_envs, g.task_x.shape[1])
            lt_l.append(lab_t.to(pol.device))
            lf_l.append(lab_f.to(pol.device))
            self.ep_return += reward
            for e in np.flatnonzero(done):
                fi = infos["final_info"]
                episodes.append(
                    {
                        "reward": float(self.ep_return[e]),
                        "makespan": float(fi["makespan"][e]),
                        "n_success": int(fi["n_success"][e]),
                        "n_tasks": int(fi["n_tasks"][e]),
                        "reconfigurations": int(fi["reconfigurations"][e]),
                    }
                )
                self.ep_return[e] = 0.0
            self.obs = obs
        elapsed = time.perf_counter() - t0
        next_value = pol.value(pol.encode(obs_to_batch(self.obs, pol.device)))
        rewards, values, dones = torch.stack(r_l), torch.stack(v_l), torch.stack(d_l)
        adv, ret = gae(rewards, values, dones, next_value, cfg.gamma, cfg.gae_lambda)
        return Rollout(
            obs=GraphBatch.cat(obs_l),
            actions=Actions(
                torch.cat([a.assign for a in act_l]),
                torch.cat([a.adj for a in act_l]),
                torch.cat([a.split for a in act_l]),
            ),
            log_prob=torch.cat(lp_l),
            values=values.reshape(-1),
            advantages=adv.reshape(-1),
            returns=ret.reshape(-1),
            label_total=torch.cat(lt_l),
            label_finish=torch.cat(lf_l),
            episodes=episodes,
            decisions_per_s=cfg.n_steps * cfg.n_envs / max(elapsed, 1e-9),
        )

    def update(self, ro: Rollout, progress: float = 0.0, pred_coef: float | None = None) -> dict[str, float]:
        """Clipped-surrogate PPO epochs over minibatches (eq. eqPpoRatio, eqPpoClipObjective, eqPolicyLoss,
        eqValueLoss, eqTotalLoss). Returns the mean losses of the last epoch and diagnostics.

        ``pred_coef`` overrides ``config.pred_coef`` (``c_p``) for this update (stage 2 passes 0)."""
        cfg, pol = self.cfg, self.policy
        c_p = cfg.pred_coef if pred_coef is None else pred_coef
        pol.train()
        if cfg.anneal_lr:
            for grp in self.optimizer.param_groups:
                grp["lr"] = cfg.lr * (1.0 - progress)
        n = ro.log_prob.shape[0]
        mb = max(1, n // cfg.minibatches)
        clipfracs, stats = [], {}
        stop = False
        for _epoch in range(cfg.epochs):
            perm = torch.randperm(n, generator=self.gen)
            for start in range(0, n, mb):
                idx = perm[start : start + mb]
                g, act = ro.obs.index(idx), ro.actions.index(idx)
                enc = pol.encode(g)
                rows = None if ro.rows is None else ro.rows[idx]
                new_lp, ent = pol.log_prob_entropy(g, enc, act, rows)
                new_v = pol.value(enc)
                log_ratio = new_lp - ro.log_prob[idx]
                ratio = log_ratio.exp()
                with torch.no_grad():  # KL estimators k1 ("old_approx_kl") and k3 (Schulman), clip fraction
                    old_approx_kl = (-log_ratio).mean()
                    approx_kl = ((ratio - 1) - log_ratio).mean()
                    clipfracs.append(((ratio - 1.0).abs() > cfg.clip_coef).float().mean().item())
                adv = ro.advantages[idx]
                if cfg.norm_adv and len(idx) > 1:  # advantage normalisation per minibatch
                    adv = (adv - adv.mean()) / (adv.std() + 1e-8)
                pg_loss = torch.max(
                    -adv * ratio, -adv * ratio.clamp(1 - cfg.clip_coef, 1 + cfg.clip_coef)
                ).mean()
                if cfg.clip_vloss:  # clipped value loss
                    v_clip = ro.values[idx] + (new_v - ro.values[idx]).clamp(-cfg.clip_coef, cfg.clip_coef)
                    v_loss = (
                        0.5
                        * torch.max((new_v - ro.returns[idx]) ** 2, (v_clip - ro.returns[idx]) ** 2).mean()
                    )
                else:
                    v_loss = 0.5 * ((new_v - ro.returns[idx]) ** 2).mean()
                ent_loss = ent.mean()
                loss = pg_loss + cfg.vf_coef * v_loss - cfg.ent_coef * ent_loss
                pred = torch.zeros(())
                if c_p > 0:
                    t_hat, f_hat = pol.predict(g, enc, act)
                    pred = prediction_loss(
                        t_hat, f_hat, ro.label_total[idx], ro.label_finish[idx], g.pending.float()
                    )
                    loss = loss + c_p * pred
                if not torch.isfinite(loss):  # NaN guard: skip and count the step
                    self.nan_steps += 1
                    continue
                self.optimizer.zero_grad()
                loss.backward()
                nn.utils.clip_grad_norm_(pol.parameters(), cfg.max_grad_norm)  # gradient-norm clipping
                self.optimizer.step()
                stats = {
                    "policy_loss": pg_loss.item(),
                    "value_loss": v_loss.item(),
                    "entropy": ent_loss.item(),
                    "old_approx_kl": old_approx_kl.item(),
                    "approx_kl": approx_kl.item(),
                    "pred": pred.item(),
                }
            if cfg.target_kl is not None and stats and stats["approx_kl"] > cfg.target_kl:  # target-KL stop
                stop = True
                break
        y, v = ro.returns.cpu().numpy(), ro.values.cpu().numpy()
        var_y = np.var(y)
        stats["explained_variance"] = float("nan") if var_y == 0 else float(1 - np.var(y - v) / var_y)
        stats["clipfrac"] = float(np.mean(clipfracs)) if clipfracs else 0.0
        stats["early_stop"] = float(stop)
        stats["nan_steps"] = float(self.nan_steps)
        return stats

    def train(
        self,
        updates: int,
        log: Callable[[str, float, int], None] | None = None,
        step0: int = 0,
        bar=None,
        pred_coef: float | None = None,
    ) -> list[dict]:
        """``updates`` rounds of collect + update; logs through ``log(tag, value, step)`` with CleanRL's
        names at ``step`` = the global step, the env decisions (samples) collected so far (from ``step0``):

        - ``charts/episodic_return`` / ``charts/episodic_length`` (decisions per episode), means over the
          episodes that ended in the rollout; ``charts/learning_rate``; ``charts/SPS`` (global steps per
          second of wall time since this call began, collection and updates);
        - ``losses/policy_loss``, ``value_loss``, ``entropy``, ``old_approx_kl``, ``approx_kl``,
          ``clipfrac``, ``explained_variance`` (CleanRL's), and ours: ``pred`` (the predictor loss),
          ``early_stop``, ``nan_steps``;
        - ``charts/episodic_makespan``, ``episodic_n_success``, ``episodic_reconfigurations``,
          ``success_rate`` (completed / all tasks of those episodes).

        ``pred_coef`` goes to :meth:`update`."""
        history = []
        step = step0
        t_start = time.perf_counter()
        for u in range(updates):
            ro = self.collect()
            stats = self.update(ro, progress=u / max(updates, 1), pred_coef=pred_coef)
            step += ro.log_prob.shape[0]
            if log is not None:
                for k, v in stats.items():
                    if math.isfinite(v):
                        log(f"losses/{k}", v, step)
                log("charts/learning_rate", float(self.optimizer.param_groups[0]["lr"]), step)
                sps = (step - step0) / max(time.perf_counter() - t_start, 1e-9)
                log("charts/SPS", float(sps), step)
                if ro.episodes:
                    ret = float(np.mean([e["reward"] for e in ro.episodes]))
                    log("charts/episodic_return", ret, step)
                    length = float(np.mean([e["reconfigurations"] + 1 for e in ro.episodes]))
                    log("charts/episodic_length", length, step)
                    for key in ("makespan", "n_success", "reconfigurations"):
                        log(f"charts/episodic_{key}", float(np.mean([e[key] for e in ro.episodes])), step)
                    log(
                        "charts/success_rate",
                        float(
                            np.sum([e["n_success"] for e in ro.episodes])
                            / np.sum([e["n_tasks"] for e in ro.episodes])
                        ),
                        step,
                    )
            history.append({"step": step, **stats, "episodes": ro.episodes})
            if bar is not None:
                bar.update(1)
                if ro.episodes:
                    bar.set_postfix(reward=f"{np.mean([e['reward'] for e in ro.episodes]):.2f}")
        return history


def _stack_actions(actions: list[dict[str, np.ndarray]]) -> dict[str, np.ndarray]:
    return {k: np.stack([a[k] for a in actions]) for k in actions[0]}


def _labels(infos: dict, done: np.ndarray, n_envs: int, max_tasks: int) -> tuple[Tensor, Tensor]:
    """Predictor labels of this step; for envs that just ended (same-step autoreset) they are in
    ``final_info``."""
    lab_t = np.array(infos.get("label_makespan", np.zeros(n_envs)), dtype=np.float32)
    lab_f = np.array(infos.get("label_finish", np.zeros((n_envs, max_tasks))), dtype=np.float32)
    if done.any():
        fi = infos["final_info"]
        lab_t[done] = np.asarray(fi["label_makespan"], dtype=np.float32)[done]
        lab_f[done] = np.asarray(fi["label_finish"], dtype=np.float32)[done]
    return torch.as_tensor(lab_t), torch.as_tensor(lab_f)
