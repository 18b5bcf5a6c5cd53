"""Benchmark of the imitation labels: local search (``labels=local``) against the exhaustive oracle.

On the states of oracle-played training episodes (N = 5, M = ``--n-tasks``), both labels per state:
simulations and seconds per state, the share of states where the local search finds the exhaustive optimum,
its regret (exhaustive best objective minus the objective of the local argmax, in objective units: 0.05 =
1 s of makespan), the largest gap of any ``Q[m, i]`` (never negative: local values are a max over a subset)
and the mean total-variation distance of the soft targets ``softmax(Q / tau)`` (the imitation loss's).

Usage: ``python scripts/bench_labels.py [--episodes 12] [--n-tasks 5 6]``.
"""

from __future__ import annotations

import argparse
import statistics
import time

import numpy as np

from dualgraph.baselines.oracle import STRONG_RULE, assignment_values, local_assignment_values
from dualgraph.env import UAVTaskAllocationEnv


def soft(q: np.ndarray, tau: float) -> np.ndarray:
    z = (q - q.max(-1, keepdims=True)) / tau
    e = np.exp(z)
    return e / e.sum(-1, keepdims=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--episodes", type=int, default=12)
    ap.add_argument("--n-tasks", type=int, nargs="+", default=[5, 6])
    ap.add_argument("--seed0", type=int, default=0, help="first training env seed")
    ap.add_argument("--tau", type=float, default=0.05)
    ap.add_argument("--refine", type=int, default=1, help="local search: sweeps per (m, i) row value")
    args = ap.parse_args()
    rows: dict[int, list[tuple]] = {}
    for m_tasks in args.n_tasks:
        env = UAVTaskAllocationEnv(n_uavs=5, n_tasks=m_tasks)
        w = (env.omega1, env.omega2)
        for s in range(args.seed0, args.seed0 + args.episodes):
            env.reset(seed=s)
            done = False
            while not done:
                t0 = time.perf_counter()
                best, q = assignment_values(env.scenario, env.timeline, STRONG_RULE, *w)
                t1 = time.perf_counter()
                arg, ql, sims = local_assignment_values(
                    env.scenario, env.timeline, STRONG_RULE, *w, refine=args.refine
                )
                t2 = time.perf_counter()
                pend = ~np.isnan(q).all(-1)
                p = int(pend.sum())
                objs = q[pend].max(-1)  # every pending row's max is the best objective
                local_best = np.nanmax(ql[pend], -1).max()
                regret = float(objs.max() - local_best)
                gap = float(np.nanmax(q[pend] - ql[pend]))
                assert gap >= -1e-9, gap
                tv = float(0.5 * np.abs(soft(q[pend], args.tau) - soft(ql[pend], args.tau)).sum(-1).mean())
                found = regret <= 1e-9
                rows.setdefault(p, []).append((t1 - t0, t2 - t1, sims, found, regret, gap, tv))
                action = env.decision_to_action(STRONG_RULE.build(env.scenario, best))
                _, _, term, trunc, _ = env.step(action)
                done = term or trunc
    print(
        f"{'pending':>8}{'states':>8}{'exh. s':>9}{'local s':>9}{'speed-up':>10}{'local sims':>12}"
        f"{'optimum found':>15}{'regret':>10}{'max Q gap':>11}{'target TV':>11}"
    )
    for p in sorted(rows):
        r = rows[p]
        te, tl = statistics.median(x[0] for x in r), statistics.median(x[1] for x in r)
        print(
            f"{p:>8}{len(r):>8}{te:>9.3f}{tl:>9.3f}{te / tl:>10.1f}"
            f"{statistics.median(x[2] for x in r):>12.0f}"
            f"{np.mean([x[3] for x in r]):>15.2f}{np.mean([x[4] for x in r]):>10.4f}"
            f"{max(x[5] for x in r):>11.4f}{np.mean([x[6] for x in r]):>11.3f}"
        )


if __name__ == "__main__":
    main()
