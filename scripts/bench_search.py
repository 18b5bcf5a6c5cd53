"""Search benchmark: candidate evaluations per second (Python engine vs the batch evaluator, same run), the
decision times of ``local_search`` and the oracle, labelled decisions per second, and a fingerprint of the
searches' decisions.

Commands:

- ``bench`` (default): on generated scenarios of each size (t = 0, seed 0, complexity 0.5)

  * ``cand/s``: the single-task moves of one local-search sweep around HEFT's assignment under the
    reference oracle's rule (every candidate link, ``aware`` split; the first ``--cap``), each scored to
    the end with its allocated rates by the Python engine (fork, apply, run, outcome; rates from the
    oracle's transmitter cache) and by :class:`dualgraph.physics.timeline.batch.BatchEvaluator` (rates
    from :class:`dualgraph.physics.allocation.incremental.TransmitterRates`); both start each repeat with
    an empty rate cache; the scenario's load-independent set-up is done once before, as in a search;
  * ``local_search s``: one ``LocalSearch.decide`` (HEFT start included) with the batch evaluator and,
    up to ``--python-max`` = N x M, with the Python engine (the same decision, asserted);
  * ``oracle``: one ``Oracle`` decision (the reference rule) at N = 5, M = 6, both evaluators;
  * ``labels/s``: labelled states per second of the imitation labels
    (:func:`dualgraph.rl.imitation.label_state`'s calls) on the states of label-played episodes at N = 5:
    exhaustive labels at M = 5, local labels (``exhaustive_upto`` 4, ``refine`` 1) at M = 6, both
    evaluators (identical labels, checked).

  CPU seconds of this process (the machine may be shared), medians of ``--repeats``.
- ``fingerprint``: SHA-256 over the outputs of ``Oracle``, ``assignment_values``,
  ``local_assignment_values`` and ``LocalSearch`` (assignments, Q tables as float hex, simulation counts) at
  t = 0 and at every reconfiguration epoch of an oracle-played episode on a fixed set of small scenarios.
  Equal digests mean identical searches.

Usage::

    python scripts/bench_search.py bench --sizes 5x6,10x20,20x50,50x100 --repeats 3
    python scripts/bench_search.py fingerprint --count 40
"""

from __future__ import annotations

import os

for _v in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "NUMBA_NUM_THREADS"):
    os.environ.setdefault(_v, "1")

import argparse  # noqa: E402
import hashlib  # noqa: E402
import statistics  # noqa: E402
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


def _timed(fn, repeats: int) -> tuple[float, float, object]:
    """Median wall and CPU seconds of ``fn()`` over ``repeats`` calls, and its last result."""
    walls, cpus, out = [], [], None
    for _ in range(repeats):
        w0, c0 = time.perf_counter(), time.process_time()
        out = fn()
        walls.append(time.perf_counter() - w0)
        cpus.append(time.process_time() - c0)
    return statistics.median(walls), statistics.median(cpus), out


def sweep(sc, cap: int):
    """The job, HEFT's assignment (reference rule) and the first ``cap`` single-task moves from it."""
    from dualgraph.baselines.heft import HEFT
    from dualgraph.baselines.oracle import _job

    job = _job(sc, None, STRONG_RULE, 1.0, 0.05)
    cur = tuple(HEFT(topology="all", splits=("aware",)).decide(sc).assign)
    n = sc.n_uavs
    moves = [cur[:m] + (i,) + cur[m + 1 :] for m in job.pending for i in range(n) if i != cur[m]]
    return job, cur, np.asarray(moves[:cap], dtype=np.int64)


