"""Quality of ``solve`` on fresh scenario files, as a new user runs it: the policy against HEFT, paired.

    python scripts/bench_solve.py --checkpoint checkpoints/default.pt --per-cell 8

Writes ``--per-cell`` scenario files per (M, complexity) cell (M = 1..6, C in {0.2, 0.5, 0.8}, N = 5) from
seeds ``--seed0 + k`` (default 20,000,000: neither training nor test seeds) with ``python -m dualgraph
scenario`` semantics, decides each with ``solve_files`` once at t = 0 and with ``replan=True`` (the policy
also with ``plan="rollout"``: its own episode compiled into one decision), and prints
mean makespan and completed tasks per method with the paired differences to HEFT (95 % CI).
"""

from __future__ import annotations

import argparse
import json
import tempfile
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from dualgraph import generate_scenario
from dualgraph.evaluation import mean_ci, solve_files
from dualgraph.nn.method import PolicyMethod


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", default="checkpoints/default.pt")
    ap.add_argument("--per-cell", type=int, default=8)
    ap.add_argument("--seed0", type=int, default=20_000_000)
    args = ap.parse_args()
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:
        files, k = [], 0
        for m in range(1, 7):
            for c in (0.2, 0.5, 0.8):
                for _ in range(args.per_cell):
                    sc = generate_scenario(
                        np.random.default_rng(args.seed0 + k), n_uavs=5, n_tasks=m, complexity=c
                    )
                    path = Path(tmp) / f"s{k}.json"
                    path.write_text(json.dumps(sc.to_dict()))
                    files.append(str(path))
                    k += 1
        for replan in (False, True):
            res = defaultdict(list)
            for name in ("policy", "policy_rollout", "policy_sim16", "heft", "heft_all"):
                if name.startswith("policy"):
                    sim = name == "policy_sim16"
                    meth = PolicyMethod.from_checkpoint(
                        args.checkpoint,
                        k=16 if sim else 1,
                        selector="simulator" if sim else "predictor",
                        plan="rollout" if name == "policy_rollout" else "epoch",
                    )
                    lines = solve_files(files, meth, replan=replan)
                else:
                    lines = solve_files(files, name, replan=replan)
                res[name] = [(ln["outcome"]["makespan"], ln["outcome"]["n_success"]) for ln in lines]
            print(f"== solve{' --replan' if replan else ''}: {len(files)} fresh scenario files")
            print(
                f"{'method':<16}{'makespan (s)':>14}{'completed':>11}{'Δ makespan vs heft':>26}"
                f"{'Δ completed vs heft':>26}"
            )
            for name, v in res.items():
                d = mean_ci([a[0] - b[0] for a, b in zip(v, res["heft"], strict=True)])
                dc = mean_ci([a[1] - b[1] for a, b in zip(v, res["heft"], strict=True)])
                print(
                    f"{name:<16}{np.mean([x[0] for x in v]):>14.3f}{np.mean([x[1] for x in v]):>11.3f}"
                    f"{d[0]:>18.3f} ± {d[1]:.3f}{dc[0]:>18.3f} ± {dc[1]:.3f}"
                )


if __name__ == "__main__":
    main()
