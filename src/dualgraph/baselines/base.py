"""The partial-decision helpers shared by the list-scheduling baselines (see :mod:`dualgraph.baselines`).
The interface of all decision methods, :class:`~dualgraph.baselines.method.Method`, lives in
:mod:`dualgraph.baselines.method` (re-exported here for older imports)."""

from __future__ import annotations

import logging
import math
import time
from collections.abc import Sequence
from typing import Any

import numpy as np

from dualgraph.baselines.method import Method  # noqa: F401  (re-export: older imports)
from dualgraph.baselines.rules import (
    Pairs,
    Row,
    estimate_rates,
    fork_timeline,
    hold_back,
    pending_rates,
)
from dualgraph.physics.allocation.arrays import _SMALL_LINKS
from dualgraph.physics.allocation.incremental import TransmitterRates
from dualgraph.physics.decision import Decision
from dualgraph.physics.scenario import Scenario, TaskCol
from dualgraph.physics.timeline import Timeline

METHOD_NAMES = (
    "greedy", "nearest", "resource", "random", "heft", "heft_all", "local_search", "oracle", "oracle_greedy",
)  # fmt: skip
RATE_MODES = ("estimate", "allocate")


# ---------------------------------------------------------------------------------------------- helpers
EVALUATORS = ("batch", "incremental", "reference")
log = logging.getLogger("dualgraph.baselines")


class ReferencePartial:
    """The plain evaluator: every candidate is one full simulation of the partial decision from the timeline
    state (the definition the incremental :class:`_Partial` reproduces bit for bit; tests and benchmarks)."""

    def __init__(
        self, scenario: Scenario, timeline: Timeline | None, topo: Pairs, rates: str, allocator: str
    ):
        if rates not in RATE_MODES:
            raise ValueError(f"rates: must be one of {RATE_MODES}, got {rates!r}")
        self.sc, self.topo, self.allocator = scenario, topo, allocator
        self.base = timeline if timeline is not None else Timeline(scenario)
        self.pending = list(self.base.unstarted)
        self.assign = [int(i) for i in self.base.assign]
        self.split: list[Row] = [((i, 1.0),) for i in self.assign]
        self.active: list[int] = []
        self.est = estimate_rates(scenario, topo) if rates == "estimate" else None

    def try_(self, m: int, i: int, row: Row) -> tuple[float, float]:
        """``(F_m, partial makespan)`` with task m placed on UAV i with split ``row``."""
        old = self.assign[m], self.split[m]
        self.assign[m], self.split[m] = i, row
        active = [*self.active, m]
        rates = self.est
        if rates is None:
            dec = Decision(tuple(self.assign), self.topo, tuple(self.split))
            rates = pending_rates(self.sc, dec, active, self.allocator)
        tl = fork_timeline(self.base)
        tl.apply(self.assign, self.split, rates)
        hold_back(tl, set(tl.unstarted) - set(active))
        tl.run()
        self.assign[m], self.split[m] = old
        return tl.finish[m], max(f for f in tl.finish if f is not None)

    def best(self, m: int, options: Sequence[tuple[int, Row]]) -> int:
        """Index in ``options`` (``(UAV, row)`` pairs) of the least ``(F_m, partial makespan, index)``."""
        return min((*self.try_(m, i, row), k) for k, (i, row) in enumerate(options))[2]

    def commit(self, m: int, i: int, row: Row) -> None:
        self.assign[m], self.split[m] = i, row
        self.active.append(m)


