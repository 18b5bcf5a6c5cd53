"""Greedy (the paper's baseline): each pending task in topological order to the UAV of earliest candidate
finish time (see :mod:`dualgraph.baselines`)."""

from __future__ import annotations

from dualgraph.baselines.base import Method, _decision, _Partial
from dualgraph.baselines.rules import (
    DecisionRule,
    pending_order,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline


class Greedy(Method):
    """Paper's Greedy: tasks in order, each to the UAV with the least candidate completion time."""

    name = "greedy"

    def __init__(self, rule: DecisionRule | None = None, rates: str = "allocate", allocator: str = "kkt"):
        self.rule = rule or DecisionRule()
        self.rates, self.allocator = rates, allocator

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        topo, rows = self.rule.table(scenario)
        part = _Partial(scenario, timeline, topo, self.rates, self.allocator)
        for m in pending_order(scenario, part.pending):
            best = min((*part.try_(m, i, rows[m][i]), i) for i in range(scenario.n_uavs))
            part.commit(m, best[2], rows[m][best[2]])
        return _decision(topo, rows, part.assign)
