"""Task-graph adapter (paper Sec. IV-B): a :class:`TaskGraph` becomes the scenario's tasks and deps, and with
UAVs and the candidate graph of docs/design.md#scenario a :class:`~dualgraph.physics.scenario.Scenario`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import replace

import numpy as np

from dualgraph.language.schema import TaskGraph
from dualgraph.physics.generator import ScenarioConfig, candidate_pairs, generate_scenario, make_links
from dualgraph.physics.scenario import UAV, Params, Scenario, Task

FORMATIONS = ("random", "line")


def to_scenario_tasks(graph: TaskGraph) -> tuple[tuple[Task, ...], tuple[tuple[int, int], ...]]:
    """The graph's tasks as :class:`~dualgraph.physics.scenario.Task` records (in graph order) and its deps
    as index
    pairs ``(p, m)`` = "m after p"."""
    tasks = tuple(
        Task(
            center=t.center,
            radius=t.radius,
            data=t.data,
            cycles_per_bit=t.cycles_per_bit,
            weight=t.weight,
            deadline=t.deadline,
        )
        for t in graph.tasks
    )
    return tasks, graph.index_deps()


def build_scenario(
    graph: TaskGraph,
    uavs: Sequence[UAV] | None = None,
    n_uavs: int = 5,
    rng: np.random.Generator | None = None,
    config: ScenarioConfig | None = None,
    formation: str = "random",
    spacing: float = 10.0,
) -> Scenario:
    """A scenario for ``graph``: the given ``uavs``, or ``n_uavs`` drawn like the generator's.

    Args:
        graph: the validated task graph.
        uavs: UAV records to use as they are; otherwise ``n_uavs`` are drawn from ``config``'s ranges with the
            generator's draws (:func:`dualgraph.physics.generator.generate_scenario`; needs ``rng``).
        n_uavs: N when drawing.
        rng: the only randomness (required when ``uavs`` is None).
        config: generator ranges, channel constants, candidate-graph rule (default :class:`ScenarioConfig`).
        formation: drawn UAVs start where the generator puts them (``"random"``, uniform in the area) or in a
            take-off ``"line"`` along the bottom edge of the area, ``spacing`` m apart and centred.
        spacing: the line's spacing (m).

    Returns:
        The scenario; its links are the candidate graph of docs/design.md#scenario over the UAV start
        positions.
    """
    cfg = config or ScenarioConfig()
    if formation not in FORMATIONS:
        raise ValueError(f"formation: must be one of {FORMATIONS}, got {formation!r}")
    if uavs is None:
        if rng is None:
            raise ValueError("rng: a np.random.Generator is required to draw the UAVs")
        if n_uavs < 1:
            raise ValueError(f"n_uavs: must be >= 1, got {n_uavs}")
        drawn = generate_scenario(rng, n_uavs, 1, 0.0, cfg).uavs  # UAVs are the generator's first draws
        if formation == "line":
            x0 = cfg.area[0] / 2 - spacing * (n_uavs - 1) / 2
            drawn = tuple(
                replace(u, pos=(x0 + spacing * k, 0.0), vel=(0.0, 0.0)) for k, u in enumerate(drawn)
            )
        uavs = drawn
    uavs = tuple(uavs)
    if not uavs:
        raise ValueError("uavs: must hold at least one UAV")
    tasks, deps = to_scenario_tasks(graph)
    pos = np.array([u.pos for u in uavs], dtype=float).reshape(len(uavs), 2)
    links = make_links(pos, candidate_pairs(pos, cfg.comm_range, cfg.k_nearest), cfg)
    return Scenario(uavs=uavs, tasks=tasks, deps=deps, links=links, params=Params(N0=cfg.N0, R_min=cfg.R_min))
