"""Non-learning baselines (DESIGN.md §7): Greedy (paper), nearest distance, resource priority, random,
HEFT-style list scheduling and an exhaustive-assignment oracle. numpy only (no torch / gymnasium).

One interface: a method has a ``name`` and ``decide(scenario, timeline=None) -> Decision``. ``timeline=None``
is the t = 0 state; otherwise the method decides the pending tasks ``timeline.unstarted`` from the state at
``timeline.now`` (UAV positions ``timeline.pos``, availability ``omega_sen`` / ``omega_cmp``, known finishes)
and copies the assignment of started tasks from ``timeline.assign`` (their split rows are rebuilt by the
method's rule so that the decision validates under the new topology; the timeline ignores them anyway).
``act(env)`` / ``__call__(obs, env)`` turn the decision into an env action via ``decision_to_action``.

Pinned rules (topology, split, resource score: see :mod:`dualgraph.baselines.rules`):

- **Task order**: a topological order of the pending tasks, lowest index first among the ready ones (Kahn).
- **Candidate evaluation** (Greedy, HEFT): the *partial* decision (started tasks, the pending tasks placed so
  far and the candidate) is simulated from the current timeline state with the other pending tasks held
  back; the candidate's score is its finish time ``F_m`` (ties: the partial makespan, then lower UAV index).
  Rates: ``rates="allocate"`` (default: :func:`dualgraph.physics.allocation.allocate` on the loads of the
      partial
  decision's pending tasks, as the env allocates; N M calls per decision, ~17 ms for Greedy at N = 5, M = 6)
  or ``rates="estimate"`` (:func:`~dualgraph.baselines.rules.estimate_rates`, equal share of B and P per
  retained out-link; ~10x faster, slightly worse decisions).
- **Greedy**: order above; the (A, X) of its :class:`DecisionRule` (default ``scored`` topology, ``mean``
  split, as in the paper).
- **Nearest**: each task to the UAV nearest to the task circle, measured from where the UAV will be after its
  earlier tasks (its current job's waypoint ``timeline.pos``, then the waypoint of each task given to it in
  this decision); ties: lower index.
- **Resource priority**: each task to ``argmax_i r_i / (1 + load_penalty * n_i)`` with ``r_i`` the resource
  score and ``n_i`` the tasks already on UAV i (given in this decision, or started and not finished at
  ``now``); ``load_penalty = 1`` (so a UAV with twice the score takes about twice the tasks).
- **Random**: uniform assignment, random connected topology, Dirichlet(1) split; ``reset(seed)`` re-seeds it
  per episode from ``(base_seed, seed)``.
- **HEFT**: upward rank ``rank(m) = w_m + max_{s in succ(m)} rank(s)`` with ``w_m`` the mean over UAVs of
  sensing plus computing time ``L_m / rho_i + kappa_i c_m L_m / f_i`` (no inter-task data, so no edge cost);
  tasks by decreasing rank among the ready ones; each to the (UAV, split rule in local/mean/aware) with the
  earliest candidate finish time; ``scored`` topology.
- **Oracle**: every assignment of the pending tasks (``N^P``), each under a fixed :class:`DecisionRule`,
  simulated to the end from the current state with rates from ``allocate`` (loads of the pending tasks);
  best ``w_success * N_succ - w_time * T_total`` (eq. eqTerminalReward's terminal part; ties: lower makespan,
  then the first assignment in lexicographic order). Deterministic for any ``n_jobs``. It is optimal over Y
  for its rule only, and assumes the decision is kept to the end (no later reconfiguration): HEFT, which
  also picks the split, can beat it. The rule defaults to Greedy's, so Greedy's decision is one of those it
  scores and its objective is never lower.
"""

from __future__ import annotations

import itertools
import math
from collections.abc import Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import dataclass
from typing import Any

import numpy as np

