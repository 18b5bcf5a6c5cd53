"""Check the paper's claims (a)-(d) and the beyond-the-paper figures against the merged results.

    python scripts/claims.py                       # reads results/, prints Markdown
    python scripts/claims.py --out results/claims.md

The analysis is :mod:`dualgraph.experiments.claims`.
"""

from __future__ import annotations

import argparse
from pathlib import Path

from dualgraph.experiments.claims import report

ROOT = Path(__file__).resolve().parents[1]


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--results", type=Path, default=ROOT / "results")
    ap.add_argument("--last", type=int, default=10, help="joint-RL updates averaged for the final reward")
    ap.add_argument("--out", type=Path, default=None, help="also write the Markdown here")
    args = ap.parse_args(argv)
    text = report(args.results, args.last)
    print(text)
    if args.out:
        args.out.write_text(text)
    return text


if __name__ == "__main__":
    main()
