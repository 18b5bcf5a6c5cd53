"""Incremental ``kkt`` rates: :func:`allocate` for many decisions on one topology, one transmitter at a time.

The ``kkt`` allocation decomposes by transmitter (DESIGN.md §3): with the topology fixed, the optimal
bandwidths and powers of UAV i's out-links do not depend on the loads, and the residual distribution
(eq. eqResidualDistribution) of UAV i depends only on its own out-link loads ``D_ij`` (eq. eqLinkDataAmount).
:class:`TransmitterRates` solves the load-independent part once per topology and then gives transmitter i's
final rates (eq. eqScaCommRate) for any loads, on the path :func:`allocate` takes for that topology (plain
floats up to ``_SMALL_LINKS`` directed links, numpy above) with the same functions on the same values, so
the rates are the same numbers as one :func:`allocate` call on the whole decision (tested). Searches over
decisions of one topology (the oracle, local search, the list-scheduling baselines, the batch evaluator of
:mod:`dualgraph.physics.timeline.batch`) cache them per transmitter and per set of tasks it senses.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from dualgraph.physics.allocation import arrays
from dualgraph.physics.allocation.arrays import DEFAULT_EPS, finalize_base, finalize_loads
from dualgraph.physics.allocation.kkt import Segments, kkt_bandwidth, scalar_base, scalar_finalize
from dualgraph.physics.channel import LN2
from dualgraph.physics.scenario import TaskCol, UavCol

if TYPE_CHECKING:
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.scenario import Scenario

Row = tuple[tuple[int, float], ...]


class TransmitterRates:
    """``allocate(scenario, decision, "kkt").rates`` per transmitter for decisions over ``topology``.

    Args:
        scenario: the instance.
        topology: the retained links (pairs); every one must be a candidate link.

    ``path`` is ``"scalar"`` or ``"arrays"`` (the path of :func:`allocate`), or ``"allocate"`` for unusual
    inputs where neither applies (then every call runs :func:`allocate`, same numbers, no speed-up).
    """

    def __init__(self, scenario: Scenario, topology: Sequence[tuple[int, int]]):
        from dualgraph.physics.allocation import _prepare, _Static, directed_links
        from dualgraph.physics.decision import Decision

        self.sc, self.topology = scenario, tuple(tuple(p) for p in topology)
        n, m = scenario.n_uavs, scenario.n_tasks
        self.n_uavs = n
        links = directed_links(Decision((), self.topology, ()))
        self.keys = [(int(i), int(j)) for i, j in links.tolist()]
        self.out: list[list[int]] = [[] for _ in range(n)]  # out-neighbours per transmitter, in link order
        self.span = [(0, 0)] * n
        for k, (i, j) in enumerate(self.keys):
            if not self.out[i]:
                self.span[i] = (k, k)
            self.out[i].append(j)
            self.span[i] = (self.span[i][0], k + 1)
        self.data = scenario.task_array[:, TaskCol.DATA]
        self._data_list = self.data.tolist()
        self.path = "allocate"
        eps = DEFAULT_EPS
        self.eps = eps
        st = scenario.memo("allocation", _Static)
        self.n0, self.r_min = st.n0, st.r_min
        n_links = len(self.keys)
        if n_links <= arrays._SMALL_LINKS:
            prep = _prepare(scenario, Decision((0,) * m, self.topology, (((0, 1.0),),) * m))
            if prep is not None:
                _, g, c, lc, root, _, groups, _, _ = prep
                a = LN2 * st.r_min
                bases = {}
                try:
                    for grp in groups:
                        base = scalar_base(c, lc, root, grp, a)
                        if base is None:
                            bases = None
                            break
                        bases[grp[0]] = (base, g[grp[1] : grp[2]])
                except (OverflowError, ZeroDivisionError, ValueError):  # pragma: no cover - extreme
                    bases = None
                if bases is not None:
                    self._scalar = bases
                    self.path = "scalar"
        elif n_links:
            i_arr = links[:, 0]
            g = np.asarray(scenario.eq_gain_matrix[i_arr, links[:, 1]], dtype=float)
            ua = scenario.uav_array
            if np.all(np.isfinite(g) & (g > 0)) and st.usable:
                sg = Segments(i_arr.astype(int), ua[:, UavCol.B_MAX], ua[:, UavCol.P_MAX])
                b, _ = kkt_bandwidth(g, sg, self.n0, self.r_min)
                p, b_res, p_res, _, _ = finalize_base(b, g, sg, self.n0, self.r_min)
                self._arr = (b, p, g, b_res[sg.seg], p_res[sg.seg])
                self.path = "arrays"

    # ------------------------------------------------------------------ loads
    def loads(self, i: int, rows: Sequence[tuple[int, Row]]) -> list[float]:
        """Transmitter i's out-link loads (Mbit, in :attr:`out` order) when it senses the tasks ``rows``
        (``(m, split row)``, increasing m; tasks not listed send nothing), summed as :func:`allocate`'s path
        sums them: in task order (plain floats), or by the ``link_loads`` product (numpy)."""
        if self.path == "arrays":
            m, n = self.sc.n_tasks, self.n_uavs
            y, x = np.zeros((m, n)), np.zeros((m, n))
            if rows:
                ts = [t for t, _ in rows]
                y[ts, i] = 1.0
                entries = [(t, j, v) for t, row in rows for j, v in row]
                ms, js, vs = zip(*entries, strict=True) if entries else ((), (), ())
                np.add.at(x, (list(ms), list(js)), list(vs))  # as link_loads' split matrix: 0 + v
            d = y.T @ (x * self.data[:, None])
            return d[i, self.out[i]].tolist()
        sent: dict[int, float] = {}
        data = self._data_list
        for t, row in rows:
            lm = data[t]
            for j, v in row:
                if j != i:
                    sent[j] = sent.get(j, 0.0) + v * lm
        return [sent.get(j, 0.0) for j in self.out[i]]

    # ------------------------------------------------------------------ rates
    def transmitter(self, i: int, rows: Sequence[tuple[int, Row]]) -> np.ndarray:
        """Transmitter i's final rates as a row ``[N]`` (Mbit/s at its out-neighbours, 0 elsewhere) when it
        senses the tasks ``rows`` (see :meth:`loads`)."""
        out = np.zeros(self.n_uavs)
        nbrs = self.out[i]
        if not nbrs:
            return out
        if self.path == "allocate":
            from dualgraph.physics.allocation import allocate
            from dualgraph.physics.decision import Decision

            m = self.sc.n_tasks
            assign, split = [i] * m, [((i, 1.0),)] * m
            for t, row in rows:
                split[t] = row
            r = allocate(self.sc, Decision(tuple(assign), self.topology, tuple(split))).rates
            out[nbrs] = [r[(i, j)] for j in nbrs]
            return out
        ds = self.loads(i, rows)
        if self.path == "scalar":
            (bs, ps, _, _, b_res, p_res, _), gs = self._scalar[i]
            r = scalar_finalize(bs, ps, b_res, p_res, gs, ds, self.n0, self.eps)[2]
            for j, v in zip(nbrs, r, strict=True):
                out[j] = v
            return out
        s, e = self.span[i]
        b, p, g, br, pr = (v[s:e] for v in self._arr)
        seg = np.zeros(e - s, dtype=np.intp)
        out[nbrs] = finalize_loads(b, p, g, np.asarray(ds), br, pr, seg, 1, self.n0, self.eps)[2]
        return out

    def rates(self, decision: Decision, active: Sequence[int] | None = None) -> dict[tuple[int, int], float]:
        """``allocate(scenario, pending_loads(decision, active)).rates`` (``active`` ``None``: every task),
        transmitter by transmitter. ``decision.topology`` must be this instance's."""
        m = self.sc.n_tasks
        keep = set(range(m) if active is None else active)
        by: list[list[tuple[int, Row]]] = [[] for _ in range(self.n_uavs)]
        for t in range(m):
            if t in keep:
                by[int(decision.assign[t])].append((t, decision.split[t]))
        out: dict[tuple[int, int], float] = {}
        for i in range(self.n_uavs):
            if self.out[i]:
                row = self.transmitter(i, by[i]).tolist()
                for j in self.out[i]:
                    out[(i, j)] = row[j]
        return dict(sorted(out.items()))
