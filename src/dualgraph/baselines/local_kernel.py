"""The unbudgeted local search of :func:`dualgraph.baselines.oracle.local_assignment_values` as one compiled
loop (numba, ``cache=True``; beyond the paper: search speed).

The Python search (:class:`dualgraph.baselines.oracle._LocalSearch`) keeps its assignments in dictionaries
and scores each sweep's moves in one call of the batch kernel; at the paper's size its own bookkeeping costs
more than the simulations. :func:`local_search_kernel` runs the same search — the same starts, the same
best-improvement sweeps and final sweep, the same refinements of every ``(m, i)`` from the first best
evaluated assignment with ``Y_m = i`` at that moment — in compiled code, each sweep's new moves simulated by
:func:`dualgraph.physics.timeline.batch_kernel.run_batch`, and returns what the Python search returns: the
evaluated assignments in evaluation order with their ``(-objective, makespan)``, from which the caller
takes the best (first among equals) and the row values ``Q``. The comparisons are Python's tuple order on
``(-objective, makespan)``. Every rate row is looked up in a dense ``(transmitter, mask)`` table computed
before the call (:meth:`dualgraph.physics.timeline.batch.RuleRates.dense_table`), so the path applies to
small pending sets only (:data:`dualgraph.baselines.oracle.KERNEL_ROWS`); the Python search stays the
reference (tests: identical assignments, values and counts).
"""

from __future__ import annotations

import numpy as np
from numba import njit

from dualgraph.physics.timeline.batch_kernel import run_batch


@njit(cache=True, inline="always")
def _less(a0: float, a1: float, b0: float, b1: float) -> bool:
    """Python's ``(a0, a1) < (b0, b1)`` on floats (the first unequal entry decides; NaN is unequal)."""
    if a0 != b0:
        return a0 < b0
    return a1 < b1


@njit(cache=True)
def _code(a, pend, n) -> int:
    """The pending tasks' UAVs of the full assignment ``a`` as one integer (base n, pending task 0 lowest)."""
    c, f = 0, 1
    for q in range(pend.shape[0]):
        c += a[pend[q]] * f
        f *= n
    return c


@njit(cache=True, inline="always")
def _slot(keys, code) -> int:
    """The slot of ``code`` in the open-addressing table ``keys`` (size a power of two, -1: empty; linear
    probing): where it is, or the empty slot where it goes."""
    mask = keys.shape[0] - 1
    h = (code * 2654435761) & mask
    while keys[h] != -1 and keys[h] != code:
        h = (h + 1) & mask
    return h


@njit(cache=True)
def score_kernel(st, assign):
    """``(-objective, makespan)`` ``[K, 2]`` of the full assignments ``assign`` ``[K, M]`` in one
    :func:`run_batch` call, every transmitter's rate row looked up in the dense ``(i, mask)`` table (``st``:
    :func:`~dualgraph.baselines.oracle.kernel_job`'s; the numbers of the batch evaluator's ``assignments``,
    tested)."""
    consts, state, rows, dense, rate_rows, pend, n, w0, w1 = st
    k_new, m_tasks = assign.shape
    row_of = np.empty((k_new, m_tasks), np.int64)
    rate_idx = np.empty((k_new, n), np.int64)
    masks = np.zeros(n, np.int64)
    for q in range(k_new):
        masks[:] = 0
        for b in range(pend.shape[0]):
            masks[assign[q, pend[b]]] |= np.int64(1) << b
        for t in range(m_tasks):
            row_of[q, t] = t * n + assign[q, t]
        for i in range(n):
            rate_idx[q, i] = dense[i, masks[i]]
    ms, ns, ws = np.empty(k_new), np.empty(k_new, np.int64), np.empty(k_new)
    fin = np.empty((1, 1))
    (tx, ty, trad, tdata, vmax, amax, sense, cmp, succ_ptr, succ_idx, deadline, weight, trapezoid) = consts
    (now0, posx0, posy0, osen0, ocmp0, ready0, ready_at0, preds_left0, n_left0, fmax0, finish0, pool0,
     ht0, hm0, hj0, hd0, hc0) = state  # fmt: skip
    row_ptr, row_j, row_x = rows
    run_batch(
        tx, ty, trad, tdata, vmax, amax, sense, cmp, succ_ptr, succ_idx, deadline, weight, trapezoid,
        now0, posx0, posy0, osen0, ocmp0, ready0, ready_at0, preds_left0, n_left0, fmax0, finish0, pool0,
        ht0, hm0, hj0, hd0, hc0,
        assign, row_of, row_ptr, row_j, row_x, rate_rows, rate_idx, ms, ns, ws, fin, False,
    )  # fmt: skip
    out = np.empty((k_new, 2))
    for q in range(k_new):
        out[q, 0] = -(w0 * ns[q] - w1 * ms[q])  # -objective: the batch result's products and difference
        out[q, 1] = ms[q]
    return out