class _Partial(ReferencePartial):
    """The incremental evaluator: the same ``(F_m, partial makespan)`` order as :class:`ReferencePartial`,
    with less simulation per candidate (exact, not an estimate):

    - **shared prefix**: placing task m on UAV i changes the run only from the first sensing start on UAV i
      (its transmitter's rates change) or m's own ready time, whichever comes first; the committed tasks'
      run is simulated once per task m, paused (:meth:`Timeline.run` ``before``) at those times and forked
      there, and each candidate resumes from its pause. Where the candidate's rates differ from the committed
      ones on another transmitter's links too, it runs from the start instead (checked per candidate);
    - **early stop**: a candidate runs until F_m is known; the partial makespan (the tie-break) is simulated
      only for candidates tied at the least F_m;
    - **rates**: with many links (the numpy path of ``allocate``) the load-independent bandwidth optimum is
      solved once per decision and only the load-dependent residual step runs per candidate
      (:class:`~dualgraph.physics.allocation.incremental.TransmitterRates`: a candidate changes only its own
      UAV's out-link loads, so only that transmitter's row is computed; the same numbers as ``allocate``).
    """

    def __init__(
        self, scenario: Scenario, timeline: Timeline | None, topo: Pairs, rates: str, allocator: str
    ):
        super().__init__(scenario, timeline, topo, rates, allocator)
        self.kkt: TransmitterRates | None = None
        if self.est is None and allocator == "kkt" and 2 * len(topo) > _SMALL_LINKS:
            self.kkt = TransmitterRates(scenario, topo)
        by_tx: dict[int, list[tuple[int, int]]] = {}
        for i, j in topo:
            by_tx.setdefault(i, []).append((i, j))
            by_tx.setdefault(j, []).append((j, i))
        self._others = {  # per UAV i: the directed links of the other transmitters
            i: [k for t, ks in by_tx.items() if t != i for k in ks] for i in range(scenario.n_uavs)
        }

    def _as_dict(self, rows: Sequence[np.ndarray]) -> dict[tuple[int, int], float]:
        """Rate rows per transmitter as the ``{(i, j): rate}`` map of the retained directed links."""
        out_links = self.kkt.out  # type: ignore[union-attr]
        return {(i, j): float(rows[i][j]) for i in range(self.sc.n_uavs) for j in out_links[i]}

    def _rates(self, active: Sequence[int]) -> dict[tuple[int, int], float]:
        if self.est is not None:
            return self.est
        dec = Decision(tuple(self.assign), self.topo, tuple(self.split))
        return pending_rates(self.sc, dec, active, self.allocator)

    def _base_run(self, rates: dict) -> Timeline:
        tl = fork_timeline(self.base)
        tl.apply(self.assign, self.split, rates)
        hold_back(tl, set(tl.unstarted) - set(self.active))
        return tl

    def _prepare(self, m: int) -> None:
        """The committed tasks' run (m held back), paused and forked at every time a candidate needs."""
        if self.kkt is not None:
            by: dict[int, list[tuple[int, Row]]] = {}
            for a in sorted(self.active):
                by.setdefault(self.assign[a], []).append((a, self.split[a]))
            self._by_tx = by
            self._rows0 = [self.kkt.transmitter(i, by.get(i, [])) for i in range(self.sc.n_uavs)]
            self._rates0 = self._as_dict(self._rows0)
        else:
            self._rates0 = self._rates(self.active)
        full = self._base_run(self._rates0)
        full.run()
        preds = self.sc.preds[m]
        ready = max((full.finish[p] for p in preds), default=0.0) if preds else (self.base.ready[m] or 0.0)
        t_m = max(ready, self.base.now)  # m cannot start before this in any candidate
        # per UAV: the first sensing start of a committed task that sends data (the first event a change of
        # that transmitter's rates can move; a local task's blocks arrive when sensed, whatever the rates)
        first = [math.inf] * self.sc.n_uavs
        for a in self.active:
            i, s = full.assign[a], full.start[a]
            if s is not None and s < first[i] and any(j != i and x > 0.0 for j, x in self.split[a]):
                first[i] = s
        self._pause = [min(f, t_m) for f in first]
        self._t_m = t_m
        tl = self._base_run(self._rates0)
        self._forks: dict[float, Timeline] = {}
        for t in sorted({*self._pause, t_m}):
            tl.run(before=t)
            self._forks[t] = tl.fork()

    def _candidate(self, m: int, i: int, row: Row) -> tuple[dict, float | None]:
        """The rates of the partial decision with task m on UAV i (split ``row``) and the pause its run can
        resume from (``None``: from the start): m's ready time if no rate changed, the first sensing start
        on UAV i (or earlier) if only UAV i's links changed."""
        if self.est is not None:
            return self.est, self._t_m
        if self.kkt is not None:  # only UAV i's out-link loads change: only its row is allocated
            new = self.kkt.transmitter(i, sorted([*self._by_tx.get(i, []), (m, row)]))
            same, others = bool(np.array_equal(new, self._rows0[i])), True
            rates = self._rates0 if same else self._as_dict([*self._rows0[:i], new, *self._rows0[i + 1 :]])
        else:
            old = self.assign[m], self.split[m]
            self.assign[m], self.split[m] = i, row
            rates = self._rates([*self.active, m])
            self.assign[m], self.split[m] = old
            r0 = self._rates0
            same = rates == r0
            others = same or all(rates[k] == r0[k] for k in self._others[i])
        return rates, (self._t_m if same else self._pause[i] if others else None)

    def _bound(self, m: int, i: int, row: Row, pause: float | None) -> float:
        """A lower bound of F_m in floats. The candidate's run equals the paused one up to ``pause`` (the
        base state without one), and from there m cannot start sensing before ``pause`` nor before UAV i is
        free (``Omega_i^sen`` only grows), nor a block of it start computing at j before ``Omega_j^cmp``:
        ``F_m >= max_j fl(max(fl(max(pause, Omega_i^sen) + T_sen), Omega_j^cmp) + x_j L_m kappa_j c_m / f_j)``
        (float rounding is monotone; flying, transmitting and queueing only add non-negative times)."""
        st = self.base._st
        at = self.base if pause is None else self._forks[pause]
        s = at.now if pause is None else pause
        s = max(s, at.omega_sen[i])
        c_sen = s + st.sense_time[m][i]
        data, cmp, o_cmp = st.task[m][TaskCol.DATA], st.cmp_per_mbit[m], at.omega_cmp
        return max((max(c_sen, o_cmp[j]) + (x * data) * cmp[j] for j, x in row if x > 0.0), default=c_sen)

    def _simulate(self, m: int, i: int, row: Row, rates: dict, pause: float | None, limit: float) -> Timeline:
        """The candidate's run, paused as soon as F_m is known, or once the next event is later than
        ``limit`` with F_m still unknown (then ``F_m > limit``: F_m is fixed at an event, at or after it)."""
        old = self.assign[m], self.split[m]
        self.assign[m], self.split[m] = i, row
        if pause is None:
            tl = fork_timeline(self.base)
            tl.apply(self.assign, self.split, rates)
            hold_back(tl, set(tl.unstarted) - {*self.active, m})
        else:
            tl = self._forks[pause].fork()
            tl.include({m})
            tl.apply(self.assign, self.split, rates)
        tl.run(until_finished=m, before=math.nextafter(limit, math.inf))
        self.assign[m], self.split[m] = old
        return tl

    def best(self, m: int, options: Sequence[tuple[int, Row]]) -> int:
        """Index in ``options`` of the least ``(F_m, partial makespan, index)``, as
        :meth:`ReferencePartial.best`. Candidates run in order of :meth:`_bound`; once the bound exceeds
        the least F_m found, no later candidate can reach it; a run stops once its time passes the least
        F_m found (its own F_m is then later); the makespan is simulated for ties only."""
        self._prepare(m)
        cands = []
        for k, (i, row) in enumerate(options):
            rates, pause = self._candidate(m, i, row)
            cands.append((self._bound(m, i, row, pause), k, rates, pause))
        cands.sort(key=lambda c: (c[0], c[1]))
        least, tied = math.inf, []
        for bound, k, rates, pause in cands:
            if bound > least:
                break
            i, row = options[k]
            tl = self._simulate(m, i, row, rates, pause, least)
            f = tl.finish[m]
            if f is None:  # stopped past the least F_m found: this one is later
                continue
            if f < least or not tied:
                least, tied = f, [(k, tl)]
            elif f == least:
                tied.append((k, tl))
        self._forks = {}
        if len(tied) == 1:
            return tied[0][0]
        scored = []
        for k, tl in tied:
            tl.run()
            scored.append((max(f for f in tl.finish if f is not None), k))
        return min(scored)[1]


