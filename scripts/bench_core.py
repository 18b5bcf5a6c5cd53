"""Benchmark of the physical core: timeline episodes and allocator decisions (one core).

Prints medians of repeats, and ratios against references measured in the same run:
- the simulator against the plain heapq event loop of ``dualgraph.physics.timeline.reference``;
- ``kkt`` against ``sca`` (and ``exact``) per allocation.

Usage::

    python scripts/bench_core.py           # the README's tables: about 4 min on a free core (13 min busy)
    python scripts/bench_core.py --quick   # ~30 s: 3 repeats instead of 7, growth rows (5, 6), (20, 50) only

The growth row N = 50, M = 100 takes most of the default run (``sca``: 40-120 s per call, 2 calls);
progress (section, row, elapsed seconds) goes to stderr, the tables to stdout.
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from dualgraph import generate_scenario, simulate  # noqa: E402
from dualgraph.physics.allocation import allocate  # noqa: E402
from dualgraph.physics.decision import mean_split_decision  # noqa: E402
from dualgraph.physics.timeline.reference import simulate_reference  # noqa: E402


def cases(n_uavs: int, n_tasks: int, count: int, seed: int = 0):
    """``count`` scenarios with a random assignment, all candidate links, mean split, and kkt rates."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        sc = generate_scenario(rng, n_uavs, n_tasks, float(rng.uniform(0.05, 0.95)))
        dec = mean_split_decision(sc, rng.integers(0, n_uavs, n_tasks))
        out.append((sc, dec, allocate(sc, dec).rates))
    return out


def per_call_us(fn, items, repeats: int, min_time: float = 0.2) -> float:
    """Median over ``repeats`` of the mean µs per call of ``fn(*item)`` over ``items``."""
    loops = 1
    while True:
        t0 = time.perf_counter()
        for _ in range(loops):
            for it in items:
                fn(*it)
        if time.perf_counter() - t0 >= min_time or loops >= 1 << 16:
            break
        loops *= 2
    ts = []
    for _ in range(repeats):
        t0 = time.perf_counter()
        for _ in range(loops):
            for it in items:
                fn(*it)
        ts.append((time.perf_counter() - t0) / (loops * len(items)) * 1e6)
    return statistics.median(ts)


_T0 = time.perf_counter()


def progress(msg: str) -> None:
    """One progress line on stderr with the seconds since the start."""
    print(f"[bench_core {time.perf_counter() - _T0:6.1f} s] {msg}", file=sys.stderr, flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument(
        "--quick",
        action="store_true",
        help="3 repeats instead of 7 and growth rows (5, 6), (20, 50) only (default run: about 4 min)",
    )
    args = ap.parse_args()
    reps = 3 if args.quick else 7
    sys.stdout.reconfigure(line_buffering=True)  # tables appear as they are measured, also in a pipe
    progress("quick run (about 30 s)" if args.quick else "full run (about 4 min; --quick for a short one)")

    print("== Timeline, N = 5, M = 6 (50 scenarios, mean split over all candidate links; µs per episode)")
    cs = cases(5, 6, 50)
    t_engine = per_call_us(lambda s, d, r: simulate(s, d, rates=r, validate=False), cs, reps)
    t_checked = per_call_us(lambda s, d, r: simulate(s, d, rates=r), cs, reps)
    t_ref = per_call_us(simulate_reference, cs, reps)
    print(f"{'simulator':<40}{'µs/episode':>12}{'vs heapq loop':>16}")
    print(f"{'simulate(..., validate=False)':<40}{t_engine:>12.1f}{t_ref / t_engine:>15.2f}x")
    print(f"{'simulate(...) with validation':<40}{t_checked:>12.1f}{t_ref / t_checked:>15.2f}x")
    print(f"{'plain heapq event loop (reference)':<40}{t_ref:>12.1f}{1.0:>15.2f}x")

    progress("timeline done; allocation kkt / exact / sca")
    print("\n== Allocation per decision, N = 5, M = 6 (µs per call)")
    small = cs[:10]
    t_kkt = per_call_us(lambda s, d, r: allocate(s, d, "kkt"), small, reps)
    t_exact = per_call_us(lambda s, d, r: allocate(s, d, "exact"), small[:5], 3, min_time=0.5)
    t_sca = per_call_us(lambda s, d, r: allocate(s, d, "sca"), small[:5], 3, min_time=0.5)
    print(f"{'method':<10}{'µs/decision':>14}{'sca / method':>14}")
    for name, t in (("kkt", t_kkt), ("exact", t_exact), ("sca", t_sca)):
        print(f"{name:<10}{t:>14.1f}{t_sca / t:>13.1f}x")

    print("\n== Growth (µs per episode / per decision)")
    sizes = [(5, 6), (10, 20), (20, 50), (50, 100)] if not args.quick else [(5, 6), (20, 50)]
    print(f"{'N':>4}{'M':>5}{'simulate':>12}{'heapq ref':>12}{'kkt':>12}{'exact':>12}{'sca':>14}")
    for n, m in sizes:
        slow = " (sca alone 1.5-4 min at this size)" if n * m >= 5000 else ""
        progress(f"growth row N = {n}, M = {m}{slow}")
        cs = cases(n, m, 5, seed=n * 1000 + m)
        ts = per_call_us(lambda s, d, r: simulate(s, d, rates=r, validate=False), cs, reps)
        tr = per_call_us(simulate_reference, cs, reps)
        tk = per_call_us(lambda s, d, r: allocate(s, d, "kkt"), cs, reps)
        te = per_call_us(lambda s, d, r: allocate(s, d, "exact"), cs[:2], 1, min_time=0.0)
        tsca = per_call_us(lambda s, d, r: allocate(s, d, "sca"), cs[:2], 1, min_time=0.0)
        print(f"{n:>4}{m:>5}{ts:>12.1f}{tr:>12.1f}{tk:>12.1f}{te:>12.0f}{tsca:>14.0f}")
    progress("done")


if __name__ == "__main__":
    main()
