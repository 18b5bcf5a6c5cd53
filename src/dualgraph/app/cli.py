"""Command line: ``python -m dualgraph {scenario,allocate,simulate} ...`` (also the ``dualgraph`` script).

Output is JSON on stdout. Bad input exits with code 2 and one line on stderr naming the field.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Callable, Sequence
from typing import Any, NoReturn

import numpy as np

from dualgraph.app.errors import CLIError
from dualgraph.physics.decision import Decision
from dualgraph.physics.errors import ValidationError, require_mapping
from dualgraph.physics.scenario import Scenario


class _Parser(argparse.ArgumentParser):
    def error(self, message: str) -> NoReturn:  # one line, exit 2 (argparse prints usage too by default)
        raise CLIError(f"{self.prog}: {message}")


def _load_json(path: str) -> Any:
    try:
        with open(path, encoding="utf-8") as fh:
            return json.load(fh)
    except FileNotFoundError:
        raise CLIError(f"{path}: no such file") from None
    except json.JSONDecodeError as e:
        raise CLIError(f"{path}: invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None


def _prefixed(prefix: str, fn: Callable[[], Any]) -> Any:
    try:
        return fn()
    except ValidationError as e:
        raise ValidationError(f"{prefix}.{e.field}" if e.field else prefix, e.reason) from None


def load_case(path: str) -> tuple[Scenario, Decision, dict[tuple[int, int], float] | None]:
    """Read a case file ``{"scenario": ..., "decision": ..., "rates": [...]}`` (rates optional)."""
    from dualgraph.physics.timeline.simulate import check_rates, parse_rates

    raw = _load_json(path)
    require_mapping(raw, "", ("scenario", "decision"))
    sc = _prefixed("scenario", lambda: Scenario.from_dict(raw["scenario"]))
    dec = _prefixed("decision", lambda: Decision.from_dict(raw["decision"], sc))
    rates = None
    if raw.get("rates") is not None:
        rates = parse_rates(raw["rates"], sc.n_uavs)
        check_rates(sc, dec, rates)
    return sc, dec, rates


def _cmd_scenario(args: argparse.Namespace) -> dict:
    from dualgraph.physics.generator import generate_scenario

    if args.uavs < 1:
        raise ValidationError("--uavs", f"must be >= 1, got {args.uavs}")
    if args.tasks < 1:
        raise ValidationError("--tasks", f"must be >= 1, got {args.tasks}")
    if not 0.0 <= args.complexity <= 1.0:
        raise ValidationError("--complexity", f"must be in [0, 1], got {args.complexity}")
    sc = generate_scenario(np.random.default_rng(args.seed), args.uavs, args.tasks, args.complexity)
    return sc.to_dict()


def _cmd_allocate(args: argparse.Namespace) -> dict:
    from dualgraph.physics.allocation import allocate

    sc, dec, _ = load_case(args.case)
    return allocate(sc, dec, method=args.method).to_dict()


def _cmd_simulate(args: argparse.Namespace) -> dict:
    from dualgraph.physics.allocation import allocate
    from dualgraph.physics.timeline.simulate import rates_to_list, simulate

    sc, dec, rates = load_case(args.case)
    out: dict[str, Any] = {}
    if rates is None:
        alloc = allocate(sc, dec, method=args.allocator)
        rates = alloc.rates
        out["allocation"] = alloc.to_dict()
    outcome = simulate(sc, dec, rates=rates, flight_model=args.flight_model)
    out["rates"] = rates_to_list(rates)
    out["outcome"] = outcome.to_dict()
    return out


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="dualgraph", description=__doc__)
    sub = p.add_subparsers(dest="command", required=True, parser_class=_Parser)
    s = sub.add_parser("scenario", help="generate a scenario and print its JSON")
    s.add_argument("--uavs", type=int, default=5)
    s.add_argument("--tasks", type=int, default=6)
    s.add_argument("--complexity", type=float, default=0.5)
    s.add_argument("--seed", type=int, default=0)
    s.add_argument("-o", "--output", help="write the JSON to this file instead of stdout")
    s.set_defaults(func=_cmd_scenario)
    a = sub.add_parser("allocate", help="allocate power and bandwidth for a case file")
    a.add_argument("case")
    a.add_argument("--method", choices=("kkt", "exact", "sca"), default="kkt")
    a.set_defaults(func=_cmd_allocate)
    m = sub.add_parser("simulate", help="simulate a case file (allocates first if it has no rates)")
    m.add_argument("case")
    m.add_argument("--allocator", choices=("kkt", "exact", "sca"), default="kkt")
    m.add_argument("--flight-model", choices=("constant", "trapezoid"), default="constant")
    m.set_defaults(func=_cmd_simulate)
    from dualgraph.app.nl2graph import add_nl2graph_parser
    from dualgraph.app.solve import add_solve_parser

    add_solve_parser(sub)
    add_nl2graph_parser(sub)
    return p


def main(argv: Sequence[str] | None = None) -> int:
    try:
        args = build_parser().parse_args(argv)
        result = args.func(args)
    except (CLIError, ValidationError) as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    if result is not None:
        text = json.dumps(result, indent=1)
        if getattr(args, "output", None):
            with open(args.output, "w", encoding="utf-8") as fh:
                fh.write(text + "\n")
        else:
            print(text)
    return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
