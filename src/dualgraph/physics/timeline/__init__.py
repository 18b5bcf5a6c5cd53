"""The discrete-event timeline (DESIGN.md §4): the engine, its :class:`Outcome`, one-shot :func:`simulate`
and a slow reference implementation for equivalence tests."""

from __future__ import annotations

from dualgraph.physics.timeline.engine import FLIGHT_MODELS, Timeline, TimelineState, flight_time, waypoint
from dualgraph.physics.timeline.outcome import Block, Outcome
from dualgraph.physics.timeline.simulate import check_rates, parse_rates, rates_to_list, simulate

__all__ = [
    "FLIGHT_MODELS",
    "Block",
    "Outcome",
    "Timeline",
    "TimelineState",
    "check_rates",
    "flight_time",
    "parse_rates",
    "rates_to_list",
    "simulate",
    "waypoint",
]
