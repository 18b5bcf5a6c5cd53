"""The result of a timeline run: :class:`Outcome` (per-task times, per-UAV busy times) and :class:`Block`."""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Any, NamedTuple


class Block(NamedTuple):
    """One computing block of a task: computing UAV ``j``, ``data`` (Mbit), and its times (s)."""

    j: int
    data: float
    arrival: float
    start: float
    finish: float


@dataclass(frozen=True)
class Outcome:
    """Result of a timeline run. Per-task tuples are in task order.

    Attributes:
        start: ``S_m`` (eq. eqTaskStartTimeEn). sensing_done: ``C_m^sen``. finish: ``F_m``
            (eq. eqTaskFinishTimeSystemEn). on_time: ``chi_m`` (eq. eqCompletionIndicatorSystemEn).
        sensing_uav: the UAV that sensed each task. fly_time: ``T_fly``. waypoint: ``q_{i->m}``.
        blocks: per task, its :class:`Block` records sorted by computing UAV.
        makespan: ``T_total = max_m F_m``. n_success: ``sum chi_m``. weighted_success: ``sum w_m chi_m``.
        epoch: the decision epoch in which each task started sensing (0 for one-shot runs).
        n_uavs: N.
    """

    start: tuple[float, ...]
    sensing_done: tuple[float, ...]
    finish: tuple[float, ...]
    on_time: tuple[bool, ...]
    sensing_uav: tuple[int, ...]
    fly_time: tuple[float, ...]
    waypoint: tuple[tuple[float, float], ...]
    blocks: tuple[tuple[Block, ...], ...]
    makespan: float
    n_success: int
    weighted_success: float
    epoch: tuple[int, ...]
    n_uavs: int

    @property
    def mean_completion(self) -> float:
        """Mean task completion time ``mean_m F_m`` (s)."""
        return sum(self.finish) / len(self.finish)

    @cached_property
    def sensing_busy(self) -> tuple[float, ...]:
        """Per UAV: total flight + sensing time (s)."""
        busy = [0.0] * self.n_uavs
        for m, i in enumerate(self.sensing_uav):
            busy[i] += self.sensing_done[m] - self.start[m]
        return tuple(busy)

    @cached_property
    def compute_busy(self) -> tuple[float, ...]:
        """Per UAV: total computing time (s)."""
        busy = [0.0] * self.n_uavs
        for blocks in self.blocks:
            for b in blocks:
                busy[b.j] += b.finish - b.start
        return tuple(busy)

    @cached_property
    def max_queue(self) -> tuple[int, ...]:
        """Per UAV: the most blocks present at once (arrived, not finished; the one in service counts)."""
        out = []
        for j in range(self.n_uavs):
            ev = sorted(
                [(b.arrival, 1) for bl in self.blocks for b in bl if b.j == j]
                + [(b.finish, -1) for bl in self.blocks for b in bl if b.j == j]
            )  # at equal times a finish (-1) precedes an arrival (+1)
            cur = best = 0
            for _, d in ev:
                cur += d
                best = max(best, cur)
            out.append(best)
        return tuple(out)

    @property
    def split_ratio(self) -> float:
        """Fraction of all sensed data computed away from the sensing UAV."""
        total = off = 0.0
        for m, blocks in enumerate(self.blocks):
            for b in blocks:
                total += b.data
                if b.j != self.sensing_uav[m]:
                    off += b.data
        return off / total if total > 0 else 0.0

    def to_dict(self) -> dict[str, Any]:
        """The §9 Outcome JSON form, plus per-UAV statistics."""
        return {
            "makespan": self.makespan,
            "n_success": self.n_success,
            "weighted_success": self.weighted_success,
            "mean_completion": self.mean_completion,
            "tasks": [
                {
                    "uav": self.sensing_uav[m],
                    "start": self.start[m],
                    "sensing_done": self.sensing_done[m],
                    "finish": self.finish[m],
                    "on_time": self.on_time[m],
                    "epoch": self.epoch[m],
                    "blocks": [b._asdict() for b in self.blocks[m]],
                }
                for m in range(len(self.start))
            ],
            "uavs": [
                {"sensing_busy": s, "compute_busy": c, "max_queue": q}
                for s, c, q in zip(self.sensing_busy, self.compute_busy, self.max_queue, strict=True)
            ],
        }
