"""Episodes of a method on scenarios, through the env or one-shot, measured as :class:`EpisodeRecord` rows
(the metrics are defined in :mod:`dualgraph.evaluation`)."""

from __future__ import annotations

import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dualgraph.baselines import Method, make_method
from dualgraph.evaluation.records import EpisodeRecord
from dualgraph.evaluation.seeds import TEST_SEEDS, scenario_for_seed
from dualgraph.physics.allocation import Allocation, allocate
from dualgraph.physics.decision import Decision
from dualgraph.physics.objective import DEFAULT_WEIGHTS, is_connected, objective
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Outcome, pending_allocation, simulate


def utilisation(scenario: Scenario, alloc: Any) -> float:
    """Mean over transmitters of ``sum_j p_ij / P_max,i`` for one allocation (0 without links)."""
    used: dict[int, float] = {}
    for (i, _), p in alloc.power.items():
        used[i] = used.get(i, 0.0) + p
    if not used:
        return 0.0
    return float(np.mean([p / scenario.uavs[i].p_max for i, p in used.items()]))


def _pending_plan(decision: Decision, pending: Sequence[int]) -> tuple[tuple, dict]:
    return decision.topology, {m: (decision.assign[m], decision.split[m]) for m in pending}


def _changed(prev: tuple[tuple, dict], cur: tuple[tuple, dict]) -> bool:
    return prev[0] != cur[0] or any(prev[1].get(m) != v for m, v in cur[1].items())


def _record(method, seed, sc, c, reconfigure, out, utils, plans, n_infeasible, reward, times, w1, w2):
    return EpisodeRecord(
        method=method,
        seed=int(seed),
        n_uavs=sc.n_uavs,
        n_tasks=sc.n_tasks,
        complexity=float(c),
        reconfigure=bool(reconfigure),
        n_success=int(out.n_success),
        weighted_success=float(out.weighted_success),
        makespan=float(out.makespan),
        mean_completion=float(out.mean_completion),
        comm_utilisation=float(np.mean(utils)) if utils else 0.0,
        queue_length=float(np.mean(out.max_queue)),
        split_ratio=float(out.split_ratio),
        reconfigurations=len(times) - 1,
        plan_changes=sum(_changed(a, b) for a, b in zip(plans, plans[1:])),
        n_decisions=len(times),
        infeasible_allocations=int(n_infeasible),
        objective=float(objective(out, w1, w2)),
        reward=float(reward),
        decision_time=float(np.mean(times)),
    )


@dataclass(frozen=True)
class Episode:
    """One episode as :func:`play_episode` played it.

    Attributes:
        record: its :class:`EpisodeRecord` (what :func:`run_episode` returns).
        outcome: the :class:`~dualgraph.physics.timeline.Outcome` of the whole episode.
        decisions: the method's decision at each epoch, as it returned it (before the env's action codec).
        allocations: per decision, the allocation of its pending tasks' loads (``comm_utilisation``'s).
    """

    record: EpisodeRecord
    outcome: Outcome
    decisions: tuple[Decision, ...]
    allocations: tuple[Allocation, ...]


def run_episode(
    method: Method,
    scenario: Scenario,
    *,
    seed: int = 0,
    name: str | None = None,
    complexity: float = math.nan,
    through_env: bool = True,
    reconfigure: bool = True,
    env: Any = None,
    allocator: str = "kkt",
    omega: tuple[float, float, float] = DEFAULT_WEIGHTS.as_tuple(),
) -> EpisodeRecord:
    """Run one episode of ``method`` on ``scenario`` and measure it.

    Args:
        method: a :mod:`dualgraph.baselines` method (or anything with ``decide`` / ``reset``).
        scenario: the instance.
        seed: recorded, and passed to ``method.reset`` (re-seeds randomised methods per episode).
        name: the record's method label (default ``method.name``).
        complexity: recorded task-graph complexity.
        through_env: run in the env (epochs, reconfiguration) or decide once and simulate.
        reconfigure: the env's ``reconfigure`` (ignored without the env: one decision).
        env: an existing :class:`~dualgraph.env.UAVTaskAllocationEnv` to reuse (its own settings apply).
        allocator: allocation method.
        omega: ``(omega1, omega2, omega3)`` of the reward.
    """
    return play_episode(
        method, scenario, seed=seed, name=name, complexity=complexity, through_env=through_env,
        reconfigure=reconfigure, env=env, allocator=allocator, omega=omega,
    ).record  # fmt: skip


