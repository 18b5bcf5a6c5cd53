"""Non-learning baselines (DESIGN.md §7) behind one interface, :class:`Method`; :func:`make_method` by
name."""

from __future__ import annotations

from dualgraph.baselines.methods import (
    HEFT,
    METHOD_NAMES,
    RATE_MODES,
    Greedy,
    Method,
    Nearest,
    Oracle,
    RandomBaseline,
    ResourcePriority,
    make_method,
)
from dualgraph.baselines.rules import DecisionRule, objective

__all__ = [
    "DecisionRule",
    "Greedy",
    "HEFT",
    "METHOD_NAMES",
    "Method",
    "Nearest",
    "Oracle",
    "RATE_MODES",
    "RandomBaseline",
    "ResourcePriority",
    "make_method",
    "objective",
]
