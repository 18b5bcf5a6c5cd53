"""Scale benchmark of the list-scheduling baselines (Greedy, HEFT) and the fingerprint of their decisions.

Two commands:

- ``bench`` (default): the seconds one ``decide`` takes at t = 0 on generated scenarios of the given sizes
  (median of ``--repeats``), with the ratio against the reference evaluator
  (:class:`dualgraph.baselines.base.ReferencePartial`, the plain re-simulation of every candidate) measured
  in the same run (``--no-reference`` skips it; it takes minutes at N = 50, M = 100).
- ``fingerprint``: a SHA-256 over the decisions of the baselines on a fixed set of scenarios (N in
  {3, 5, 7, 10}, M in 1..20, C in 0.05..0.95), both at t = 0 and at every reconfiguration epoch of an episode
  (the env's decision process: allocate on the pending loads, run to the next epoch, decide again). Equal
  digests before and after a change mean bit-identical decisions.

Usage::

    python scripts/bench_scale.py bench --sizes 50x100 --repeats 3
    python scripts/bench_scale.py bench --sizes 100x200 --repeats 1 --no-reference
    python scripts/bench_scale.py fingerprint --count 50
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import logging  # noqa: E402
import statistics  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from dualgraph import generate_scenario  # noqa: E402
from dualgraph.baselines import make_method  # noqa: E402
from dualgraph.physics.allocation import allocate  # noqa: E402
from dualgraph.physics.decision import Decision, pending_loads  # noqa: E402
from dualgraph.physics.timeline import Timeline  # noqa: E402

FINGERPRINT_METHODS = ("greedy", "heft", "heft_all", "nearest", "resource", "greedy_estimate")


def build(name: str, **kwargs):
    """A baseline by name; ``greedy_estimate`` is Greedy with ``rates="estimate"``."""
    if name == "greedy_estimate":
        m = make_method("greedy", rates="estimate", **kwargs)
        m.name = name
        return m
    return make_method(name, **kwargs)


def decision_text(dec: Decision) -> str:
    """An exact text form of a decision (floats as hex)."""
    split = ";".join(",".join(f"{j}:{float(x).hex()}" for j, x in row) for row in dec.split)
    return f"{list(dec.assign)}|{list(dec.topology)}|{split}"


def episode_decisions(method, sc) -> list[Decision]:
    """The method's decisions at t = 0 and at every epoch of an episode with reconfiguration."""
    tl = Timeline(sc)
    out = []
    while True:
        dec = method.decide(sc, None if not out else tl)
        out.append(dec)
        pend = set(tl.unstarted)
        assign = tuple(a if m in pend else tl.assign[m] for m, a in enumerate(dec.assign))
        loads = pending_loads(Decision(assign, dec.topology, dec.split), pend)
        tl.apply(dec.assign, dec.split, allocate(sc, loads).rates)
        if tl.run(stop_at_epoch=True):
            return out


def fingerprint_scenarios(count: int, seed: int = 2024) -> list:
    """``count`` scenarios: N cycles through 3, 5, 7, 10; M and C are drawn from a seeded generator."""
    rng = np.random.default_rng(seed)
    out = []
    for k in range(count):
        n = (3, 5, 7, 10)[k % 4]
        m = int(rng.integers(1, 21))
        c = float(rng.choice(np.round(np.arange(0.05, 0.951, 0.1), 2)))
        out.append(generate_scenario(np.random.default_rng([seed, k]), n, m, c))
    return out


def fingerprint(count: int, methods=FINGERPRINT_METHODS) -> dict[str, str]:
    """SHA-256 per method (and ``all``) over its decisions on :func:`fingerprint_scenarios`."""
    scs = fingerprint_scenarios(count)
    digests = {}
    total = hashlib.sha256()
    for name in methods:
        h = hashlib.sha256()
        for sc in scs:
            h.update(decision_text(build(name).decide(sc)).encode())
            for dec in episode_decisions(build(name), sc):
                h.update(decision_text(dec).encode())
        digests[name] = h.hexdigest()
        total.update(digests[name].encode())
    digests["all"] = total.hexdigest()
    return digests


def time_decide(name: str, sc, repeats: int, **kwargs) -> float:
    """Median seconds of ``build(name).decide(sc)``."""
    ts = []
    for _ in range(repeats):
        method = build(name, **kwargs)
        t0 = time.perf_counter()
        method.decide(sc)
        ts.append(time.perf_counter() - t0)
    return statistics.median(ts)


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd")
    b = sub.add_parser("bench", help="time decide() on large scenarios")
    b.add_argument("--sizes", default="50x100", help="comma-separated NxM, e.g. 50x100,100x200")
    b.add_argument("--methods", default="greedy,heft")
    b.add_argument("--repeats", type=int, default=3)
    b.add_argument("--complexity", type=float, default=0.5)
    b.add_argument("--no-reference", action="store_true", help="skip the reference evaluator")
    b.add_argument("--progress", action="store_true", help="log the baselines' progress (INFO) to stderr")
    f = sub.add_parser("fingerprint", help="SHA-256 of the baselines' decisions")
    f.add_argument("--count", type=int, default=50)
    f.add_argument("--methods", default=",".join(FINGERPRINT_METHODS))
    args = p.parse_args(argv)
    if args.cmd == "fingerprint":
        t0 = time.perf_counter()
        for name, d in fingerprint(args.count, tuple(args.methods.split(","))).items():
            print(f"{name:16s} {d}")
        print(f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        return 0
    if args.cmd is None:
        args = p.parse_args(["bench", *(argv or sys.argv[1:])])
    if args.progress:
        logging.basicConfig(level=logging.INFO, format="%(asctime)s %(name)s: %(message)s", stream=sys.stderr)
    print(f"{'method':8s} {'N x M':>8s} {'new s':>8s} {'reference s':>12s} {'speed-up':>9s}")
    for size in args.sizes.split(","):
        n, m = (int(v) for v in size.lower().split("x"))
        sc = generate_scenario(np.random.default_rng(0), n, m, args.complexity)
        for name in args.methods.split(","):
            new = time_decide(name, sc, args.repeats)
            if args.no_reference:
                print(f"{name:8s} {size:>8s} {new:8.2f} {'-':>12s} {'-':>9s}", flush=True)
                continue
            ref = time_decide(name, sc, 1, evaluator="reference")
            print(f"{name:8s} {size:>8s} {new:8.2f} {ref:12.2f} {ref / new:8.1f}x", flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
