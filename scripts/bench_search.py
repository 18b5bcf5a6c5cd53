"""Search benchmark: candidate evaluations per second (Python engine vs the batch evaluator, same run), the
decision times of ``local_search`` and the oracle, labelled decisions per second, and a fingerprint of the
searches' decisions.

Commands:

- ``bench`` (default): on generated scenarios of each size (t = 0, seed 0, complexity 0.5)

  * ``cand/s``: the single-task moves of one local-search sweep around HEFT's assignment under the
    reference oracle's rule (every candidate link, ``aware`` split), each scored to the end with its
    allocated rates, by the Python engine (fork, apply, run, outcome; rates from the transmitter cache) and
    by :class:`dualgraph.physics.timeline.batch.BatchEvaluator` (rates from
    :class:`dualgraph.physics.allocation.incremental.TransmitterRates`, cache cleared per repeat);
  * ``local_search s``: one ``LocalSearch.decide`` (HEFT start included), batch path; with ``--python``
    also the Python path (minutes at 20 x 50);
  * ``oracle s``: one ``Oracle`` decision (the reference rule) at N = 5, M = 6;
  * ``labels/s``: labelled states per second of :func:`dualgraph.rl.imitation.label_state` on the states
    of oracle-played episodes at N = 5 (exhaustive labels at M = 5, local labels at M = 6).

  Medians of ``--repeats``.
- ``fingerprint``: SHA-256 over the outputs of ``Oracle``, ``assignment_values``,
  ``local_assignment_values`` and ``LocalSearch`` (assignments, Q tables as float hex, simulation counts) at
  t = 0 and at every reconfiguration epoch of an oracle-played episode on a fixed set of small scenarios.
  Equal digests mean identical searches.

Usage::

    python scripts/bench_search.py bench --sizes 5x6,10x20,20x50,50x100 --repeats 3
    python scripts/bench_search.py fingerprint --count 12
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402

import numpy as np  # noqa: E402

from dualgraph import generate_scenario  # noqa: E402
from dualgraph.baselines.oracle import (  # noqa: E402
    STRONG_RULE,
    LocalSearch,
    Oracle,
    assignment_values,
    local_assignment_values,
)
from dualgraph.physics.allocation import allocate  # noqa: E402
from dualgraph.physics.decision import pending_loads  # noqa: E402
from dualgraph.physics.timeline import Timeline  # noqa: E402


def _hex(a) -> str:
    return ",".join("nan" if np.isnan(v) else float(v).hex() for v in np.asarray(a, dtype=float).ravel())


def fingerprint_states(count: int, seed: int = 7):
    """``(scenario, timeline)`` at t = 0 and at every epoch of an oracle-played episode with
    reconfiguration; N cycles through 2..5, M through 1..5, complexity drawn from a seeded generator."""
    rng = np.random.default_rng(seed)
    oracle = Oracle(STRONG_RULE)
    for k in range(count):
        n, m = 2 + k % 4, 1 + k % 5
        c = float(rng.choice([0.0, 0.3, 0.6, 0.9]))
        sc = generate_scenario(np.random.default_rng([seed, k]), n, m, c)
        tl = Timeline(sc, "trapezoid" if k % 3 == 2 else "constant")
        while True:
            yield sc, (None if tl.now == 0.0 and tl.epoch == 0 else tl)
            dec = oracle.decide(sc, tl)
            tl.apply(dec.assign, dec.split, allocate(sc, pending_loads(dec, tl.unstarted)).rates)
            if tl.run(stop_at_epoch=True):
                break


def fingerprint(count: int) -> dict[str, str]:
    hs = {k: hashlib.sha256() for k in ("oracle", "assignment_values", "local_values", "local_search")}
    for sc, tl in fingerprint_states(count):
        hs["oracle"].update(str(Oracle().decide(sc, tl).assign).encode())
        best, q = assignment_values(sc, tl)
        hs["assignment_values"].update(f"{best}|{_hex(q)}".encode())
        arg, ql, sims = local_assignment_values(sc, tl)
        hs["local_values"].update(f"{arg}|{_hex(ql)}|{sims}".encode())
        hs["local_search"].update(str(LocalSearch().decide(sc, tl).assign).encode())
    out = {k: h.hexdigest() for k, h in hs.items()}
    total = hashlib.sha256("".join(out.values()).encode())
    out["all"] = total.hexdigest()
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd")
    f = sub.add_parser("fingerprint", help="SHA-256 of the searches' outputs")
    f.add_argument("--count", type=int, default=12)
    args = p.parse_args(argv)
    if args.cmd == "fingerprint":
        t0 = time.perf_counter()
        for name, d in fingerprint(args.count).items():
            print(f"{name:18s} {d}")
        print(f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
