"""Incremental ``kkt`` rates: :func:`allocate` for many decisions on one topology, one transmitter at a time.

The ``kkt`` allocation decomposes by transmitter (docs/design.md#allocation): with the topology fixed, the
optimal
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

import math
import sys
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np
from numba import njit

from dualgraph.physics.allocation import arrays
from dualgraph.physics.allocation.arrays import DEFAULT_EPS, finalize_base, finalize_loads
from dualgraph.physics.allocation.kkt import Segments, kkt_bandwidth, scalar_base, scalar_finalize
from dualgraph.physics.channel import LN2
from dualgraph.physics.scenario import TaskCol, UavCol

if TYPE_CHECKING:
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.scenario import Scenario

Row = tuple[tuple[int, float], ...]


@njit(cache=True)
def _finalize_many(
    key_tx, e_ptr, e_t, e_j, e_x, data, pos, span0, span1, b, p, g, b_res, p_res, n0, eps, scalar, loads,
    out_b, out_arg,
):  # fmt: skip
    """Per key q (transmitter ``key_tx[q]`` sensing the tasks of entries ``e_ptr[q]:e_ptr[q + 1]``, each
    ``(task, j, x)`` in task order): the final bandwidth and ``1 + p g / (N0 b)`` of every out-link of the
    transmitter (eqs. eqResidualDistribution, eqScaCommRate before the logarithm), with the operations of
    :func:`~dualgraph.physics.allocation.kkt.scalar_finalize` (``scalar``: loads summed here in task
    order, as ``allocate``'s plain-float path does) or of :func:`~dualgraph.physics.allocation.arrays.
    finalize_loads` (loads given per link, from the ``link_loads`` product). Links of transmitter i:
    ``span0[i]:span1[i]``; ``pos[i, j]``: the link ``(i, j)`` or -1; ``b``, ``p``, ``g`` per link, ``b_res``,
    ``p_res`` per transmitter."""
    for q in range(key_tx.shape[0]):
        i = key_tx[q]
        s0, s1 = span0[i], span1[i]
        if scalar:
            for lk in range(s0, s1):
                loads[q, lk - s0] = 0.0
            for e in range(e_ptr[q], e_ptr[q + 1]):
                j = e_j[e]
                if j != i:
                    lk = pos[i, j]
                    if lk >= 0:
                        loads[q, lk - s0] = loads[q, lk - s0] + e_x[e] * data[e_t[e]]
        denom = 0.0  # the sum of w = D g over the data links, in link order (0 + w: exact)
        for lk in range(s0, s1):
            d = loads[q, lk - s0]
            if d > 0:
                denom += d * g[lk]
        denom += eps
        for lk in range(s0, s1):
            d = loads[q, lk - s0]
            bb, pp = b[lk], p[lk]
            if scalar:
                if d > 0:
                    share = d * g[lk] / denom
                    bb, pp = bb + b_res[i] * share, pp + p_res[i] * share
            else:  # numpy: every link gets b + b_res * share, share 0 unless w > 0
                w = d * g[lk] if d > 0 else 0.0
                share = w / denom if w > 0 else 0.0
                bb, pp = bb + b_res[i] * share, pp + p_res[i] * share
            out_b[q, lk - s0] = bb
            arg = 1.0 + pp * g[lk] / (n0 * bb)
            out_arg[q, lk - s0] = bb * math.log2(arg) if scalar else arg  # numpy's log2 for the arrays path


@njit(cache=True)
def _entries(tx, masks, pending, n, row_ptr, row_j, row_x):
    """The ``(task, j, x)`` entries (CSR by key) of keys ``(tx[q], masks[q])`` under a rule table: bit a of
    the mask is pending task ``pending[a]`` (increasing), its split row the table's row ``m N + i``; one
    mask per transmitter (else a named ValueError: nothing is read past either array)."""
    k = tx.shape[0]
    if masks.shape[0] != k:
        raise ValueError("masks: one mask per transmitter expected (tx and masks differ in length)")
    cnt = 0
    for q in range(k):
        for a in range(pending.shape[0]):
            if (masks[q] >> a) & 1:
                r = pending[a] * n + tx[q]
                cnt += row_ptr[r + 1] - row_ptr[r]
    e_ptr = np.empty(k + 1, np.int64)
    e_t = np.empty(cnt, np.int64)
    e_j = np.empty(cnt, np.int64)
    e_x = np.empty(cnt)
    c = 0
    for q in range(k):
        e_ptr[q] = c
        for a in range(pending.shape[0]):
            if (masks[q] >> a) & 1:
                m = pending[a]
                r = m * n + tx[q]
                for e in range(row_ptr[r], row_ptr[r + 1]):
                    e_t[c], e_j[c], e_x[c] = m, row_j[e], row_x[e]
                    c += 1
    e_ptr[k] = c
    return e_ptr, e_t, e_j, e_x


class TransmitterRates:
    """``allocate(scenario, decision, "kkt").rates`` per transmitter for decisions over ``topology``.

    Args:
        scenario: the instance.
        topology: the retained links (pairs); every one must be a candidate link.

    ``path`` is ``"scalar"`` or ``"arrays"`` (the path of :func:`allocate`), or ``"allocate"`` for unusual
    inputs where neither applies (then every call runs :func:`allocate`, same numbers, no speed-up).
    """

    def __init__(self, scenario: Scenario, topology: Sequence[tuple[int, int]]):  # noqa: C901
        from dualgraph.physics.allocation import _prepare, _Static, directed_links
        from dualgraph.physics.decision import Decision

        self.sc = scenario
        self.topology: tuple[tuple[int, int], ...] = tuple((int(a), int(b)) for a, b in topology)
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
                bases: dict[int, tuple] | None = {}
                try:
                    for grp in groups:
                        base = scalar_base(c, lc, root, grp, a)
                        if base is None:
                            bases = None
                            break
                        bases[grp[0]] = (base, g[grp[1] : grp[2]])  # type: ignore[index]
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
        # the compiled residual step (many transmitter rows at once): per-link b, p, g, per-UAV residuals
        self._pos = np.full((n, n), -1, dtype=np.int64)
        for k, (i, j) in enumerate(self.keys):
            self._pos[i, j] = k
        self._span = (
            np.asarray([a for a, _ in self.span], np.int64),
            np.asarray([z for _, z in self.span], np.int64),
        )
        self._deg = max((len(o) for o in self.out), default=0)
        # the rate row's columns per transmitter, padded with column n (dropped): one scatter per batch
        self._cols = np.full((n, max(self._deg, 1)), n, dtype=np.int64)
        for i, o in enumerate(self.out):
            self._cols[i, : len(o)] = o
        self._res = np.zeros(n), np.zeros(n)
        if self.path == "scalar":
            bl, pl, gl = np.zeros(n_links), np.zeros(n_links), np.zeros(n_links)
            for i, ((bs, ps, _, _, b_res, p_res, _), gs) in self._scalar.items():
                s0, s1 = self.span[i]
                bl[s0:s1], pl[s0:s1], gl[s0:s1] = bs, ps, gs
                self._res[0][i], self._res[1][i] = b_res, p_res
            self._links = (bl, pl, gl)
        elif self.path == "arrays":
            b, p, g, br, pr = self._arr
            self._links = (b, p, g)
            for i, (s0, s1) in enumerate(self.span):
                if s1 > s0:
                    self._res[0][i], self._res[1][i] = br[s0], pr[s0]
        # plain-float sums are sequential before Python 3.12 (compensated from 3.12 on: no compiled path)
        self.compiled = self.path == "arrays" or (self.path == "scalar" and sys.version_info < (3, 12))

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
            assign = [i] * m
            split: list[Row] = [((i, 1.0),)] * m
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

    def many(self, keys: Sequence[tuple[int, Sequence[tuple[int, Row]]]]) -> np.ndarray:
        """:meth:`transmitter` for many ``(i, rows)`` keys at once, ``[K, N]`` (rows in task order): the
        residual step compiled (:func:`_finalize_many`, the same operations in the same order)."""
        if not self.compiled or not keys:
            out = np.zeros((len(keys), self.n_uavs))
            for q, (i, rows) in enumerate(keys):
                out[q] = self.transmitter(i, rows)
            return out
        ptr, ts, js, xs = [0], [], [], []
        for _, rows in keys:
            for t, row in rows:
                for j, x in row:
                    ts.append(t)
                    js.append(j)
                    xs.append(x)
            ptr.append(len(ts))
        tx = np.asarray([i for i, _ in keys], dtype=np.int64)
        entries = (np.asarray(ptr, np.int64), np.asarray(ts, np.int64), np.asarray(js, np.int64))
        loads = None if self.path == "scalar" else [self.loads(i, rows) for i, rows in keys]
        return self._finalize(tx, (*entries, np.asarray(xs, dtype=float)), loads)

    def many_masks(
        self, tx: np.ndarray, masks: np.ndarray, pending: Sequence[int], table: tuple
    ) -> np.ndarray:
        """:meth:`many` for keys ``(tx[q], masks[q])`` of a rule table (``table``: the
        :class:`~dualgraph.physics.timeline.batch.RowStore` arrays, row ``m N + i``; bit a: pending task
        ``pending[a]``, increasing)."""
        n, m = self.n_uavs, self.sc.n_tasks
        pend = np.asarray(pending, dtype=np.int64)
        tx = np.asarray(tx, np.int64)
        entries = _entries(tx, np.asarray(masks, np.int64), pend, n, *table)
        loads = None
        if self.path == "arrays":  # link_loads' product per key, on the table's rows for transmitter i
            ptr, row_j, row_x = table
            sel = (np.asarray(masks, np.int64)[:, None] >> np.arange(len(pend), dtype=np.int64)[None, :]) & 1
            key, bit = np.nonzero(sel)  # each key's sensing matrix y (1 at (task, i)), all keys at once
            ys = np.zeros((len(tx), m, n))
            ys[key, pend[bit], tx[key]] = 1.0
            loads = [None] * len(tx)
            for i in np.unique(tx).tolist():
                # the split matrix of every task sensed by i (np.add.at: 0 + x), times L_m
                x = np.zeros((m, n))
                r = np.arange(m) * n + i
                lens = ptr[r + 1] - ptr[r]  # the entries of rows r, in order
                idx = np.arange(lens.sum()) + np.repeat(ptr[r] - (np.cumsum(lens) - lens), lens)
                np.add.at(x, (np.repeat(np.arange(m), lens), row_j[idx]), row_x[idx])
                z = x * self.data[:, None]
                qs = np.flatnonzero(tx == i)
                d = np.matmul(ys[qs].transpose(0, 2, 1), z)  # y.T @ z per key, one BLAS product each
                for q, row in zip(qs.tolist(), d[:, i, self.out[i]].tolist(), strict=True):
                    loads[q] = row
        return self._finalize(tx, entries, loads)

    def _finalize(self, tx: np.ndarray, entries: tuple, loads: list | None) -> np.ndarray:
        k, n = len(tx), self.n_uavs
        out = np.zeros((k, n))
        if not self.compiled:  # Python >= 3.12, or the "allocate" path: the per-key path
            ptr, ts, js, xs = entries
            for q, i in enumerate(tx.tolist()):
                rows: dict[int, list] = {}
                for e in range(int(ptr[q]), int(ptr[q + 1])):
                    rows.setdefault(int(ts[e]), []).append((int(js[e]), float(xs[e])))
                out[q] = self.transmitter(i, sorted((t, tuple(r)) for t, r in rows.items()))
            return out
        buf = np.zeros((k, max(self._deg, 1)))
        scalar = self.path == "scalar"
        if not scalar:
            for q, i in enumerate(tx.tolist()):
                if self.out[i]:
                    buf[q, : len(self.out[i])] = loads[q]  # type: ignore[index]
        out_b, out_r = np.zeros_like(buf), np.ones_like(buf)  # unused slots: rate 0, no warnings
        _finalize_many(  # type: ignore[call-arg]
            tx, *entries, self.data, self._pos, *self._span, *self._links, *self._res, self.n0, self.eps,
            scalar, buf, out_b, out_r,
        )  # fmt: skip
        if not scalar:  # rate(): b log2(1 + p g / (N0 b)), 0 where b = 0, with numpy's log2
            with np.errstate(divide="ignore", invalid="ignore"):
                out_r = np.where(out_b > 0, out_b * np.log2(out_r), 0.0)
        wide = np.zeros((k, n + 1))
        wide[np.arange(k)[:, None], self._cols[tx]] = out_r
        out[:] = wide[:, :n]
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
