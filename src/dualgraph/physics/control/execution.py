"""Kinematic execution of an allocation's plan (paper Sec. IV-B, application case),
:mod:`dualgraph.physics.control`.

The UAVs fly the outcome's plan under PD + CBF safety filter; the compute stage is re-timed on the kinematic
sensing times; each task's image frames are given to its computing UAVs by the split ratios.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from dualgraph.physics.control.dynamics import ControlConfig, Reference, Trajectory, control_step, integrate
from dualgraph.physics.scenario import TaskCol, UavCol
from dualgraph.physics.timeline.engine import Timeline
from dualgraph.physics.timeline.outcome import Block

if TYPE_CHECKING:
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.scenario import Scenario
    from dualgraph.physics.timeline.outcome import Outcome


class FrameRange(NamedTuple):
    """Image frames ``[start, stop)`` of one task computed by UAV ``j``."""

    j: int
    start: int
    stop: int


def assign_frames(n_frames: int, split_row: Sequence[tuple[int, float]]) -> tuple[FrameRange, ...]:
    """Split frame indices ``0 .. n_frames-1`` by the ratios ``x_jim`` (largest-remainder rounding, ties to
    the lower UAV index) into contiguous ranges in increasing ``j``; UAVs with zero frames are left out."""
    row = sorted((int(j), float(x)) for j, x in split_row if x > 0)
    total = sum(x for _, x in row)
    if not row or n_frames <= 0:
        return ()
    quota = [n_frames * x / total for _, x in row]
    base = [math.floor(q) for q in quota]
    order = sorted(range(len(row)), key=lambda k: (-(quota[k] - base[k]), row[k][0]))
    for k in order[: n_frames - sum(base)]:
        base[k] += 1
    out, at = [], 0
    for (j, _), c in zip(row, base, strict=True):
        if c:
            out.append(FrameRange(j, at, at + c))
            at += c
    return tuple(out)


def frame_counts(scenario: Scenario, frame_size: float) -> tuple[int, ...]:
    """Image frames per task: ``max(1, round(L_m / frame_size))`` (``frame_size`` Mbit per frame)."""
    return tuple(max(1, round(float(d) / frame_size)) for d in scenario.task_array[:, TaskCol.DATA])


@dataclass(frozen=True)
class PlanTimes:
    """The timing of one execution of a plan, as every executor records it (:class:`Execution` here, the 3-D
    case's ``Sim3dExecution``). Per-task tuples are in task order; times in s, ``NaN`` if it never happened.

    Attributes:
        start / arrive / sensing_done / finish: departure, waypoint arrival, ``C_m^sen`` and ``F_m``.
        blocks: the compute blocks (the timeline's compute stage on the executed sensing times).
        makespan: ``max_m F_m`` (``inf`` unless every task finished). timeline_makespan: the outcome's.
        frames, n_frames: image frame ranges per task and their count (:func:`assign_frames`).
    """

    start: tuple[float, ...]
    arrive: tuple[float, ...]
    sensing_done: tuple[float, ...]
    finish: tuple[float, ...]
    blocks: tuple[tuple[Block, ...], ...]
    makespan: float
    timeline_makespan: float
    frames: tuple[tuple[FrameRange, ...], ...]
    n_frames: tuple[int, ...]


@dataclass(frozen=True)
class Execution(PlanTimes):
    """A kinematic flight of an allocation's plan (see :func:`execute`): its :class:`PlanTimes` and

    Attributes:
        trajectory: the sampled flight (until the last sensing ends). min_separation (m), max_speed /
            max_accel (per UAV, m/s and m/s^2), n_relaxed (UAV-steps with relaxed CBF), completed (every
            task finished before ``t_max``).
    """

    trajectory: Trajectory
    min_separation: float
    max_speed: tuple[float, ...]
    max_accel: tuple[float, ...]
    n_relaxed: int
    completed: bool

    def to_dict(self) -> dict[str, Any]:
        """JSON-able summary (no trajectory samples)."""
        return {
            "makespan": self.makespan,
            "timeline_makespan": self.timeline_makespan,
            "completed": self.completed,
            "min_separation": self.min_separation,
            "max_speed": list(self.max_speed),
            "max_accel": list(self.max_accel),
            "n_relaxed": self.n_relaxed,
            "tasks": [
                {
                    "start": self.start[m],
                    "arrive": self.arrive[m],
                    "sensing_done": self.sensing_done[m],
                    "finish": self.finish[m],
                    "n_frames": self.n_frames[m],
                    "frames": [list(f) for f in self.frames[m]],
                    "blocks": [b._asdict() for b in self.blocks[m]],
                }
                for m in range(len(self.start))
            ],
        }


class PlanWalk:
    """The walk of an outcome's plan that every executor shares; the executor owns the motion.

    Each UAV visits its tasks' waypoints ``q_{i->m}`` (the outcome's) in the order of the outcome's start
    times. Each control step at time ``t`` the executor calls :meth:`end_sensing` (sensing that has ended
    hands its blocks to the compute stage), :meth:`depart` (an idle UAV leaves for its next task once that
    task is ready: all predecessors finished, on the executed times) and, with its reference moved,
    :meth:`check_arrivals` (a UAV that has arrived starts sensing for ``T_sen = L_m / rho_i``); at the end
    :meth:`times`.

    Compute stage: each block of the outcome keeps its transmit time (arrival minus ``C_m^sen``) and its
    compute time, so its arrival is shifted by the task's executed ``C_m^sen``; the FCFS queues and ``F_m``
    (eq. eqTaskFinishTimeSystemEn) are the timeline's own compute stage
    (:meth:`~dualgraph.physics.timeline.Timeline.sensed`).

    Attributes:
        plan: per UAV, its tasks in visiting order. start / arrive / sensing_done: per task (``NaN`` until
            it happens). current: per UAV, the task it flies to or senses (``None``: idle). n_sensed: tasks
            whose sensing has ended. frames, n_frames: as in :class:`PlanTimes`.
    """

    def __init__(self, scenario: Scenario, decision: Decision, outcome: Outcome, frame_size: float):
        n, m_count = scenario.n_uavs, scenario.n_tasks
        self._scenario, self._outcome = scenario, outcome
        order = sorted(range(m_count), key=lambda m: (outcome.start[m], m))
        self.plan = [[m for m in order if decision.assign[m] == i] for i in range(n)]
        nan = math.nan
        self.start, self.arrive, self.sensing_done = ([nan] * m_count for _ in range(3))
        self._compute = Timeline(scenario)  # its compute stage, fed the executed sensing times
        self.current: list[int | None] = [None] * n
        self._next = [0] * n
        self.n_sensed = 0
        self.n_frames = frame_counts(scenario, frame_size)
        self.frames = tuple(assign_frames(self.n_frames[m], decision.split[m]) for m in range(m_count))

    @property
    def all_sensed(self) -> bool:
        """Whether every task's sensing has ended."""
        return self.n_sensed == self._scenario.n_tasks

    def end_sensing(self, t: float) -> list[int]:
        """End the sensing jobs done by ``t`` (their UAVs become idle, their blocks go to the compute stage),
        then compute every block that arrives by ``t``. Returns the tasks whose sensing ended, by UAV."""
        ended = []
        out, sen_done = self._outcome, self.sensing_done
        for i, m in enumerate(self.current):
            if m is not None and sen_done[m] <= t:
                self.current[i] = None
                self.n_sensed += 1
                shift = sen_done[m] - out.sensing_done[m]  # transmit and compute times are kept
                blocks = [(b.arrival + shift, b.j, b.data, b.finish - b.start) for b in out.blocks[m]]
                self._compute.sensed(m, sen_done[m], blocks)
                ended.append(m)
        self._compute.compute_until(t)
        return ended

    def depart(
        self, t: float, ref: Reference, pos: np.ndarray, can_leave: Sequence[bool] | None = None
    ) -> None:
        """Send each idle UAV i (with ``can_leave[i]``, if given) towards its next task once that task is
        ready by ``t``: its reference goes from ``pos[i]`` to the task's waypoint."""
        ready = self._compute.ready
        for i, m in enumerate(self.current):
            if m is None and self._next[i] < len(self.plan[i]) and (can_leave is None or can_leave[i]):
                m = self.plan[i][self._next[i]]
                r = ready[m]
                if r is not None and r <= t:
                    self.current[i], self.start[m] = m, t
                    self._next[i] += 1
                    ref.go(i, pos[i], self._outcome.waypoint[m])

    def check_arrivals(
        self,
        t: float,
        pos: np.ndarray,
        vel: np.ndarray,
        ref: Reference,
        ref_done: np.ndarray,
        cfg: ControlConfig,
        can_arrive: Sequence[bool] | None = None,
    ) -> None:
        """Mark UAV i arrived at ``t`` (its sensing then ends ``T_sen`` later) when it flies to a task,
        ``can_arrive[i]`` holds (if given), its speed ``|vel[i]|`` is at most ``cfg.arrive_speed`` and
        ``pos[i]`` is within ``cfg.arrive_tol`` m of the waypoint with its reference ended (``ref_done[i]``);
        or within ``arrive_tol + d_min``, ended or not, if another UAV is closer than ``d_min`` to the
        waypoint (the safety filter would never let it reach it)."""
        ua, ta = self._scenario.uav_array, self._scenario.task_array
        for i, m in enumerate(self.current):
            if (
                m is not None
                and math.isnan(self.arrive[m])
                and (can_arrive is None or can_arrive[i])
                and math.hypot(*vel[i]) <= cfg.arrive_speed
            ):
                gap = np.linalg.norm(pos - ref.goal[i], axis=-1)
                tol = cfg.arrive_tol if ref_done[i] else -1.0
                if np.delete(gap, i).min(initial=math.inf) < cfg.d_min:  # waypoint occupied by another UAV
                    tol = cfg.arrive_tol + cfg.d_min
                if gap[i] <= tol:
                    self.arrive[m] = t
                    self.sensing_done[m] = t + ta[m, TaskCol.DATA] / ua[i, UavCol.SENSE_RATE]

    def times(self) -> PlanTimes:
        """Compute every block still queued and return the walk's :class:`PlanTimes`."""
        self._compute.compute_until(math.inf)
        finish = [math.nan if f is None else f for f in self._compute.finish]
        completed = not any(math.isnan(f) for f in finish)
        return PlanTimes(
            start=tuple(self.start),
            arrive=tuple(self.arrive),
            sensing_done=tuple(self.sensing_done),
            finish=tuple(finish),
            blocks=tuple(tuple(sorted(b)) for b in self._compute.blocks),
            makespan=float(max(finish)) if completed else math.inf,
            timeline_makespan=self._outcome.makespan,
            frames=self.frames,
            n_frames=self.n_frames,
        )


def execute(
    scenario: Scenario,
    decision: Decision,
    outcome: Outcome,
    dt: float = 0.05,
    config: ControlConfig | None = None,
    frame_size: float = 0.5,
    t_max: float | None = None,
) -> Execution:
    """Fly the plan of ``outcome`` with PD + CBF filter and re-time the compute stage on the kinematic times.

    The plan walk is :class:`PlanWalk`'s: each UAV visits its tasks' waypoints ``q_{i->m}`` (the outcome's)
    in the order of the outcome's start times; it leaves for task m once it is idle and m is ready (all
    predecessors finished, kinematically), has arrived when its reference has ended and it is within
    ``arrive_tol`` m (``arrive_tol + d_min`` if another UAV is closer than ``d_min`` to the waypoint, which
    the safety filter would never let it reach) and ``arrive_speed`` m/s of the waypoint, then hovers there
    for ``T_sen = L_m / rho_i``.

    Compute stage: each block of the outcome keeps its transmit time (arrival minus ``C_m^sen``) and its
    compute time, so its arrival is shifted by the task's kinematic ``C_m^sen``; the FCFS queues and ``F_m``
    (eq. eqTaskFinishTimeSystemEn) are then recomputed by the timeline's own compute stage
    (:meth:`~dualgraph.physics.timeline.Timeline.sensed`).
    The compute stage uses the continuous split ratios; the frame ranges (``round(L_m / frame_size)`` frames,
    :func:`assign_frames`) say which images each computing UAV processes.

    The timeline flies at ``v_max`` from the start without acceleration, so the kinematic makespan is
    normally >= the timeline's; it can be shorter only by the arrival tolerance and by FCFS re-orderings.

    Args:
        scenario, decision, outcome: the plan (``outcome`` from :func:`dualgraph.physics.timeline.simulate`
            of ``decision``).
        dt: control step (s); overrides ``config.dt``. config: gains and safety constants.
        frame_size: Mbit per image frame. t_max: stop the flight here (default ``3 T_timeline + 120`` s).
    """
    cfg = replace(config or ControlConfig(), dt=dt)
    ua = scenario.uav_array
    p, v = ua[:, 0:2].copy(), ua[:, 2:4].copy()
    a_max, v_max = ua[:, UavCol.A_MAX].copy(), ua[:, UavCol.V_MAX].copy()
    t_max = 3.0 * outcome.makespan + 120.0 if t_max is None else t_max
    walk = PlanWalk(scenario, decision, outcome, frame_size)
    ref = Reference(p, v_max, cfg.ref_accel * a_max)  # to the current waypoint, or hover where it waits
    t, k, relaxed = 0.0, 0, 0
    ts, ps, vs, us = [], [], [], []
    while not walk.all_sensed and t <= t_max:
        walk.end_sensing(t)
        walk.depart(t, ref, p)
        p_ref, v_ref, ref_done = ref.at()
        walk.check_arrivals(t, p, v, ref, ref_done, cfg)
        if walk.all_sensed:
            break
        u, r = control_step(p, v, p_ref, v_ref, ref.goal, a_max, v_max, cfg)
        ref.advance(p, p_ref, cfg.dt, cfg.lag)
        relaxed += r
        ts.append(t), ps.append(p), vs.append(v), us.append(u)
        p, v = integrate(p, v, u, cfg.dt)
        k += 1
        t = k * cfg.dt
    ts.append(t), ps.append(p), vs.append(v), us.append(np.zeros_like(p))
    times = walk.times()
    traj = Trajectory(np.array(ts), np.stack(ps), np.stack(vs), np.stack(us), relaxed)
    return Execution(
        **vars(times),
        trajectory=traj,
        min_separation=traj.min_separation,
        max_speed=tuple(np.linalg.norm(traj.v, axis=-1).max(axis=0).tolist()),
        max_accel=tuple(np.linalg.norm(traj.u, axis=-1).max(axis=0).tolist()),
        n_relaxed=relaxed,
        completed=not any(math.isnan(f) for f in times.finish),
    )
