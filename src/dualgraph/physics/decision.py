"""A decision (Y, A, X): sensing assignment, retained topology and computation split
(docs/design.md#environment, docs/cli.md#file-formats)."""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from dualgraph.physics.errors import ValidationError
from dualgraph.physics.validation import require_int, require_list, require_mapping, require_range

if TYPE_CHECKING:
    from dualgraph.physics.scenario import Scenario
    from dualgraph.physics.timeline import Timeline

SPLIT_SUM_TOL = 1e-6
_UAV_KEY = re.compile(r"0|[1-9][0-9]{0,8}", re.ASCII)  # a split key: a UAV index in canonical decimal


@dataclass(frozen=True)
class Decision:
    """Assignment ``assign[m] = i`` (Y), retained links ``topology`` as sorted pairs (A), split rows (X).

    ``split[m]`` is a tuple of ``(j, x_jim)`` pairs: the fraction of task m's data computed by UAV j. Use
    :meth:`validate` to check it against a scenario (feasible computing sets ``C_{i,m} = {i} ∪ N_i(A)``).
    """

    assign: tuple[int, ...]
    topology: tuple[tuple[int, int], ...]
    split: tuple[tuple[tuple[int, float], ...], ...]

    def adjacency(self, n_uavs: int) -> np.ndarray:
        a = np.zeros((n_uavs, n_uavs), dtype=bool)
        for i, j in self.topology:
            a[i, j] = a[j, i] = True
        return a

    def split_matrix(self, n_uavs: int) -> np.ndarray:
        """Split fractions as a dense array ``X[m, j]``. Shape [M, N]."""
        x = np.zeros((len(self.split), n_uavs))
        for m, row in enumerate(self.split):
            for j, v in row:
                x[m, j] += v
        return x

    # ------------------------------------------------------------------ constructors
    @classmethod
    def from_arrays(cls, assign, topology_adj, split) -> Decision:
        """Build from ``assign [M]``, a symmetric ``[N, N]`` adjacency and a dense split ``[M, N]``.

        Zero split entries are dropped; no validation (call :meth:`validate`).
        """
        a = np.asarray(topology_adj, dtype=bool)
        iu, ju = np.nonzero(np.triu(a, 1))
        x = np.asarray(split, dtype=float)
        rows = tuple(tuple((int(j), float(x[m, j])) for j in np.flatnonzero(x[m] > 0)) for m in range(len(x)))
        return cls(
            assign=tuple(int(v) for v in assign),
            topology=tuple(zip(iu.tolist(), ju.tolist(), strict=True)),
            split=rows,
        )

    @classmethod
    def from_dict(cls, d: Any, scenario: Scenario | None = None) -> Decision:
        """Parse the §9 form ``{"assign", "topology", "split"}``; validate against ``scenario`` if given."""
        require_mapping(
            d, "decision" if scenario is None else "", ("assign", "topology", "split"), optional=()
        )
        assign = tuple(
            require_int(v, f"assign[{m}]", 0) for m, v in enumerate(require_list(d["assign"], "assign"))
        )
        topo = []
        for k, e in enumerate(require_list(d["topology"], "topology")):
            if not isinstance(e, (list, tuple)) or len(e) != 2:
                raise ValidationError(f"topology[{k}]", f"must be a pair [i, j], got {e!r}")
            i = require_int(e[0], f"topology[{k}][0]", 0)
            j = require_int(e[1], f"topology[{k}][1]", 0)
            topo.append((min(i, j), max(i, j)) if i != j else (i, j))
        rows = []
        for m, row in enumerate(require_list(d["split"], "split")):
            if not isinstance(row, dict):
                raise ValidationError(f"split[{m}]", f"must be an object {{uav: fraction}}, got {row!r}")
            parsed = []
            for key, v in row.items():
                # canonical decimal strings ("0", "12"; not "00", "+0", " 0", "٠", "0.7"), or ints from Python
                canonical = isinstance(key, str) and _UAV_KEY.fullmatch(key)
                if not (canonical or (isinstance(key, int) and not isinstance(key, bool) and key >= 0)):
                    raise ValidationError(f"split[{m}]", f"key {key!r} is not a UAV index (0, 1, 2, ...)")
                j = int(key)
                parsed.append((j, require_range(v, f"split[{m}].{key}", ge=0)))
            rows.append(tuple(sorted(parsed)))
        dec = cls(assign=assign, topology=tuple(topo), split=tuple(rows))
        if scenario is not None:
            dec.validate(scenario)
        return dec

    def to_dict(self) -> dict[str, Any]:
        return {
            "assign": list(self.assign),
            "topology": [list(p) for p in self.topology],
            "split": [{str(j): x for j, x in row} for row in self.split],
        }

    # ------------------------------------------------------------------ validation
    def validate(self, scenario: Scenario) -> None:
        """Raise :class:`ValidationError` unless the decision fits ``scenario``.

        Checks: one assignment per task with a valid UAV index; retained links are distinct candidate
        links; each split row is non-negative, puts weight only on ``C_{i,m} = {i} ∪ N_i(A)``
        (eq. eqSplitRatioConstraint) and sums to 1 within 1e-6.
        """
        n, m_count = scenario.n_uavs, scenario.n_tasks
        if len(self.assign) != m_count:
            raise ValidationError(
                "assign", f"must have one entry per task ({m_count}), got {len(self.assign)}"
            )
        for m, i in enumerate(self.assign):
            require_int(i, f"assign[{m}]", 0, n)
        cand = scenario.candidate_adj
        seen = set()
        for k, (i, j) in enumerate(self.topology):
            require_int(i, f"topology[{k}][0]", 0, n)
            require_int(j, f"topology[{k}][1]", 0, n)
            if i == j:
                raise ValidationError(f"topology[{k}]", f"self-link of UAV {i}")
            if not cand[i, j]:
                raise ValidationError(f"topology[{k}]", f"({i}, {j}) is not a candidate link")
            if (i, j) in seen:
                raise ValidationError(f"topology[{k}]", f"duplicate link ({i}, {j})")
            seen.add((i, j))
        if len(self.split) != m_count:
            raise ValidationError("split", f"must have one row per task ({m_count}), got {len(self.split)}")
        adj = self.adjacency(n)
        for m, row in enumerate(self.split):
            i = self.assign[m]
            total = 0.0
            for j, x in row:
                f = f"split[{m}].{j}"
                require_int(j, f, 0, n)
                require_range(x, f, ge=0)
                if x > 0 and j != i and not adj[i, j]:
                    raise ValidationError(
                        f, f"UAV {j} is not in C_(i,m) of sensing UAV {i} under the topology"
                    )
                total += x
            if abs(total - 1.0) > SPLIT_SUM_TOL:
                raise ValidationError(f"split[{m}]", f"fractions must sum to 1, got {total!r}")


