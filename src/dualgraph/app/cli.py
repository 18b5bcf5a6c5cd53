"""Command line: ``python -m dualgraph {scenario,allocate,simulate,solve,nl2graph} ...`` (also the
``dualgraph`` script).

Output is strict JSON on stdout. Bad input (arguments, files, fields, results that overflow a float) exits
with code 2 and one line on stderr naming the field or file and the reason.

Names are the same in every subcommand: ``--allocator`` is the power / bandwidth allocator (kkt, exact,
sca) and ``--method`` the decision method (a baseline, or ``policy`` in ``solve``). A removed spelling
(``--decide``; ``--method kkt`` for the allocator) is an error that gives the new one.
"""

from __future__ import annotations

import argparse
import logging
import math
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

import numpy as np

from dualgraph.app.argtypes import Renamed, method_name
from dualgraph.app.errors import CLIError
from dualgraph.app.output import BROKEN_PIPE_EXIT, silence_stdout, to_json, write_text
from dualgraph.physics.decision import Decision
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.jsonio import read_json
from dualgraph.physics.scenario import CASE_KEYS, Scenario
from dualgraph.physics.validation import require_mapping

MAX_GENERATED = 1000  # largest --uavs / --tasks of the scenario command


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2 (argparse prints usage too by default)
        raise CLIError(f"{self.prog}: {message}")


def _check_common(args: argparse.Namespace) -> None:
    """Pure argument checks shared by the subcommands (e.g. a ``--timeout`` must be finite and > 0)."""
    timeout = getattr(args, "timeout", None)
    if timeout is not None and not (math.isfinite(timeout) and timeout > 0):
        raise ValidationError("--timeout", f"must be a finite number of seconds > 0, got {timeout!r}")


def _prefixed(prefix: str, fn: Callable[[], Any]) -> Any:
    try:
        return fn()
    except ValidationError as e:
        raise ValidationError(f"{prefix}.{e.field}" if e.field else prefix, e.reason) from None


def _case_hint(path: str) -> str:
    return (
        f"pass --method NAME (a method such as greedy or heft) to decide it first, or make a case file with "
        f"`dualgraph solve {path} --emit-case > case.json`"
    )


def load_case(
    path: str, decide: str | None = None
) -> tuple[Scenario, Decision, dict[tuple[int, int], float] | None]:
    """Read a case file ``{"scenario": ..., "decision": ..., "rates": [...]}`` (rates optional; no other key).

    With ``decide`` (a method name), the file may instead be a bare scenario (or a case without a decision):
    the method decides it once at t = 0, as ``solve`` does.
    """
    raw = read_json(path)
    try:
        return _case(raw, path, decide)
    except ValidationError as e:
        if e.field.startswith(path):
            raise
        raise ValidationError(f"{path}: {e.field}", e.reason) from None


def _case(raw: Any, path: str, decide: str | None) -> tuple[Scenario, Decision, dict | None]:
    from dualgraph.physics.timeline.simulate import check_rates, parse_rates

    bare = isinstance(raw, dict) and "uavs" in raw and "scenario" not in raw
    if decide is not None and bare:
        raw = {"scenario": raw}
    if bare and decide is None:
        raise ValidationError(
            path, f"is a bare scenario, not a case file (it has no decision): {_case_hint(path)}"
        )
    require_mapping(raw, "", ("scenario",), optional=CASE_KEYS[1:])
    if "decision" not in raw and decide is None:
        raise ValidationError("decision", f"is required; {_case_hint(path)}")
    sc = _prefixed("scenario", lambda: Scenario.from_dict(raw["scenario"]))
    if decide is not None:
        if raw.get("decision") is not None or raw.get("rates") is not None:
            raise ValidationError("--method", f"{path} already holds a decision or rates: drop --method")
        return sc, _decide(sc, decide, path), None
    dec = _prefixed("decision", lambda: Decision.from_dict(raw["decision"], sc))
    rates = None
    if raw.get("rates") is not None:
        rates = parse_rates(raw["rates"], sc.n_uavs)
        check_rates(sc, dec, rates)
    return sc, dec, rates


def _decide(sc: Scenario, name: str, path: str) -> Decision:
    """The decision of method ``name`` at t = 0 (reset with seed 0, as ``solve`` does)."""
    from dualgraph.baselines import make_method

    meth = make_method(name)
    meth.reset(0)
    try:
        return meth.decide(sc)
    except ValidationError:
        raise
    except ValueError as e:  # e.g. the oracle refuses M > 6
        raise ValidationError(path, f"--method {name}: {e}") from None


def _cmd_scenario(args: argparse.Namespace) -> dict:
    from dualgraph.physics.generator import generate_scenario

    for flag, value in (("--uavs", args.uavs), ("--tasks", args.tasks)):
        if not 1 <= value <= MAX_GENERATED:
            raise ValidationError(flag, f"must be in 1..{MAX_GENERATED}, got {value}")
    if args.seed < 0:
        raise ValidationError("--seed", f"must be >= 0, got {args.seed}")
    if not 0.0 <= args.complexity <= 1.0:
        raise ValidationError("--complexity", f"must be in [0, 1], got {args.complexity}")
    sc = generate_scenario(np.random.default_rng(args.seed), args.uavs, args.tasks, args.complexity)
    return sc.to_dict()


