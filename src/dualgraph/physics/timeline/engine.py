"""Discrete-event timeline of Sec. II-C (docs/design.md#timeline): fly, sense, transmit, FCFS compute,
deadlines.

numpy/stdlib only (imports without torch). One engine, :class:`Timeline`, serves both the one-shot
:func:`dualgraph.physics.timeline.simulate` and the environment's decision epochs (§5): it keeps its state
between calls, a new decision applies to the tasks that have not started sensing, and :meth:`Timeline.run`
can stop at the next epoch (a task completion while some task has not started). Its result is an
:class:`~dualgraph.physics.timeline.outcome.Outcome`.

How the engine orders events (equivalent to a full event simulation, with fewer events):
- block arrivals are processed in time order (ties: lower task index); a block's compute start is
  ``max(arrival, Omega_j^cmp)`` at that moment, since the FCFS queue of UAV j is the arrival order;
- a task's finish time is known once its last block has arrived; its successors' ready times then follow;
- the next sensing start is the smallest ``S = max(Omega_i^sen, r_m)`` over the unstarted tasks whose ready
  time is known (ties: ready time, then task index); it is committed once no unprocessed arrival precedes it.
  A task whose ready time is still unknown has a predecessor block arriving later, so ``r_m > S``.
"""

from __future__ import annotations

import copy
import heapq
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, fields
from typing import TYPE_CHECKING, TypeVar

from dualgraph.physics.scenario import TaskCol, UavCol
from dualgraph.physics.timeline.outcome import Block, Outcome

if TYPE_CHECKING:
    from dualgraph.physics.scenario import Scenario

FLIGHT_MODELS = ("constant", "trapezoid")
# plain-int column indices for the event loop (TaskCol / UavCol members, as ints)
_TX, _TY, _TRADIUS, _TDATA = (c.value for c in (TaskCol.X, TaskCol.Y, TaskCol.RADIUS, TaskCol.DATA))
_UV_MAX, _UA_MAX = UavCol.V_MAX.value, UavCol.A_MAX.value
_State = TypeVar("_State", bound="TimelineState")


def flight_time(dist: float, v_max: float, a_max: float, model: str) -> float:
    """Time to fly ``dist`` m: ``dist / v_max`` (``constant``), or from rest to rest with acceleration
    ``a_max`` and top speed ``v_max`` (``trapezoid``)."""
    if model == "constant" or dist <= 0.0:
        return dist / v_max
    if dist >= v_max * v_max / a_max:
        return dist / v_max + v_max / a_max
    return 2.0 * math.sqrt(dist / a_max)


def waypoint(px: float, py: float, cx: float, cy: float, radius: float) -> tuple[float, float, float]:
    """``q_{i->m}``: the point of the task circle nearest the UAV on the segment to the centre, or the UAV's
    own position if it is already inside. Returns ``(x, y, distance)``."""
    dx, dy = cx - px, cy - py
    d = math.hypot(dx, dy)
    if d <= radius:
        return px, py, 0.0
    s = (d - radius) / d
    return px + s * dx, py + s * dy, d - radius


class _Static:
    """Per-scenario constants of the timeline, computed once and cached on the scenario object."""

    __slots__ = ("uav", "task", "cmp_per_mbit", "succs", "preds", "sense_time", "deadline", "weight")

    def __init__(self, scenario: Scenario):
        ua = scenario.uav_array.tolist()  # rows: UAV_COLUMNS
        ta = scenario.task_array.tolist()  # rows: TASK_COLUMNS
        self.uav = ua
        self.task = ta
        T, U = TaskCol, UavCol
        # kappa_j c_m / f_j, [M][N]
        self.cmp_per_mbit = [[u[U.KAPPA] * t[T.CYCLES_PER_BIT] / u[U.CPU_FREQ] for u in ua] for t in ta]
        self.sense_time = [
            [t[T.DATA] / u[U.SENSE_RATE] for u in ua] for t in ta
        ]  # T_sen = L_m / rho_i, [M][N]
        self.succs = scenario.succs
        self.preds = scenario.preds
        self.deadline = [t[T.DEADLINE] for t in ta]
        self.weight = [t[T.WEIGHT] for t in ta]


