"""One fast evaluation of many candidate decisions from one timeline state (beyond the paper: search speed).

:class:`BatchEvaluator` takes a scenario and a state (t = 0, or a mid-episode :class:`Timeline`, with its
held-back tasks) and runs a batch of candidate decisions to the end in one compiled loop
(:func:`dualgraph.physics.timeline.batch_kernel.run_batch`, numba): per candidate its objective
``omega_1 N_succ - omega_2 T_total``, makespan, on-time count and weight and, on request, per-task finish
times. Two kinds of batch:

- :meth:`BatchEvaluator.assignments`: assignments of the pending tasks under one (A, X) rule table
  (``rows[m][i]``, :meth:`dualgraph.baselines.rules.DecisionRule.table`), with rates per transmitter from a
  :class:`RuleRates` (the allocation decomposes by transmitter: the rates of UAV i's out-links depend only on
  the pending tasks it senses) or one fixed rate map;
- :meth:`BatchEvaluator.decisions`: general :class:`~dualgraph.physics.decision.Decision` s, each with its
  own topology and split, allocated on their pending loads (:func:`allocate`) unless rates are given.

The Python :class:`Timeline` is the reference: the kernel performs the same floating-point operations in
the same order, so the numbers are equal (tests: to 1e-9 relative; in practice bit for bit).
"""

from __future__ import annotations

from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dualgraph.physics.timeline.batch_kernel import run_batch
from dualgraph.physics.timeline.engine import Timeline, _Static

if TYPE_CHECKING:
    from dualgraph.physics.allocation.incremental import TransmitterRates
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.scenario import Scenario

Row = tuple[tuple[int, float], ...]


@dataclass(frozen=True)
class BatchResult:
    """Per candidate (shape ``[K]``): ``objective``, ``makespan`` (max known finish; NaN if none),
    ``n_success``, ``weighted_success``; ``finish`` ``[K, M]`` (NaN: not finished) when asked for."""

    objective: np.ndarray
    makespan: np.ndarray
    n_success: np.ndarray
    weighted_success: np.ndarray
    finish: np.ndarray | None = None

    def order(self) -> np.ndarray:
        """Candidate indices best first by :func:`~dualgraph.physics.objective.rank_order` (objective,
        then makespan, then index)."""
        from dualgraph.physics.objective import rank_order

        return rank_order(self.objective, self.makespan)


class _Consts:
    """The scenario's columns as the kernel reads them (kept by :meth:`Scenario.memo`)."""

    def __init__(self, scenario: Scenario):
        st = scenario.memo("timeline", _Static)
        from dualgraph.physics.scenario import TaskCol, UavCol

        ta, ua = np.asarray(st.task, dtype=float), np.asarray(st.uav, dtype=float)
        m = len(st.task)
        self.tx, self.ty = ta[:, TaskCol.X].copy(), ta[:, TaskCol.Y].copy()
        self.trad, self.tdata = ta[:, TaskCol.RADIUS].copy(), ta[:, TaskCol.DATA].copy()
        self.vmax, self.amax = ua[:, UavCol.V_MAX].copy(), ua[:, UavCol.A_MAX].copy()
        self.sense = np.asarray(st.sense_time, dtype=float).reshape(m, len(st.uav))
        self.cmp = np.asarray(st.cmp_per_mbit, dtype=float).reshape(m, len(st.uav))
        counts = [len(s) for s in st.succs]
        self.succ_ptr = np.concatenate([[0], np.cumsum(counts)]).astype(np.int64)
        self.succ_idx = np.asarray([s for ss in st.succs for s in ss], dtype=np.int64)
        self.deadline = np.asarray(st.deadline, dtype=float)
        self.weight = np.asarray(st.weight, dtype=float)

    def args(self) -> tuple:
        return (
            self.tx, self.ty, self.trad, self.tdata, self.vmax, self.amax, self.sense, self.cmp,
            self.succ_ptr, self.succ_idx, self.deadline, self.weight,
        )  # fmt: skip


def _nan(values: Iterable[float | None]) -> np.ndarray:
    return np.asarray([np.nan if v is None else v for v in values], dtype=float)


