"""Episode-group rollouts with a shared baseline (POMO; RL4CO's ``shared`` baseline).

``n_envs = n_groups * group_size`` plain envs; every env of a group is reset with the same seed, so the
group plays the same scenario ``group_size`` times with independently sampled decisions. Each episode runs
to its end (at most M decision epochs); the advantage of every step of episode e is
``R_e - mean_{e' in group(e)} R_e'`` with ``R`` the episode return (gamma = 1), so the scenario's difficulty,
which dominates the return's variance across instances, cancels. The rows that act at a step (the pending
tasks that start sensing before the next epoch; re-decided tasks do not act) are recorded for the loss.
"""

from __future__ import annotations

import time

import numpy as np
import torch

from dualgraph.nn.encoder import GraphBatch
from dualgraph.nn.policy import Actions, DualGraphPolicy, obs_to_batch


def group_advantages(returns: np.ndarray, group: np.ndarray) -> np.ndarray:
    """``R_e - mean of R over e's group``: zero-mean within every group. Shapes ``[E]``."""
    adv = np.empty_like(returns, dtype=np.float64)
    for gid in np.unique(group):
        sel = group == gid
        adv[sel] = returns[sel] - returns[sel].mean()
    return adv


def acting_rows(pending: np.ndarray, next_pending: np.ndarray | None) -> np.ndarray:
    """Rows that act at a step: pending now and not pending at the next epoch (all pending at the last
    step). Shapes ``[M]`` (0/1 floats) → bool ``[M]``."""
    now = pending > 0.5
    if next_pending is None:
        return now
    return now & ~(next_pending > 0.5)


@torch.no_grad()
def collect_groups(
    policy: DualGraphPolicy,
    envs: list,
    group_size: int,
    seeds: list[int],
    generator: torch.Generator,
    k_candidates: int = 1,
) -> dict:
    """Play ``len(seeds)`` groups of ``group_size`` episodes (env ``g * group_size + r`` plays seed g).

    Returns a dict of flat per-decision tensors (obs, actions, log-prob under the acting rows, value,
    advantage, return, rows, predictor labels) plus the finished episodes and the decisions per second."""
    t0 = time.perf_counter()
    n = len(seeds) * group_size
    obs = [envs[e].reset(seed=int(seeds[e // group_size]))[0] for e in range(n)]
    active = list(range(n))
    steps: list[list[dict]] = [[] for _ in range(n)]
    ep_ret = np.zeros(n)
    episodes = []
    while active:
        batch = {k: np.stack([obs[e][k] for e in active]) for k in obs[active[0]]}
        g = obs_to_batch(batch, policy.device)
        act, info = policy.act(g, mode="sample", k=k_candidates, generator=generator)
        env_actions = act.to_env()
        still = []
        for q, e in enumerate(active):
            nxt, r, term, trunc, inf = envs[e].step(env_actions[q])
            done = bool(term or trunc)
            rows = acting_rows(obs[e]["pending"], None if done else nxt["pending"])
            steps[e].append(
                {
                    "g": g.index(slice(q, q + 1)),
                    "act": act.index(slice(q, q + 1)),
                    "value": float(info["value"][q]),
                    "reward": float(r),
                    "rows": torch.as_tensor(rows, device=policy.device)[None],
                    "lab_t": float(inf.get("label_makespan", 0.0)),
                    "lab_f": torch.as_tensor(
                        np.asarray(inf.get("label_finish", np.zeros(len(rows))), dtype=np.float32)
                    )[None].to(policy.device),
                }
            )
            ep_ret[e] += r
            if done:
                episodes.append(
                    {
                        "reward": float(ep_ret[e]),
                        "makespan": float(inf["makespan"]),
                        "n_success": int(inf["n_success"]),
                        "n_tasks": int(inf["n_tasks"]),
                        "reconfigurations": int(inf["reconfigurations"]),
                    }
                )
            else:
                obs[e] = nxt
                still.append(e)
        active = still
    adv_ep = group_advantages(ep_ret, np.arange(n) // group_size)
    flat = [(e, s) for e in range(n) for s in steps[e]]
    g_all = GraphBatch.cat([s["g"] for _, s in flat])
    act_all = Actions(
        torch.cat([s["act"].assign for _, s in flat]),
        torch.cat([s["act"].adj for _, s in flat]),
        torch.cat([s["act"].split for _, s in flat]),
    )
    rows = torch.cat([s["rows"] for _, s in flat])
    lp, _ = policy.log_prob_entropy(g_all, policy.encode(g_all), act_all, rows)
    # return-to-go (gamma = 1) for the value head, the group advantage for the policy
    rtg = []
    for e in range(n):
        acc = 0.0
        out = []
        for s in reversed(steps[e]):
            acc += s["reward"]
            out.append(acc)
        rtg += out[::-1]
    elapsed = time.perf_counter() - t0
    dev = policy.device
    return {
        "obs": g_all,
        "actions": act_all,
        "log_prob": lp,
        "values": torch.tensor([s["value"] for _, s in flat], dtype=torch.float32, device=dev),
        "advantages": torch.tensor([adv_ep[e] for e, _ in flat], dtype=torch.float32, device=dev),
        "returns": torch.tensor(rtg, dtype=torch.float32, device=dev),
        "rows": rows,
        "label_total": torch.tensor([s["lab_t"] for _, s in flat], dtype=torch.float32, device=dev),
        "label_finish": torch.cat([s["lab_f"] for _, s in flat]),
        "episodes": episodes,
        "decisions_per_s": len(flat) / max(elapsed, 1e-9),
    }
