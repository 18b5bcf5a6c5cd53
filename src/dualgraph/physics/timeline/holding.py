"""Holding a decision: the one place that turns a decision at an epoch into timeline input and an outcome.

- :func:`pending_allocation`: the allocation a decision gets at an epoch (the pending tasks' loads only).
- :func:`allocate_and_apply`: allocate the decision's pending loads
  (:func:`~dualgraph.physics.decision.pending_loads`: started tasks keep their frozen rows and load no
  link) and apply it to a timeline, in place. The env's step and every look-ahead that re-decides at the
  epochs use it.
- :func:`hold`: the outcome of a decision held fixed to the end from a timeline's state ("fork → allocate
  the pending loads → apply → run → outcome"), leaving that timeline untouched. The env's predictor labels,
  the policy's plans and best-of-K, the oracles and :func:`~dualgraph.physics.timeline.simulate` use it.

A batch evaluator of many decisions from one state takes the same arguments as :func:`hold` (the scenario,
a timeline or ``None``, the decision(s), ``rates`` / ``allocator`` and ``flight_model``) and must give the
same outcomes; :func:`hold` is the reference it is tested against.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING

from dualgraph.physics.allocation import Allocation, allocate
from dualgraph.physics.decision import Decision, pending_loads
from dualgraph.physics.timeline.engine import Timeline
from dualgraph.physics.timeline.outcome import Outcome

if TYPE_CHECKING:
    from dualgraph.physics.scenario import Scenario


def pending_allocation(
    scenario: Scenario, timeline: Timeline, decision: Decision, allocator: str = "kkt"
) -> Allocation:
    """The allocation of ``decision`` at ``timeline``'s epoch: ``allocate`` on the loads of the pending
    tasks only (:func:`~dualgraph.physics.decision.pending_loads`; docs/design.md#environment)."""
    return allocate(scenario, pending_loads(decision, timeline.unstarted), method=allocator)


def allocate_and_apply(
    scenario: Scenario, timeline: Timeline, decision: Decision, allocator: str = "kkt"
) -> Allocation:
    """Allocate ``decision`` on the loads of ``timeline``'s pending tasks and apply it to ``timeline``.

    Args:
        scenario: the instance of ``timeline``.
        timeline: the state at a decision epoch; changed in place (:meth:`Timeline.apply`: started tasks
            keep their decision and rates).
        decision: (Y, A, X) for every task; rows of started tasks are ignored by the allocation (made
            local) and by the timeline.
        allocator: the allocation method of :func:`~dualgraph.physics.allocation.allocate`.

    Returns:
        The :class:`~dualgraph.physics.allocation.Allocation` whose rates were applied.
    """
    alloc = pending_allocation(scenario, timeline, decision, allocator)
    timeline.apply(decision.assign, decision.split, alloc.rates)
    return alloc


def hold(
    scenario: Scenario,
    timeline: Timeline | None,
    decision: Decision,
    *,
    rates: Mapping[tuple[int, int], float] | None = None,
    allocator: str = "kkt",
    flight_model: str = "constant",
) -> Outcome:
    """The outcome of ``decision`` held fixed from ``timeline``'s state to the end (no further epochs).

    Args:
        scenario: the instance.
        timeline: the current state (forked: it is not changed), or ``None`` for t = 0 (a new
            :class:`Timeline` of ``scenario`` with ``flight_model``; a given timeline keeps its own).
        decision: (Y, A, X) for every task; started tasks keep their frozen decision. Not validated (see
            :func:`~dualgraph.physics.timeline.simulate`).
        rates: ``(i, j) -> Mbit/s`` to apply as given; ``None`` allocates the pending loads with
            ``allocator`` (:func:`allocate_and_apply`).
        allocator: the allocation method when ``rates`` is ``None``.
        flight_model: of the new timeline when ``timeline`` is ``None``.

    Returns:
        The :class:`~dualgraph.physics.timeline.Outcome` of the whole run.
    """
    tl = timeline.fork() if timeline is not None else Timeline(scenario, flight_model=flight_model)
    if rates is None:
        allocate_and_apply(scenario, tl, decision, allocator)
    else:
        tl.apply(decision.assign, decision.split, rates)
    tl.run()
    return tl.outcome()
