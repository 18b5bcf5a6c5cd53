"""Topology and split rules shared by the baselines (docs/design.md#baselines), and the timeline-state
helpers they use
(fork, hold back, pending order, pending-load rates); numpy only.

Pinned rules (all deterministic except the ``random`` ones, which take an explicit generator):

- **Resource score** of UAV i: ``r_i = (f_i/max f + B_i/max B + P_i/max P + v_i/max v) / 4`` in (0, 1], each
  attribute normalised by its maximum over the scenario's UAVs.
- **Link score** of a candidate link: ``s_ij = w * g_hat_ij + (1 - w) * (r_i + r_j) / 2`` with ``w = 0.5`` and
  ``g_hat`` the min-max normalised ``log g_bar`` over the candidate links (1 when all are equal); ``g_bar``
  (eq. eqEquivalentChannelGain) falls with distance, so this is the paper's "distance and resource score".
- **Topologies**: ``all`` = every candidate link; ``scored`` = the maximum spanning tree of ``s`` (Kruskal,
  ties by lower pair) plus, for each UAV, its best-scored incident candidate link not yet retained
  (``extra_links`` per UAV, default 1); ``random`` = the spanning tree of i.i.d. uniform weights plus every
  other candidate link with probability ``p_extra`` (0.5). All three contain a spanning tree of the
  (connected) candidate graph, so ``lambda_2(L(A)) > 0``.
- **Splits** over ``C_{i,m} = {i} ∪ N_i(A)`` (eq. eqSplitRatioConstraint): ``local`` (``x_ii = 1``), ``mean``
  (uniform), ``aware``: ``x_j ∝ 1 / tau_j`` with ``tau_j = [j != i] / R_ij + kappa_j c_m / f_j`` the time one
  Mbit of task m spends in transmission and computation at j. With idle queues a block of fraction ``x_j``
  finishes at ``C_m^sen + x_j L_m tau_j``, so this rule equalises the block finish times (the water-filling
  optimum when every queue is empty). ``R_ij`` is :func:`estimate_rates` (load independent, so the rule is a
  function of (A, Y) only). ``dirichlet``: ``Dirichlet(1, ..., 1)`` over ``C_{i,m}`` (random baseline).
- **Rate estimate** (:func:`estimate_rates`): transmitter i shares ``B_i`` and ``P_i`` equally among its
  retained out-links: ``R_ij = b log2(1 + p g_bar_ij / (N0 b))`` (eq. eqScaCommRate), ``b = B_i / k_i``,
  ``p = P_i / k_i``.
"""

from __future__ import annotations

import heapq
from collections.abc import Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from dualgraph.physics.decision import Decision, pending_loads
from dualgraph.physics.scenario import UavCol

if TYPE_CHECKING:
    from dualgraph.physics.scenario import Scenario
    from dualgraph.physics.timeline import Timeline

Pairs = tuple[tuple[int, int], ...]
Row = tuple[tuple[int, float], ...]

TOPOLOGY_RULES = ("all", "scored", "random")
SPLIT_RULES = ("local", "mean", "aware", "dirichlet")


# ---------------------------------------------------------------------------------------------- scores
def resource_scores(scenario: Scenario) -> np.ndarray:
    """``r_i`` = mean of ``f, B_max, P_max, v_max`` each divided by its maximum over the UAVs. Shape [N]."""
    ua = scenario.uav_array
    cols = ua[:, [UavCol.CPU_FREQ, UavCol.B_MAX, UavCol.P_MAX, UavCol.V_MAX]]  # [N, 4]
    return (cols / cols.max(axis=0)).mean(axis=1)


def link_scores(scenario: Scenario, gain_weight: float = 0.5) -> dict[tuple[int, int], float]:
    """``s_ij`` per candidate pair (i < j): normalised log gain mixed with the endpoints' resource scores."""
    pairs = scenario.candidate_pairs
    if not pairs:
        return {}
    g = scenario.eq_gain_matrix
    logg = np.log(np.array([g[i, j] for i, j in pairs]))
    span = logg.max() - logg.min()
    ghat = (logg - logg.min()) / span if span > 0 else np.ones_like(logg)
    r = resource_scores(scenario)
    return {
        (i, j): float(gain_weight * gh + (1.0 - gain_weight) * 0.5 * (r[i] + r[j]))
        for (i, j), gh in zip(pairs, ghat, strict=True)
    }


# ---------------------------------------------------------------------------------------------- topologies
def spanning_tree(n: int, weights: dict[tuple[int, int], float]) -> set[tuple[int, int]]:
    """Maximum spanning forest by Kruskal (ties: lower pair first) with a union-find."""
    parent = list(range(n))

    def root(a: int) -> int:
        while parent[a] != a:
            parent[a] = parent[parent[a]]
            a = parent[a]
        return a

    tree = set()
    for (i, j), _ in sorted(weights.items(), key=lambda kv: (-kv[1], kv[0])):
        ri, rj = root(i), root(j)
        if ri != rj:
            parent[ri] = rj
            tree.add((i, j))
    return tree


