"""Draw every figure of the paper's Sec. IV-A from ``results/`` into ``figures/`` (PNG and PDF).

    python scripts/plot.py                                  # merge each experiment, then draw
    python scripts/plot.py --results results --figures figures --no-merge

Never trains or evaluates: it reads the jobs written by ``scripts/benchmark.py`` (merging them first, as
``scripts/aggregate.py`` does) and skips figures whose results are missing.
"""

from __future__ import annotations

import argparse
import os
import sys

import matplotlib

matplotlib.use("Agg")

from dualgraph.experiments.plotting import plot_all  # noqa: E402


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--results", default="results", help="results directory (default: results)")
    p.add_argument("--figures", default="figures", help="output directory (default: figures)")
    p.add_argument("--no-merge", action="store_true", help="use the existing summary files as they are")
    args = p.parse_args(argv)
    if os.path.exists(args.figures) and not os.path.isdir(args.figures):
        print(f"error: --figures: {args.figures}: not a directory", file=sys.stderr)
        return 2
    try:
        paths = plot_all(args.results, args.figures, merge=not args.no_merge)
    except OSError as exc:  # an unwritable --figures or --results folder: one line
        print(f"error: {exc.filename}: {exc.strerror}", file=sys.stderr)
        return 2
    for path in paths:
        print(path)
    if not paths:
        print(f"no results under {args.results}: run scripts/benchmark.py first")
    return 0


if __name__ == "__main__":
    sys.exit(main())
