"""Random scenario generator (docs/design.md#scenario): UAVs, tasks, task DAG of given complexity, candidate
graph.

Every draw comes from the ``np.random.Generator`` passed in; the draw order is fixed, so a seed fixes the
scenario.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from dualgraph.physics.channel import los_probability, path_gain
from dualgraph.physics.scenario import UAV, Link, Params, Scenario, Task


@dataclass(frozen=True)
class ScenarioConfig:
    """Ranges of the generator (paper Table 1; the rest are docs/design.md#scenario defaults). Ranges are
    ``(lo, hi)``
    for ``U(lo, hi)``."""

    area: tuple[float, float] = (100.0, 100.0)
    v_max: tuple[float, float] = (7.0, 14.0)
    cpu_freq: tuple[float, float] = (6.0, 14.0)
    b_max: tuple[float, float] = (18.0, 42.0)
    p_max: tuple[float, float] = (0.65, 1.65)
    data: tuple[float, float] = (5.0, 16.0)
    cycles_per_bit: tuple[float, float] = (3.0, 10.0)
    deadline: tuple[float, float] = (24.0, 58.0)
    radius: tuple[float, float] = (2.0, 6.0)
    kappa: tuple[float, float] = (1.0, 1.0)
    sense_rate: float = 8.0
    a_max: float = 4.0
    weight: float = 1.0
    N0: float = 0.018
    R_min: float = 0.10
    beta0: float = 1e4
    alpha: float = 2.0
    d_los: float = 150.0
    comm_range: float = 60.0
    k_nearest: int = 2


def n_dag_edges(n_tasks: int, complexity: float) -> int:
    """Implements eq. eqTaskComplexity inverted: ``round(C * M (M - 1) / 2)`` edges, rounding half up
    (within 1e-9)."""
    if not 0.0 <= complexity <= 1.0:
        raise ValueError(f"complexity: must be in [0, 1], got {complexity!r}")
    pairs = n_tasks * (n_tasks - 1) // 2
    # 1e-9 absorbs float error in C * P (0.95 * 630 = 598.4999...): the intended half rounds up
    return min(pairs, int(math.floor(complexity * pairs + 0.5 + 1e-9)))


def random_dag(n_tasks: int, complexity: float, rng: np.random.Generator) -> tuple[tuple[int, int], ...]:
    """A DAG with exactly ``n_dag_edges(M, C)`` edges drawn uniformly among the pairs ``(u before v)`` of a
    random topological order (docs/design.md#scenario). Edges are returned sorted."""
    k = n_dag_edges(n_tasks, complexity)
    order = rng.permutation(n_tasks)
    iu, ju = np.triu_indices(n_tasks, 1)
    pick = rng.choice(len(iu), size=k, replace=False) if k else np.empty(0, dtype=int)
    edges = sorted((int(order[iu[e]]), int(order[ju[e]])) for e in pick)
    return tuple(edges)


def candidate_pairs(pos: np.ndarray, comm_range: float = 60.0, k_nearest: int = 2) -> list[tuple[int, int]]:
    """Candidate links: pairs within ``comm_range``, plus each UAV's ``k_nearest`` neighbours; then, while
    disconnected, the shortest link between two components is added (so lambda_2 > 0). Sorted pairs."""
    n = len(pos)
    d = np.linalg.norm(pos[:, None, :] - pos[None, :, :], axis=-1)
    adj = d <= comm_range
    np.fill_diagonal(adj, False)
    if n > 1:
        order = np.argsort(d + np.diag(np.full(n, np.inf)), axis=1, kind="stable")[:, : min(k_nearest, n - 1)]
        for i in range(n):
            adj[i, order[i]] = True
    adj |= adj.T
    comp = _components(adj)
    while comp.max() > 0:
        other = comp[:, None] != comp[None, :]
        dd = np.where(other, d, np.inf)
        i, j = np.unravel_index(int(np.argmin(dd)), dd.shape)  # type: ignore[assignment]
        adj[i, j] = adj[j, i] = True
        comp = _components(adj)
    iu, ju = np.nonzero(np.triu(adj, 1))
    return list(zip(iu.tolist(), ju.tolist(), strict=True))


def _components(adj: np.ndarray) -> np.ndarray:
    n = len(adj)
    comp = np.full(n, -1)
    c = 0
    for s in range(n):
        if comp[s] >= 0:
            continue
        stack = [s]
        comp[s] = c
        while stack:
            v = stack.pop()
            for w in np.flatnonzero(adj[v]):
                if comp[w] < 0:
                    comp[w] = c
                    stack.append(w)  # type: ignore[arg-type]
        c += 1
    return comp


def make_links(pos: np.ndarray, pairs: list[tuple[int, int]], cfg: ScenarioConfig) -> tuple[Link, ...]:
    """Channel on each candidate pair: ``g = beta0 d^-alpha`` (d >= 1 m), ``rho_LOS = exp(-d/d_LOS)``."""
    out = []
    for i, j in pairs:
        d = float(np.linalg.norm(pos[i] - pos[j]))
        g = float(path_gain(d, cfg.beta0, cfg.alpha))
        los = float(los_probability(d, cfg.d_los))
        out.append(Link(i=i, j=j, gain=g, los=los))
    return tuple(out)


def generate_scenario(
    rng: np.random.Generator,
    n_uavs: int = 5,
    n_tasks: int = 6,
    complexity: float = 0.5,
    config: ScenarioConfig | None = None,
) -> Scenario:
    """Draw a scenario. UAVs start uniform in the area at rest; tasks are uniform in the area.

    Args:
        rng: the only source of randomness.
        n_uavs: N >= 1.
        n_tasks: M >= 1.
        complexity: task-graph complexity C in [0, 1] (eq. eqTaskComplexity).
        config: ranges; defaults to :class:`ScenarioConfig`.
    """
    cfg = config or ScenarioConfig()
    if n_uavs < 1:
        raise ValueError(f"n_uavs: must be >= 1, got {n_uavs}")
    if n_tasks < 1:
        raise ValueError(f"n_tasks: must be >= 1, got {n_tasks}")
    ax, ay = cfg.area

    def u(lo_hi: tuple[float, float], size: int) -> np.ndarray:
        return rng.uniform(lo_hi[0], lo_hi[1], size=size)

    pos = np.column_stack([rng.uniform(0, ax, n_uavs), rng.uniform(0, ay, n_uavs)])
    v_max, f, b, p, kap = (u(r, n_uavs) for r in (cfg.v_max, cfg.cpu_freq, cfg.b_max, cfg.p_max, cfg.kappa))
    uavs = tuple(
        UAV(
            pos=(float(pos[i, 0]), float(pos[i, 1])),
            vel=(0.0, 0.0),
            sense_rate=cfg.sense_rate,
            p_max=float(p[i]),
            b_max=float(b[i]),
            cpu_freq=float(f[i]),
            kappa=float(kap[i]),
            v_max=float(v_max[i]),
            a_max=cfg.a_max,
        )
        for i in range(n_uavs)
    )
    centers = np.column_stack([rng.uniform(0, ax, n_tasks), rng.uniform(0, ay, n_tasks)])
    rad, data, cyc, dl = (u(r, n_tasks) for r in (cfg.radius, cfg.data, cfg.cycles_per_bit, cfg.deadline))
    tasks = tuple(
        Task(
            center=(float(centers[m, 0]), float(centers[m, 1])),
            radius=float(rad[m]),
            data=float(data[m]),
            cycles_per_bit=float(cyc[m]),
            weight=cfg.weight,
            deadline=float(dl[m]),
        )
        for m in range(n_tasks)
    )
    deps = random_dag(n_tasks, complexity, rng)
    links = make_links(pos, candidate_pairs(pos, cfg.comm_range, cfg.k_nearest), cfg)
    return Scenario(uavs=uavs, tasks=tasks, deps=deps, links=links, params=Params(N0=cfg.N0, R_min=cfg.R_min))