def scored_topology(scenario: Scenario, gain_weight: float = 0.5, extra_links: int = 1) -> Pairs:
    """Maximum spanning tree of the link score plus each UAV's ``extra_links`` best other incident links."""
    s = link_scores(scenario, gain_weight)
    keep = spanning_tree(scenario.n_uavs, s)
    tree = frozenset(keep)
    for i in range(scenario.n_uavs):
        extra = sorted(((-v, p) for p, v in s.items() if i in p and p not in tree))
        keep.update(p for _, p in extra[:extra_links])
    return tuple(sorted(keep))


def random_topology(scenario: Scenario, rng: np.random.Generator, p_extra: float = 0.5) -> Pairs:
    """A random spanning tree of the candidate graph plus each other candidate link with prob. ``p_extra``."""
    pairs = scenario.candidate_pairs
    w = rng.random(len(pairs))
    keep = spanning_tree(scenario.n_uavs, dict(zip(pairs, w.tolist(), strict=True)))
    coins = rng.random(len(pairs))
    keep.update(p for p, c in zip(pairs, coins, strict=True) if p not in keep and c < p_extra)
    return tuple(sorted(keep))


def make_topology(scenario: Scenario, rule: str, rng: np.random.Generator | None = None) -> Pairs:
    """The retained links under ``rule`` in :data:`TOPOLOGY_RULES` (``random`` needs ``rng``)."""
    if rule == "all":
        return scenario.candidate_pairs
    if rule == "scored":
        return scored_topology(scenario)
    if rule == "random":
        if rng is None:
            raise ValueError("topology rule 'random' needs an rng")
        return random_topology(scenario, rng)
    raise ValueError(f"topology: must be one of {TOPOLOGY_RULES}, got {rule!r}")


# ---------------------------------------------------------------------------------------------- rates, splits
def neighbours(n: int, topology: Pairs) -> list[list[int]]:
    out: list[list[int]] = [[] for _ in range(n)]
    for i, j in topology:
        out[i].append(j)
        out[j].append(i)
    return [sorted(x) for x in out]


def estimate_rates(scenario: Scenario, topology: Pairs) -> dict[tuple[int, int], float]:
    """Equal-share rate estimate on every retained directed link (see the module docstring). Mbit/s."""
    nb = neighbours(scenario.n_uavs, topology)
    g = scenario.eq_gain_matrix
    n0 = scenario.params.N0
    out = {}
    for i, u in enumerate(scenario.uavs):
        if not nb[i]:
            continue
        b, p = u.b_max / len(nb[i]), u.p_max / len(nb[i])
        for j in nb[i]:
            out[(i, j)] = float(b * np.log2(1.0 + p * g[i, j] / (n0 * b)))
    return out


def computing_set(i: int, nb: list[list[int]]) -> list[int]:
    """``C_{i,m} = {i} ∪ N_i(A)``, sorted."""
    return sorted({i, *nb[i]})


def _aware_shares(
    scenario: Scenario, i: int, c: list[int], rates: dict[tuple[int, int], float] | None, cyc: np.ndarray
) -> np.ndarray:
    """The ``aware`` rule's shares ``[K, |C|]`` of sensing UAV i over its computing set ``c`` for tasks of
    ``cyc`` ``[K, 1]`` cycles per bit: ``1 / (tx_ij + kappa_j c / f_j)`` over their running (left to right)
    sum, ``tx_ij`` the inverse estimated rate (0 at j = i, infinite without an estimate)."""
    ua, rates = scenario.uav_array, rates or {}
    tx = np.asarray(
        [0.0 if j == i else (1.0 / rates[(i, j)] if rates.get((i, j), 0.0) > 0 else np.inf) for j in c]
    )
    speed = 1.0 / (tx[None, :] + ua[c, UavCol.KAPPA][None, :] * cyc / ua[c, UavCol.CPU_FREQ][None, :])
    return speed / np.add.accumulate(speed, axis=1)[:, -1:]


def split_row(
    scenario: Scenario,
    rule: str,
    m: int,
    i: int,
    nb: list[list[int]],
    rates: dict[tuple[int, int], float] | None = None,
    rng: np.random.Generator | None = None,
) -> Row:
    """Split row of task m sensed by UAV i under ``rule`` in :data:`SPLIT_RULES`; sums to 1 over C_{i,m}.

    ``aware`` uses ``rates`` (default: :func:`estimate_rates` is the caller's job; missing links count as
    infinitely slow); ``dirichlet`` needs ``rng``.
    """
    if rule == "local":
        return ((i, 1.0),)
    c = computing_set(i, nb)
    if rule == "mean":
        return tuple((j, 1.0 / len(c)) for j in c)
    if rule == "aware":
        x = _aware_shares(scenario, i, c, rates, np.asarray([[scenario.tasks[m].cycles_per_bit]]))[0]
    elif rule == "dirichlet":
        if rng is None:
            raise ValueError("split rule 'dirichlet' needs an rng")
        x = rng.dirichlet(np.ones(len(c)))
    else:
        raise ValueError(f"split: must be one of {SPLIT_RULES}, got {rule!r}")
    x = x / x.sum()
    return tuple((j, float(v)) for j, v in zip(c, x, strict=True) if v > 0)