def _cmd_allocate(args: argparse.Namespace) -> dict:
    from dualgraph.physics.allocation import allocate

    sc, dec, _ = load_case(args.case, args.method)
    out = allocate(sc, dec, method=args.allocator).to_dict()
    return {"decision": dec.to_dict(), **out} if args.method else out


def _cmd_simulate(args: argparse.Namespace) -> dict:
    from dualgraph.physics.allocation import allocate
    from dualgraph.physics.timeline.simulate import rates_to_list, simulate

    sc, dec, rates = load_case(args.case, args.method)
    out: dict[str, Any] = {"decision": dec.to_dict()} if args.method else {}
    if rates is None:
        alloc = allocate(sc, dec, method=args.allocator)
        rates = alloc.rates
        out["allocation"] = alloc.to_dict()
    outcome = simulate(sc, dec, rates=rates, flight_model=args.flight_model)
    out["rates"] = rates_to_list(rates)
    out["outcome"] = outcome.to_dict()
    return out


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(
        prog="dualgraph",
        description="Multi-UAV task allocation: generate a scenario, allocate and simulate a case, decide "
        "scenario files (solve), turn mission text into a task graph (nl2graph). Output is strict JSON on "
        "stdout; bad input exits with code 2 and one line on stderr naming the field or file and the reason.",
    )
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("scenario", help="generate a scenario and print its JSON")
    s.add_argument("--uavs", type=int, default=5)
    s.add_argument("--tasks", type=int, default=6)
    s.add_argument("--complexity", type=float, default=0.5)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("-o", "--output", help="write the JSON to this file instead of stdout")
    s.set_defaults(func=_cmd_scenario)
    from dualgraph.app.nl2graph import add_nl2graph_parser
    from dualgraph.app.solve import add_solve_parser
    from dualgraph.baselines import METHOD_NAMES
    from dualgraph.physics.allocation import ALLOCATORS

    method_help = (
        f"a decision method ({', '.join(METHOD_NAMES)}) deciding a bare scenario file once at t = 0 first; "
        "without it the file must be a case (make one with `solve SCENARIO --emit-case`)"
    )
    a = sub.add_parser(
        "allocate", help="allocate power and bandwidth for a case file (or --method NAME a scenario)"
    )
    a.add_argument("case", help="case JSON {scenario, decision, rates?}, or a scenario with --method")
    a.add_argument("--allocator", choices=ALLOCATORS, default="kkt", help="the allocator (default kkt)")
    a.add_argument("--method", type=method_name(METHOD_NAMES), metavar="NAME", help=method_help)
    a.add_argument("--decide", action=Renamed, new="--method NAME")
    a.set_defaults(func=_cmd_allocate)
    m = sub.add_parser("simulate", help="simulate a case file (allocates first if it has no rates)")
    m.add_argument("case", help="case JSON {scenario, decision, rates?}, or a scenario with --method")
    m.add_argument("--allocator", choices=ALLOCATORS, default="kkt", help="the allocator (default kkt)")
    m.add_argument("--flight-model", choices=("constant", "trapezoid"), default="constant")
    m.add_argument("--method", type=method_name(METHOD_NAMES), metavar="NAME", help=method_help)
    m.add_argument("--decide", action=Renamed, new="--method NAME")
    m.set_defaults(func=_cmd_simulate)

    add_solve_parser(sub)
    add_nl2graph_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    """Run one command; returns the exit code: 0, 2 for a user error (one line on stderr), or
    :data:`~dualgraph.app.output.BROKEN_PIPE_EXIT` when stdout's reader has gone (quietly)."""
    from dualgraph.baselines import show_progress

    progress = show_progress()  # long decisions (> 2 s) print their progress on stderr
    try:
        with np.errstate(all="ignore"):  # overflow shows up as a non-finite result, reported by to_json
            args = build_parser().parse_args(argv)
            _check_common(args)
            result = args.func(args)
            if result is not None:
                text = to_json(result, getattr(args, "case", ""), indent=1)
                if getattr(args, "output", None):
                    write_text(args.output, text + "\n")
                else:
                    print(text, flush=True)
    except (CLIError, ValidationError) as e:
        print(f"error: {_one_line(str(e))}", file=sys.stderr)
        return 2
    except BrokenPipeError:
        silence_stdout()
        return BROKEN_PIPE_EXIT
    finally:
        logging.getLogger("dualgraph.baselines").removeHandler(progress)
    return 0


def _one_line(text: str, limit: int = 400) -> str:
    """An error message as one line of at most ``limit`` characters."""
    text = " ".join(part.strip() for part in text.splitlines() if part.strip())
    return text if len(text) <= limit else text[: limit - 3] + "..."


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
