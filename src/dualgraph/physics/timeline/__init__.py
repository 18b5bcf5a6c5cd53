"""The discrete-event timeline (docs/design.md#timeline): the engine, its :class:`Outcome`, :func:`hold` (a
decision
held fixed to the end from a state), one-shot :func:`simulate` and a slow reference implementation for
equivalence tests."""

from __future__ import annotations

from dualgraph.physics.timeline.engine import FLIGHT_MODELS, Timeline, TimelineState, flight_time, waypoint
from dualgraph.physics.timeline.holding import allocate_and_apply, hold, pending_allocation
from dualgraph.physics.timeline.outcome import Block, Outcome
from dualgraph.physics.timeline.simulate import check_rates, parse_rates, rates_to_list, simulate

__all__ = [
    "FLIGHT_MODELS",
    "Block",
    "Outcome",
    "Timeline",
    "TimelineState",
    "allocate_and_apply",
    "check_rates",
    "flight_time",
    "hold",
    "parse_rates",
    "pending_allocation",
    "rates_to_list",
    "simulate",
    "waypoint",
]