@njit(cache=True)
def _evaluate(cands, nc, st, sr, n_seen):
    """Simulate the candidates ``cands[:nc]`` not seen yet (one :func:`run_batch` call) and record them in
    order as :meth:`_LocalSearch._values` does. ``st``: the job (constants, state, split rows, rate table,
    pending tasks, N, the objective's weights); ``sr``: the search (``seen``: a :func:`_slot` table of
    codes and each one's evaluation index; the assignments and values in evaluation order; ``best_v`` /
    ``best_k`` / ``has``: the first least value per ``(m, i)`` and its assignment's index). Returns the new
    count of seen assignments."""
    pend, n = st[5], st[6]
    seen, seen_a, seen_v, best_v, best_k, has = sr
    m_tasks = cands.shape[1]
    new = np.empty(nc, np.int64)
    k_new = 0
    for c in range(nc):  # the new ones in order, each once (seen takes its index now)
        code = _code(cands[c], pend, n)
        h = _slot(seen[0], code)
        if seen[0][h] != code:
            if n_seen + k_new >= seen_a.shape[0]:
                raise ValueError("local_search_kernel: cap too small for the assignments evaluated")
            seen[0][h], seen[1][h] = code, n_seen + k_new
            new[k_new] = c
            k_new += 1
    if k_new == 0:
        return n_seen
    assign = np.empty((k_new, m_tasks), np.int64)
    for q in range(k_new):
        assign[q, :] = cands[new[q]]
    vals = score_kernel(st, assign)
    for q in range(k_new):
        v0, v1 = vals[q, 0], vals[q, 1]
        idx = n_seen
        seen_a[idx] = assign[q]
        seen_v[idx, 0], seen_v[idx, 1] = v0, v1
        n_seen += 1
        for b in range(pend.shape[0]):
            mt = pend[b]
            i = assign[q, mt]
            if not has[mt, i] or _less(v0, v1, best_v[mt, i, 0], best_v[mt, i, 1]):
                best_v[mt, i, 0], best_v[mt, i, 1] = v0, v1
                best_k[mt, i] = idx
                has[mt, i] = True
    return n_seen


@njit(cache=True, inline="always")
def _index(seen, code) -> int:
    """The evaluation index of an assignment already seen."""
    return seen[1][_slot(seen[0], code)]


@njit(cache=True)
def _moves(cur, free, n, out) -> int:
    """The single-task moves of the ``free`` tasks from ``cur`` into ``out``, in the order of
    :meth:`_LocalSearch.moves`; their count. (Its ``stay`` variant only adds ``cur`` itself, which a
    descent has always evaluated before its final sweep, so the compiled loop needs no such variant.)"""
    k = 0
    for f in range(free.shape[0]):
        m = free[f]
        for i in range(n):
            if i != cur[m]:
                out[k, :] = cur
                out[k, m] = i
                k += 1
    return k


@njit(cache=True)
def _descend(cur0, sweeps, free, st, sr, n_seen, buf):
    """:meth:`_LocalSearch.descend` without a budget: best-improvement sweeps, then the final sweep around
    the last assignment when the sweep limit stopped it (``st``, ``sr``: as :func:`_evaluate`'s)."""
    pend, n = st[5], st[6]
    seen, seen_v = sr[0], sr[2]
    cur = cur0.copy()
    one = cur.reshape(1, -1)
    n_seen = _evaluate(one, one.shape[0], st, sr, n_seen)
    s = _index(seen, _code(cur, pend, n))
    b0, b1 = seen_v[s, 0], seen_v[s, 1]
    for _ in range(sweeps):
        k = _moves(cur, free, n, buf)
        n_seen = _evaluate(buf, k, st, sr, n_seen)
        move = -1
        for c in range(k):
            s = _index(seen, _code(buf[c], pend, n))
            if _less(seen_v[s, 0], seen_v[s, 1], b0, b1):
                b0, b1, move = seen_v[s, 0], seen_v[s, 1], c
        if move < 0:
            return n_seen
        cur[:] = buf[move]
    k = _moves(cur, free, n, buf)  # the final sweep around the last assignment
    return _evaluate(buf, k, st, sr, n_seen)