from dualgraph.baselines.rules import (
    DecisionRule,
    Pairs,
    Row,
    estimate_rates,
    fork_timeline,
    hold_back,
    make_topology,
    neighbours,
    objective,
    pending_order,
    pending_rates,
    random_topology,
    resource_scores,
    split_row,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline, waypoint

METHOD_NAMES = ("greedy", "nearest", "resource", "random", "heft", "oracle")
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


class HEFT(Method):
    """HEFT-style list scheduling: decreasing upward rank, earliest finish over (UAV, split rule)."""

    name = "heft"

    def __init__(
        self,
        topology: str = "scored",
        splits: Sequence[str] = ("local", "mean", "aware"),
        rates: str = "allocate",
        allocator: str = "kkt",
    ):
        self.topology, self.splits = topology, tuple(splits)
        self.rates, self.allocator = rates, allocator

    @staticmethod
    def upward_rank(scenario: Scenario, tasks: Sequence[int] | None = None) -> list[float]:
        """``rank(m) = w_m + max_{s in succ(m)} rank(s)`` over ``tasks`` (default all), 0 for the others."""
        ua, ta = scenario.uav_array, scenario.task_array
        tasks = range(scenario.n_tasks) if tasks is None else tasks
        keep = set(tasks)
        w = ta[:, 3:4] / ua[None, :, 4] + ua[None, :, 8] * ta[:, 4:5] * ta[:, 3:4] / ua[None, :, 7]  # [M, N]
        w_bar = w.mean(axis=1)
        rank = [0.0] * scenario.n_tasks
        for m in reversed(pending_order(scenario, sorted(keep))):
            rank[m] = float(w_bar[m]) + max((rank[s] for s in scenario.succs[m] if s in keep), default=0.0)
        return rank

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        topo = make_topology(scenario, self.topology)
        nb = neighbours(scenario.n_uavs, topo)
        est = estimate_rates(scenario, topo)
        part = _Partial(scenario, timeline, topo, self.rates, self.allocator)
        rank = self.upward_rank(scenario, part.pending)
        for m in pending_order(scenario, part.pending, priority=[-r for r in rank]):
            best = None
            for i in range(scenario.n_uavs):
                for k, rule in enumerate(self.splits):
                    row = split_row(scenario, rule, m, i, nb, est)
                    key = (*part.try_(m, i, row), i, k, row)
                    if best is None or key[:4] < best[:4]:
                        best = key
            part.commit(m, best[2], best[4])
        return Decision(assign=tuple(part.assign), topology=topo, split=tuple(part.split))


# ---------------------------------------------------------------------------------------------- oracle
@dataclass(frozen=True)
class _OracleJob:
    scenario: Scenario
    base: Timeline
    pending: tuple[int, ...]
    fixed: tuple[int, ...]
    topo: Pairs
    rows: tuple[tuple[Row, ...], ...]
    w_success: float
    w_time: float
    rates: str
    allocator: str

    def assign(self, k: int) -> list[int]:
        """The k-th assignment in lexicographic order (first pending task most significant)."""
        n = self.scenario.n_uavs
        out = list(self.fixed)
        for m in reversed(self.pending):
            k, out[m] = divmod(k, n)
        return out


class _RateCache:
    """``allocate`` rates per transmitter, keyed by the pending tasks it senses.

    The allocation decomposes by transmitter: with a fixed topology the optimal bandwidths do not depend on
    the loads, and the residual distribution of UAV i depends only on its own out-link loads, which under a
    :class:`DecisionRule` are a function of the set of tasks i senses. So ``N 2^P`` allocator calls replace
    ``N^P``; the rates are the same numbers as one ``allocate`` call on the whole decision (tested).
    """

    def __init__(self, job: _OracleJob):
        self.job = job
        self.cache: dict[tuple[int, tuple[int, ...]], dict[tuple[int, int], float]] = {}

    def rates(self, assign: Sequence[int]) -> dict[tuple[int, int], float]:
        job = self.job
        out: dict[tuple[int, int], float] = {}
        for i in range(job.scenario.n_uavs):
            key = (i, tuple(m for m in job.pending if assign[m] == i))
            r = self.cache.get(key)
            if r is None:
                sub = list(job.fixed)
                for m in key[1]:
                    sub[m] = i
                dec = _decision(job.topo, job.rows, sub)
                full = pending_rates(job.scenario, dec, key[1], job.allocator)
                r = {lk: v for lk, v in full.items() if lk[0] == i}
                self.cache[key] = r
            out.update(r)
        return out


def _oracle_chunk(job: _OracleJob, start: int, stop: int) -> tuple[float, float, int]:
    """Best ``(-objective, makespan, k)`` over assignments ``k`` in ``[start, stop)``."""
    est = estimate_rates(job.scenario, job.topo) if job.rates == "estimate" else None
    cache = _RateCache(job)
    best = (math.inf, math.inf, -1)
    for k in range(start, stop):
        assign = job.assign(k)
        split = [job.rows[m][i] for m, i in enumerate(assign)]
        tl = fork_timeline(job.base)
        tl.apply(assign, split, est if est is not None else cache.rates(assign))
        tl.run()
        out = tl.outcome()
        key = (-objective(out, job.w_success, job.w_time), out.makespan, k)
        if key < best:
            best = key
    return best


class Oracle(Method):
    """Exhaustive assignment search under a fixed (A, X) rule (DESIGN.md §7), for ``n_tasks <= max_tasks``.

    Args:
        rule: the topology / split rule (default: Greedy's, ``scored`` + ``mean``).
        max_tasks: largest ``n_tasks`` accepted (``ValueError`` above it).
        n_jobs: worker processes (``ProcessPoolExecutor``); the result does not depend on it.
        w_success, w_time: ``omega_1``, ``omega_2`` of the objective.
        rates: ``"allocate"`` (default: the rates of the env and of
            :func:`~dualgraph.physics.timeline.simulate`) or
            ``"estimate"``.
        allocator: the allocator method.
    """

    name = "oracle"

    def __init__(
        self,
        rule: DecisionRule | None = None,
        max_tasks: int = 6,
        n_jobs: int = 1,
        w_success: float = 1.0,
        w_time: float = 0.05,
        rates: str = "allocate",
        allocator: str = "kkt",
    ):
        if rates not in RATE_MODES:
            raise ValueError(f"rates: must be one of {RATE_MODES}, got {rates!r}")
        if n_jobs < 1:
            raise ValueError(f"n_jobs: must be >= 1, got {n_jobs}")
        self.rule = rule or DecisionRule()
        self.max_tasks, self.n_jobs = max_tasks, n_jobs
        self.w_success, self.w_time = w_success, w_time
        self.rates, self.allocator = rates, allocator

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        if scenario.n_tasks > self.max_tasks:
            raise ValueError(
                f"n_tasks: the oracle enumerates N^M assignments and accepts M <= {self.max_tasks} "
                f"(max_tasks), got {scenario.n_tasks}"
            )
        base, pending, fixed = _state(scenario, timeline)
        topo, rows = self.rule.table(scenario)
        job = _OracleJob(
            scenario, base, tuple(pending), tuple(fixed), topo, tuple(map(tuple, rows)),
            self.w_success, self.w_time, self.rates, self.allocator,
        )  # fmt: skip
        total = scenario.n_uavs ** len(pending)
        if self.n_jobs == 1 or total < 2 * self.n_jobs:
            best = _oracle_chunk(job, 0, total)
        else:
            n_chunks = self.n_jobs  # one rate cache per chunk: few large chunks
            bounds = [total * c // n_chunks for c in range(n_chunks + 1)]
            with ProcessPoolExecutor(max_workers=self.n_jobs) as ex:
                best = min(ex.map(_oracle_chunk, itertools.repeat(job), bounds[:-1], bounds[1:]))
        return _decision(topo, rows, job.assign(best[2]))


def make_method(name: str, **kwargs: Any) -> Method:
    """Build a baseline by name (:data:`METHOD_NAMES`); ``kwargs`` go to its constructor."""
    classes = {
        "greedy": Greedy,
        "nearest": Nearest,
        "resource": ResourcePriority,
        "random": RandomBaseline,
        "heft": HEFT,
        "oracle": Oracle,
    }
    if name not in classes:
        raise ValueError(f"method: must be one of {METHOD_NAMES}, got {name!r}")
    return classes[name](**kwargs)