class _BatchPartial(ReferencePartial):
    """The batch evaluator: every candidate of a task in one compiled batch
    (:class:`~dualgraph.physics.timeline.batch.BatchEvaluator` from the timeline state, the other unstarted
    tasks held back), each run to the end; the same ``(F_m, partial makespan, index)`` order as
    :class:`ReferencePartial` on the same numbers (the kernel replays the engine). Rates per transmitter
    from :class:`~dualgraph.physics.allocation.incremental.TransmitterRates` (``kkt``): a candidate changes
    only its own UAV's out-link loads, so only that row is allocated per candidate."""

    def __init__(
        self, scenario: Scenario, timeline: Timeline | None, topo: Pairs, rates: str, allocator: str
    ):
        super().__init__(scenario, timeline, topo, rates, allocator)
        self.tr = (  # the load-independent part of the allocation once per scenario and topology
            scenario.memo(("transmitter_rates", topo), lambda sc: TransmitterRates(sc, topo))
            if self.est is None and allocator == "kkt"
            else None
        )
        self._tx_rows: dict[int, np.ndarray] = {}  # committed rate row per transmitter

    def _tx_rows_of(self, i: int) -> list[tuple[int, Row]]:
        """The committed tasks transmitter i senses, with their split rows, in task order."""
        return sorted((a, self.split[a]) for a in self.active if self.assign[a] == i)

    def _tx_row(self, i: int) -> np.ndarray:
        """Transmitter i's rates with the committed tasks it senses."""
        r = self._tx_rows.get(i)
        if r is None:
            r = self._tx_rows[i] = self.tr.transmitter(i, self._tx_rows_of(i))  # type: ignore[union-attr]
        return r

    def best(self, m: int, options: Sequence[tuple[int, Row]]) -> int:
        """Index in ``options`` of the least ``(F_m, partial makespan, index)``, as
        :meth:`ReferencePartial.best`."""
        from dualgraph.physics.timeline.batch import BatchEvaluator, RowStore, _rate_matrix

        n, k = self.sc.n_uavs, len(options)
        active = {*self.active, m}
        be = BatchEvaluator(self.sc, self.base, exclude=set(self.base.unstarted) - active)
        store = RowStore()
        base_rows = [store.add(row) for row in self.split]
        row_of = np.repeat(np.asarray(base_rows, dtype=np.int64)[None, :], k, axis=0)
        assign = np.repeat(np.asarray(self.assign, dtype=np.int64)[None, :], k, axis=0)
        for c, (i, row) in enumerate(options):
            assign[c, m], row_of[c, m] = i, store.add(row)
        if self.est is not None:
            rate_rows, rate_idx = _rate_matrix(self.est, n), np.tile(np.arange(n), (k, 1))
        elif self.tr is not None:
            committed = np.stack([self._tx_row(i) for i in range(n)])
            keys = [(i, sorted([*self._tx_rows_of(i), (m, row)])) for i, row in options]
            rate_rows = np.concatenate([committed, self.tr.many(keys)])  # type: ignore[union-attr]
            rate_idx = np.tile(np.arange(n), (k, 1))
            rate_idx[np.arange(k), [i for i, _ in options]] = n + np.arange(k)
        else:  # another allocator: the whole allocation per candidate
            mats = []
            for i, row in options:
                old = self.assign[m], self.split[m]
                self.assign[m], self.split[m] = i, row
                dec = Decision(tuple(self.assign), self.topo, tuple(self.split))
                mats.append(_rate_matrix(pending_rates(self.sc, dec, sorted(active), self.allocator), n))
                self.assign[m], self.split[m] = old
            rate_rows, rate_idx = np.concatenate(mats), np.arange(k * n).reshape(k, n)
        res = be.evaluate(assign, row_of, store.arrays(), rate_rows, rate_idx, (0.0, 0.0), finish=True)
        f_m = res.finish[:, m]  # type: ignore[index]
        return int(np.lexsort((np.arange(k), res.makespan, f_m))[0])

    def commit(self, m: int, i: int, row: Row) -> None:
        super().commit(m, i, row)
        self._tx_rows.pop(i, None)


