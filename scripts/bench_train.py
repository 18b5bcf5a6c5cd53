"""Benchmark of the learning code (one core): training decisions/s per recipe and policy inference latency.

For the default recipe and ``recipe=paper``, measured in the same run (same machine state): PPO rollout
decisions/s and the whole update throughput ``decisions / (collect + update)``, medians of repeats, and the
ratio default / paper. Then per-decision inference latency of ``DualGraphPolicy.act`` at batch 1 and 64.
Then the default recipe's own learning stage, stage 0 (imitation): labelled decisions/s of
``--label-episodes`` expert-played training episodes (N = 5, M = 1..6) with exhaustive and with local-search
labels (``train.imitation_labels``), label time plus one fitting epoch over them, one worker, same run.

Usage: ``python scripts/bench_train.py [--checkpoint checkpoints/default.pt] [--repeats 5]
[--label-episodes 60]``.
"""

from __future__ import annotations

import argparse
import statistics
import time
from pathlib import Path

import numpy as np
import torch
from hydra import compose, initialize_config_dir
from hydra.utils import instantiate

from dualgraph.env import UAVTaskAllocationEnv
from dualgraph.nn import DualGraphPolicy, obs_to_batch
from dualgraph.rl.ppo import PPO
from dualgraph.rl.stages import make_plain_envs, make_vector_env

CONFIGS = str(Path(__file__).resolve().parent.parent / "configs")


def median_time(fn, repeats: int = 7, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def recipe_throughput(recipe: str, repeats: int) -> tuple[float, float]:
    """``(rollout decisions/s, training decisions/s)`` of one recipe's stage-3 PPO (collect + update)."""
    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        cfg = compose("config", overrides=[f"recipe={recipe}"])
    torch.manual_seed(0)
    pol = DualGraphPolicy(instantiate(cfg.model))
    ppo_cfg = instantiate(cfg.algo)
    env_kw = {"n_uavs": cfg.env.n_uavs, "n_tasks": list(cfg.env.n_tasks)}
    shared = ppo_cfg.baseline == "shared"
    envs = make_plain_envs(ppo_cfg.n_envs, env_kw) if shared else make_vector_env(ppo_cfg.n_envs, env_kw)
    ppo = PPO(pol, envs, ppo_cfg, torch.Generator().manual_seed(0))
    ppo.reset(seed=0)
    collects, totals = [], []
    ppo.update(ppo.collect())  # warm-up
    for _ in range(repeats):
        t0 = time.perf_counter()
        ro = ppo.collect()
        t1 = time.perf_counter()
        ppo.update(ro)
        t2 = time.perf_counter()
        n = ro.log_prob.shape[0]
        collects.append(n / (t1 - t0))
        totals.append(n / (t2 - t0))
    envs.close()
    return statistics.median(collects), statistics.median(totals)


def imitation_throughput(labels: str, episodes: int) -> tuple[float, float, int]:
    """``(labelled decisions/s, labelled + one fitting epoch decisions/s, states)`` of stage 0 on
    ``episodes`` expert-played episodes (seeds 0..episodes-1), one worker."""
    from dualgraph.rl.imitation import ImitationConfig, collect, imitation_loss

    with initialize_config_dir(config_dir=CONFIGS, version_base="1.3"):
        cfg = compose("config")
    env_kw = {"n_uavs": cfg.env.n_uavs, "n_tasks": list(cfg.env.n_tasks)}
    icfg = ImitationConfig(labels=labels)
    t0 = time.perf_counter()
    data = collect(
        env_kw, list(range(episodes)), None, 1, 0, (icfg.labels, icfg.exhaustive_upto, icfg.refine)
    )
    t1 = time.perf_counter()
    torch.manual_seed(0)
    pol = DualGraphPolicy(instantiate(cfg.model))
    opt = torch.optim.AdamW(pol.parameters(), lr=icfg.lr)
    g, q = data.tensors()
    for s in range(0, len(data), icfg.batch):
        idx = torch.arange(s, min(s + icfg.batch, len(data)))
        loss, _ = imitation_loss(pol, g.index(idx), q[idx], icfg)
        opt.zero_grad()
        loss.backward()
        opt.step()
    t2 = time.perf_counter()
    return len(data) / (t1 - t0), len(data) / (t2 - t0), len(data)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", default=None)
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--label-episodes", type=int, default=60)
    args = ap.parse_args()
    torch.set_num_threads(1)

    print("== Training throughput, stage-3 PPO (N = 5, M = 1..6), median of", args.repeats, "updates")
    rows = {r: recipe_throughput(r, args.repeats) for r in ("default", "paper")}
    print(f"{'recipe':<10}{'rollout decisions/s':>22}{'training decisions/s (collect+update)':>40}")
    for r, (c, t) in rows.items():
        print(f"{r:<10}{c:>22.0f}{t:>40.0f}")
    print(f"ratio default / paper (training decisions/s): {rows['default'][1] / rows['paper'][1]:.2f}")

    print(
        f"\n== Stage 0 (imitation) of the default recipe, {args.label_episodes} expert-played episodes, "
        "one worker"
    )
    print(
        f"{'labels':<12}{'states':>8}{'labelled decisions/s':>22}{'label + 1 fitting epoch decisions/s':>38}"
    )
    lab = {lb: imitation_throughput(lb, args.label_episodes) for lb in ("exhaustive", "local")}
    for lb, (a, b, n) in lab.items():
        print(f"{lb:<12}{n:>8}{a:>22.1f}{b:>38.1f}")
    print(f"ratio local / exhaustive (labelled decisions/s): {lab['local'][0] / lab['exhaustive'][0]:.2f}")

    torch.manual_seed(0)
    pol = DualGraphPolicy.from_checkpoint(args.checkpoint) if args.checkpoint else DualGraphPolicy()
    pol.eval()
    print("\n== Inference latency per decision (ms), N = 5, M = 6")
    env = UAVTaskAllocationEnv(n_uavs=5, n_tasks=6)
    obs, _ = env.reset(seed=0)
    gen = torch.Generator().manual_seed(0)
    print(f"{'batch':>6}{'greedy K=1':>12}{'greedy K=4':>12}{'sample K=1':>12}{'sample K=4':>12}")
    for b in (1, 64):
        g = obs_to_batch({k: np.stack([v] * b) for k, v in obs.items()})
        row = [
            median_time(lambda g=g: pol.act(g, mode="greedy", k=1, generator=gen)),
            median_time(lambda g=g: pol.act(g, mode="greedy", k=4, generator=gen)),
            median_time(lambda g=g: pol.act(g, mode="sample", k=1, generator=gen)),
            median_time(lambda g=g: pol.act(g, mode="sample", k=4, generator=gen)),
        ]
        print(f"{b:>6}" + "".join(f"{1e3 * t / b:>12.3f}" for t in row))


if __name__ == "__main__":
    main()
