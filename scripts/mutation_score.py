"""Mutation score of the physical model per module, from the results of ``mutmut run`` (``make mutation``).

Reads mutmut's per-file result files under ``mutants/`` and prints, per module of ``src/dualgraph/physics``,
the mutants killed (a selected test failed, or the mutant timed out), survived, not covered by any selected
test, not run yet, and the score ``killed / (killed + survived + no tests)`` over the mutants that were run.
Mutants argued equivalent (listed in ``scripts/mutation_equivalent.txt``, one mutmut name per line with the
argument after a ``#``) are left out of the score and counted apart.

Usage: ``python scripts/mutation_score.py [--survivors] [--module PREFIX ...] [--earlier DIR ...]``;
``--pending`` prints the names of the mutants not run yet and the survivors instead (``mutmut run $(...
--pending)`` re-runs them). ``--earlier DIR``: a copy of ``mutants/src`` kept from an earlier run (``cp -r
mutants/src DIR`` before a named re-run, which forgets the other mutants' results): a mutant the current
results have not run takes its result there if its function is unchanged (mutmut's hash of the function;
tests may have been added since, which can only turn a survivor into a kill).
"""

from __future__ import annotations

import argparse
import json
import time
from collections import Counter
from collections.abc import Sequence
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MUTANTS = ROOT / "mutants" / "src"
EQUIVALENT = Path(__file__).with_name("mutation_equivalent.txt")
# mutmut's exit codes (mutmut.stats.status_by_exit_code)
STATUS: dict[int | None, str] = {1: "killed", 3: "killed", 0: "survived", 5: "no tests", 33: "no tests"}
STATUS |= {34: "skipped", None: "not run"}
STATUS |= {c: "timeout" for c in (36, 24, -24, 152, 255)} | {-11: "segfault", -9: "segfault"}


def equivalent_names() -> set[str]:
    """Mutant names argued equivalent (``scripts/mutation_equivalent.txt``)."""
    if not EQUIVALENT.exists():
        return set()
    lines = (line.split("#", 1)[0].strip() for line in EQUIVALENT.read_text().splitlines())
    return {line for line in lines if line}


def results(earlier: Sequence[Path] = ()) -> dict[str, dict[str, int | None]]:
    """``{module: {mutant name: exit code}}`` for every mutated file of the physical model; mutants not
    run take their result from the ``earlier`` copies (newest first) where their function is unchanged
    (mutmut's hash of the function's source is the same)."""
    out = {}
    for meta in sorted(MUTANTS.glob("dualgraph/physics/**/*.py.meta")):
        rel = meta.relative_to(MUTANTS)
        module = ".".join(rel.with_suffix("").with_suffix("").parts)
        now = _read(meta)
        codes, hashes = now["exit_code_by_key"], now.get("hash_by_function_name", {})
        for old in earlier:
            if not (old / rel).exists():
                continue
            before = _read(old / rel)
            old_codes, old_hashes = before["exit_code_by_key"], before.get("hash_by_function_name", {})
            for name, code in codes.items():
                func = name.rsplit(".", 1)[1].rsplit("__mutmut_", 1)[0]
                same = func in hashes and hashes[func] == old_hashes.get(func)
                if code is None and same and old_codes.get(name) is not None:
                    codes[name] = old_codes[name]
        if codes:
            out[module] = codes
    return out


def _read(meta: Path) -> dict:
    """A result file, re-read while a running ``mutmut run`` is rewriting it."""
    for _ in range(50):
        try:
            return json.loads(meta.read_text())
        except json.JSONDecodeError:
            time.sleep(0.1)
    return json.loads(meta.read_text())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--survivors", action="store_true", help="list the surviving mutants")
    ap.add_argument("--module", nargs="*", default=(), help="only modules starting with these prefixes")
    ap.add_argument(
        "--pending",
        action="store_true",
        help="only print the names of the mutants not run yet and the survivors (for `mutmut run NAMES`)",
    )
    ap.add_argument(
        "--earlier", nargs="*", type=Path, default=(),
        help="copies of mutants/src from earlier runs (newest first) for the mutants not run now",
    )  # fmt: skip
    args = ap.parse_args()
    if not MUTANTS.exists():
        raise SystemExit("no mutmut results: run `make mutation` (or `mutmut run`) first")
    equivalent = equivalent_names()
    if args.pending:
        for module, codes in results(args.earlier).items():
            if not args.module or module.startswith(tuple(args.module)):
                print("\n".join(n for n, code in codes.items() if code in (None, 0) and n not in equivalent))
        return
    total: Counter[str] = Counter()
    survivors = []
    head = ("killed", "surv.", "no test", "equiv.", "not run", "score")
    print(f"{'module':44s} " + " ".join(f"{h:>7s}" for h in head))
    for module, codes in results(args.earlier).items():
        if args.module and not module.startswith(tuple(args.module)):
            continue
        c: Counter[str] = Counter()
        for name, code in codes.items():
            status = STATUS.get(code, "suspicious")
            if name in equivalent and status == "survived":
                status = "equivalent"
            c["killed" if status in ("killed", "timeout", "segfault") else status] += 1
            if status == "survived":
                survivors.append(name)
        total += c
        print(_row(module, c))
    print(_row("total", total))
    if args.survivors:
        print("\nsurvivors:")
        print("\n".join(sorted(survivors)))


def _row(name: str, c: Counter[str]) -> str:
    run = c["killed"] + c["survived"] + c["no tests"]
    score = f"{100.0 * c['killed'] / run:6.1f}%" if run else "     -"
    counts = (c["killed"], c["survived"], c["no tests"], c["equivalent"], c["not run"] + c["skipped"])
    return f"{name:44s} " + " ".join(f"{v:7d}" for v in counts) + f" {score:>7s}"


if __name__ == "__main__":
    main()