def bench_candidates(sc, repeats: int, cap: int) -> tuple[float, float]:
    """Candidate evaluations per second (CPU time), Python engine and batch evaluator, same candidates."""
    from dualgraph.baselines.oracle import _Scorer

    job, _, moves = sweep(sc, cap)

    def python():
        return _Scorer(job, "python").scores(moves)

    def batch():
        scorer = _Scorer(job, "batch")  # a fresh rate cache; the scenario's tables stay memoised
        return scorer.scores(moves)

    batch()  # per-scenario set-up (rule table, load-independent allocation, kernel constants) once
    _, c_py, ref = _timed(python, max(1, repeats // 2))
    _, c_b, got = _timed(batch, repeats)
    assert all(np.array_equal(a, b) for a, b in zip(ref, got, strict=True)), "batch != python"  # type: ignore[arg-type]
    return len(moves) / c_py, len(moves) / c_b


def label_states(n_tasks: int, episodes: int, labels: tuple[str, int, int]):
    """The states of label-played episodes (N = 5; the oracle's or the local search's argmax), as
    ``(scenario, timeline copy, start)``."""
    from dualgraph.env import UAVTaskAllocationEnv
    from dualgraph.rl.imitation import label_state

    env = UAVTaskAllocationEnv(n_uavs=5, n_tasks=n_tasks)
    w = (env.omega1, env.omega2)
    out = []
    for seed in range(episodes):
        env.reset(seed=seed)
        done, best = False, None
        while not done:
            out.append((env.scenario, env.timeline.fork(), best))
            best, _ = label_state(env.scenario, env.timeline, w, labels, start=best)
            _, _, term, trunc, _ = env.step(env.decision_to_action(STRONG_RULE.build(env.scenario, best)))
            done = term or trunc
    return out, w


def label_all(states, w, labels, evaluator: str):
    """:func:`dualgraph.rl.imitation.label_state`'s labels of every state with the given evaluator."""
    kind, upto, refine = labels
    out = []
    for sc, tl, start in states:
        if kind == "exhaustive" or len(tl.unstarted) <= upto:
            out.append(assignment_values(sc, tl, STRONG_RULE, *w, evaluator=evaluator))
        else:
            starts = () if start is None else (start,)
            best, q, _ = local_assignment_values(
                sc, tl, STRONG_RULE, *w, starts=starts, refine=refine, evaluator=evaluator
            )
            out.append((best, q))
    return out


def bench(args) -> None:
    print(
        f"# bench_search: median of {args.repeats} (CPU seconds of this process; the machine may be shared)"
    )
    print(f"{'N x M':>8} {'cands':>6} {'python cand/s':>14} {'batch cand/s':>13} {'ratio':>7}"
          f" {'local_search s (py)':>20} {'local_search s':>15}")  # fmt: skip
    for size in args.sizes.split(","):
        n, m = (int(v) for v in size.lower().split("x"))
        sc = generate_scenario(np.random.default_rng(0), n, m, 0.5)
        py, fast = bench_candidates(sc, args.repeats, args.cap)
        if args.candidates_only:
            print(
                f"{size:>8} {min(args.cap, m * (n - 1)):>6} {py:>14.0f} {fast:>13.0f} {fast / py:>6.1f}x",
                flush=True,
            )
            continue
        k = min(args.cap, m * (n - 1))

        def ls(ev: str, sc=sc):
            return LocalSearch(evaluator=ev).decide(sc)

        _, c_ls, d_b = _timed(lambda: ls("batch"), args.repeats)
        py_ls = "-"
        if n * m <= args.python_max:
            _, c_pls, d_p = _timed(lambda: ls("python"), 1)
            assert d_p == d_b, "local_search: python and batch decisions differ"
            py_ls = f"{c_pls:.3f}"
        print(
            f"{size:>8} {k:>6} {py:>14.0f} {fast:>13.0f} {fast / py:>6.1f}x {py_ls:>20} {c_ls:>15.3f}",
            flush=True,
        )
    if args.candidates_only:
        return
    sc = generate_scenario(np.random.default_rng(0), 5, 6, 0.5)
    _, c_op, d_p = _timed(lambda: Oracle(STRONG_RULE, evaluator="python").decide(sc), 1)
    _, c_ob, d_b = _timed(lambda: Oracle(STRONG_RULE).decide(sc), args.repeats)
    assert d_p == d_b, "oracle: python and batch decisions differ"
    print(f"oracle (reference rule) 5 x 6: python {c_op:.3f} s, batch {c_ob:.4f} s ({c_op / c_ob:.0f}x)")
    for name, m, labels in (("exhaustive", 5, ("exhaustive", 0, 0)), ("local", 6, ("local", 4, 1))):
        states, w = label_states(m, args.episodes, labels)
        _, c_p, ref = _timed(lambda: label_all(states, w, labels, "python"), 1)  # noqa: B023
        _, c_b, got = _timed(lambda: label_all(states, w, labels, "batch"), args.repeats)  # noqa: B023
        same = all(a[0] == b[0] and np.array_equal(a[1], b[1], equal_nan=True) for a, b in zip(ref, got))  # type: ignore[arg-type]
        print(f"labels {name:10s} 5 x {m}: {len(states)} states, python {len(states) / c_p:.0f}/s, "
              f"batch {len(states) / c_b:.0f}/s ({c_p / c_b:.0f}x), identical: {same}")  # fmt: skip


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    sub = p.add_subparsers(dest="cmd")
    b = sub.add_parser("bench", help="evaluations per second, decision times, labels per second")
    b.add_argument("--sizes", default="5x6,10x20,20x50,50x100")
    b.add_argument("--repeats", type=int, default=3)
    b.add_argument("--cap", type=int, default=300, help="candidates per size (the first moves of a sweep)")
    b.add_argument("--python-max", type=int, default=200, help="largest N*M for the Python local search")
    b.add_argument("--episodes", type=int, default=2, help="label-played episodes per label kind")
    b.add_argument("--candidates-only", action="store_true", help="only the candidate evaluations")
    f = sub.add_parser("fingerprint", help="SHA-256 of the searches' outputs")
    f.add_argument("--count", type=int, default=12)
    args = p.parse_args(argv)
    if args.cmd is None:
        args = p.parse_args(["bench", *(argv or sys.argv[1:])])
    if args.cmd == "bench":
        bench(args)
        return 0
    if args.cmd == "fingerprint":
        t0 = time.perf_counter()
        for name, d in fingerprint(args.count).items():
            print(f"{name:18s} {d}")
        print(f"({time.perf_counter() - t0:.1f} s)", file=sys.stderr)
        return 0
    return 0


if __name__ == "__main__":
    sys.exit(main())
