"""Quality benchmark: trained policies against Greedy, HEFT and the oracles on held-out test seeds.

    python scripts/evaluate.py --checkpoint checkpoints/default.pt            # 240 episodes, M = 1..6
    python scripts/evaluate.py --checkpoint A.pt B.pt --seeds-per-cell 3 --no-oracle

The grid is M = 1..6 x complexity {0.05, 0.35, 0.65, 0.95} x ``--seeds-per-cell`` test seeds (from
``dualgraph.evaluation.eval_seeds``, disjoint from training seeds), N = 5, with reconfiguration. Prints
mean ± 95 % CI of makespan and completed tasks per method, the paired differences to Greedy, HEFT and HEFT
on all links (same scenarios), and the mean relative gap to the reference oracle (``oracle``: every Y under
all candidate links and the aware split).

Output: every episode as CSV plus the printed table. By default both go into a new run folder
``outputs/evaluate/<date>/<time>/`` (``quality.csv``, ``table.txt``); ``--out FILE.csv`` writes the CSV
(and ``FILE.txt``) there instead, and refuses an existing file unless ``--overwrite`` is given, so the
committed ``results/quality.csv`` is never replaced by accident. The script prints where it writes, first.
Bad arguments (a missing or unloadable checkpoint, an unwritable ``--out``, ``--out`` ending in ``.txt``
(the table's name), K outside 1..1024, more than 10,000 seeds per cell) exit with code 2 and one line,
before the evaluation. Several checkpoints get distinct row labels (their file stems, or their paths
where two stems are equal); the files are written atomically.
"""

from __future__ import annotations

import argparse
import os
import re
import sys
import time
from collections import defaultdict
from pathlib import Path

import numpy as np
import torch

from dualgraph.baselines import make_method
from dualgraph.evaluation import aggregate, eval_seeds, evaluate, mean_ci, write_csv
from dualgraph.evaluation.files import atomic_path, write_text
from dualgraph.experiments.configs import MAX_EVAL_SEEDS, MAX_K
from dualgraph.nn.method import PLANS, PolicyMethod

REFERENCES = ("greedy", "heft", "heft_all")


class UsageError(Exception):
    """A bad argument: printed as one ``error:`` line, exit code 2."""


def parse_mode(spec: str) -> tuple[str, int, str, str]:
    """``MODE:K:SELECTOR[:PLAN]`` → ``(mode, k, selector, plan)``, each checked (PLAN: ``epoch``, the
    default, ``rollout``, ``search`` or ``search_heft``: :class:`~dualgraph.nn.method.PolicyMethod`'s
    ``plan``)."""
    parts = spec.split(":")
    if len(parts) not in (3, 4):
        raise UsageError(f"--modes: {spec!r} is not MODE:K:SELECTOR[:PLAN] (e.g. greedy:1:predictor)")
    mode, k, sel = parts[:3]
    plan = parts[3] if len(parts) == 4 else "epoch"
    if plan not in PLANS:
        raise UsageError(f"--modes: {spec!r}: PLAN must be one of {', '.join(PLANS)}, got {plan!r}")
    if mode not in ("greedy", "sample"):
        raise UsageError(f"--modes: {spec!r}: MODE must be greedy or sample, got {mode!r}")
    if not re.fullmatch(r"[0-9]{1,12}", k) or not 1 <= int(k) <= MAX_K:
        raise UsageError(f"--modes: {spec!r}: K must be an integer in 1..{MAX_K}, got {k!r}")
    if sel not in ("predictor", "simulator"):
        raise UsageError(f"--modes: {spec!r}: SELECTOR must be predictor or simulator, got {sel!r}")
    return mode, int(k), sel, plan


def load_policy(path: str):
    """The policy of checkpoint ``path`` (:meth:`dualgraph.nn.policy.DualGraphPolicy.from_checkpoint`:
    missing, truncated, unsafe, wrong architecture and non-finite weights alike); :class:`UsageError` naming
    the file."""
    from dualgraph.nn.checkpoint import CheckpointError
    from dualgraph.nn.policy import DualGraphPolicy

    try:
        return DualGraphPolicy.from_checkpoint(path)
    except CheckpointError as exc:
        raise UsageError(f"--checkpoint: {exc}") from None


def output_paths(out: str | None, overwrite: bool) -> tuple[str, str]:
    """``(csv, table)`` paths: a new run folder by default, else ``--out`` and its ``.txt`` sibling."""
    if out is None:
        run = os.path.join("outputs", "evaluate", time.strftime("%Y-%m-%d"), time.strftime("%H-%M-%S"))
        k, base = 1, run
        while os.path.exists(run):  # two runs in the same second
            run, k = f"{base}-{k}", k + 1
        return os.path.join(run, "quality.csv"), os.path.join(run, "table.txt")
    if os.path.isdir(out):
        raise UsageError(f"--out: {out}: is a directory (give a CSV file name)")
    table = os.path.splitext(out)[0] + ".txt"
    if os.path.abspath(table) == os.path.abspath(out):
        raise UsageError(
            f"--out: {out}: the table is written to FILE.txt, so the episodes file must not end in .txt"
        )
    for path in (out, table):
        if os.path.exists(path) and not overwrite:
            raise UsageError(f"--out: {path} exists; pass --overwrite to replace it")
    parent = os.path.dirname(os.path.abspath(out))
    if os.path.exists(parent) and not os.path.isdir(parent):
        raise UsageError(f"--out: {parent}: not a directory")
    return out, table