def evaluation_bound(n_starts: int, p: int, n: int, max_sweeps: int, refine: int) -> int:
    """An upper bound on the assignments :func:`local_search_kernel` evaluates: each descent of ``s``
    sweeps evaluates its start, at most ``s`` sweeps of ``p (n - 1)`` moves and one final sweep of ``p n``;
    never more than the ``n^p`` assignments of the pending tasks."""
    one = 1 + (max_sweeps + 1) * p * n
    ref = p * n * (1 + (refine + 1) * p * n) if refine > 0 and p > 1 else 0
    return int(min(n_starts * one + ref, n**p))


@njit(cache=True)
def local_search_kernel(job, starts, max_sweeps, refine, cap):
    """The search of :func:`~dualgraph.baselines.oracle.local_assignment_values` without a budget (module
    docstring). ``job``: ``(consts, state, rows, dense, rate_rows, pend, n, w0, w1)``: the batch kernel's
    scenario constants (with the trapezoid flag), state and split-row arrays, ``dense[i, mask]`` the row
    of ``rate_rows`` for transmitter i sensing the pending tasks of ``mask``, the pending tasks ``pend``,
    N and the objective's weights; ``starts`` ``[S, M]`` (full assignments, distinct, in order); ``cap`` at
    least :func:`evaluation_bound`. Returns ``(best, Q, K)``: the best evaluated assignment by
    ``(-objective, makespan)`` (the first evaluated among equals, as :func:`best_index` over the
    evaluation order), ``Q[m, i]`` the best objective over the evaluated assignments with ``Y_m = i`` (NaN
    elsewhere, as ``_row_values``) and the number of assignments evaluated."""
    pend, n = job[5], job[6]
    m_tasks = starts.shape[1]
    p = pend.shape[0]
    size = 2
    while size < 2 * cap:
        size *= 2
    seen = (np.full(size, -1, np.int64), np.empty(size, np.int64))  # codes, evaluation index: under half full
    seen_a = np.empty((cap, m_tasks), np.int64)
    seen_v = np.empty((cap, 2))
    best_v = np.empty((m_tasks, n, 2))
    best_k = np.full((m_tasks, n), -1, np.int64)
    has = np.zeros((m_tasks, n), np.bool_)
    buf = np.empty((max(p * n, 1), m_tasks), np.int64)
    sr = (seen, seen_a, seen_v, best_v, best_k, has)
    n_seen = np.int64(0)  # a typed zero: a literal 0 would compile a second specialisation of _descend
    for s in range(starts.shape[0]):
        n_seen = _descend(starts[s], max_sweeps, pend, job, sr, n_seen, buf)
    if refine > 0 and p > 1:
        others = np.empty(p - 1, np.int64)
        for a in range(p):
            m = pend[a]
            q = 0
            for b in range(p):
                if b != a:
                    others[q] = pend[b]
                    q += 1
            for i in range(n):
                if has[m, i]:
                    start = seen_a[best_k[m, i]].copy()
                    n_seen = _descend(start, refine, others, job, sr, n_seen, buf)
    q_val = np.full((m_tasks, n), np.nan)
    arg = 0
    for k in range(n_seen):
        v0 = seen_v[k, 0]
        if k > 0 and _less(v0, seen_v[k, 1], seen_v[arg, 0], seen_v[arg, 1]):
            arg = k
        for b in range(p):
            mt = pend[b]
            i = seen_a[k, mt]
            if not q_val[mt, i] >= -v0:  # NaN or lower
                q_val[mt, i] = -v0
    return seen_a[arg].copy(), q_val, n_seen
