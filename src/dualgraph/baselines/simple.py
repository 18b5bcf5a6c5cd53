"""Simple baselines: nearest distance, resource priority and random (see :mod:`dualgraph.baselines`)."""

from __future__ import annotations

import numpy as np

from dualgraph.baselines.base import _state
from dualgraph.baselines.method import Method
from dualgraph.baselines.rules import (
    DecisionRule,
    neighbours,
    pending_order,
    random_topology,
    resource_scores,
    split_row,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline, waypoint


class Nearest(Method):
    """Each task to the UAV nearest its circle, from where the UAV will be after its earlier tasks."""

    name = "nearest"

    def __init__(self, rule: DecisionRule | None = None):
        self.rule = rule or DecisionRule()

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        base, pending, assign = _state(scenario, timeline)
        pos = list(base.pos)
        for m in pending_order(scenario, pending):
            cx, cy = scenario.tasks[m].center
            rad = scenario.tasks[m].radius
            wps = [waypoint(px, py, cx, cy, rad) for px, py in pos]
            i = min(range(len(pos)), key=lambda k: (wps[k][2], k))
            assign[m], pos[i] = i, wps[i][:2]
        return self.rule.build(scenario, assign)


class ResourcePriority(Method):
    """Each task to the UAV with the best resource score, discounted by its load."""

    name = "resource"

    def __init__(self, rule: DecisionRule | None = None, load_penalty: float = 1.0):
        self.rule = rule or DecisionRule()
        self.load_penalty = load_penalty

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        base, pending, assign = _state(scenario, timeline)
        r = resource_scores(scenario)
        load = [0] * scenario.n_uavs
        pend = set(pending)
        for m in range(scenario.n_tasks):
            if m not in pend and not base.is_done_by(m, base.now):
                load[assign[m]] += 1
        for m in pending_order(scenario, pending):
            i = max(range(len(load)), key=lambda k: (r[k] / (1.0 + self.load_penalty * load[k]), -k))
            assign[m] = i
            load[i] += 1
        return self.rule.build(scenario, assign)


class RandomBaseline(Method):
    """Uniform assignment, random connected topology, Dirichlet split."""

    name = "random"

    def __init__(self, rng: np.random.Generator | int = 0, p_extra: float = 0.5):
        self.base_seed = rng if isinstance(rng, int) else None
        self.rng = np.random.default_rng(rng) if isinstance(rng, int) else rng
        self.p_extra = p_extra

    def reset(self, seed: int | None = None) -> None:
        if seed is not None and self.base_seed is not None:
            self.rng = np.random.default_rng([self.base_seed, seed])

    def decide(
        self, scenario: Scenario, timeline: Timeline | None = None, rng: np.random.Generator | None = None
    ) -> Decision:
        rng = rng if rng is not None else self.rng
        _, pending, assign = _state(scenario, timeline)
        for m, i in zip(pending, rng.integers(scenario.n_uavs, size=len(pending)), strict=True):
            assign[m] = int(i)
        topo = random_topology(scenario, rng, self.p_extra)
        nb = neighbours(scenario.n_uavs, topo)
        pend = set(pending)
        split = tuple(
            split_row(scenario, "dirichlet" if m in pend else "local", m, i, nb, rng=rng)
            for m, i in enumerate(assign)
        )
        return Decision(assign=tuple(assign), topology=topo, split=split)
