"""``solve FILE... --method NAME``: one JSON line per scenario file (decision, rates, outcome), or with
``--emit-case`` one case file line (scenario, decision, rates) for ``allocate`` / ``simulate``.

Flags that do not apply to the chosen method are an error naming it: ``--checkpoint``, ``--k``,
``--selector``, ``--plan`` and ``--device`` are the policy's, ``--jobs`` the oracles', ``--seed`` the random
method's and the policy's. Caps: ``--k`` <= :data:`~dualgraph.experiments.configs.MAX_K`, ``--jobs`` <=
:func:`~dualgraph.experiments.configs.max_jobs`, ``0 <= --seed <=``
:data:`~dualgraph.experiments.configs.MAX_SEED`."""

from __future__ import annotations

import argparse
from typing import Any

from dualgraph.app.output import to_json
from dualgraph.baselines import METHOD_NAMES, Method, make_method
from dualgraph.evaluation import solve_files
from dualgraph.experiments.configs import MAX_K, MAX_SEED, max_jobs
from dualgraph.physics.allocation import ALLOCATORS
from dualgraph.physics.errors import ValidationError

POLICY_FLAGS = ("checkpoint", "k", "selector", "plan", "device")  # only --method policy reads them
JOBS_METHODS = ("oracle", "oracle_greedy")
SEED_METHODS = ("random", "policy")
DEFAULTS = {"k": 1, "selector": "predictor", "plan": "auto", "device": "cpu", "jobs": 1, "seed": 0}


def check_flags(args: argparse.Namespace) -> None:
    """A flag given for a method that does not read it is an error naming the method; then the unset
    flags take their defaults (:data:`DEFAULTS`)."""
    name = args.method
    given = {k for k in (*POLICY_FLAGS, "jobs", "seed") if getattr(args, k, None) is not None}
    for k in sorted(given):
        flag = f"--{k}"
        if k in POLICY_FLAGS and name != "policy":
            raise ValidationError(flag, f"does not apply to --method {name} (only to --method policy)")
        if k == "jobs" and name not in JOBS_METHODS:
            raise ValidationError(flag, f"does not apply to --method {name} (only to the oracles)")
        if k == "seed" and name not in SEED_METHODS:
            raise ValidationError(flag, f"does not apply to --method {name} (a deterministic method)")
    for k, v in DEFAULTS.items():
        if getattr(args, k, None) is None:
            setattr(args, k, v)


def _policy(args: argparse.Namespace) -> Method:
    """The policy of ``--checkpoint`` (a bad file is one error line naming it and the reason)."""
    if not args.checkpoint:
        raise ValidationError("--checkpoint", "is required with --method policy")
    from dualgraph.nn.method import PolicyMethod  # torch is imported only here
    from dualgraph.nn.policy import resolve_device

    try:
        resolve_device(args.device)
    except ValueError as e:
        raise ValidationError("--device", str(e).removeprefix("device: ")) from None
    return PolicyMethod.from_checkpoint(
        args.checkpoint,
        mode="greedy",
        k=args.k,
        selector=args.selector,
        seed=args.seed,
        device=args.device,
        plan=args.plan if args.plan != "auto" else ("epoch" if args.replan else "rollout"),
    )


def _cmd_solve(args: argparse.Namespace) -> None:
    check_flags(args)
    if args.emit_case and args.replan:
        raise ValidationError("--emit-case", "a case holds one decision at t = 0: drop --replan")
    if args.method == "policy":
        method = _policy(args)
    else:
        kwargs: dict[str, Any] = {}
        if args.method == "random":
            kwargs["rng"] = args.seed
        if args.method == "oracle":
            kwargs["n_jobs"] = args.jobs
        method = make_method(args.method, **kwargs)
    for path in args.files:  # one file at a time: each line is printed as soon as it is decided
        try:
            (line,) = solve_files([path], method, allocator=args.allocator, replan=args.replan)
        except ValidationError:
            raise
        except ValueError as e:  # a method refusing the scenario, e.g. the oracle with M > 6
            raise ValidationError(path, f"--method {args.method}: {e}") from None
        if args.emit_case:
            from dualgraph.physics.scenario import load_scenario

            case = {
                "scenario": load_scenario(path).to_dict(),
                "decision": line["decision"],
                "rates": line["rates"],
            }
            print(to_json(case, path), flush=True)
        else:
            print(to_json(line, path), flush=True)


