"""Greedy (the paper's baseline): each pending task in topological order to the UAV of earliest candidate
finish time (see :mod:`dualgraph.baselines`)."""

from __future__ import annotations

from dualgraph.baselines.base import Progress, _decision, make_partial
from dualgraph.baselines.method import Method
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

    def __init__(
        self,
        rule: DecisionRule | None = None,
        rates: str = "allocate",
        allocator: str = "kkt",
        evaluator: str = "batch",
    ):
        """``evaluator``: ``batch`` (default: each task's candidates in one compiled batch), ``incremental``
        or ``reference`` (one full simulation per candidate); the same decisions (see
        :class:`dualgraph.baselines.base.ReferencePartial`)."""
        self.rule = rule or DecisionRule()
        self.rates, self.allocator, self.evaluator = rates, allocator, evaluator

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        topo, rows = self.rule.table(scenario)
        part = make_partial(self.evaluator, scenario, timeline, topo, self.rates, self.allocator)
        order = pending_order(scenario, part.pending)
        progress = Progress(self.name, len(order))
        for k, m in enumerate(order):
            options = [(i, rows[m][i]) for i in range(scenario.n_uavs)]
            part.commit(m, *options[part.best(m, options)])
            progress.step(k + 1)
        return _decision(topo, rows, part.assign)
