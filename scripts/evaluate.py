"""Quality benchmark: trained policies against Greedy, HEFT and the oracles on held-out test seeds.

    python scripts/evaluate.py --checkpoint checkpoints/default.pt            # 240 episodes, M = 1..6
    python scripts/evaluate.py --checkpoint A.pt B.pt --seeds-per-cell 3 --no-oracle

The grid is M = 1..6 x complexity {0.05, 0.35, 0.65, 0.95} x ``--seeds-per-cell`` test seeds (from
``dualgraph.evaluation.eval_seeds``, disjoint from training seeds), N = 5, with reconfiguration. Prints
mean ± 95 % CI of makespan and completed tasks per method, the paired differences to Greedy, HEFT and HEFT
on all links (same scenarios), and the mean relative gap to the reference oracle (``oracle``: every Y under
all candidate links and the aware split). Writes every episode to ``--out`` (CSV; default a new file under
``outputs/evaluate/``, so committed tables are never overwritten unless asked) and says where.
"""

from __future__ import annotations

import argparse
import os
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from dualgraph.baselines import make_method
from dualgraph.evaluation import aggregate, eval_seeds, evaluate, mean_ci, write_csv
from dualgraph.nn.method import PolicyMethod

REFERENCES = ("greedy", "heft", "heft_all")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", nargs="+", required=True, help="one or more policy checkpoints")
    ap.add_argument("--seeds-per-cell", type=int, default=10)
    ap.add_argument(
        "--modes",
        nargs="+",
        default=["greedy:1:predictor", "greedy:4:predictor", "sample:4:predictor", "greedy:16:simulator"],
        help="MODE:K:SELECTOR with MODE greedy|sample, SELECTOR predictor|simulator",
    )
    ap.add_argument("--baselines", nargs="+", default=["greedy", "heft", "heft_all"])
    ap.add_argument("--no-oracle", action="store_true", help="skip both oracles (the slowest rows)")
    ap.add_argument("--no-reconfigure", action="store_true")
    ap.add_argument("--out", default=None, help="episodes CSV (default: outputs/evaluate/quality-<time>.csv)")
    args = ap.parse_args()
    torch.set_num_threads(1)
    methods = {}
    for ck in args.checkpoint:
        tag = "" if len(args.checkpoint) == 1 else f"{Path(ck).stem}:"
        for spec in args.modes:
            mode, k, sel = spec.split(":")
            methods[f"{tag}policy[{mode},K={k},{sel[:4]}]"] = PolicyMethod.from_checkpoint(
                ck, mode=mode, k=int(k), selector=sel
            )
    for name in args.baselines:
        methods[name] = make_method(name)
    if not args.no_oracle:
        methods["oracle"] = make_method("oracle")
        methods["oracle_greedy"] = make_method("oracle_greedy")
    t0 = time.perf_counter()
    recs = evaluate(
        methods,
        seeds=eval_seeds(args.seeds_per_cell),
        n_uavs=5,
        n_tasks=[1, 2, 3, 4, 5, 6],
        complexity=[0.05, 0.35, 0.65, 0.95],
        reconfigure=not args.no_reconfigure,
    )
    wall = time.perf_counter() - t0
    out = args.out or os.path.join("outputs", "evaluate", f"quality-{time.strftime('%Y%m%d-%H%M%S')}.csv")
    os.makedirs(os.path.dirname(os.path.abspath(out)), exist_ok=True)
    write_csv(recs, out)
    n_ep = len(recs) // len(methods)
    print(
        f"{n_ep} episodes per method (M = 1..6 x 4 complexities x {args.seeds_per_cell} seeds), {wall:.0f} s;"
        f" episodes in {out}"
    )
    by_key: dict[str, dict[tuple, object]] = defaultdict(dict)
    for r in recs:
        by_key[r.method][(r.seed, r.n_tasks, r.complexity)] = r
    refs = [b for b in REFERENCES if b in by_key]
    orc = by_key.get("oracle")
    width = max(len(m) for m in methods) + 2
    print(
        f"{'method':<{width}}{'makespan (s)':>16}{'completed':>15}"
        + "".join(f"{'Δ makespan vs ' + b:>24}" for b in refs)
        + (f"{'gap to oracle':>15}" if orc else "")
    )
    for row in aggregate(recs, by=("method",)):
        name = row["method"]
        line = (
            f"{name:<{width}}{row['makespan_mean']:>9.3f} ± {row['makespan_ci']:<5.2f}"
            f"{row['n_success_mean']:>8.3f} ± {row['n_success_ci']:<4.2f}"
        )
        keys = list(by_key[name])
        for b in refs:  # paired differences on the same scenarios
            m, h = mean_ci([by_key[name][k].makespan - by_key[b][k].makespan for k in keys])
            line += f"{m:>16.3f} ± {h:<6.3f}"
        if orc is not None:
            gap = [(by_key[name][k].makespan - orc[k].makespan) / orc[k].makespan for k in keys]
            line += f"{100 * np.mean(gap):>13.2f} %"
        print(line)


if __name__ == "__main__":
    main()
