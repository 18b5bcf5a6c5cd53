"""Benchmark of the learning code (one core): training decisions/s and policy inference latency.

Prints medians of repeats: PPO rollout decisions/s and full update throughput (collect + update), and
per-decision inference latency of DualGraphPolicy.act at batch 1 and 64, with and without best-of-K.

Usage: ``python scripts/bench_train.py [--checkpoint checkpoints/default.pt]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np
import torch

from dualgraph.env import UAVTaskAllocationEnv
from dualgraph.nn import DualGraphPolicy, obs_to_batch
from dualgraph.rl.ppo import PPO, PPOConfig
from dualgraph.rl.stages import make_vector_env


def median_time(fn, repeats: int = 7, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        fn()
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("--checkpoint", default=None)
    args = ap.parse_args()
    torch.set_num_threads(1)
    torch.manual_seed(0)
    pol = DualGraphPolicy.from_checkpoint(args.checkpoint) if args.checkpoint else DualGraphPolicy()
    pol.eval()

    print("== Training throughput (N = 5, M = 1..6; 16 envs x 8 epochs per rollout)")
    cfg = PPOConfig()
    envs = make_vector_env(cfg.n_envs, {"n_uavs": 5, "n_tasks": [1, 6]})
    ppo = PPO(pol, envs, cfg, torch.Generator().manual_seed(0))
    ppo.reset(seed=0)
    n = cfg.n_envs * cfg.n_steps
    t_collect = median_time(ppo.collect, repeats=5)
    ro = ppo.collect()
    t_update = median_time(lambda: ppo.update(ro), repeats=3, warmup=1)
    envs.close()
    print(f"{'rollout decisions/s':<36}{n / t_collect:>10.0f}")
    print(f"{'training decisions/s (collect+update)':<36}{n / (t_collect + t_update):>10.0f}")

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
