"""dualgraph: dual-graph multi-UAV task allocation (scenarios, allocator, timeline, environment, policy).

The physical model imports only numpy / scipy / networkx / cvxpy; the environment adds gymnasium and the
learning code torch, each imported only when used.
"""

from __future__ import annotations

from dualgraph.physics.decision import Decision, mean_split_decision
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.generator import ScenarioConfig, generate_scenario
from dualgraph.physics.scenario import UAV, Link, Params, Scenario, Task, load_scenario
from dualgraph.physics.timeline import Block, Outcome, Timeline, simulate

__all__ = [
    "UAV",
    "Block",
    "Decision",
    "Link",
    "Outcome",
    "Params",
    "Scenario",
    "ScenarioConfig",
    "Task",
    "Timeline",
    "ValidationError",
    "allocate",
    "generate_scenario",
    "load_scenario",
    "mean_split_decision",
    "simulate",
]
__version__ = "0.1.0"


def __getattr__(name: str):
    if name == "allocate":  # cvxpy is imported lazily: the timeline alone stays light
        from dualgraph.physics.allocation import allocate

        return allocate
    raise AttributeError(f"module 'dualgraph' has no attribute {name!r}")