class Progress:
    """INFO lines on the ``dualgraph.baselines`` logger while a long decision runs: from ``after`` seconds
    on, at most one every ``every`` seconds (``k of n tasks placed``). Silent for quick decisions."""

    def __init__(self, name: str, total: int, after: float = 2.0, every: float = 2.0):
        self.name, self.total, self.after, self.every = name, total, after, every
        self.t0 = self.last = time.perf_counter()

    def step(self, done: int) -> None:
        now = time.perf_counter()
        if now - self.t0 >= self.after and now - self.last >= self.every:
            self.last = now
            log.info("%s: %d of %d tasks placed (%.1f s)", self.name, done, self.total, now - self.t0)


def show_progress(stream: Any = None) -> logging.Handler:
    """Print :class:`Progress` lines (``greedy: 40 of 100 tasks placed (6.1 s)``) on ``stream`` (default
    stderr): adds one handler to the ``dualgraph.baselines`` logger and sets it to INFO; returns the handler
    (``log.removeHandler`` undoes it). Decisions under 2 s print nothing."""
    import sys

    handler = logging.StreamHandler(sys.stderr if stream is None else stream)
    handler.setFormatter(logging.Formatter("%(message)s"))
    log.addHandler(handler)
    log.setLevel(logging.INFO)
    return handler


def make_partial(
    evaluator: str, scenario: Scenario, timeline: Timeline | None, topo: Pairs, rates: str, allocator: str
) -> ReferencePartial:
    """The candidate evaluator by name (:data:`EVALUATORS`)."""
    if evaluator not in EVALUATORS:
        raise ValueError(f"evaluator: must be one of {EVALUATORS}, got {evaluator!r}")
    cls = {"batch": _BatchPartial, "incremental": _Partial, "reference": ReferencePartial}[evaluator]
    return cls(scenario, timeline, topo, rates, allocator)


def _decision(topo: Pairs, rows: list[list[Row]], assign: Sequence[int]) -> Decision:
    return Decision(
        assign=tuple(int(i) for i in assign),
        topology=topo,
        split=tuple(rows[m][int(i)] for m, i in enumerate(assign)),
    )


def _state(scenario: Scenario, timeline: Timeline | None) -> tuple[Timeline, list[int], list[int]]:
    base = timeline if timeline is not None else Timeline(scenario)
    return base, list(base.unstarted), [int(i) for i in base.assign]