def restrict(
    scenario: Scenario,
    timeline: Timeline | None,
    assign: Sequence[int],
    links: Iterable[tuple[int, int]],
    split: Sequence[Sequence[float]],
) -> tuple[Decision, dict[str, tuple]]:
    """The action-masking rule (docs/design.md#environment): a requested, possibly padded (Y, A, X) as a
    :class:`Decision`
    for ``scenario`` at ``timeline``'s epoch, and what was masked. The env's action codec and the policy's
    decisions both go through it.

    - **links** ``(i, j)``, ``i < j``: kept only on candidate links (a pair with a UAV index ``>= N`` or not a
      candidate is dropped and reported); the decision's topology keeps the given order.
    - **assign** of a pending task: a UAV index ``i >= N`` (a padded slot) becomes ``i mod N`` (reported).
    - **split** row of a pending task sensed by i: its positive entries restricted to the computing set
      ``C_{i,m} = {i} ∪ N_i(A)`` under the kept links (eq. eqSplitRatioConstraint; positive entries outside
      it, padded UAVs included, are reported) and renormalised: the kept fractions, in UAV order, are
      summed left to right and each divided by the sum; all zero: local, ``x_ii = 1``.
    - **started tasks** (not in ``timeline.unstarted``) keep their frozen assignment and split row; their
      entries are ignored. Entries of padded tasks (``m >= M``) are ignored.

    Args:
        scenario: the instance (N UAVs, M tasks, candidate links).
        timeline: the current state (``None``: t = 0, every task pending).
        assign: sensing UAV per task, length ``>= M``.
        links: requested links as pairs ``(i, j)`` with ``i < j``.
        split: per task (``>= M`` rows) the requested fraction per UAV (``split[m][j]``, ``j = 0, 1, ...``,
            at least N entries), any non-negative numbers.

    Returns:
        ``(decision, masked)``, ``masked = {"assign": ((m, given, used), ...), "topology": ((i, j), ...),
        "split": ((m, j), ...)}``.
    """
    n, m_count = scenario.n_uavs, scenario.n_tasks
    cand = scenario.memo("candidate_adj_lists", _candidate_lists)
    topology, bad_links = [], []
    members = [{i} for i in range(n)]  # C_{i,m} = {i} ∪ N_i(A) per sensing UAV i
    for i, j in links:
        if i < n and j < n and cand[i][j]:
            topology.append((i, j))
            members[i].add(j)
            members[j].add(i)
        else:
            bad_links.append((i, j))
    if timeline is None:
        pending: Iterable[int] = range(m_count)
        assign_out: list[int] = [0] * m_count
        split_out: list = [()] * m_count
    else:
        pending, assign_out, split_out = timeline.unstarted, list(timeline.assign), list(timeline.split)
    bad_assign, bad_split = [], []
    for m in pending:
        i = assign[m]
        if i >= n:
            bad_assign.append((m, i, i % n))
            i %= n
        assign_out[m] = i
        c = members[i]
        kept, total = [], 0.0
        for j, v in enumerate(split[m]):
            if v > 0.0:
                if j in c:
                    kept.append((j, v))
                    total += v
                else:
                    bad_split.append((m, j))
        split_out[m] = tuple((j, v / total) for j, v in kept) if total > 0.0 else ((i, 1.0),)
    masked = {"assign": tuple(bad_assign), "topology": tuple(bad_links), "split": tuple(bad_split)}
    return Decision(assign=tuple(assign_out), topology=tuple(topology), split=tuple(split_out)), masked


