"""Benchmark the environment: decisions per second with a random policy (one core).

Each decision is ``action_space.sample()`` + ``env.step``; resets (scenario generation included) are part of
the measured time. Times are process CPU time (``time.process_time``), so other load on the machine matters
less than with wall-clock time. Also reported: the time per decision spent in ``allocate`` (measured on the
same decisions), to separate the allocator from the env's own overhead.

    python scripts/bench_env.py [--decisions 3000] [--repeats 5]
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

import dualgraph.env.environment as env_mod
import dualgraph.physics.allocation as allocation
from dualgraph.env import UAVTaskAllocationEnv


def decisions_per_second(env: UAVTaskAllocationEnv, n_decisions: int, seed: int) -> tuple[float, float]:
    """Run ``n_decisions`` random decisions; return (decisions/s, mean allocate time per decision in µs)."""
    env.reset(seed=seed)
    env.action_space.seed(seed)
    spent = [0.0]
    real = allocation.allocate

    def timed(*args, **kwargs):
        t = time.process_time()
        out = real(*args, **kwargs)
        spent[0] += time.process_time() - t
        return out

    env_mod.allocate = timed
    try:
        t0 = time.process_time()
        for _ in range(n_decisions):
            _, _, done, _, _ = env.step(env.action_space.sample())
            if done:
                env.reset()
        dt = time.process_time() - t0
    finally:
        env_mod.allocate = real
    return n_decisions / dt, spent[0] / n_decisions * 1e6


def bench(label: str, n_decisions: int, repeats: int, **kwargs) -> None:
    env = UAVTaskAllocationEnv(**kwargs)
    decisions_per_second(env, min(200, n_decisions), seed=123)  # warm-up (caches, imports)
    runs = [decisions_per_second(env, n_decisions, seed=k) for k in range(repeats)]
    rate = statistics.median(r for r, _ in runs)
    alloc_us = statistics.median(a for _, a in runs)
    per = 1e6 / rate
    print(f"{label:<34} {rate:>10.0f} {per:>10.1f} {alloc_us:>10.1f} {per - alloc_us:>10.1f}")


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--decisions", type=int, default=3000)
    p.add_argument("--repeats", type=int, default=5)
    args = p.parse_args()
    n, r = args.decisions, args.repeats
    print(f"random policy, {n} decisions x {r} repeats (median); numpy {np.__version__}")
    print(f"{'config':<34} {'dec/s':>10} {'us/dec':>10} {'alloc us':>10} {'env us':>10}")
    fixed = UAVTaskAllocationEnv(n_uavs=5, n_tasks=6, complexity=0.5)
    fixed.reset(seed=0)
    bench("N=5 M=6 fixed scenario", n, r, scenarios=[fixed.scenario])
    bench("N=5 M=6 generator C~U(.05,.95)", n, r, n_uavs=5, n_tasks=6)
    bench("N=5 M=1..6 generator", n, r, n_uavs=5, n_tasks=(1, 6))
    bench("N=5 M=6 reconfigure=False", n, r, n_uavs=5, n_tasks=6, reconfigure=False)
    for nu, mt in ((10, 12), (10, 25), (20, 25), (20, 50)):
        bench(f"N={nu} M={mt} generator", max(n // 5, 200), r, n_uavs=nu, n_tasks=mt)


if __name__ == "__main__":
    main()
