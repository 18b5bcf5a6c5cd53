"""HEFT-style list scheduling: upward rank, earliest candidate finish time over (UAV, split rule)."""

from __future__ import annotations

from collections.abc import Sequence

from dualgraph.baselines.base import Progress, make_partial
from dualgraph.baselines.method import Method
from dualgraph.baselines.rules import (
    DecisionRule,
    Pairs,
    Row,
    estimate_rates,
    make_topology,
    neighbours,
    pending_order,
    split_row,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.scenario import Scenario, TaskCol, UavCol
from dualgraph.physics.timeline import Timeline


class HEFT(Method):
    """HEFT-style list scheduling: decreasing upward rank, earliest finish over (UAV, split rule)."""

    name = "heft"

    def __init__(
        self,
        topology: str = "scored",
        splits: Sequence[str] = ("local", "mean", "aware"),
        rates: str = "allocate",
        allocator: str = "kkt",
        evaluator: str = "batch",
    ):
        """``evaluator``: ``batch`` (default: each task's candidates in one compiled batch), ``incremental``
        or ``reference`` (one full simulation per candidate); the same decisions (see
        :class:`dualgraph.baselines.base.ReferencePartial`)."""
        self.topology, self.splits = topology, tuple(splits)
        self.rates, self.allocator, self.evaluator = rates, allocator, evaluator

    @staticmethod
    def upward_rank(scenario: Scenario, tasks: Sequence[int] | None = None) -> list[float]:
        """``rank(m) = w_m + max_{s in succ(m)} rank(s)`` over ``tasks`` (default all), 0 for the others."""
        ua, ta = scenario.uav_array, scenario.task_array
        tasks = range(scenario.n_tasks) if tasks is None else tasks
        keep = set(tasks)
        data, cyc = ta[:, [TaskCol.DATA]], ta[:, [TaskCol.CYCLES_PER_BIT]]  # [M, 1]
        rho, kappa, f = (ua[None, :, c] for c in (UavCol.SENSE_RATE, UavCol.KAPPA, UavCol.CPU_FREQ))  # [1, N]
        w = data / rho + kappa * cyc * data / f  # [M, N]
        w_bar = w.mean(axis=1)
        rank = [0.0] * scenario.n_tasks
        for m in reversed(pending_order(scenario, sorted(keep))):
            rank[m] = float(w_bar[m]) + max((rank[s] for s in scenario.succs[m] if s in keep), default=0.0)
        return rank

    def _rule(self, split: str) -> DecisionRule:
        return DecisionRule(self.topology, split)

    def options(self, scenario: Scenario) -> tuple[Pairs, list[list[tuple[int, Row]]]]:
        """The topology and, per task, the candidates ``(UAV, split row)`` in (UAV, split rule) order: ties
        in (F_m, makespan) go to the lower (i, k). They depend on the scenario only (the split rows on the
        topology and the rate estimate), so they are kept per scenario (:meth:`Scenario.memo`)."""

        def build(sc: Scenario) -> tuple[Pairs, list[list[tuple[int, Row]]]]:
            if self.topology in ("all", "scored") and set(self.splits) <= {"local", "mean", "aware"}:
                # the rule tables (memoised per scenario, shared with the searches that score the same rule)
                tables = [sc.memo(("rule_table", r), r.table) for r in map(self._rule, self.splits)]
                topo = tables[0][0] if tables else make_topology(sc, self.topology)
                rows = [
                    [(i, t[1][m][i]) for i in range(sc.n_uavs) for t in tables] for m in range(sc.n_tasks)
                ]
                return topo, rows
            topo = make_topology(sc, self.topology)  # other rules: each row by split_row (its errors)
            nb = neighbours(sc.n_uavs, topo)
            est = estimate_rates(sc, topo)
            rows = [
                [(i, split_row(sc, rule, m, i, nb, est)) for i in range(sc.n_uavs) for rule in self.splits]
                for m in range(sc.n_tasks)
            ]
            return topo, rows

        return scenario.memo(("heft_options", self.topology, self.splits), build)

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        topo, options = self.options(scenario)
        part = make_partial(self.evaluator, scenario, timeline, topo, self.rates, self.allocator)
        rank = self.upward_rank(scenario, part.pending)
        order = pending_order(scenario, part.pending, priority=[-r for r in rank])
        progress = Progress(self.name, len(order))
        for done, m in enumerate(order):
            part.commit(m, *options[m][part.best(m, options[m])])
            progress.step(done + 1)
        return Decision(assign=tuple(part.assign), topology=topo, split=tuple(part.split))
