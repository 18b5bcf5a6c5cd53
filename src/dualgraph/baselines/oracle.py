"""The exhaustive-assignment oracle: every assignment of the pending tasks under one decision rule, simulated
to the end (see :mod:`dualgraph.baselines`)."""

from __future__ import annotations

import itertools
import math
import time
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass

import numpy as np

from dualgraph.baselines.base import RATE_MODES, Method, _decision, _state
from dualgraph.baselines.rules import (
    DecisionRule,
    Pairs,
    Row,
    estimate_rates,
    pending_rates,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.objective import DEFAULT_WEIGHTS, best_index, rank_key, rank_order
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline, hold
from dualgraph.physics.timeline.batch import MASK_TASKS, BatchEvaluator, RuleRates, RuleTable

EVALUATORS = ("batch", "python")  # the compiled batch evaluator (default), the Python engine (reference)
_CHUNK = 1 << 15  # candidates per batch of the exhaustive enumeration
_AHEAD = 1 << 14  # local search: most candidates scored ahead for the refinements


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

    def transmitter(self, i: int, tasks: tuple[int, ...]) -> dict[tuple[int, int], float]:
        """The rates of UAV i's out-links when it senses the pending ``tasks``."""
        key = (i, tasks)
        r = self.cache.get(key)
        if r is None:
            job = self.job
            sub = list(job.fixed)
            for m in tasks:
                sub[m] = i
            dec = _decision(job.topo, job.rows, sub)
            full = pending_rates(job.scenario, dec, tasks, job.allocator)
            r = {lk: v for lk, v in full.items() if lk[0] == i}
            self.cache[key] = r
        return r

    def rates(self, assign: Sequence[int]) -> dict[tuple[int, int], float]:
        job = self.job
        out: dict[tuple[int, int], float] = {}
        for i in range(job.scenario.n_uavs):
            out.update(self.transmitter(i, tuple(m for m in job.pending if assign[m] == i)))
        return out


def _play_assign(job: _OracleJob, assign: Sequence[int], cache: _RateCache, est: dict | None = None):
    """The outcome of the assignment ``assign`` (all tasks) under the job's rule, held to the end."""
    rates = est if est is not None else cache.rates(assign)
    return hold(job.scenario, job.base, _decision(job.topo, job.rows, assign), rates=rates)


class _Scorer:
    """``(-objective, makespan)`` of full assignments of one search state under the job's rule, by the
    batch evaluator (:mod:`dualgraph.physics.timeline.batch`; rates per transmitter from
    :class:`~dualgraph.physics.allocation.incremental.TransmitterRates`, or the rate cache of
    :class:`_RateCache` for the other allocators) or, with ``evaluator="python"``, by the Python engine
    (:func:`_play_assign`, the reference). Both give the same numbers (tested). ``prefill``: compute every
    rate row of a small pending set at the first lookup (:class:`RuleRates`; for searches that reach most of
    them: the enumeration, the refinements of the local-search labels)."""

    def __init__(self, job: _OracleJob, evaluator: str = "batch", prefill: bool = False):
        if evaluator not in EVALUATORS:
            raise ValueError(f"evaluator: must be one of {EVALUATORS}, got {evaluator!r}")
        self.job, self.evaluator = job, evaluator
        self.w = (job.w_success, job.w_time)
        self.est = estimate_rates(job.scenario, job.topo) if job.rates == "estimate" else None
        if evaluator == "python":
            self.cache = _RateCache(job)
            return
        from dualgraph.physics.allocation.incremental import TransmitterRates

        sc = job.scenario
        self.batch = BatchEvaluator(sc, job.base)
        key = ("batch_rule_table", job.topo, job.rows)
        self.table = sc.memo(key, lambda _: RuleTable(job.topo, job.rows))
        if self.est is None:
            if job.allocator == "kkt":
                tr = sc.memo(("transmitter_rates", job.topo), lambda _: TransmitterRates(sc, job.topo))
                self.rr = RuleRates.of_table(tr, self.table, job.pending, prefill)
            else:
                cache = _RateCache(job)
                n = job.scenario.n_uavs

                def row(i: int, tasks: tuple[int, ...]) -> np.ndarray:
                    out = np.zeros(n)
                    for (_, j), v in cache.transmitter(i, tasks).items():
                        out[j] = v
                    return out

                self.rr = RuleRates(row, n, job.pending)

    def move_indices(self, base: tuple[int, ...], assigns: np.ndarray) -> np.ndarray:
        """Rate row ids ``[K, N]`` of assignments that are mostly single-task moves from ``base``: a move of
        task m from UAV i0 to i1 changes only the rows of i0 and i1."""
        rr, n = self.rr, self.job.scenario.n_uavs
        by: list[list[int]] = [[] for _ in range(n)]
        for m in self.job.pending:
            by[base[m]].append(m)
        sets = [tuple(t) for t in by]
        out = np.tile(np.asarray([rr.index(i, sets[i]) for i in range(n)], dtype=np.int64), (len(assigns), 1))
        diff = assigns != np.asarray(base, dtype=np.int64)[None, :]
        count = diff.sum(axis=1)
        where = diff.argmax(axis=1).tolist()
        removed: dict[int, int] = {}
        for k, (c, m) in enumerate(zip(count.tolist(), where, strict=True)):
            if c == 1:
                i0, i1 = base[m], int(assigns[k, m])
                r0 = removed.get(m)
                if r0 is None:
                    r0 = removed[m] = rr.index(i0, tuple(t for t in sets[i0] if t != m))
                out[k, i0] = r0
                out[k, i1] = rr.index(i1, tuple(sorted((*sets[i1], m))))
            elif c > 1:
                out[k] = rr.indices(assigns[k].tolist())
        return out

    def scores(self, assigns: np.ndarray, rate_idx: np.ndarray | None = None) -> tuple[np.ndarray, ...]:
        """``(-objective, makespan)`` per full assignment ``[K, M]``."""
        if self.evaluator == "python":
            negobj, span = np.empty(len(assigns)), np.empty(len(assigns))
            for k, a in enumerate(assigns.tolist()):
                out = _play_assign(self.job, a, self.cache, self.est)
                negobj[k], span[k] = rank_key(out, *self.w)
            return negobj, span
        rates = self.est if self.est is not None else self.rr
        res = self.batch.assignments(self.table, assigns, rates, self.w, rate_idx=rate_idx)
        return -res.objective, res.makespan

    def enumeration(self, start: int, stop: int) -> tuple[np.ndarray, np.ndarray]:
        """``(-objective, makespan)`` of the assignments ``k`` in ``[start, stop)`` in the oracle's order."""
        job = self.job
        n, p = job.scenario.n_uavs, len(job.pending)
        negobj, span = np.empty(stop - start), np.empty(stop - start)
        pend = np.asarray(job.pending, dtype=np.int64)
        for c0 in range(start, stop, _CHUNK):
            ks = np.arange(c0, min(c0 + _CHUNK, stop), dtype=np.int64)
            digits = (ks[:, None] // n ** np.arange(p - 1, -1, -1, dtype=np.int64)[None, :]) % n  # [K, P]
            assigns = np.repeat(np.asarray(job.fixed, dtype=np.int64)[None, :], len(ks), axis=0)
            assigns[:, pend] = digits
            sl = slice(c0 - start, c0 - start + len(ks))
            negobj[sl], span[sl] = self.scores(assigns)
        return negobj, span


def _oracle_chunk(job: _OracleJob, start: int, stop: int, evaluator: str = "batch") -> tuple[float, ...]:
    """Best ``(-objective, makespan, k)`` over assignments ``k`` in ``[start, stop)``."""
    negobj, span = _Scorer(job, evaluator, prefill=True).enumeration(start, stop)
    if stop <= start:
        return (math.inf, math.inf, -1)
    best = int(rank_order(-negobj, span)[0])  # the objective's ranking, ties to the lower k
    return (float(negobj[best]), float(span[best]), start + best)


class Oracle(Method):
    """Exhaustive assignment search under a fixed (A, X) rule (docs/design.md#baselines), for ``n_tasks <=
    max_tasks``.

    Args:
        rule: the topology / split rule (default: Greedy's, ``scored`` + ``mean``).
        max_tasks: largest ``n_tasks`` accepted (``ValueError`` above it).
        n_jobs: worker processes (``ProcessPoolExecutor``); the result does not depend on it.
        w_success, w_time: ``omega_1``, ``omega_2`` of the objective.
        rates: ``"allocate"`` (default: the rates of the env and of
            :func:`~dualgraph.physics.timeline.simulate`) or
            ``"estimate"``.
        allocator: the allocator method.
        evaluator: ``"batch"`` (default: the compiled batch evaluator) or ``"python"`` (the engine, one
            candidate at a time: the reference); the decision does not depend on it.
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
        evaluator: str = "batch",
    ):
        if rates not in RATE_MODES:
            raise ValueError(f"rates: must be one of {RATE_MODES}, got {rates!r}")
        if evaluator not in EVALUATORS:
            raise ValueError(f"evaluator: must be one of {EVALUATORS}, got {evaluator!r}")
        if n_jobs < 1:
            raise ValueError(f"n_jobs: must be >= 1, got {n_jobs}")
        self.rule = rule or DecisionRule()
        self.max_tasks, self.n_jobs = max_tasks, n_jobs
        self.w_success, self.w_time = w_success, w_time
        self.rates, self.allocator, self.evaluator = rates, allocator, evaluator

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        if scenario.n_tasks > self.max_tasks:
            raise ValueError(
                f"n_tasks: the oracle enumerates N^M assignments and accepts M <= {self.max_tasks} "
                f"(max_tasks), got {scenario.n_tasks}"
            )
        job = _job(scenario, timeline, self.rule, self.w_success, self.w_time, self.rates, self.allocator)
        total = scenario.n_uavs ** len(job.pending)
        if self.n_jobs == 1 or total < 2 * self.n_jobs:
            best = _oracle_chunk(job, 0, total, self.evaluator)
        else:
            n_chunks = self.n_jobs  # one rate cache per chunk: few large chunks
            bounds = [total * c // n_chunks for c in range(n_chunks + 1)]
            with ProcessPoolExecutor(max_workers=self.n_jobs) as ex:
                ev = itertools.repeat(self.evaluator)
                best = min(ex.map(_oracle_chunk, itertools.repeat(job), bounds[:-1], bounds[1:], ev))
        return _decision(job.topo, list(job.rows), job.assign(best[2]))


STRONG_RULE = DecisionRule("all", "aware")  # the reference oracle's rule: every candidate link, aware split


class SearchBudget:
    """An anytime search's budget: at most ``max_evals`` candidate evaluations (simulations) and / or
    ``max_ms`` milliseconds of wall time from construction (``None``: unlimited). Shared by
    :func:`local_assignment_values` and the learned search (:mod:`dualgraph.nn.search`) so the two are
    compared at equal budgets."""

    CHUNK = 128  # candidates per batch while a time limit is set (the clock is read between batches)

    def __init__(self, max_evals: int | None = None, max_ms: float | None = None):
        if max_evals is not None and (
            isinstance(max_evals, bool) or int(max_evals) != max_evals or max_evals < 1
        ):
            raise ValueError(f"max_evals: must be a positive int or None, got {max_evals!r}")
        if max_ms is not None and not (math.isfinite(max_ms) and max_ms > 0):
            raise ValueError(f"max_ms: must be a positive number of milliseconds or None, got {max_ms!r}")
        self.max_evals = None if max_evals is None else int(max_evals)
        self.max_ms = None if max_ms is None else float(max_ms)
        self.t0 = time.perf_counter()
        self.used = 0

    @property
    def unlimited(self) -> bool:
        return self.max_evals is None and self.max_ms is None

    def elapsed_ms(self) -> float:
        return (time.perf_counter() - self.t0) * 1e3

    def left(self) -> int | None:
        """Evaluations still allowed (``None``: no count limit); 0 once the time is up."""
        if self.max_ms is not None and self.elapsed_ms() >= self.max_ms:
            return 0
        return None if self.max_evals is None else max(self.max_evals - self.used, 0)

    @property
    def spent(self) -> bool:
        return self.left() == 0

    def take(self, k: int) -> int:
        """How many of ``k`` candidates to score in the next batch (all while unlimited; up to
        :attr:`CHUNK` at a time under a time limit); counts them as used."""
        left = self.left()
        k = k if left is None else min(k, left)
        if self.max_ms is not None:
            k = min(k, self.CHUNK)
        self.used += k
        return k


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
    topo, rows = scenario.memo(("rule_table", rule), rule.table)  # deterministic rules: one table each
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
    evaluator: str = "batch",
) -> tuple[list[int], np.ndarray]:
    """The oracle's assignment and, per task m and UAV i, the best objective over every assignment of the
    pending tasks with ``Y_m = i`` (``Q[m, i]``, NaN on started tasks), under ``rule``.

    The same enumeration and ordering as :class:`Oracle` (its argmax is the oracle's decision); the values
    label the imitation stage (:mod:`dualgraph.rl.imitation`). Shapes: ``Q`` ``[M, N]``. ``evaluator``:
    as :class:`Oracle`'s (same values).
    """
    job = _job(scenario, timeline, rule, w_success, w_time)
    pending = job.pending
    n, p = scenario.n_uavs, len(pending)
    negobj, span = _Scorer(job, evaluator, prefill=True).enumeration(0, n**p)
    obj = -negobj
    q = np.full((scenario.n_tasks, n), np.nan)
    table = obj.reshape((n,) * p)
    for a, m in enumerate(pending):
        q[m] = table.max(axis=tuple(b for b in range(p) if b != a)) if p > 1 else table
    return job.assign(int(rank_order(obj, span)[0])), q  # the oracle's ranking: objective, makespan, index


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
    evaluator: str = "batch",
    max_evals: int | None = None,
    max_ms: float | None = None,
    compiled: bool = True,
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
    ``Y_m = i``. About ``(starts x sweeps + refine x P (N - 1)) x P (N - 1)`` simulations instead of
    ``N^P``; each sweep's moves are scored in one batch (``evaluator``: as :class:`Oracle`'s, same values).

    Anytime (:class:`SearchBudget`): ``max_evals`` caps the simulations (the count returned, starts
    included) and ``max_ms`` the wall time from the call (HEFT's start included; under a time limit the
    sweeps are scored in batches of :attr:`SearchBudget.CHUNK` and the clock is read between them). When
    the budget runs out mid-sweep, the best move among those scored is taken if it improves and the search
    stops (no final sweep, no scoring ahead; ``Q`` rows may keep NaN entries). Without a budget (default)
    the search is the unbudgeted one above, number for number.

    ``compiled`` (default): without a budget, with the batch evaluator and ``allocate``'s rates, and a
    pending set whose every transmitter rate row fits a table of :data:`KERNEL_ROWS` rows, the same search
    runs as one compiled loop (:func:`dualgraph.baselines.local_kernel.local_search_kernel`; the same
    assignment, ``Q`` and count, tested); ``False``: always the Python search (the reference).
    """
    if max_sweeps < 1:
        raise ValueError(f"max_sweeps: must be >= 1, got {max_sweeps}")
    if refine < 0:
        raise ValueError(f"refine: must be >= 0, got {refine}")
    budget = SearchBudget(max_evals, max_ms)
    job = _job(scenario, timeline, rule, w_success, w_time)
    search = _LocalSearch(job, _Scorer(job, evaluator, prefill=refine > 0), budget)  # refinements: most masks
    firsts = _local_starts(job, scenario, timeline, rule, starts, heft_start)
    distinct = list(dict.fromkeys(firsts))
    if compiled and budget.unlimited:
        out = _kernel_search(job, search.scorer, distinct, max_sweeps, refine)
        if out is not None:
            return out
    if budget.unlimited and len(distinct) > 1 and len(job.pending) <= MASK_TASKS:  # descents in lockstep
        search.ahead([(cur, job.pending) for cur in distinct], max_sweeps)
    for cur in distinct:  # each distinct start once, in order
        search.descend(cur, max_sweeps, job.pending)
    if refine and len(job.pending) > 1:
        if budget.unlimited:
            search.score_ahead(refine)
        for m in job.pending:
            others = [k for k in job.pending if k != m]
            for i in range(scenario.n_uavs):
                if (m, i) in search.best_at and not budget.spent:  # always, without a budget
                    search.descend(search.best_with(m, i), refine, others)
    seen = search.seen
    q = _row_values(seen, job.pending, (scenario.n_tasks, scenario.n_uavs))
    if not seen:  # the time was up before the first simulation: the first start, unscored
        return list(firsts[0]), q, 0
    arg = list(seen)[best_index(seen.values())]  # dicts keep insertion order: the first evaluated wins ties
    return list(arg), q, len(seen)


KERNEL_ROWS = 512  # local search: the compiled loop up to this many transmitter rate rows (N 2^P)


def kernel_job(job: _OracleJob, scorer: _Scorer) -> tuple | None:
    """The arguments of the compiled searches (:mod:`dualgraph.baselines.local_kernel`) for one search state:
    ``(consts, state, rows, dense, rate_rows, pend, n, w0, w1)`` with every rate row of the dense
    ``(transmitter, mask)`` table computed first, or ``None`` where they do not apply (the Python evaluator,
    estimated rates or another allocator, more than :data:`KERNEL_ROWS` rate rows)."""
    n, p = job.scenario.n_uavs, len(job.pending)
    if scorer.evaluator != "batch" or scorer.est is not None or job.allocator != "kkt":
        return None
    if (n << p) > KERNEL_ROWS:
        return None
    table = scorer.rr.dense_table()
    if table is None:
        return None
    dense, matrix = table
    ev = scorer.batch
    consts = (*ev.consts.args(), ev.flight_model == "trapezoid")
    pend = np.asarray(job.pending, dtype=np.int64)
    return (consts, ev.state, scorer.table.arrays, dense, np.ascontiguousarray(matrix), pend, n, *scorer.w)


def _kernel_search(
    job: _OracleJob, scorer: _Scorer, starts: list[tuple[int, ...]], max_sweeps: int, refine: int
) -> tuple[list[int], np.ndarray, int] | None:
    """:func:`local_assignment_values`'s unbudgeted search by the compiled loop, or ``None`` where it does
    not apply (:func:`kernel_job`): every rate row computed first, then one kernel call."""
    from dualgraph.baselines.local_kernel import evaluation_bound, local_search_kernel

    kjob = kernel_job(job, scorer)
    if kjob is None:
        return None
    n, p = job.scenario.n_uavs, len(job.pending)
    cap = evaluation_bound(len(starts), p, n, max_sweeps, refine)
    start = np.asarray(starts, dtype=np.int64).reshape(len(starts), job.scenario.n_tasks)
    best, q, count = local_search_kernel(kjob, start, max_sweeps, refine, cap)
    return best.tolist(), q, int(count)


class _LocalSearch:
    """The state of :func:`local_assignment_values`: ``seen`` (the evaluated assignments in evaluation
    order, with their ``(-objective, makespan)``), ``scored`` (also those scored ahead) and the first best
    evaluated assignment per ``(m, i)``. Each sweep's moves are scored in one batch (``budget``: as many as
    it allows, :class:`SearchBudget`)."""

    def __init__(self, job: _OracleJob, scorer: _Scorer, budget: SearchBudget | None = None):
        self.job, self.scorer, self.n = job, scorer, job.scenario.n_uavs
        self.budget = budget or SearchBudget()
        self.seen: dict[tuple[int, ...], tuple[float, float]] = {}
        self.scored: dict[tuple[int, ...], tuple[float, float]] = {}
        self.best_at: dict[tuple[int, int], tuple[tuple[float, float], tuple[int, ...]]] = {}

    def score(self, cands: Sequence[tuple[int, ...]], base: tuple[int, ...] | None = None) -> None:
        """Score the ``cands`` not scored yet in one batch (``base``: they are moves from it)."""
        new = list(dict.fromkeys(a for a in cands if a not in self.scored))
        if not new:
            return
        scorer, arr, idx = self.scorer, np.asarray(new, dtype=np.int64), None
        big = len(self.job.pending) > MASK_TASKS  # beyond bit masks: rate rows of the moves one by one
        if base is not None and big and scorer.evaluator == "batch" and scorer.est is None:
            idx = scorer.move_indices(base, arr)
        negobj, span = scorer.scores(arr, idx)
        self.scored.update(zip(new, zip(negobj.tolist(), span.tolist(), strict=True), strict=True))

    def values(self, cands: Sequence[tuple[int, ...]], base: tuple[int, ...] | None = None) -> None:
        """Evaluate ``cands``: ``seen`` takes the new ones in the given order (the order one evaluation
        after the other would insert them), with their scores; under a budget, the first ones it allows,
        batch by batch."""
        budget = self.budget
        if budget.unlimited:
            self._values(cands, base)
            return
        new = list(dict.fromkeys(a for a in cands if a not in self.seen))
        while new and not budget.spent:
            k = budget.take(len(new))
            self._values(new[:k], base)
            new = new[k:]

    def _values(self, cands: Sequence[tuple[int, ...]], base: tuple[int, ...] | None) -> None:
        self.score(cands, base)
        seen, best_at, pending = self.seen, self.best_at, self.job.pending
        for a in cands:
            if a not in seen:
                v = seen[a] = self.scored[a]
                for m in pending:
                    b = best_at.get((m, a[m]))
                    if b is None or v < b[0]:
                        best_at[(m, a[m])] = (v, a)

    def moves(self, cur: tuple[int, ...], free: Sequence[int], stay: bool = False) -> list[tuple[int, ...]]:
        """The single-task moves of the ``free`` tasks from ``cur`` (``stay``: also ``cur`` itself)."""
        n = self.n
        return [cur[:m] + (i,) + cur[m + 1 :] for m in free for i in range(n) if stay or i != cur[m]]

    def descend(self, cur: tuple[int, ...], sweeps: int, free: Sequence[int]) -> None:
        """Best-improvement sweeps of single-task moves of the ``free`` tasks from ``cur``."""
        self.values([cur])
        best = self.seen.get(cur)
        if best is None:  # the budget is spent
            return
        for _ in range(sweeps):
            moves = self.moves(cur, free)
            self.values(moves, cur)
            move = None
            for a in moves:  # the first strictly better than the best so far: best improvement
                v = self.seen.get(a)  # None: not evaluated (the budget ran out)
                if v is not None and v < best:
                    best, move = v, a
            if move is None or self.budget.spent:
                return
            cur = move
        self.values(self.moves(cur, free, stay=True), cur)  # the sweep limit stopped it: every move around

    def best_with(self, m: int, i: int) -> tuple[int, ...]:
        """The first evaluated assignment with ``Y_m = i`` of the least ``(-objective, makespan)``."""
        return self.best_at[(m, i)][1]

    def score_ahead(self, sweeps: int = 1) -> None:
        """Score ahead the refinements of ``sweeps`` sweeps: every (m, i) from its start as it is now (most
        starts coincide), the other tasks free (:meth:`ahead`)."""
        pending, fronts = self.job.pending, []
        for m in pending:
            others = [k for k in pending if k != m]
            fronts.extend((self.best_with(m, i), others) for i in range(self.n))
        self.ahead(fronts, sweeps)

    def ahead(self, fronts: Sequence[tuple[tuple[int, ...], Sequence[int]]], sweeps: int) -> None:
        """Score ahead, one batch per level, what :meth:`descend` of ``sweeps`` sweeps will evaluate from
        each ``(start, free tasks)`` of ``fronts`` in lockstep: the starts, then level 0 their first sweep's
        moves, then, from the move each descent takes on those scores (the first strictly better one, as
        :meth:`descend`), the next sweep's (the last level: the final sweep around the descent's end). The
        descents then run in order as before and ``seen`` (what they evaluate, in order) is unchanged: a
        descent whose start has moved since scores its own moves; scoring ahead only moves work into fewer
        batches."""
        scored = self.scored
        self.score(list(dict.fromkeys(f[0] for f in fronts)))
        alive = [(cur, free, scored[cur]) for cur, free in fronts]
        for _ in range(sweeps + 1):
            if not alive:
                return
            cands: dict[tuple[int, ...], None] = {}
            for cur, free, _ in alive:
                cands.update(dict.fromkeys(self.moves(cur, free)))
            if len(cands) > _AHEAD:
                return
            self.score(list(cands))
            nxt = []
            for cur, free, best in alive:
                move = None
                for a in self.moves(cur, free):
                    v = scored[a]
                    if v < best:
                        best, move = v, a
                if move is not None:
                    nxt.append((move, free, best))
            alive = nxt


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
        rule: the (A, X) rule; max_sweeps: the local search's limit; w_success, w_time: the objective;
        evaluator: as :class:`Oracle`'s; max_evals, max_ms: an anytime budget per decision
        (:class:`SearchBudget`: simulations, wall milliseconds including HEFT's start; ``None``, the
        default: until no move improves or ``max_sweeps``, the unbudgeted search).
    """

    name = "local_search"

    def __init__(
        self,
        rule: DecisionRule | None = None,
        max_sweeps: int = 8,
        w_success: float = DEFAULT_WEIGHTS.success,
        w_time: float = DEFAULT_WEIGHTS.time,
        evaluator: str = "batch",
        max_evals: int | None = None,
        max_ms: float | None = None,
    ):
        if evaluator not in EVALUATORS:
            raise ValueError(f"evaluator: must be one of {EVALUATORS}, got {evaluator!r}")
        SearchBudget(max_evals, max_ms)  # checks the values
        self.rule = rule or STRONG_RULE
        self.max_sweeps, self.w_success, self.w_time = max_sweeps, w_success, w_time
        self.evaluator, self.max_evals, self.max_ms = evaluator, max_evals, max_ms

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        best, _, _ = local_assignment_values(
            scenario, timeline, self.rule, self.w_success, self.w_time, max_sweeps=self.max_sweeps, refine=0,
            evaluator=self.evaluator, max_evals=self.max_evals, max_ms=self.max_ms,
        )  # fmt: skip
        topo, rows = scenario.memo(("rule_table", self.rule), self.rule.table)  # = rule.build, memoised
        return _decision(topo, rows, best)