def split_rows(
    scenario: Scenario, rule: str, nb: list[list[int]], rates: dict[tuple[int, int], float] | None = None
) -> list[list[Row]]:
    """:func:`split_row` of every (task m, sensing UAV i) of a deterministic ``rule`` (``local``, ``mean``,
    ``aware``): ``rows[m][i]``, the same rows number for number. ``aware`` takes each UAV's computing set once
    and every task's shares as one array operation (:func:`_aware_shares`, as :func:`split_row` does for one
    task)."""
    n, m_tasks = scenario.n_uavs, scenario.n_tasks
    if rule != "aware":
        return [[split_row(scenario, rule, m, i, nb, rates) for i in range(n)] for m in range(m_tasks)]
    cyc = np.asarray([t.cycles_per_bit for t in scenario.tasks], dtype=float)[:, None]  # [M, 1]
    out: list[list[Row]] = [[() for _ in range(n)] for _ in range(m_tasks)]
    for i in range(n):
        c = computing_set(i, nb)
        x = _aware_shares(scenario, i, c, rates, cyc)
        x = x / x.sum(axis=1, keepdims=True)  # split_row's final normalisation, row by row
        for m, row in enumerate(x.tolist()):
            out[m][i] = tuple((j, v) for j, v in zip(c, row, strict=True) if v > 0)
    return out


@dataclass(frozen=True)
class DecisionRule:
    """A fixed (A, X) rule: the decision for an assignment Y is ``build(scenario, assign)``.

    Deterministic for the topology rules ``all`` / ``scored`` and the split rules ``local`` / ``mean`` /
    ``aware``, so the oracle and the method it is compared with build identical decisions for the same Y.
    """

    topology: str = "scored"
    split: str = "mean"

    def __post_init__(self) -> None:
        if self.topology not in ("all", "scored"):
            raise ValueError(f"topology: a DecisionRule needs 'all' or 'scored', got {self.topology!r}")
        if self.split not in ("local", "mean", "aware"):
            raise ValueError(f"split: a DecisionRule needs 'local', 'mean' or 'aware', got {self.split!r}")

    def table(self, scenario: Scenario) -> tuple[Pairs, list[list[Row]]]:
        """The topology and the split row of every (task m, sensing UAV i): ``rows[m][i]``."""
        topo = make_topology(scenario, self.topology)
        nb = neighbours(scenario.n_uavs, topo)
        rates = estimate_rates(scenario, topo) if self.split == "aware" else None
        return topo, split_rows(scenario, self.split, nb, rates)

    def build(self, scenario: Scenario, assign) -> Decision:
        topo, rows = self.table(scenario)
        return Decision(
            assign=tuple(int(i) for i in assign),
            topology=topo,
            split=tuple(rows[m][int(i)] for m, i in enumerate(assign)),
        )


# ------------------------------------------------------------------------------------------- timeline state
def fork_timeline(tl: Timeline) -> Timeline:
    """An independent copy of a timeline's state (:meth:`Timeline.fork`)."""
    return tl.fork()


def hold_back(tl: Timeline, tasks: set[int]) -> None:
    """Exclude unstarted ``tasks`` from a (forked) timeline's run (:meth:`Timeline.exclude`); tested against
    a run on the sub-scenario."""
    tl.exclude(tasks)


def pending_order(
    scenario: Scenario, pending: Sequence[int], priority: Sequence[float] | None = None
) -> list[int]:
    """Topological order of ``pending`` (Kahn); among ready tasks the lowest ``priority[m]``, then index."""
    pend = set(pending)
    indeg = {m: sum(p in pend for p in scenario.preds[m]) for m in pending}
    key = (lambda m: (priority[m], m)) if priority is not None else (lambda m: (0.0, m))
    heap = [(key(m), m) for m in pending if indeg[m] == 0]
    heapq.heapify(heap)
    out = []
    while heap:
        _, m = heapq.heappop(heap)
        out.append(m)
        for s in scenario.succs[m]:
            if s in pend:
                indeg[s] -= 1
                if indeg[s] == 0:
                    heapq.heappush(heap, (key(s), s))
    return out


def pending_rates(
    scenario: Scenario, decision: Decision, active: Sequence[int], allocator: str = "kkt"
) -> dict[tuple[int, int], float]:
    """``allocate`` on the loads of the ``active`` tasks only (the others are made local: no link data)."""
    from dualgraph.physics.allocation import allocate

    return dict(allocate(scenario, pending_loads(decision, active), method=allocator).rates)
