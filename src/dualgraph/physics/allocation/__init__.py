"""Communication resource allocation (paper Sec. "Communication Resource Allocation",
docs/design.md#allocation).

Per transmitter ``i`` over its retained directed out-links (eq. eqActiveTxLinkSet):
``min sum_j p_ij  s.t.  p_ij >= pmin(b_ij) (eq. eqPowerLowerBound),  sum_j b_ij <= B_i,  sum_j p_ij <= P_i``.
``pmin`` is convex and decreasing, so the optimum has ``sum b = B_i``, ``p = pmin(b)``; the power budget never
binds it and only decides feasibility (``kkt`` / ``exact`` check it afterwards, ``sca`` keeps it in its LP as
eq. eqScaSubproblem does). The residual budgets then go to the data-carrying links (eq.
eqResidualDistribution) and the final rates follow from eq. eqScaCommRate. Methods: ``kkt`` (default; exact
optimum from stationarity by a joint Newton iteration, no cvxpy: in plain Python floats up to
``_SMALL_LINKS`` directed links, where numpy's per-call overhead would dominate, vectorised over all links in
numpy above; both paths agree to ~1e-13), ``exact`` (cvxpy + Clarabel, exponential cones; verification) and
``sca`` (the paper's SCA, one cached DPP LP for all transmitters). The kernels live in
:mod:`dualgraph.physics.allocation.kkt` and :mod:`dualgraph.physics.allocation.cvx`; this module validates,
prepares the links and loads, and distributes the residual budgets (on arrays:
:mod:`dualgraph.physics.allocation.arrays`).

Pinned choices: a transmitter without retained out-links has no entry anywhere. An infeasible transmitter
(optimal ``sum pmin > P_i``) never raises: its powers are scaled down proportionally to ``sum p = P_i``
(rates fall below ``R_min``), it gets no residual, is marked infeasible and its ``min_power`` is still the
optimal ``sum pmin``. Solver failures of ``exact`` / ``sca`` are reported in ``messages`` and fall back to
``kkt``. cvxpy is imported only by ``exact`` / ``sca``. Units (docs/design.md#units): MHz, W, W/MHz, Mbit,
Mbit/s.
"""

from __future__ import annotations

import math
import operator
from collections.abc import Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from dualgraph.physics.allocation import arrays
from dualgraph.physics.allocation.arrays import (
    ALLOCATORS,
    DEFAULT_EPS,
    METHODS,
    AllocationArrays,
    _check_options,
    allocate_arrays,
)
from dualgraph.physics.allocation.kkt import allocate_scalar
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.scenario import TaskCol, UavCol
from dualgraph.physics.validation import require_int, require_number

if TYPE_CHECKING:
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.scenario import Scenario

__all__ = [
    "ALLOCATORS",
    "DEFAULT_EPS",
    "METHODS",
    "Allocation",
    "AllocationArrays",
    "allocate",
    "allocate_arrays",
    "directed_links",
    "link_loads",
    "rates_to_list",
]


@dataclass(frozen=True)
class Allocation:
    """Bandwidth (MHz), power (W) and rate (Mbit/s) per retained directed link ``(tx, rx)``."""

    rates: dict[tuple[int, int], float]
    bandwidth: dict[tuple[int, int], float]
    power: dict[tuple[int, int], float]
    min_power: dict[int, float]
    feasible_by_uav: dict[int, bool]
    method: str
    messages: tuple[str, ...] = ()
    iterations: int = 0

    @property
    def feasible(self) -> bool:
        """Every transmitter meets ``R_min`` within its power budget (``True`` without links)."""
        return all(self.feasible_by_uav.values())

    def rates_list(self) -> list[dict]:
        """Rates in the docs/cli.md#file-formats format ``[{"i", "j", "rate"}]``, sorted by ``(i, j)``."""
        return rates_to_list(self.rates)

    def to_dict(self) -> dict[str, Any]:
        """JSON-able form (rates list; ``min_power`` and ``feasible_by_uav`` with string keys)."""
        return {
            "rates": self.rates_list(),
            "min_power": {str(i): float(v) for i, v in sorted(self.min_power.items())},
            "feasible": bool(self.feasible),
            "feasible_by_uav": {str(i): bool(v) for i, v in sorted(self.feasible_by_uav.items())},
            "method": self.method,
            "messages": list(self.messages),
            "iterations": int(self.iterations),
        }


