"""The one interface of all decision methods, :class:`Method`, and the partial-decision helpers shared by
the list-scheduling baselines (see :mod:`dualgraph.baselines`)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from dualgraph.baselines.rules import (
    Pairs,
    Row,
    estimate_rates,
    fork_timeline,
    hold_back,
    pending_rates,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline

METHOD_NAMES = ("greedy", "nearest", "resource", "random", "heft", "heft_all", "oracle", "oracle_greedy")
RATE_MODES = ("estimate", "allocate")


# ---------------------------------------------------------------------------------------------- helpers
class _Partial:
    """Simulates partial decisions from a timeline state, holding back the pending tasks not yet placed."""

    def __init__(
        self, scenario: Scenario, timeline: Timeline | None, topo: Pairs, rates: str, allocator: str
    ):
        if rates not in RATE_MODES:
            raise ValueError(f"rates: must be one of {RATE_MODES}, got {rates!r}")
        self.sc, self.topo, self.allocator = scenario, topo, allocator
        self.base = timeline if timeline is not None else Timeline(scenario)
        self.pending = list(self.base.unstarted)
        self.assign = [int(i) for i in self.base.assign]
        self.split: list[Row] = [((i, 1.0),) for i in self.assign]
        self.active: list[int] = []
        self.est = estimate_rates(scenario, topo) if rates == "estimate" else None

    def try_(self, m: int, i: int, row: Row) -> tuple[float, float]:
        """``(F_m, partial makespan)`` with task m placed on UAV i with split ``row``."""
        old = self.assign[m], self.split[m]
        self.assign[m], self.split[m] = i, row
        active = [*self.active, m]
        rates = self.est
        if rates is None:
            dec = Decision(tuple(self.assign), self.topo, tuple(self.split))
            rates = pending_rates(self.sc, dec, active, self.allocator)
        tl = fork_timeline(self.base)
        tl.apply(self.assign, self.split, rates)
        hold_back(tl, set(tl.unstarted) - set(active))
        tl.run()
        self.assign[m], self.split[m] = old
        return tl.finish[m], max(f for f in tl.finish if f is not None)

    def commit(self, m: int, i: int, row: Row) -> None:
        self.assign[m], self.split[m] = i, row
        self.active.append(m)


def _decision(topo: Pairs, rows: list[list[Row]], assign: Sequence[int]) -> Decision:
    return Decision(
        assign=tuple(int(i) for i in assign),
        topology=topo,
        split=tuple(rows[m][int(i)] for m, i in enumerate(assign)),
    )


def _state(scenario: Scenario, timeline: Timeline | None) -> tuple[Timeline, list[int], list[int]]:
    base = timeline if timeline is not None else Timeline(scenario)
    return base, list(base.unstarted), [int(i) for i in base.assign]


# ---------------------------------------------------------------------------------------------- methods
class Method:
    """Base of every baseline: ``decide`` plus the env adapters."""

    name = "method"

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        raise NotImplementedError

    def reset(self, seed: int | None = None) -> None:
        """Called by the evaluation before each episode; re-seeds randomised methods."""

    def act(self, env: Any) -> dict:
        """The env action for the current epoch of ``env`` (a ``dualgraph/UAVTaskAllocation-v0`` env)."""
        u = env.unwrapped
        return u.decision_to_action(self.decide(u.scenario, u.timeline))

    def __call__(self, obs: Any, env: Any) -> dict:
        return self.act(env)

    def __repr__(self) -> str:
        return f"{type(self).__name__}(name={self.name!r})"