def add_solve_parser(subparsers: Any) -> argparse.ArgumentParser:
    """Add ``solve FILE... --method NAME``: one JSON line per scenario file (decision, rates, outcome)."""
    from dualgraph.app.argtypes import bounded_int, method_name

    p = subparsers.add_parser(
        "solve",
        help="decide scenario files with a baseline or the trained policy (once at t = 0; every epoch with "
        "--replan) and simulate; one JSON line per file",
        description="Decide each scenario file with --method (a baseline, or the trained policy with "
        "--checkpoint), allocate and simulate. Without --replan the method decides once at t = 0 and that "
        "decision is simulated; with --replan it re-decides the pending tasks at every decision epoch. "
        "--emit-case prints case files for `allocate` / `simulate` instead.",
    )
    p.add_argument("files", nargs="+", metavar="FILE", help="scenario JSON (§9), or a case file holding one")
    p.add_argument(
        "--method",
        type=method_name((*METHOD_NAMES, "policy")),
        default="greedy",
        metavar="NAME",
        help=f"the decision method: {', '.join((*METHOD_NAMES, 'policy'))} (default greedy)",
    )
    p.add_argument("--checkpoint", help="trained policy checkpoint (with --method policy)")
    p.add_argument(
        "--k",
        type=bounded_int(1, MAX_K),
        default=None,
        help=f"candidates of the policy (1..{MAX_K}): 1 = its greedy decision alone (default); K > 1 = "
        "greedy + K - 1 samples",
    )
    p.add_argument(
        "--selector",
        choices=("predictor", "simulator"),
        default=None,
        help="how the policy picks among K candidates: its predictor (the paper, default) or by simulating "
        "each",
    )
    p.add_argument(
        "--device", choices=("auto", "cpu", "cuda"), default=None, help="device of the policy (cpu)"
    )
    p.add_argument(
        "--plan",
        choices=("auto", "epoch", "rollout", "search", "search_local", "search_heft"),
        default=None,
        help="the policy's decision: 'epoch' = this epoch's (the paper); 'rollout' = the better (simulated) "
        "of it and the policy's own episode played forward and compiled into one decision; 'auto' "
        "(default) = rollout for the one decision at t = 0, epoch with --replan; 'search' = the learned "
        "search (moves ranked by the policy, simulated in batches, best improving one taken; never worse "
        "than the epoch decision); 'search_local' / 'search_heft' = its assignment improved by plain local "
        "search (also from HEFT's)",
    )
    p.add_argument(
        "--replan",
        action="store_true",
        help="decide at every decision epoch (re-deciding pending tasks after each completion) instead of "
        "once at t = 0; the outcome is the whole episode's",
    )
    p.add_argument(
        "--emit-case",
        action="store_true",
        help="print a case file {scenario, decision, rates} per scenario (the decision at t = 0) for "
        "`allocate` / `simulate`, instead of the result line",
    )
    p.add_argument("--allocator", choices=ALLOCATORS, default="kkt")
    p.add_argument(
        "--seed",
        type=bounded_int(0, MAX_SEED),
        default=None,
        help=f"seed of the random method and the policy's sampling (0..{MAX_SEED}, default 0)",
    )
    p.add_argument(
        "--jobs",
        type=bounded_int(1, max_jobs()),
        default=None,
        help=f"worker processes of the oracles (1..{max_jobs()}: at most 4 per CPU core and 64; default 1)",
    )
    p.set_defaults(func=_cmd_solve)
    return p