@dataclass(eq=False, repr=False)
class TimelineState:
    """The mutable state of a :class:`Timeline` run (everything that changes as it advances).

    The scenario's constants (``_Static``) are shared between copies; the per-UAV and per-task lists below are
    not. ``_arrivals`` is the heap of block arrivals ``(arrival, m, j, D, T_cmp)``, ``_finishes`` the known
    finishes ``(F_m, m)`` not yet passed in epoch mode, ``_candidate`` the next sensing start
    ``(S, r_m, m)`` (valid unless ``_dirty``).
    """

    now: float
    epoch: int
    pos: list[tuple[float, float]]
    omega_sen: list[float]
    omega_cmp: list[float]
    start: list[float | None]
    sensing_done: list[float | None]
    finish: list[float | None]
    fly: list[float]
    wp: list[tuple[float, float] | None]
    task_epoch: list[int]
    blocks: list[list[Block]]
    _n_blocks_left: list[int]
    _finish_max: list[float]
    _preds_left: list[int]
    _ready_at: list[float]
    ready: list[float | None]
    unstarted: list[int]
    _ready_pool: list[int]
    _arrivals: list[tuple[float, int, int, float, float]]
    _finishes: list[tuple[float, int]]
    assign: list[int]
    split: list[Sequence[tuple[int, float]]]
    rates: list[list[float]]
    _candidate: tuple[float, float, int] | None
    _dirty: bool
    _applied: bool

    def copy(self: _State) -> _State:
        """An independent copy: every list of the state is copied (``blocks`` one level deeper); the items
        (tuples, floats, blocks) and anything outside the state are shared."""
        new = copy.copy(self)
        for f in fields(TimelineState):
            value = getattr(self, f.name)
            if isinstance(value, list):
                setattr(new, f.name, list(value))
        new.blocks = [list(b) for b in self.blocks]
        return new