def _candidate_lists(scenario: Scenario) -> list[list[bool]]:
    return scenario.candidate_adj.tolist()


def pending_loads(decision: Decision, pending) -> Decision:
    """The decision the allocator sees at an epoch (docs/design.md#environment): tasks not in ``pending`` get
    a local split
    row ``((i, 1.0),)``, so only the pending tasks load the links."""
    keep = set(pending)
    if len(keep) == len(decision.split):
        return decision
    split = tuple(row if m in keep else ((decision.assign[m], 1.0),) for m, row in enumerate(decision.split))
    return Decision(assign=decision.assign, topology=decision.topology, split=split)


def local_decision(
    scenario: Scenario, assign, topology: tuple[tuple[int, int], ...] | None = None
) -> Decision:
    """Every task computed by its sensing UAV (``x_ii = 1``); topology defaults to all candidate links."""
    topo = scenario.candidate_pairs if topology is None else tuple(topology)
    return Decision(
        assign=tuple(int(i) for i in assign),
        topology=topo,
        split=tuple(((int(i), 1.0),) for i in assign),
    )


def mean_split_decision(
    scenario: Scenario, assign, topology: tuple[tuple[int, int], ...] | None = None
) -> Decision:
    """Uniform split over ``C_{i,m} = {i} ∪ N_i(A)``; topology defaults to all candidate links."""
    topo = scenario.candidate_pairs if topology is None else tuple(topology)
    n = scenario.n_uavs
    adj = np.zeros((n, n), dtype=bool)
    for i, j in topo:
        adj[i, j] = adj[j, i] = True
    rows = []
    for i in assign:
        members = sorted({int(i), *np.flatnonzero(adj[i]).tolist()})
        rows.append(tuple((j, 1.0 / len(members)) for j in members))
    return Decision(assign=tuple(int(i) for i in assign), topology=topo, split=tuple(rows))
