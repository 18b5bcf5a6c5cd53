"""The exhaustive-assignment oracle: every assignment of the pending tasks under one decision rule, simulated
to the end (see :mod:`dualgraph.baselines`)."""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from dualgraph.baselines.base import RATE_MODES, _decision, _state
from dualgraph.baselines.method import Method
from dualgraph.baselines.rules import (
    DecisionRule,
    Pairs,
    Row,
    estimate_rates,
    pending_rates,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.objective import DEFAULT_WEIGHTS, best_index, objective, rank_key
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline, hold


# ---------------------------------------------------------------------------------------------- oracle
@dataclass(frozen=True)
class _OracleJob:
    scenario: Scenario
    base: Timeline
    pending: tuple[int, ...]
    fixed: tuple[int, ...]
    topo: Pairs
    rows: tuple[tuple[Row, ...], ...]
    w_success: float
    w_time: float
    rates: str
    allocator: str

    def assign(self, k: int) -> list[int]:
        """The k-th assignment in lexicographic order (first pending task most significant)."""
        n = self.scenario.n_uavs
        out = list(self.fixed)
        for m in reversed(self.pending):
            k, out[m] = divmod(k, n)
        return out


class _RateCache:
    """``allocate`` rates per transmitter, keyed by the pending tasks it senses.

    The allocation decomposes by transmitter: with a fixed topology the optimal bandwidths do not depend on
    the loads, and the residual distribution of UAV i depends only on its own out-link loads, which under a
    :class:`DecisionRule` are a function of the set of tasks i senses. So ``N 2^P`` allocator calls replace
    ``N^P``; the rates are the same numbers as one ``allocate`` call on the whole decision (tested).
    """

    def __init__(self, job: _OracleJob):
        self.job = job
        self.cache: dict[tuple[int, tuple[int, ...]], dict[tuple[int, int], float]] = {}

    def rates(self, assign: Sequence[int]) -> dict[tuple[int, int], float]:
        job = self.job
        out: dict[tuple[int, int], float] = {}
        for i in range(job.scenario.n_uavs):
            key = (i, tuple(m for m in job.pending if assign[m] == i))
            r = self.cache.get(key)
            if r is None:
                sub = list(job.fixed)
                for m in key[1]:
                    sub[m] = i
                dec = _decision(job.topo, job.rows, sub)
                full = pending_rates(job.scenario, dec, key[1], job.allocator)
                r = {lk: v for lk, v in full.items() if lk[0] == i}
                self.cache[key] = r
            out.update(r)
        return out


def _play(job: _OracleJob, k: int, cache: _RateCache, est: dict | None = None):
    """The outcome of the k-th assignment under the job's rule, simulated to the end from its state."""
    return _play_assign(job, job.assign(k), cache, est)


def _play_assign(job: _OracleJob, assign: Sequence[int], cache: _RateCache, est: dict | None = None):
    """The outcome of the assignment ``assign`` (all tasks) under the job's rule, held to the end."""
    rates = est if est is not None else cache.rates(assign)
    return hold(job.scenario, job.base, _decision(job.topo, job.rows, assign), rates=rates)


def _oracle_chunk(job: _OracleJob, start: int, stop: int) -> tuple[float, float, int]:
    """The least ``(*rank_key, k)`` over assignments ``k`` in ``[start, stop)`` (the objective's ranking
    :func:`~dualgraph.physics.objective.rank_key`, ties to the lower ``k``)."""
    est = estimate_rates(job.scenario, job.topo) if job.rates == "estimate" else None
    cache = _RateCache(job)
    best = (math.inf, math.inf, -1)
    for k in range(start, stop):
        key = (*rank_key(_play(job, k, cache, est), job.w_success, job.w_time), k)
        if key < best:
            best = key
    return best


class Oracle(Method):
    """Exhaustive assignment search under a fixed (A, X) rule (DESIGN.md §7), for ``n_tasks <= max_tasks``.

    Args:
        rule: the topology / split rule (default: Greedy's, ``scored`` + ``mean``).
        max_tasks: largest ``n_tasks`` accepted (``ValueError`` above it).
        n_jobs: worker processes (``ProcessPoolExecutor``); the result does not depend on it.
        w_success, w_time: ``omega_1``, ``omega_2`` of the objective.
        rates: ``"allocate"`` (default: the rates of the env and of
            :func:`~dualgraph.physics.timeline.simulate`) or
            ``"estimate"``.
        allocator: the allocator method.
    """

    name = "oracle"

    def __init__(
        self,
        rule: DecisionRule | None = None,
        max_tasks: int = 6,
        n_jobs: int = 1,
        w_success: float = DEFAULT_WEIGHTS.success,
        w_time: float = DEFAULT_WEIGHTS.time,
        rates: str = "allocate",
        allocator: str = "kkt",
    ):
        if rates not in RATE_MODES:
            raise ValueError(f"rates: must be one of {RATE_MODES}, got {rates!r}")
        if n_jobs < 1:
            raise ValueError(f"n_jobs: must be >= 1, got {n_jobs}")
        self.rule = rule or DecisionRule()
        self.max_tasks, self.n_jobs = max_tasks, n_jobs
        self.w_success, self.w_time = w_success, w_time
        self.rates, self.allocator = rates, allocator

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        if scenario.n_tasks > self.max_tasks:
            raise ValueError(
                f"n_tasks: the oracle enumerates N^M assignments and accepts M <= {self.max_tasks} "
                f"(max_tasks), got {scenario.n_tasks}"
            )
        job = _job(scenario, timeline, self.rule, self.w_success, self.w_time, self.rates, self.allocator)
        total = scenario.n_uavs ** len(job.pending)
        if self.n_jobs == 1 or total < 2 * self.n_jobs:
            best = _oracle_chunk(job, 0, total)
        else:
            n_chunks = self.n_jobs  # one rate cache per chunk: few large chunks
            bounds = [total * c // n_chunks for c in range(n_chunks + 1)]
            with ProcessPoolExecutor(max_workers=self.n_jobs) as ex:
                best = min(ex.map(_oracle_chunk, itertools.repeat(job), bounds[:-1], bounds[1:]))
        return _decision(job.topo, list(job.rows), job.assign(best[2]))


STRONG_RULE = DecisionRule("all", "aware")  # the reference oracle's rule: every candidate link, aware split


def _job(
    scenario: Scenario,
    timeline: Timeline | None,
    rule: DecisionRule,
    w_success: float,
    w_time: float,
    rates: str = "allocate",
    allocator: str = "kkt",
) -> _OracleJob:
    """The search state of one decision: the timeline, pending / fixed tasks and ``rule``'s table."""
    base, pending, fixed = _state(scenario, timeline)
    topo, rows = rule.table(scenario)
    return _OracleJob(
        scenario, base, tuple(pending), tuple(fixed), topo, tuple(map(tuple, rows)),
        w_success, w_time, rates, allocator,
    )  # fmt: skip


def assignment_values(
    scenario: Scenario,
    timeline: Timeline | None = None,
    rule: DecisionRule = STRONG_RULE,
    w_success: float = DEFAULT_WEIGHTS.success,
    w_time: float = DEFAULT_WEIGHTS.time,
) -> tuple[list[int], np.ndarray]:
    """The oracle's assignment and, per task m and UAV i, the best objective over every assignment of the
    pending tasks with ``Y_m = i`` (``Q[m, i]``, NaN on started tasks), under ``rule``.

    The same enumeration and ordering as :class:`Oracle` (its argmax is the oracle's decision); the values
    label the imitation stage (:mod:`dualgraph.rl.imitation`). Shapes: ``Q`` ``[M, N]``.
    """
    job = _job(scenario, timeline, rule, w_success, w_time)
    pending = job.pending
    n, p = scenario.n_uavs, len(pending)
    cache = _RateCache(job)
    obj = np.empty(n**p)
    keys = []
    for k in range(n**p):
        out = _play(job, k, cache)
        obj[k] = objective(out, w_success, w_time)
        keys.append(rank_key(out, w_success, w_time))
    q = np.full((scenario.n_tasks, n), np.nan)
    table = obj.reshape((n,) * p)
    for a, m in enumerate(pending):
        q[m] = table.max(axis=tuple(b for b in range(p) if b != a)) if p > 1 else table
    return job.assign(best_index(keys)), q  # the oracle's ranking: objective, makespan, index


def local_assignment_values(
    scenario: Scenario,
    timeline: Timeline | None = None,
    rule: DecisionRule = STRONG_RULE,
    w_success: float = DEFAULT_WEIGHTS.success,
    w_time: float = DEFAULT_WEIGHTS.time,
    starts: Sequence[Sequence[int]] = (),
    max_sweeps: int = 8,
    refine: int = 1,
    heft_start: bool = True,
) -> tuple[list[int], np.ndarray, int]:
    """A cheap stand-in for :func:`assignment_values`: best-improvement local search over single-task moves
    (change one pending task's UAV) from each start, under ``rule``.

    Starts: ``starts`` (full assignments; started tasks keep their UAV) and (``heft_start``) HEFT's
    assignment under the same rule (every candidate link, ``aware`` split for the strong rule). ``Q[m, i]``
    is the best objective over every assignment *evaluated* with ``Y_m = i``: a max over a subset of the
    exhaustive one, so it never exceeds :func:`assignment_values`'s ``Q`` (tested), and the final sweep
    around the local optimum evaluates every single move, so each pending row is filled. Returns
    ``(assignment, Q, simulations)``; the assignment is the best evaluated one by the oracle's ranking
    (:func:`~dualgraph.physics.objective.rank_key`: objective, then makespan, then first evaluated).
    ``refine`` > 0 then improves every row value: for each (m, i), up to ``refine`` sweeps of the same local
    search over the other tasks with ``Y_m = i`` pinned, from the best evaluated assignment with
    ``Y_m = i``. About
    ``(starts x sweeps + refine x P (N - 1)) x P (N - 1)`` simulations instead of ``N^P``.
    """
    if max_sweeps < 1:
        raise ValueError(f"max_sweeps: must be >= 1, got {max_sweeps}")
    if refine < 0:
        raise ValueError(f"refine: must be >= 0, got {refine}")
    job = _job(scenario, timeline, rule, w_success, w_time)
    n = scenario.n_uavs
    cache = _RateCache(job)
    seen: dict[tuple[int, ...], tuple[float, float]] = {}

    def value(a: tuple[int, ...]) -> tuple[float, float]:
        v = seen.get(a)
        if v is None:
            v = seen[a] = rank_key(_play_assign(job, a, cache), w_success, w_time)
        return v

    firsts = _local_starts(job, scenario, timeline, rule, starts, heft_start)

    def descend(cur: tuple[int, ...], sweeps: int, free: Sequence[int]) -> None:
        best = value(cur)
        for _ in range(sweeps):
            move = None
            for m in free:
                for i in range(n):
                    if i != cur[m]:
                        a = cur[:m] + (i,) + cur[m + 1 :]
                        v = value(a)
                        if v < best:
                            best, move = v, a
            if move is None:
                return
            cur = move
        for m in free:  # the sweep limit stopped it: evaluate every single move around the last point
            for i in range(n):
                value(cur[:m] + (i,) + cur[m + 1 :])

    def best_with(m: int, i: int) -> tuple[int, ...]:
        with_i = [a for a in seen if a[m] == i]
        return with_i[best_index(seen[a] for a in with_i)]

    for cur in dict.fromkeys(firsts):  # each distinct start once, in order
        descend(cur, max_sweeps, job.pending)
    if refine and len(job.pending) > 1:
        for m in job.pending:
            others = [k for k in job.pending if k != m]
            for i in range(n):
                descend(best_with(m, i), refine, others)
    q = _row_values(seen, job.pending, (scenario.n_tasks, n))
    arg = list(seen)[best_index(seen.values())]  # dicts keep insertion order: the first evaluated wins ties
    return list(arg), q, len(seen)


def _row_values(
    seen: dict[tuple[int, ...], tuple[float, float]], pending: Sequence[int], shape: tuple[int, int]
) -> np.ndarray:
    """``Q[m, i]``: the best objective over the evaluated assignments (``seen``: assignment -> (-objective,
    makespan)) with ``Y_m = i``, for the pending tasks m; NaN elsewhere."""
    q = np.full(shape, np.nan)
    for a, (negobj, _) in seen.items():
        for m in pending:
            if not q[m, a[m]] >= -negobj:  # NaN or lower
                q[m, a[m]] = -negobj
    return q


def _local_starts(
    job: _OracleJob,
    scenario: Scenario,
    timeline: Timeline | None,
    rule: DecisionRule,
    starts: Sequence[Sequence[int]],
    heft_start: bool,
) -> list[tuple[int, ...]]:
    """The starts of :func:`local_assignment_values` as full assignments (started tasks keep their UAV):
    ``starts``, then HEFT's under ``rule`` if ``heft_start``; a start of the wrong length or with a UAV index
    out of range is a named error."""
    from dualgraph.baselines.heft import HEFT

    if not starts and not heft_start:
        raise ValueError("starts: give at least one start when heft_start is False")
    heft = (
        [HEFT(topology=rule.topology, splits=(rule.split,)).decide(scenario, timeline).assign]
        if heft_start
        else []
    )
    n = scenario.n_uavs
    firsts = []
    for st in (*starts, *heft):
        if len(st) != scenario.n_tasks:
            raise ValueError(
                f"starts: each start assigns all {scenario.n_tasks} tasks, got {len(st)} entries"
            )
        a = list(job.fixed)
        for m in job.pending:
            a[m] = int(st[m])
        if not all(0 <= i < n for i in a):
            raise ValueError(f"starts: UAV indices must be in [0, {n}), got {list(st)}")
        firsts.append(tuple(a))
    return firsts


class LocalSearch(Method):
    """HEFT's assignment improved by local search (beyond the paper; a stronger baseline than HEFT).

    :func:`local_assignment_values` under ``rule`` (default the reference oracle's: every candidate link and
    the ``aware`` split) from HEFT's assignment under the same rule: best-improvement single-task moves, each
    scored by simulating the decision to the end from the current state, until none improves or
    ``max_sweeps``. About ``sweeps x P (N - 1)`` simulations per decision (tens of ms at N = 5, M = 6).

    Args:
        rule: the (A, X) rule; max_sweeps: the local search's limit; w_success, w_time: the objective.
    """

    name = "local_search"

    def __init__(
        self,
        rule: DecisionRule | None = None,
        max_sweeps: int = 8,
        w_success: float = DEFAULT_WEIGHTS.success,
        w_time: float = DEFAULT_WEIGHTS.time,
    ):
        self.rule = rule or STRONG_RULE
        self.max_sweeps, self.w_success, self.w_time = max_sweeps, w_success, w_time

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        best, _, _ = local_assignment_values(
            scenario, timeline, self.rule, self.w_success, self.w_time, max_sweeps=self.max_sweeps, refine=0
        )
        return self.rule.build(scenario, best)