def rates_to_list(rates: Mapping[tuple[int, int], float]) -> list[dict[str, Any]]:
    """``{(i, j): rate}`` to the §9 list form, sorted by ``(i, j)``."""
    return [{"i": i, "j": j, "rate": r} for (i, j), r in sorted(rates.items())]


def link_loads(scenario: Scenario, decision: Decision) -> np.ndarray:
    """Implements eq. eqLinkDataAmount: ``D[i, j]`` (Mbit) sent by sensing UAV i to computing UAV j != i.

    ``D[i, j] = sum over tasks m with assign[m] == i of x_{m,j} L_m``; the diagonal is 0. Shape ``[N, N]``.
    """
    n, m = scenario.n_uavs, scenario.n_tasks
    y = np.zeros((m, n))
    y[np.arange(m), np.asarray(decision.assign, dtype=int)] = 1.0
    d = y.T @ (_split_matrix(decision, n) * scenario.task_array[:, TaskCol.DATA][:, None])
    np.fill_diagonal(d, 0.0)
    return d


def _split_matrix(decision: Decision, n: int) -> np.ndarray:
    """``decision.split_matrix(n)`` by one ``np.add.at`` (same sums, same order) for integer keys."""
    rows = decision.split
    js = np.asarray([j for row in rows for j, _ in row])
    if js.dtype.kind != "i":  # no entries, or keys that are not integers: numpy's own indexing rules
        return decision.split_matrix(n)
    x = np.zeros((len(rows), n))
    np.add.at(x, ([m for m, row in enumerate(rows) for _ in row], js), [v for row in rows for _, v in row])  # type: ignore[arg-type]
    return x