class RowStore:
    """Split rows in one flat store (``row_ptr``, ``row_j``, ``row_x``): a row id per ``(j, x)`` tuple."""

    def __init__(self) -> None:
        self.ptr, self.js, self.xs = [0], [], []  # type: ignore[var-annotated]

    def add(self, row: Row) -> int:
        for j, x in row:
            self.js.append(int(j))
            self.xs.append(float(x))
        self.ptr.append(len(self.js))
        return len(self.ptr) - 2

    def arrays(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        return (
            np.asarray(self.ptr, dtype=np.int64),
            np.asarray(self.js, dtype=np.int64),
            np.asarray(self.xs, dtype=float),
        )


class RuleTable:
    """A rule's split rows ``rows[m][i]`` in a :class:`RowStore`: row id ``m N + i``."""

    def __init__(self, topology, rows: Sequence[Sequence[Row]]):
        self.topology, self.rows = tuple(topology), rows
        store = RowStore()
        for per_task in rows:
            for row in per_task:
                store.add(row)
        self.n = len(rows[0]) if rows else 0
        self.arrays = store.arrays()


MASK_TASKS = 62  # RuleRates.many: up to this many pending tasks, a transmitter's tasks as an int64 mask
_DENSE_MAX = 1 << 20  # RuleRates: largest N 2^P of the dense (i, mask) table (8 MiB of row ids)
_PREFILL = 1 << 9  # RuleRates: up to this N 2^P, the first lookup computes every row of the table


class RuleRates:
    """Rate rows per transmitter, keyed by the pending tasks it senses, for assignments under one rule:
    ``allocate`` on the pending loads of a whole decision gives UAV i's out-links rates that depend only on
    the tasks i senses (the allocation decomposes by transmitter; tested), so ``N 2^P`` transmitter
    allocations cover all ``N^P`` assignments. ``transmitter(i, tasks)`` gives the row ``[N]`` (e.g.
    :meth:`TransmitterRates.transmitter` on those tasks' split rows); :attr:`matrix` holds one row per key
    seen, :meth:`index` its row id. ``batch(tx, masks)`` (optional) computes the rows of many keys at once,
    each transmitter's tasks as a bit mask over the pending tasks (:meth:`TransmitterRates.many_masks`)."""

    def __init__(
        self,
        transmitter: Callable[[int, tuple[int, ...]], np.ndarray],
        n_uavs: int,
        pending,
        batch: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None,
        prefill: bool = False,
    ):
        self.transmitter, self.n_uavs, self.batch = transmitter, n_uavs, batch
        self.prefill = prefill
        self.pending = tuple(pending)
        self._index: dict[tuple[int, tuple[int, ...]], int] = {}
        self._masks: dict[tuple[int, int], int] = {}
        self._buf = np.zeros((64, n_uavs))
        self._n = 0
        p = len(self.pending)  # few pending tasks: row ids by (i, mask) in a dense table (-1: not computed)
        small = batch is not None and n_uavs << p <= _DENSE_MAX
        self._dense = np.full((n_uavs, 1 << p), -1, dtype=np.int64) if small else None

    @classmethod
    def of_table(cls, rates: TransmitterRates, table: RuleTable, pending, prefill: bool = False) -> RuleRates:
        """Rows from :class:`TransmitterRates` on the rule table's split rows ``rows[m][i]``."""
        rows = table.rows

        def one(i: int, tasks: tuple[int, ...]) -> np.ndarray:
            return rates.transmitter(i, [(m, rows[m][i]) for m in tasks])

        def batch(tx: np.ndarray, masks: np.ndarray) -> np.ndarray:
            return rates.many_masks(tx, masks, pending, table.arrays)

        return cls(one, rates.n_uavs, pending, batch, prefill)

    def index(self, i: int, tasks: tuple[int, ...]) -> int:
        """The row id of transmitter i's rates when it senses the pending ``tasks`` (increasing)."""
        key = (i, tasks)
        r = self._index.get(key)
        if r is None:
            r = self._store(key, self.transmitter(i, tasks))
        return r

    def _store(self, key: tuple[int, tuple[int, ...]], vec: np.ndarray) -> int:
        while self._n >= len(self._buf):
            self._buf = np.concatenate([self._buf, np.zeros_like(self._buf)])
        self._buf[self._n] = vec
        r = self._index[key] = self._n
        self._n += 1
        return r

    def indices(self, assign: Sequence[int]) -> list[int]:
        """The row ids of every transmitter for one full assignment."""
        by: list[list[int]] = [[] for _ in range(self.n_uavs)]
        for m in self.pending:
            by[assign[m]].append(m)
        return [self.index(i, tuple(t)) for i, t in enumerate(by)]

    def many(self, assigns: np.ndarray) -> np.ndarray:
        """Row ids ``[K, N]`` of full assignments ``[K, M]``: each transmitter's set of pending tasks as a
        bit mask (bit a: pending task ``a`` in order), looked up once per distinct mask (up to 62 pending
        tasks; one assignment at a time above)."""
        assigns = np.asarray(assigns, dtype=np.int64)
        k, n, p = len(assigns), self.n_uavs, len(self.pending)
        out = np.empty((k, n), dtype=np.int64)
        if p > MASK_TASKS:
            for c, a in enumerate(assigns.tolist()):
                out[c] = self.indices(a)
            return out
        sub = assigns[:, list(self.pending)]  # [K, P]
        bits = np.left_shift(1, np.arange(p, dtype=np.int64))
        masks = ((sub[:, :, None] == np.arange(n)[None, None, :]) * bits[None, :, None]).sum(axis=1)  # [K, N]
        if self._dense is not None:
            return self._dense_ids(masks)
        if self.batch is not None and p + n.bit_length() <= 62:  # one key per (i, mask): mask N + i
            keys, inv = np.unique(masks * n + np.arange(n, dtype=np.int64)[None, :], return_inverse=True)
            pairs = [(kk % n, kk // n) for kk in keys.tolist()]
            need = [im for im in pairs if im not in self._masks]
            if need:
                tx_m = np.asarray(need, dtype=np.int64).reshape(-1, 2)
                self._compute(tx_m[:, 0], tx_m[:, 1])
            ids = np.asarray([self._masks[im] for im in pairs], dtype=np.int64)
            out[:] = ids[inv.reshape(-1)].reshape(k, n)
            return out
        get, flat = self._masks.get, []
        for row in masks.tolist():
            for i, mk in enumerate(row):
                r = get((i, mk))
                flat.append(self._by_mask(i, mk) if r is None else r)
        out[:] = np.asarray(flat, dtype=np.int64).reshape(k, n)
        return out

    def _dense_ids(self, masks: np.ndarray) -> np.ndarray:
        """:meth:`many`'s row ids by the dense table; the keys not computed yet (in increasing ``mask N + i``,
        the order of the sparse path) in one :attr:`batch` call: those of ``masks``, or, with ``prefill`` and
        a table of at most :data:`_PREFILL` keys, all of them (for searches that reach most of them: one call
        instead of one per batch; a single sweep pays more for it than it saves)."""
        dense, n = self._dense, self.n_uavs
        assert dense is not None
        cols = np.arange(n, dtype=np.int64)[None, :]
        ids = dense[cols, masks]
        miss = ids < 0
        if miss.any():
            if self.prefill and dense.size <= _PREFILL:  # a small table: every row not computed yet, at once
                self.dense_table()
            else:
                keys = np.unique(masks[miss] * n + np.broadcast_to(cols, masks.shape)[miss])
                tx, mk = keys % n, keys // n
                dense[tx, mk] = self._compute(tx, mk)
            ids = dense[cols, masks]
        return ids

    def dense_table(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Every row of the dense table computed (those not computed yet in one :attr:`batch` call, in
        increasing ``mask N + i``, as the prefill), for a search that looks rows up itself: ``(ids,
        matrix)``, ``ids[i, mask]`` the row of :attr:`matrix` for transmitter i sensing the pending tasks of
        ``mask``; ``None`` without a dense table (no ``batch``, or more than ``2^20`` keys)."""
        dense, n = self._dense, self.n_uavs
        if dense is None:
            return None
        keys = np.flatnonzero(dense.T.reshape(-1) < 0)  # key mask N + i: row-major over (mask, i)
        if len(keys):
            tx, mk = keys % n, keys // n
            dense[tx, mk] = self._compute(tx, mk)
        return dense, self.matrix

    def _compute(self, tx: np.ndarray, masks: np.ndarray) -> np.ndarray:
        """Compute the rows of the keys ``(tx[q], masks[q])`` in one :attr:`batch` call and store them in
        one block; their row ids, in order."""
        assert self.batch is not None
        vecs = np.asarray(self.batch(tx, masks), dtype=float).reshape(-1, self.n_uavs)
        k, first = len(tx), self._n
        if len(vecs) != k:
            raise ValueError(f"batch: one rate row per key expected, got {len(vecs)} for {k} keys")
        while first + k > len(self._buf):
            self._buf = np.concatenate([self._buf, np.zeros_like(self._buf)])
        self._buf[first : first + k] = vecs
        self._n = first + k
        ids = np.arange(first, first + k, dtype=np.int64)
        if self._dense is None:  # the sparse path's keys; the dense table holds its own
            self._masks.update(zip(zip(tx.tolist(), masks.tolist(), strict=True), ids.tolist(), strict=True))
        return ids

    def _tasks(self, mask: int) -> tuple[int, ...]:
        return tuple(m for a, m in enumerate(self.pending) if mask >> a & 1)

    def _by_mask(self, i: int, mask: int) -> int:
        r = self._masks.get((i, mask))
        if r is None:
            r = self._masks[(i, mask)] = self.index(i, self._tasks(mask))
        return r

    @property
    def matrix(self) -> np.ndarray:
        return self._buf[: max(self._n, 1)]


class BatchEvaluator:
    """Many candidate decisions from one state (module docstring).

    Args:
        scenario: the instance.
        timeline: the state (``None``: t = 0 of a fresh :class:`Timeline`); it is read, never changed.
        flight_model: ``None``: the timeline's (``"constant"`` at t = 0).
        exclude: unstarted tasks held back (:meth:`Timeline.exclude`) in every candidate's run.
    """

    def __init__(
        self,
        scenario: Scenario,
        timeline: Timeline | None = None,
        flight_model: str | None = None,
        exclude: Iterable[int] = (),
    ):
        tl = timeline if timeline is not None else Timeline(scenario, flight_model or "constant")
        self.scenario, self.timeline = scenario, tl
        self.flight_model = flight_model or tl.flight_model
        if self.flight_model not in ("constant", "trapezoid"):
            raise ValueError(f"flight_model: must be 'constant' or 'trapezoid', got {self.flight_model!r}")
        self.consts = scenario.memo("batch", _Consts)
        held = set(exclude) & set(tl.unstarted)
        preds_left = np.asarray(tl._preds_left, dtype=np.int64)
        for m in held:
            preds_left[m] += 1
        heap = tl._arrivals
        self.state = (
            float(tl.now),
            np.asarray([p[0] for p in tl.pos], dtype=float),
            np.asarray([p[1] for p in tl.pos], dtype=float),
            np.asarray(tl.omega_sen, dtype=float),
            np.asarray(tl.omega_cmp, dtype=float),
            _nan(tl.ready),
            np.asarray(tl._ready_at, dtype=float),
            preds_left,
            np.asarray(tl._n_blocks_left, dtype=np.int64),
            np.asarray(tl._finish_max, dtype=float),
            _nan(tl.finish),
            np.asarray([m for m in tl._ready_pool if m not in held], dtype=np.int64),
            np.asarray([a[0] for a in heap], dtype=float),
            np.asarray([a[1] for a in heap], dtype=np.int64),
            np.asarray([a[2] for a in heap], dtype=np.int64),
            np.asarray([a[3] for a in heap], dtype=float),
            np.asarray([a[4] for a in heap], dtype=float),
        )
        self.pending = [m for m in tl.unstarted if m not in held]
        self.fixed = np.asarray(tl.assign, dtype=np.int64)

    # ------------------------------------------------------------------ the core call
    def evaluate(
        self,
        assign: np.ndarray,
        row_of: np.ndarray,
        rows: tuple[np.ndarray, np.ndarray, np.ndarray],
        rate_rows: np.ndarray,
        rate_idx: np.ndarray,
        w: tuple[float, float],
        finish: bool = False,
    ) -> BatchResult:
        """Run ``K`` candidates: ``assign`` / ``row_of`` ``[K, M]`` (UAV and split row id per task; started
        tasks' entries are ignored), ``rows`` the :class:`RowStore` arrays, ``rate_rows`` ``[R, N]`` and
        ``rate_idx`` ``[K, N]`` (transmitter i's rate row per candidate), ``w = (omega_1, omega_2)``."""
        assign = np.ascontiguousarray(assign, dtype=np.int64)
        k, m = assign.shape
        ms, ns, ws = np.empty(k), np.empty(k, dtype=np.int64), np.empty(k)
        fin = np.empty((k, m) if finish else (1, 1))
        run_batch(  # type: ignore[call-arg]
            *self.consts.args(), self.flight_model == "trapezoid", *self.state,
            assign, np.ascontiguousarray(row_of, dtype=np.int64), *rows,
            np.ascontiguousarray(rate_rows, dtype=float), np.ascontiguousarray(rate_idx, dtype=np.int64),
            ms, ns, ws, fin, finish,
        )  # fmt: skip
        obj = w[0] * ns - w[1] * ms  # objective(): the same two products and difference per candidate
        return BatchResult(obj, ms, ns, ws, fin if finish else None)

    # ------------------------------------------------------------------ rule assignments
    def assignments(
        self,
        table: RuleTable,
        assign: np.ndarray,
        rates: RuleRates | Mapping[tuple[int, int], float],
        w: tuple[float, float],
        rate_idx: np.ndarray | None = None,
        finish: bool = False,
    ) -> BatchResult:
        """Full assignments ``[K, M]`` under ``table``; ``rates`` a :class:`RuleRates` (``rate_idx``
        ``[K, N]`` from it, computed here when not given) or one rate map for every candidate."""
        assign = np.ascontiguousarray(assign, dtype=np.int64)
        n = table.n
        row_of = np.arange(assign.shape[1], dtype=np.int64)[None, :] * n + assign
        if isinstance(rates, RuleRates):
            if rate_idx is None:
                rate_idx = rates.many(assign)
            matrix = rates.matrix
        else:
            matrix = _rate_matrix(rates, n)
            rate_idx = np.broadcast_to(np.arange(n, dtype=np.int64), (len(assign), n))
        return self.evaluate(assign, row_of, table.arrays, matrix, rate_idx, w, finish)

    # ------------------------------------------------------------------ general decisions
    def decisions(
        self,
        decisions: Sequence[Decision],
        w: tuple[float, float],
        rates: Sequence[Mapping[tuple[int, int], float]] | None = None,
        finish: bool = False,
        allocator: str = "kkt",
    ) -> BatchResult:
        """General decisions, each with its own topology and split; ``rates`` per decision, or ``None``:
        ``allocate`` (``allocator``) on each decision's pending loads (the env's and :func:`hold`'s)."""
        from dualgraph.physics.allocation import allocate
        from dualgraph.physics.decision import pending_loads

        n, m = self.scenario.n_uavs, self.scenario.n_tasks
        store = RowStore()
        row_of = np.empty((len(decisions), m), dtype=np.int64)
        mats = []
        for k, dec in enumerate(decisions):
            row_of[k] = [store.add(row) for row in dec.split]
            if rates is None:
                alloc = allocate(self.scenario, pending_loads(dec, self.pending), method=allocator)
                mats.append(_rate_matrix(alloc.rates, n))
            else:
                mats.append(_rate_matrix(rates[k], n))
        assign = np.asarray([d.assign for d in decisions], dtype=np.int64).reshape(len(decisions), m)
        matrix = np.concatenate(mats) if mats else np.zeros((1, n))
        rate_idx = np.arange(len(decisions) * n, dtype=np.int64).reshape(len(decisions), n)
        return self.evaluate(assign, row_of, store.arrays(), matrix, rate_idx, w, finish)


def _rate_matrix(rates: Mapping[tuple[int, int], float], n: int) -> np.ndarray:
    out = np.zeros((n, n))
    for (i, j), r in rates.items():
        out[i, j] = r
    return out


def hold_many(
    scenario: Scenario,
    timeline: Timeline | None,
    decisions: Sequence[Decision],
    *,
    w: tuple[float, float],
    rates: Sequence[Mapping[tuple[int, int], float]] | None = None,
    allocator: str = "kkt",
    flight_model: str = "constant",
    finish: bool = False,
) -> BatchResult:
    """:func:`~dualgraph.physics.timeline.hold` for many decisions from one state, in one batch: the same
    arguments (``rates`` per decision, ``flight_model`` of the new timeline when ``timeline`` is ``None``)
    plus the objective's weights ``w = (omega_1, omega_2)``; the same numbers (tested)."""
    ev = BatchEvaluator(scenario, timeline, flight_model if timeline is None else None)
    return ev.decisions(decisions, w, rates=rates, finish=finish, allocator=allocator)


def warm_up() -> None:
    """Compile (or load from numba's on-disk cache) the batch kernels and the compiled rates on a tiny
    case: about 10 s of CPU once per checkout (``cache=True``), well under a second afterwards. Call it to
    keep that one-time cost out of a timed or logged first decision."""
    from dualgraph.physics.allocation.incremental import TransmitterRates
    from dualgraph.physics.generator import generate_scenario

    sc = generate_scenario(np.random.default_rng(0), 2, 2, 0.0)
    topo = sc.candidate_pairs
    rows = [[((0, 0.5), (1, 0.5)) if topo else ((i, 1.0),) for i in range(2)] for _ in range(2)]
    table = RuleTable(topo, rows)
    rr = RuleRates.of_table(TransmitterRates(sc, topo), table, (0, 1))
    BatchEvaluator(sc).assignments(table, np.asarray([[0, 1], [1, 1]]), rr, (1.0, 0.05), finish=True)