def labels(paths: list[str]) -> dict[str, str]:
    """Distinct row labels of the checkpoints: their file stems, or (where two stems are equal) their paths
    without the suffix; the same file twice is an error."""
    real = [os.path.realpath(p) for p in paths]
    if len(set(real)) < len(real):
        dup = next(p for p, r in zip(paths, real, strict=True) if real.count(r) > 1)
        raise UsageError(f"--checkpoint: {dup} is given twice")
    stems = [Path(p).stem for p in paths]
    if len(set(stems)) == len(stems):
        return dict(zip(paths, stems, strict=True))
    return {p: os.path.splitext(os.path.normpath(p))[0] for p in paths}


def check_writable(path: str) -> None:
    """The folder of ``path`` exists (it is created) and is writable: checked before the evaluation."""
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
    except OSError as exc:
        raise UsageError(f"--out: cannot create the folder of {path} ({exc.strerror or exc})") from None
    if not os.access(folder, os.W_OK | os.X_OK):
        raise UsageError(f"--out: {folder}: the folder is not writable")


def main(argv: list[str] | None = None) -> int:
    try:
        return run(argv)
    except UsageError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2


def run(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--checkpoint", nargs="+", required=True, help="one or more policy checkpoints")
    ap.add_argument("--seeds-per-cell", type=int, default=10)
    ap.add_argument(
        "--modes",
        nargs="+",
        default=["greedy:1:predictor", "greedy:4:predictor", "sample:4:predictor", "greedy:16:simulator"],
        help="MODE:K:SELECTOR[:PLAN] with MODE greedy|sample, SELECTOR predictor|simulator, PLAN "
        "epoch (default) | rollout | search | search_heft",
    )
    ap.add_argument("--baselines", nargs="+", default=["greedy", "heft", "heft_all"])
    ap.add_argument("--no-oracle", action="store_true", help="skip both oracles (the slowest rows)")
    ap.add_argument("--no-reconfigure", action="store_true")
    ap.add_argument(
        "--out",
        default=None,
        help="episodes CSV (default: a new outputs/evaluate/<date>/<time>/quality.csv)",
    )
    ap.add_argument("--overwrite", action="store_true", help="allow --out to replace an existing file")
    args = ap.parse_args(argv)
    if not 1 <= args.seeds_per_cell <= MAX_EVAL_SEEDS:
        raise UsageError(f"--seeds-per-cell: must be in 1..{MAX_EVAL_SEEDS}, got {args.seeds_per_cell}")
    modes = [parse_mode(spec) for spec in args.modes]
    csv_path, table_path = output_paths(args.out, args.overwrite)
    policies = {ck: load_policy(ck) for ck in args.checkpoint}
    baselines = {}
    for name in args.baselines:
        try:
            baselines[name] = make_method(name)
        except (KeyError, ValueError) as exc:
            raise UsageError(f"--baselines: {exc}") from None
    check_writable(csv_path)
    tags = labels(args.checkpoint)
    print(f"writing the episodes to {csv_path} and the table to {table_path}", flush=True)
    torch.set_num_threads(1)
    methods = {}
    for ck, pol in policies.items():
        tag = "" if len(args.checkpoint) == 1 else f"{tags[ck]}:"
        for mode, k, sel, plan in modes:
            name = f"{tag}policy[{mode},K={k},{sel[:4]}{'' if plan == 'epoch' else ',' + plan}]"
            methods[name] = PolicyMethod(pol, mode=mode, k=k, selector=sel, plan=plan)
    for name in args.baselines:
        methods[name] = baselines[name]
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
    with atomic_path(csv_path) as tmp:
        write_csv(recs, tmp)
    n_ep = len(recs) // len(methods)
    lines = [
        f"{n_ep} episodes per method (M = 1..6 x 4 complexities x {args.seeds_per_cell} seeds), {wall:.0f} s"
    ]
    by_key: dict[str, dict[tuple, object]] = defaultdict(dict)
    for r in recs:
        by_key[r.method][(r.seed, r.n_tasks, r.complexity)] = r
    refs = [b for b in REFERENCES if b in by_key]
    orc = by_key.get("oracle")
    width = max(len(m) for m in methods) + 2
    lines.append(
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
        lines.append(line)
    text = "\n".join(lines)
    print(text)
    write_text(table_path, text + "\n")
    print(f"wrote {csv_path} and {table_path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