def directed_links(decision: Decision) -> np.ndarray:
    """Implements eq. eqActiveTxLinkSet: both directions of every retained link, sorted, ``[L, 2]``."""
    pairs = np.asarray(decision.topology, dtype=int).reshape(-1, 2)
    base = int(pairs.max(initial=0)) + 1
    keys = np.unique(np.concatenate([pairs[:, 0] * base + pairs[:, 1], pairs[:, 1] * base + pairs[:, 0]]))
    keys = keys[keys // base != keys % base]
    return np.column_stack([keys // base, keys % base]).astype(int)


class _Static:
    """Per-scenario plain-float views for the scalar ``kkt`` path (kept by `Scenario.memo`)."""

    def __init__(self, scenario: Scenario):
        prm, ua = scenario.params, scenario.uav_array
        self.n, self.m = scenario.n_uavs, scenario.n_tasks
        self.n0, self.r_min = float(prm.N0), float(prm.R_min)
        self.b_max, self.p_max = ua[:, UavCol.B_MAX].tolist(), ua[:, UavCol.P_MAX].tolist()
        self.tx_ok = [
            0 < b < math.inf and 0 <= p < math.inf for b, p in zip(self.b_max, self.p_max, strict=True)
        ]
        self.data = scenario.task_array[:, TaskCol.DATA].tolist()
        finite = [self.n0, self.r_min, *self.data]
        self.usable = self.n0 > 0 and self.r_min > 0 and all(-math.inf < v < math.inf for v in finite)
        self.g = scenario.eq_gain_matrix.tolist()
        # per candidate link (g_bar > 0, finite): N0 / g_bar, its log and square root; None elsewhere
        self.c = [[self.n0 / v if 0 < v < math.inf else None for v in row] for row in self.g]
        self.lc = [[None if v is None else math.log(v) for v in row] for row in self.c]
        self.root = [[None if v is None else math.sqrt(v) for v in row] for row in self.c]


def _prepare(scenario: Scenario, decision: Decision) -> tuple | None:
    """Directed links (eq. eqActiveTxLinkSet) and their loads (eq. eqLinkDataAmount) in plain Python.

    The same values as :func:`directed_links` / :func:`link_loads` from the decision's tuples, without numpy.
    Returns ``(links, g, c, lc, root, loads, groups, total, kept)``: links sorted, their ``g_bar``,
    ``N0 / g_bar``, its log and square root, loads, ``(tx, start, stop, B, P)`` per transmitter, the data sent
    over all (also non-retained) pairs and over the retained links; or ``None`` for anything unusual
    (indices out of range or not integers, non-candidate links, negative or non-finite loads, budgets or
    parameters): the numpy path then handles it and raises the errors.
    """
    st = scenario.memo("allocation", _Static)
    n, index, inf = st.n, operator.index, math.inf
    if not st.usable or len(decision.assign) != st.m or len(decision.split) != st.m:
        return None
    try:
        pairs = set()
        for i, j in decision.topology:
            i, j = index(i), index(j)
            if not (0 <= i < n and 0 <= j < n):
                return None
            if i != j:
                pairs.add((i, j))
                pairs.add((j, i))
        sent: dict[tuple[int, int], float] = {}
        total = 0.0
        for i, row, lm in zip(decision.assign, decision.split, st.data, strict=True):
            i = index(i)
            if not 0 <= i < n:
                return None
            for j, x in row:
                j = index(j)
                if not (0 <= j < n and -inf < x < inf):
                    return None
                if j != i:
                    v = x * lm
                    sent[i, j] = sent.get((i, j), 0.0) + v
                    total += v
    except (TypeError, ValueError):
        return None
    links = sorted(pairs)
    g, c, lc, root, loads, groups = [], [], [], [], [], []
    kept, start, last = 0.0, 0, -1
    for k, (i, j) in enumerate(links):
        cij, d = st.c[i][j], sent.get((i, j), 0.0)
        if cij is None or not 0 <= d < inf or not st.tx_ok[i]:
            return None
        if i != last:
            if last >= 0:
                groups.append((last, start, k, st.b_max[last], st.p_max[last]))
            start, last = k, i
        g.append(st.g[i][j])
        c.append(cij)
        lc.append(st.lc[i][j])
        root.append(st.root[i][j])
        loads.append(d)
        kept += d
    if last >= 0:
        groups.append((last, start, len(links), st.b_max[last], st.p_max[last]))
    return links, g, c, lc, root, loads, groups, total, kept


def allocate(scenario: Scenario, decision: Decision, method: str = "kkt", **options: Any) -> Allocation:
    """Allocate bandwidth and power on both directions of every retained link of ``decision``
    (docs/design.md#allocation).

    Args:
        scenario: gains ``eq_gain_matrix``, budgets ``b_max`` / ``p_max``, ``N0``, ``R_min``, task data.
        decision: assignment and split (for the loads of eq. eqLinkDataAmount) and the retained topology.
        method: ``"kkt"`` (default), ``"exact"`` or ``"sca"``.
        **options: see :func:`allocate_arrays`.

    Returns:
        :class:`Allocation` with an entry per directed retained link and per transmitting UAV.

    Raises:
        ValueError: unknown ``method`` / option, a retained link that is not a candidate link, or (a
            :class:`~dualgraph.physics.errors.ValidationError`) an index out of range or not an integer.
    """
    _check_options(method, options)
    prep = _prepare(scenario, decision) if 2 * len(decision.topology) <= arrays._SMALL_LINKS else None
    if prep is None:  # large or unusual input: the numpy path (which also raises the errors)
        _check_indices(scenario, decision)
        links = directed_links(decision)
        i, j = links[:, 0], links[:, 1]
        g = scenario.eq_gain_matrix[i, j]
        if np.any(g <= 0):
            k = int(np.argmax(g <= 0))
            raise ValueError(f"decision.topology: ({i[k]}, {j[k]}) is not a candidate link (g_bar = 0)")
        load_matrix = link_loads(scenario, decision)
        loads = load_matrix[i, j]
        total, kept = float(load_matrix.sum()), float(loads.sum())
        keys, tx = list(zip(i.tolist(), j.tolist(), strict=True)), i
    else:
        keys, g, c, lc, root, loads, groups, total, kept = prep
        if method == "kkt" and len(keys) <= arrays._SMALL_LINKS:
            st, eps = scenario.memo("allocation", _Static), options.get("eps", DEFAULT_EPS)
            if isinstance(eps, (int, float)) and eps >= 0:
                out = allocate_scalar(g, c, lc, root, loads, groups, st.n0, st.r_min, float(eps))
                if out is not None:
                    b_fin, p_fin, r_fin, _, _, mins, oks, messages = out
                    txs = [grp[0] for grp in groups]
                    return Allocation(
                        rates=dict(zip(keys, r_fin, strict=True)),
                        bandwidth=dict(zip(keys, b_fin, strict=True)),
                        power=dict(zip(keys, p_fin, strict=True)),
                        min_power=dict(zip(txs, mins, strict=True)),
                        feasible_by_uav=dict(zip(txs, oks, strict=True)),
                        method="kkt",
                        messages=(*messages, *_stray(total, kept)),
                    )
        tx = np.array([k[0] for k in keys], dtype=int)
    ua, prm = scenario.uav_array, scenario.params
    raw = allocate_arrays(
        g, tx, ua[:, UavCol.B_MAX], ua[:, UavCol.P_MAX], prm.N0, prm.R_min, loads, method, **options
    )
    active = np.flatnonzero(raw.has_links).tolist()
    return Allocation(
        rates=dict(zip(keys, raw.rates.tolist(), strict=True)),
        bandwidth=dict(zip(keys, raw.bandwidth.tolist(), strict=True)),
        power=dict(zip(keys, raw.power.tolist(), strict=True)),
        min_power={k: float(raw.min_power[k]) for k in active},
        feasible_by_uav={k: bool(raw.feasible[k]) for k in active},
        method=raw.method,
        messages=(*raw.messages, *_stray(total, kept)),
        iterations=raw.iterations,
    )


def _check_indices(scenario: Scenario, decision: Decision) -> None:
    """Raise :class:`ValidationError` naming the entry unless every index of ``decision`` is an integer UAV
    index of ``scenario`` and it has one assignment and split row per task (what numpy would index with)."""
    n, m = scenario.n_uavs, scenario.n_tasks
    if len(decision.assign) != m or len(decision.split) != m:
        raise ValidationError(
            "decision",
            f"needs {m} assign entries and split rows, got {len(decision.assign)} / {len(decision.split)}",
        )
    for k, i in enumerate(decision.assign):
        require_int(i, f"decision.assign[{k}]", 0, n)
    for k, pair in enumerate(decision.topology):
        if not (isinstance(pair, (tuple, list)) and len(pair) == 2):
            raise ValidationError(f"decision.topology[{k}]", f"must be a pair (i, j), got {pair!r}")
        require_int(pair[0], f"decision.topology[{k}][0]", 0, n)
        require_int(pair[1], f"decision.topology[{k}][1]", 0, n)
    for k, row in enumerate(decision.split):
        if not isinstance(row, (tuple, list)):
            raise ValidationError(f"decision.split[{k}]", f"must be a sequence of (j, x) pairs, got {row!r}")
        for entry in row:
            if not (isinstance(entry, (tuple, list)) and len(entry) == 2):
                raise ValidationError(f"decision.split[{k}]", f"must hold (j, x) pairs, got {entry!r}")
            require_int(entry[0], f"decision.split[{k}].{entry[0]}", 0, n)
            require_number(entry[1], f"decision.split[{k}].{entry[0]}")


def _stray(total: float, kept: float) -> tuple[str, ...]:
    """The message on data split over pairs that are not retained links (``total`` vs ``kept`` Mbit)."""
    stray = total - kept
    if stray > 1e-9 * max(1.0, total):
        return (f"decision: {stray:.6g} Mbit split over links that are not retained (ignored)",)
    return ()
