"""``solve FILE... --method NAME``: one JSON line per scenario file (decision, rates, outcome)."""

from __future__ import annotations

import argparse
import json
import os
from typing import Any

from dualgraph.baselines import METHOD_NAMES, Method
from dualgraph.evaluation import solve_files
from dualgraph.physics.errors import ValidationError


def _cmd_solve(args: argparse.Namespace) -> None:
    kwargs: dict[str, Any] = {}
    if args.method == "policy":
        if not args.checkpoint:
            raise ValidationError("--checkpoint", "is required with --method policy")
        if not os.path.exists(args.checkpoint):
            raise ValidationError("--checkpoint", f"{args.checkpoint}: no such file")
        from dualgraph.nn.method import PolicyMethod  # torch is imported only here
        from dualgraph.nn.policy import resolve_device

        try:
            resolve_device(args.device)
        except ValueError as e:
            raise ValidationError("--device", str(e).removeprefix("device: ")) from None

        method: str | Method = PolicyMethod.from_checkpoint(
            args.checkpoint,
            mode="greedy",
            k=args.k,
            selector=args.selector,
            seed=args.seed,
            device=args.device,
        )
        for line in solve_files(args.files, method, allocator=args.allocator, replan=args.replan):
            print(json.dumps(line))
        return
    if args.method == "random":
        kwargs["rng"] = args.seed
    if args.method == "oracle":
        kwargs["n_jobs"] = args.jobs
    for line in solve_files(args.files, args.method, allocator=args.allocator, replan=args.replan, **kwargs):
        print(json.dumps(line))


def add_solve_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``solve FILE... --method NAME``: one JSON line per scenario file (decision, rates, outcome)."""
    p = subparsers.add_parser(
        "solve", help="decide scenario files with a baseline or the policy; one JSON line per file"
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="scenario JSON (§9), or a case file holding one")
    p.add_argument("--method", choices=(*METHOD_NAMES, "policy"), default="greedy")
    p.add_argument("--checkpoint", help="trained policy checkpoint (with --method policy)")
    p.add_argument(
        "--k",
        type=int,
        default=1,
        help="candidates of the policy: 1 = its greedy decision alone; K > 1 = greedy + K - 1 samples",
    )
    p.add_argument(
        "--selector",
        choices=("predictor", "simulator"),
        default="predictor",
        help="how the policy picks among K candidates: its predictor (the paper) or by simulating each",
    )
    p.add_argument("--device", choices=("auto", "cpu", "cuda"), default="cpu", help="device of the policy")
    p.add_argument(
        "--replan",
        action="store_true",
        help="decide at every decision epoch (re-deciding pending tasks after each completion) instead of "
        "once at t = 0; the outcome is the whole episode's",
    )
    p.add_argument("--allocator", choices=("kkt", "exact", "sca"), default="kkt")
    p.add_argument("--seed", type=int, default=0, help="seed of the random method")
    p.add_argument("--jobs", type=int, default=1, help="worker processes of the oracle")
    p.set_defaults(func=_cmd_solve)
    return p
