"""Merge the finished jobs of benchmark experiments into their summary files (no Hydra, no training).

    python scripts/aggregate.py                       # every experiment under results/
    python scripts/aggregate.py completion rounds     # some of them
    python scripts/aggregate.py --results /tmp/results

Same as ``python scripts/benchmark.py aggregate=true experiment=NAME``; writes
``results/<experiment>/summary.csv`` (mean ± 95 % CI) and the other files of
:func:`dualgraph.experiments.merging.merge_experiment`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dualgraph.experiments.merging import merge_experiment


def main(argv: list[str] | None = None) -> None:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("experiments", nargs="*", help="experiment names (default: every one under --results)")
    p.add_argument("--results", default="results", help="results directory (default: results)")
    args = p.parse_args(argv)
    root = Path(args.results)
    names = args.experiments or sorted(d.name for d in root.iterdir() if d.is_dir() and d.name != "models")
    for name in names:
        written = merge_experiment(root / name)
        print(f"{name}: {', '.join(written) or 'no finished jobs'}")


if __name__ == "__main__":
    main()
