"""Checkpoints across sizes: one decision at t = 0, paired on held-out scenarios, against HEFT on all links
and ``local_search``.

For each size group (scenarios of our generator from the test seeds ``10_000_000 + k``, complexity
``--complexity``) every method decides once at t = 0 and its decision is simulated to the end, held fixed
(rates from ``allocate``). Methods: ``heft_all``, ``local_search`` (unbudgeted; skipped in groups listed in
``--no-local``), and per checkpoint ``NAME=PATH`` the greedy decision (K = 1, ``plan=epoch``) and the
learned search (:func:`dualgraph.nn.search.learned_search`, ``--evals`` simulations). Methods run
interleaved per scenario (order rotated); CPU seconds of each decision are recorded.

    python scripts/bench_sizes.py --checkpoints shipped=checkpoints/default.pt sizes=checkpoints/sizes.pt \\
        --groups 5x1-6:60,10x20:20,20x50:20,50x100:4 --out results/sizes

Writes ``episodes.csv`` and ``table.md`` (mean makespan, paired differences with 95 % CI against
``heft_all`` and ``local_search`` in seconds and percent, mean CPU ms) to ``--out``.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import csv  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from collections import defaultdict  # noqa: E402
from pathlib import Path  # noqa: E402

import torch  # noqa: E402
from bench_quality_time import Learned, parse_groups  # noqa: E402  (this folder: the groups and the search)

from dualgraph.baselines import make_method  # noqa: E402
from dualgraph.baselines.oracle import LocalSearch  # noqa: E402
from dualgraph.evaluation.seeds import scenario_for_seed  # noqa: E402
from dualgraph.evaluation.stats import ci  # noqa: E402
from dualgraph.nn.method import PolicyMethod  # noqa: E402
from dualgraph.nn.policy import DualGraphPolicy  # noqa: E402
from dualgraph.physics.objective import objective  # noqa: E402
from dualgraph.physics.timeline import simulate  # noqa: E402


def methods(policies, group, no_local, evals):
    out = [("heft_all", make_method("heft_all"))]
    if group not in no_local and "all" not in no_local:
        out.append(("local_search", LocalSearch()))
    for name, pol in policies.items():
        out.append((f"{name}_k1", PolicyMethod(pol)))
        if evals > 0:
            out.append((f"{name}_search{evals}", Learned(pol, max_evals=evals, own=False)))
    return out


def run(args):
    torch.set_num_threads(1)
    policies = {}
    for item in args.checkpoints:
        name, _, path = item.partition("=")
        policies[name] = DualGraphPolicy.from_checkpoint(path)
    rows = []
    for group, n, ms, count in parse_groups(args.groups):
        meths = methods(policies, group, set(args.no_local), args.evals)
        warm = scenario_for_seed(args.seed0 - 1, n, ms[-1], args.complexity)
        for _, m in meths:
            m.decide(warm)
        for k in range(count):
            seed, m_tasks = args.seed0 + k, ms[k % len(ms)]
            rot = k % len(meths)
            for name, meth in meths[rot:] + meths[:rot]:
                sc = scenario_for_seed(seed, n, m_tasks, args.complexity)
                if hasattr(meth, "reset"):
                    meth.reset(seed)
                c0 = time.process_time()
                dec = meth.decide(sc)
                cpu = time.process_time() - c0
                out = simulate(sc, dec)
                rows.append(dict(group=group, seed=seed, n_uavs=n, n_tasks=m_tasks, method=name,
                                 objective=objective(out), makespan=out.makespan, n_success=out.n_success,
                                 cpu_time=cpu))  # fmt: skip
            print(f"{group} seed {seed} M={m_tasks} done", file=sys.stderr)
    return rows


def table(rows):
    by = defaultdict(dict)
    for r in rows:
        by[(r["group"], r["method"])][r["seed"]] = r
    lines = [
        "| group | method | n | makespan s | vs heft_all s (CI) | vs heft_all % (CI) "
        "| vs local_search s (CI) "
        "| vs local_search % (CI) | mean CPU ms |",
        "|---|---|---|---|---|---|---|---|---|",
    ]

    def paired(per, ref):
        common = sorted(set(per) & set(ref))
        if not common:
            return "-", "-"
        d = ci([per[s]["makespan"] - ref[s]["makespan"] for s in common])
        p = ci([100 * (per[s]["makespan"] - ref[s]["makespan"]) / ref[s]["makespan"] for s in common])
        return f"{d[0]:+.3f} ± {d[1]:.3f}", f"{p[0]:+.2f} ± {p[1]:.2f}"

    for (group, method), per in by.items():
        ha, ls = (
            paired(per, by.get((group, "heft_all"), {})),
            paired(per, by.get((group, "local_search"), {})),
        )
        span = statistics.fmean(r["makespan"] for r in per.values())
        cpu = 1e3 * statistics.fmean(r["cpu_time"] for r in per.values())
        lines.append(f"| {group} | {method} | {len(per)} | {span:.2f} | {ha[0]} | {ha[1]} | {ls[0]} "
                     f"| {ls[1]} | {cpu:.1f} |")  # fmt: skip
    return "\n".join(lines) + "\n"


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument(
        "--checkpoints", nargs="+", default=["shipped=checkpoints/default.pt"], metavar="NAME=PATH"
    )
    ap.add_argument("--groups", default="5x1-6:60,10x20:20,20x50:20")
    ap.add_argument("--no-local", nargs="*", default=["50x100"], help="groups without local_search ('all')")
    ap.add_argument("--evals", type=int, default=1000, help="the learned search's budget (0: no search rows)")
    ap.add_argument("--seed0", type=int, default=10_000_000)
    ap.add_argument("--complexity", type=float, default=0.3)
    ap.add_argument("--out", default="results/sizes")
    args = ap.parse_args(argv)
    rows = run(args)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    with open(out / "episodes.csv", "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)
    (out / "table.md").write_text(table(rows))
    print(table(rows))


if __name__ == "__main__":
    main()