def play_episode(
    method: Method,
    scenario: Scenario,
    *,
    seed: int = 0,
    name: str | None = None,
    complexity: float = math.nan,
    through_env: bool = True,
    reconfigure: bool = True,
    env: Any = None,
    allocator: str = "kkt",
    omega: tuple[float, float, float] = DEFAULT_WEIGHTS.as_tuple(),
) -> Episode:
    """:func:`run_episode` (the same arguments), returning the whole :class:`Episode`: the record, the outcome
    and every decision with its allocation."""
    w1, w2, w3 = omega
    method.reset(seed)
    label = name or method.name
    sc = scenario
    utils, plans, times, decs, allocs = [], [], [], [], []
    if not through_env:
        t0 = time.perf_counter()
        dec = method.decide(sc)
        times.append(time.perf_counter() - t0)
        alloc = allocate(sc, dec, method=allocator)
        out = simulate(sc, dec, rates=alloc.rates)
        utils.append(utilisation(sc, alloc))
        reward = objective(out, w1, w2) - (0.0 if is_connected(sc.n_uavs, dec.topology) else w3)
        n_inf = int(not alloc.feasible)
        rec = _record(label, seed, sc, complexity, False, out, utils, [], n_inf, reward, times, w1, w2)
        return Episode(rec, out, (dec,), (alloc,))
    if env is None:
        from dualgraph.env import UAVTaskAllocationEnv

        env = UAVTaskAllocationEnv(
            n_uavs=sc.n_uavs,
            n_tasks=sc.n_tasks,
            reconfigure=reconfigure,
            allocator=allocator,
            omega1=w1,
            omega2=w2,
            omega3=w3,
        )
    u = env.unwrapped
    env.reset(seed=seed, options={"scenario": sc})
    reward, done, info = 0.0, False, {}
    while not done:
        tl = u.timeline
        pending = list(tl.unstarted)
        t0 = time.perf_counter()
        dec = method.decide(u.scenario, tl)
        times.append(time.perf_counter() - t0)
        plans.append(_pending_plan(dec, pending))
        alloc = pending_allocation(u.scenario, tl, dec, u.allocator)
        utils.append(utilisation(u.scenario, alloc))
        decs.append(dec)
        allocs.append(alloc)
        _, r, done, _, info = env.step(u.decision_to_action(dec))
        reward += r
    out = info["outcome"]
    n_inf = info["n_infeasible_allocations"]
    rc = u.reconfigure
    rec = _record(label, seed, sc, complexity, rc, out, utils, plans, n_inf, reward, times, w1, w2)
    return Episode(rec, out, tuple(decs), tuple(allocs))


def _as_list(v: Any) -> list:
    return list(v) if isinstance(v, (list, tuple)) else [v]


def evaluate(
    methods: Mapping[str, Method] | Sequence[Method | str],
    *,
    seeds: Iterable[int] = TEST_SEEDS,
    n_uavs: int | Sequence[int] = 5,
    n_tasks: int | Sequence[int] = 6,
    complexity: float | Sequence[float] = 0.5,
    through_env: bool = True,
    reconfigure: bool = True,
    allocator: str = "kkt",
    omega: tuple[float, float, float] = DEFAULT_WEIGHTS.as_tuple(),
) -> list[EpisodeRecord]:
    """Run every method on every (config, seed); configs are the product of the ``n_uavs`` / ``n_tasks`` /
    ``complexity`` lists (scalars are one-element lists).

    Args:
        methods: ``{label: method}``, or methods / names of :data:`~dualgraph.baselines.METHOD_NAMES`.
        seeds: scenario seeds (default :data:`TEST_SEEDS`).
        through_env, reconfigure, allocator, omega: see :func:`run_episode`.

    Returns:
        Records ordered by config, then seed, then method.
    """
    if isinstance(methods, Mapping):
        named = list(methods.items())
    else:
        objs = [make_method(m) if isinstance(m, str) else m for m in methods]
        named = [(m.name, m) for m in objs]
    seeds = list(seeds)
    out = []
    for n in _as_list(n_uavs):
        for m in _as_list(n_tasks):
            env = None
            if through_env:
                from dualgraph.env import UAVTaskAllocationEnv

                w1, w2, w3 = omega
                env = UAVTaskAllocationEnv(
                    n_uavs=n, n_tasks=m, reconfigure=reconfigure, allocator=allocator,
                    omega1=w1, omega2=w2, omega3=w3,
                )  # fmt: skip
            for c in _as_list(complexity):
                for seed in seeds:
                    sc = scenario_for_seed(seed, n, m, c)
                    for label, meth in named:
                        out.append(
                            run_episode(
                                meth,
                                sc,
                                seed=seed,
                                name=label,
                                complexity=c,
                                through_env=through_env,
                                reconfigure=reconfigure,
                                env=env,
                                allocator=allocator,
                                omega=omega,
                            )  # fmt: skip
                        )
    return out