class Timeline(TimelineState):
    """Stateful discrete-event engine over one scenario (see the module docstring for the event order).

    Args:
        scenario: the instance.
        flight_model: ``"constant"`` (``T_fly = dist / v_max``, the paper's) or ``"trapezoid"``.

    Typical use: ``tl.apply(assign, split, rates); tl.run(stop_at_epoch=False); tl.outcome()``.

    Public state (read it, do not write it): ``now``, ``epoch``, ``pos`` (where each UAV is once its current
    sensing job is done), ``omega_sen`` / ``omega_cmp`` (``Omega_i^sen`` / ``Omega_j^cmp`` as known at
    ``now``), per task ``start``, ``sensing_done``, ``finish`` (``None`` until known), ``ready`` (ready time
    once every predecessor's finish is known), ``unstarted`` (task indices, increasing), ``assign``,
    ``split``. All of it is a :class:`TimelineState`; :meth:`fork` copies it.
    """

    def __init__(self, scenario: Scenario, flight_model: str = "constant"):
        if flight_model not in FLIGHT_MODELS:
            raise ValueError(f"flight_model: must be one of {FLIGHT_MODELS}, got {flight_model!r}")
        st = scenario.memo("timeline", _Static)
        self.scenario = scenario
        self.flight_model = flight_model
        self._st = st
        n = len(st.uav)
        m = len(st.task)
        self.n_uavs, self.n_tasks = n, m
        super().__init__(
            now=0.0,
            epoch=0,
            pos=[(u[UavCol.X], u[UavCol.Y]) for u in st.uav],
            omega_sen=[0.0] * n,
            omega_cmp=[0.0] * n,
            start=[None] * m,
            sensing_done=[None] * m,
            finish=[None] * m,
            fly=[0.0] * m,
            wp=[None] * m,
            task_epoch=[0] * m,
            blocks=[[] for _ in range(m)],
            _n_blocks_left=[0] * m,
            _finish_max=[0.0] * m,
            _preds_left=[len(p) for p in st.preds],
            _ready_at=[-math.inf] * m,
            ready=[None if p else 0.0 for p in st.preds],
            unstarted=list(range(m)),
            _ready_pool=[k for k in range(m) if not st.preds[k]],
            _arrivals=[],
            _finishes=[],
            assign=[0] * m,
            split=[()] * m,
            rates=[],
            _candidate=None,
            _dirty=True,
            _applied=False,
        )

    # ------------------------------------------------------------------ inputs
    def apply(
        self,
        assign: Sequence[int],
        split: Sequence[Sequence[tuple[int, float]]],
        rates: Mapping[tuple[int, int], float] | Sequence[Sequence[float]],
    ) -> None:
        """Set the decision for every task that has not started sensing; started tasks keep theirs (§5).

        Args:
            assign: sensing UAV per task (length M; entries of started tasks are ignored).
            split: per task, ``(j, x_jim)`` pairs summing to 1.
            rates: ``(i, j) -> Mbit/s`` for the directed links that carry data, or an ``[N][N]`` matrix.
                A task's rates are frozen when its sensing starts.
        """
        n = self.n_uavs
        if isinstance(rates, Mapping):
            rm = [[0.0] * n for _ in range(n)]
            for (i, j), r in rates.items():
                rm[i][j] = r
        else:
            rm = [[float(v) for v in row] for row in rates]
        self.rates = rm
        for m in self.unstarted:
            self.assign[m] = int(assign[m])
            self.split[m] = split[m]
        self._dirty = True
        self._applied = True

    # ------------------------------------------------------------------ the engine
    @property
    def done(self) -> bool:
        return not self.unstarted and not self._arrivals

    def run(
        self, stop_at_epoch: bool = False, until_finished: int | None = None, before: float = math.inf
    ) -> bool:
        """Advance the timeline. Returns ``True`` when every task has finished.

        With ``stop_at_epoch`` it returns ``False`` at the next decision epoch: the first task completion
        time ``t`` at which some task has not started sensing (tasks that start exactly at ``t`` are still
        pending). ``now`` is then ``t`` and :meth:`apply` may change the pending tasks' decision.

        Pauses for what-if runs (list-scheduling baselines; without them ``stop_at_epoch=False`` runs to the
        end): ``until_finished=m`` returns ``False`` as soon as task m's finish is known; ``before=t`` returns
        ``False`` when the next event (a sensing start or a block arrival) is at ``t`` or later, or there is
        none, so every event before ``t`` has been processed and none at or after it (``now`` stays the time
        of the last one). Calling :meth:`run` again resumes exactly where it paused (the same events in the
        same order as one uninterrupted run).

        One loop over local names for the sensing commits and the block arrivals (the simulator's hot path);
        the choice of the next sensing start (:meth:`_next_candidate`, after a sensing commit, a decision or
        a release that the incremental update does not cover) and the epoch pause (:meth:`_passed_epoch`)
        are methods.
        """
        if not self._applied:
            raise RuntimeError("Timeline.run: call apply() with a decision first")
        st = self._st
        uav, task, cmp_per_mbit, sense_time = st.uav, st.task, st.cmp_per_mbit, st.sense_time
        arrivals, finishes = self._arrivals, self._finishes
        unstarted, assign, split, finish = self.unstarted, self.assign, self.split, self.finish
        omega_sen, pos, rates = self.omega_sen, self.pos, self.rates
        n_left, fmax, task_finished = self._n_blocks_left, self._finish_max, self._task_finished
        omega_cmp, blocks, new_tuple = self.omega_cmp, self.blocks, tuple.__new__
        constant = self.flight_model == "constant"
        heappush, heappop, hypot, inf = heapq.heappush, heapq.heappop, math.hypot, math.inf
        cand = self._candidate
        dirty = self._dirty
        now = self.now
        while True:
            if dirty:
                cand = self._next_candidate(now)
                dirty = False
            s_next = cand[0] if cand is not None else inf
            a_next = arrivals[0][0] if arrivals else inf
            if s_next >= before and a_next >= before and before < inf:
                self.now = now
                self._candidate, self._dirty = cand, dirty
                return False
            if stop_at_epoch and finishes and self._passed_epoch(s_next, a_next):
                self._candidate, self._dirty = cand, True
                return False
            if (
                cand is not None
                and s_next <= a_next
                and not (stop_at_epoch and a_next == s_next and finishes)
            ):
                # ---- commit sensing of task m by UAV i at S (eq. eqTaskStartTimeEn). In epoch mode with a
                # finish known, a block arriving at the same instant is computed first: the finish is at
                # most that instant (an epoch at t pauses before any sensing start at t), and the arrival
                # may finish another task at t, which joins the same epoch.
                m = cand[2]
                i = assign[m]
                u = uav[i]
                t = task[m]
                px, py = pos[i]
                dx, dy = t[_TX] - px, t[_TY] - py
                dist = hypot(dx, dy)
                if dist <= t[_TRADIUS]:
                    wx, wy, dist = px, py, 0.0
                else:
                    f = (dist - t[_TRADIUS]) / dist
                    wx, wy, dist = px + f * dx, py + f * dy, dist - t[_TRADIUS]
                v_max = u[_UV_MAX]
                fly = dist / v_max if constant else flight_time(dist, v_max, u[_UA_MAX], self.flight_model)
                c_sen = s_next + fly + sense_time[m][i]
                pos[i] = (wx, wy)
                omega_sen[i] = c_sen
                self.start[m], self.sensing_done[m], self.fly[m], self.wp[m] = s_next, c_sen, fly, (wx, wy)
                self.task_epoch[m] = self.epoch
                unstarted.remove(m)
                self._ready_pool.remove(m)
                now = s_next
                rates_i = rates[i]
                cmp = cmp_per_mbit[m]
                data = t[_TDATA]
                k = 0
                for j, x in split[m]:
                    if x > 0.0:
                        d = x * data
                        heappush(arrivals, (c_sen if j == i else c_sen + d / rates_i[j], m, j, d, d * cmp[j]))
                        k += 1
                n_left[m] = k
                dirty = True
                if k == 0:  # nothing to compute (not produced by a validated split): done when sensed
                    fmax[m] = c_sen
                    self._task_finished(m, c_sen, stop_at_epoch)
            elif arrivals:
                # ---- a block arrives at UAV j: FCFS compute; its task may finish and release successors
                # (the body of _compute_next, inlined: the hot path)
                now, mb, j, d, t_cmp = heappop(arrivals)
                o = omega_cmp[j]
                fin = (now if now > o else o) + t_cmp
                omega_cmp[j] = fin
                blocks[mb].append(new_tuple(Block, (j, d, now, now if now > o else o, fin)))
                if fin > fmax[mb]:
                    fmax[mb] = fin
                n_left[mb] -= 1
                released = None if n_left[mb] else task_finished(mb, fmax[mb], stop_at_epoch)
                if released:
                    for r_s, s in released:
                        if not dirty and cand is not None:  # incremental candidate update
                            o = omega_sen[assign[s]]
                            key = (r_s if r_s > o else o, r_s, s)
                            if key < cand:
                                cand = key
                        else:
                            dirty = True
                if until_finished is not None and finish[until_finished] is not None:
                    self.now = now
                    self._candidate, self._dirty = cand, dirty
                    return False
            else:
                self.now = max(now, max(fmax, default=0.0))
                self._candidate, self._dirty = cand, dirty
                return True

    def _next_candidate(self, now: float) -> tuple[float, float, int] | None:
        """The next sensing start ``(S, r_m, m)``: the smallest ``S = max(Omega_i^sen, r_m, now)`` (ties:
        ``r_m``, then ``m``) over the unstarted tasks whose ready time is known; ``None`` if there is none.
        ``now`` enters because a decision never starts a task in the past (after an epoch)."""
        ready, omega_sen, assign = self.ready, self.omega_sen, self.assign
        cand = None
        for m in self._ready_pool:  # the unstarted tasks whose ready time is known
            r = ready[m]
            assert r is not None  # a task enters the ready pool with its ready time
            s = omega_sen[assign[m]]
            if r > s:
                s = r
            if now > s:
                s = now
            key = (s, r, m)
            if cand is None or key < cand:
                cand = key
        return cand

    def _passed_epoch(self, s_next: float, a_next: float) -> bool:
        """In epoch mode with known finishes: whether the earliest finish ``t`` is a decision epoch before the
        next event (a sensing start ``s_next`` at ``t`` or later, a block arrival ``a_next`` after ``t``). If
        so, ``now`` becomes ``t`` and ``epoch`` advances. With no task left to re-decide the known finishes
        are dropped (no more epochs)."""
        finishes = self._finishes
        if not self.unstarted:
            finishes.clear()
            return False
        if not (finishes[0][0] <= s_next and finishes[0][0] < a_next):
            return False
        f_next = heapq.heappop(finishes)[0]
        while finishes and finishes[0][0] == f_next:
            heapq.heappop(finishes)
        self.now = f_next
        self.epoch += 1
        return True

    # ------------------------------------------------------------------ the compute stage
    def sensed(
        self, m: int, sensing_done: float, arrivals: Iterable[tuple[float, int, float, float]]
    ) -> None:
        """Hook for sensing timed outside the engine (the kinematic executor): task m's sensing ended at
        ``sensing_done`` and its blocks ``(arrival, j, D, T_cmp)`` reach their computing UAVs at the given
        times. :meth:`compute_until` then computes them with the engine's own FCFS and successor rules; a task
        without blocks is done when sensed."""
        self.sensing_done[m] = sensing_done
        k = 0
        for arr, j, d, t_cmp in arrivals:
            heapq.heappush(self._arrivals, (arr, m, j, d, t_cmp))
            k += 1
        self._n_blocks_left[m] = k
        if k == 0:
            self._finish_max[m] = sensing_done
            self._task_finished(m, sensing_done, False)

    def compute_until(self, t: float) -> None:
        """Compute every queued block that arrives by ``t``, in arrival order (see :meth:`sensed`)."""
        arrivals = self._arrivals
        while arrivals and arrivals[0][0] <= t:
            self._compute_next(False)

    def _compute_next(self, stop_at_epoch: bool) -> list[tuple[float, int]] | None:
        """Pop the next block arrival and compute it at its UAV j from ``max(arrival, Omega_j^cmp)`` (FCFS:
        the queue of UAV j is the arrival order). If it was its task's last block, the task finishes
        (:meth:`_task_finished`); returns the successors that became ready then, else ``None``."""
        arr, m, j, d, t_cmp = heapq.heappop(self._arrivals)
        o = self.omega_cmp[j]
        b_st = arr if arr > o else o
        fin = b_st + t_cmp
        self.omega_cmp[j] = fin
        self.blocks[m].append(tuple.__new__(Block, (j, d, arr, b_st, fin)))
        fmax = self._finish_max
        if fin > fmax[m]:
            fmax[m] = fin
        self._n_blocks_left[m] -= 1
        if self._n_blocks_left[m]:
            return None
        return self._task_finished(m, fmax[m], stop_at_epoch)  # F_m = last block finish

    def _task_finished(self, m: int, f: float, stop_at_epoch: bool) -> list[tuple[float, int]]:
        """Record ``F_m`` (eq. eqTaskFinishTimeSystemEn) and release successors: ``r_s = max_p F_p`` once
        every predecessor has finished (eq. eqReadyTaskSetEn). Returns ``(r_s, s)`` for the successors that
        became ready."""
        self.finish[m] = f
        released = []
        preds_left, ready_at = self._preds_left, self._ready_at  # ready_at[s]: max F_p of finished preds
        for s in self._st.succs[m]:
            if f > ready_at[s]:
                ready_at[s] = f
            preds_left[s] -= 1
            if preds_left[s] == 0:
                r = ready_at[s]
                self.ready[s] = r
                self._ready_pool.append(s)
                released.append((r, s))
        if stop_at_epoch and self.unstarted:
            heapq.heappush(self._finishes, (f, m))
        return released

    def fork(self) -> Timeline:
        """An independent copy of the current state (for what-if rollouts: labels, look-ahead baselines)."""
        return self.copy()

    def exclude(self, tasks: set[int]) -> None:
        """Leave unstarted ``tasks`` out of the rest of the run: they never start, so their successors never
        become ready (what-if runs of a partial decision, e.g. list-scheduling baselines)."""
        if not tasks:
            return
        self.unstarted = [m for m in self.unstarted if m not in tasks]
        self._ready_pool = [m for m in self._ready_pool if m not in tasks]
        for m in tasks:
            self._preds_left[m] += 1  # a held-back task never becomes ready
        self._dirty = True

    def include(self, tasks: set[int]) -> None:
        """Undo :meth:`exclude` for ``tasks`` (held back, never started): they take part in the rest of the
        run again, ready at the time their last predecessor finished if all of them have."""
        if not tasks:
            return
        preds_left, preds = self._preds_left, self._st.preds
        for m in sorted(tasks):
            preds_left[m] -= 1
            if preds_left[m] == 0 and preds[m]:
                self.ready[m] = self._ready_at[m]
            if preds_left[m] == 0 and m not in self._ready_pool:
                self._ready_pool.append(m)
        self.unstarted = sorted({*self.unstarted, *tasks})
        self._dirty = True

    # ------------------------------------------------------------------ state queries
    def is_done_by(self, m: int, t: float) -> bool:
        """Whether task m has finished by time t (its finish is known and ``<= t``)."""
        f = self.finish[m]
        return f is not None and f <= t

    def outcome(self) -> Outcome:
        """The :class:`Outcome` of a finished run."""
        if not self.done:
            raise RuntimeError("Timeline.outcome: the run has not finished; call run() until it returns True")
        finish = tuple(self.finish)
        on_time = tuple(
            [f <= dl for f, dl in zip(finish, self._st.deadline)]
        )  # eq. eqCompletionIndicatorSystemEn
        weights = self._st.weight
        return Outcome(
            start=tuple(self.start),  # type: ignore[arg-type]
            sensing_done=tuple(self.sensing_done),  # type: ignore[arg-type]
            finish=finish,  # type: ignore[arg-type]
            on_time=on_time,
            sensing_uav=tuple(self.assign),
            fly_time=tuple(self.fly),
            waypoint=tuple(self.wp),  # type: ignore[arg-type]
            blocks=tuple(tuple(sorted(b)) if len(b) > 1 else tuple(b) for b in self.blocks),
            makespan=max(finish),  # type: ignore[arg-type, type-var]
            n_success=sum(on_time),
            weighted_success=sum([w for w, ok in zip(weights, on_time) if ok]),
            epoch=tuple(self.task_epoch),
            n_uavs=self.n_uavs,
        )
