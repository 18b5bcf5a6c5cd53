"""Main job. Until the learning stages land, a short demo of the physical core:
generate a scenario, allocate power and bandwidth, simulate a simple decision, print the outcome table."""

from __future__ import annotations

import numpy as np

from dualgraph import generate_scenario, simulate
from dualgraph.allocation import allocate
from dualgraph.decision import mean_split_decision


def main(seed: int = 0) -> None:
    rng = np.random.default_rng(seed)
    sc = generate_scenario(rng, n_uavs=5, n_tasks=6, complexity=0.5)
    # a simple decision: each task to the UAV nearest its centre, all candidate links, mean split
    pos = sc.uav_array[:, :2]
    assign = [int(np.argmin(np.linalg.norm(pos - np.array(t.center), axis=1))) for t in sc.tasks]
    dec = mean_split_decision(sc, assign)
    alloc = allocate(sc, dec)
    out = simulate(sc, dec, rates=alloc.rates)
    print(f"scenario: N={sc.n_uavs} M={sc.n_tasks} deps={list(sc.deps)} links={len(sc.links)}")
    print(
        f"allocation: feasible={alloc.feasible} min power per UAV (W): "
        + ", ".join(f"{i}:{p:.4f}" for i, p in sorted(alloc.min_power.items()))
    )
    print(f"{'task':>4} {'uav':>4} {'start':>8} {'sensed':>8} {'finish':>8} {'deadline':>9} {'on time':>8}")
    for m, t in enumerate(sc.tasks):
        print(
            f"{m:>4} {out.sensing_uav[m]:>4} {out.start[m]:>8.2f} {out.sensing_done[m]:>8.2f} "
            f"{out.finish[m]:>8.2f} {t.deadline:>9.2f} {str(out.on_time[m]):>8}"
        )
    print(
        f"makespan {out.makespan:.2f} s, {out.n_success}/{sc.n_tasks} on time, "
        f"mean completion {out.mean_completion:.2f} s"
    )


if __name__ == "__main__":
    main()
