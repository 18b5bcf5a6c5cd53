"""The compiled event loop of :mod:`dualgraph.physics.timeline.batch` (numba, ``cache=True``).

:func:`run_batch` replays :meth:`Timeline.run <dualgraph.physics.timeline.engine.Timeline.run>` (run to the
end, no epochs) for many candidate decisions from one state, with the same floating-point operations in the
same order: the same event order (block arrivals by ``(arrival, task, UAV)``, sensing starts by
``(S, r_m, m)``), the same flight / waypoint / FCFS arithmetic and :func:`hypot`, CPython's correctly rounded
``math.hypot``. The Python engine stays the reference (tests compare both).
"""

from __future__ import annotations

import math

import numpy as np
from numba import njit

_SPLIT = 134217729.0  # 2^27 + 1: Veltkamp's split of a double into two 26-bit halves
_DBL_MIN = 2.2250738585072014e-308


@njit(cache=True, inline="always")
def _two_prod(a: float, b: float) -> tuple[float, float]:
    """``a * b`` as ``hi + lo`` exactly (Dekker's product, the error-free transformation CPython's
    ``dl_mul`` computes with an fma)."""
    p = a * b
    t = _SPLIT * a
    ah = t - (t - a)
    al = a - ah
    t = _SPLIT * b
    bh = t - (t - b)
    bl = b - bh
    return p, ((ah * bh - p) + ah * bl + al * bh) + al * bl


@njit(cache=True)
def hypot(x: float, y: float) -> float:
    """``math.hypot(x, y)`` as CPython computes it (``vector_norm``: lossless scaling and squaring,
    compensated sums and a differential correction of the square root: correctly rounded), so that compiled
    distances equal the engine's bit for bit."""
    x, y = abs(x), abs(y)
    mx = x if x > y else y
    if math.isinf(mx):
        return mx
    if math.isnan(x) or math.isnan(y):
        return math.nan
    if mx == 0.0:
        return mx
    _, max_e = math.frexp(mx)
    if max_e < -1023:  # subnormal: scale up first, as CPython does
        return _DBL_MIN * hypot(x / _DBL_MIN, y / _DBL_MIN)
    scale = math.ldexp(1.0, -max_e)
    csum, frac1, frac2 = 1.0, 0.0, 0.0
    for v in (x, y):
        v *= scale
        hi, lo = _two_prod(v, v)
        s = csum + hi
        frac2 += (csum - s) + hi
        csum = s
        frac1 += lo
    h = math.sqrt(csum - 1.0 + (frac1 + frac2))
    hi, lo = _two_prod(-h, h)
    s = csum + hi
    frac2 += (csum - s) + hi
    csum = s
    frac1 += lo
    v = csum - 1.0 + (frac1 + frac2)
    h += v / (2.0 * h)
    return h / scale


@njit(cache=True, inline="always")
def _less(t1: float, k1: int, t2: float, k2: int) -> bool:
    """The arrival order ``(t, m, j)`` with ``(m, j)`` packed into one key ``m N + j`` (``0 <= j < N``, so
    the keys order as the pairs do)."""
    if t1 != t2:
        return t1 < t2
    return k1 < k2


@njit(cache=True)
def _push(ht, hk, hc, n, t, k, c) -> int:
    """Push a block arrival (time, key ``m N + j``, compute time) onto the binary heap of size n."""
    q = n
    while q > 0:
        p = (q - 1) >> 1
        if _less(t, k, ht[p], hk[p]):
            ht[q], hk[q], hc[q] = ht[p], hk[p], hc[p]
            q = p
        else:
            break
    ht[q], hk[q], hc[q] = t, k, c
    return n + 1


@njit(cache=True)
def _pop(ht, hk, hc, n) -> int:
    """Remove the root (read it before calling); returns the new size."""
    n -= 1
    if n == 0:
        return 0
    t, k, c = ht[n], hk[n], hc[n]
    q = 0
    while True:
        a = 2 * q + 1
        if a >= n:
            break
        b = a + 1
        if b < n and _less(ht[b], hk[b], ht[a], hk[a]):
            a = b
        if _less(ht[a], hk[a], t, k):
            ht[q], hk[q], hc[q] = ht[a], hk[a], hc[a]
            q = a
        else:
            break
    ht[q], hk[q], hc[q] = t, k, c
    return n


@njit(cache=True)
def _next_start(pool, npool, ready, osen, a_k, now):
    """The next sensing start ``(S, r_m, m)``: the least ``(max(Omega_i^sen, r_m, now), r_m, m)`` over the
    ready pool (the engine's candidate); ``has`` False when the pool is empty."""
    has, c_s, c_r, c_m = False, 0.0, 0.0, 0
    for q in range(npool):
        m = pool[q]
        r = ready[m]
        s = osen[a_k[m]]
        if r > s:
            s = r
        if now > s:
            s = now  # a decision never starts a task in the past (after an epoch)
        if not has or s < c_s or (s == c_s and (r < c_r or (r == c_r and m < c_m))):
            has, c_s, c_r, c_m = True, s, r, m
    return has, c_s, c_r, c_m


@njit(cache=True)
def _fly(dist, v, a, trapezoid):
    """:func:`~dualgraph.physics.timeline.engine.flight_time` (``constant`` or ``trapezoid``)."""
    if not trapezoid or dist <= 0.0:
        return dist / v
    if dist >= v * v / a:
        return dist / v + v / a
    return 2.0 * math.sqrt(dist / a)


@njit(cache=True)
def _remove(pool, npool, m):
    """Drop task m from the ready pool (order is irrelevant: the candidate keys are unique)."""
    for q in range(npool):
        if pool[q] == m:
            pool[q] = pool[npool - 1]
            return npool - 1
    return npool


@njit(cache=True, error_model="numpy")
def _sense(k, m, s_next, a_k, consts, posx, posy, osen, row_of, row_ptr, row_j, row_x, rate_rows, rate_idx,
           heap, nh, n_left):  # fmt: skip
    """Commit the sensing of task m by its UAV at ``s_next`` (eq. eqTaskStartTimeEn): fly to the waypoint,
    sense, push its blocks' arrivals. Returns ``(C_m^sen, heap size, number of blocks)``."""
    tx, ty, trad, tdata, vmax, amax, sense, cmp, trapezoid = consts
    ht, hk, hc = heap
    n_uavs = posx.shape[0]
    i = a_k[m]
    px, py = posx[i], posy[i]
    dx, dy = tx[m] - px, ty[m] - py
    dist = hypot(dx, dy)
    if dist <= trad[m]:
        wx, wy, dist = px, py, 0.0
    else:
        f = (dist - trad[m]) / dist
        wx, wy, dist = px + f * dx, py + f * dy, dist - trad[m]
    c_sen = s_next + _fly(dist, vmax[i], amax[i], trapezoid) + sense[m, i]
    posx[i], posy[i] = wx, wy
    osen[i] = c_sen
    row = row_of[k, m]
    rr = rate_rows[rate_idx[k, i]]
    data = tdata[m]
    nb = 0
    for e in range(row_ptr[row], row_ptr[row + 1]):
        x = row_x[e]
        if x > 0.0:
            j = row_j[e]
            d = x * data
            arr = c_sen if j == i else c_sen + d / rr[j]
            nh = _push(ht, hk, hc, nh, arr, m * n_uavs + j, d * cmp[m, j])
            nb += 1
    n_left[m] = nb
    return c_sen, nh, nb


@njit(cache=True)
def _finished(m, f, succ_ptr, succ_idx, ready_at, preds_left, ready, finish, pool, npool, cand, osen, a_k):
    """Task m finishes at ``f`` (eq. eqTaskFinishTimeSystemEn); successors whose last predecessor it was
    become ready at ``max_p F_p`` (eq. eqReadyTaskSetEn) and join the pool. ``cand = (dirty, has, S, r, m)``
    is updated as the engine does (incrementally while it is valid, else marked dirty)."""
    dirty, has_c, c_s, c_r, c_m = cand
    finish[m] = f
    for e in range(succ_ptr[m], succ_ptr[m + 1]):
        s2 = succ_idx[e]
        if f > ready_at[s2]:
            ready_at[s2] = f
        preds_left[s2] -= 1
        if preds_left[s2] == 0:
            r_s = ready_at[s2]
            ready[s2] = r_s
            pool[npool] = s2
            npool += 1
            if not dirty and has_c:  # incremental candidate update, as the engine's
                o2 = osen[a_k[s2]]
                ks = r_s if r_s > o2 else o2
                if ks < c_s or (ks == c_s and (r_s < c_r or (r_s == c_r and s2 < c_m))):
                    c_s, c_r, c_m = ks, r_s, s2
            else:
                dirty = True
    return npool, (dirty, has_c, c_s, c_r, c_m)


@njit(cache=True)
def _summary(k, finish, deadline, weight, makespan, n_success, w_success, finish_out, keep_finish):
    """Candidate k's makespan (max known finish; NaN if none), on-time count and weight, finish times."""
    best, ns, ws, known = -math.inf, 0, 0.0, False
    for m in range(finish.shape[0]):
        f = finish[m]
        if not math.isnan(f):
            if not known or f > best:
                best = f
            known = True
            if f <= deadline[m]:
                ns += 1
                ws += weight[m]
        if keep_finish:
            finish_out[k, m] = f
    makespan[k] = best if known else math.nan
    n_success[k] = ns
    w_success[k] = ws


@njit(cache=True, error_model="numpy")
def run_batch(
    # scenario constants
    tx,
    ty,
    trad,
    tdata,
    vmax,
    amax,
    sense,
    cmp,
    succ_ptr,
    succ_idx,
    deadline,
    weight,
    trapezoid,
    # state
    now0,
    posx0,
    posy0,
    osen0,
    ocmp0,
    ready0,
    ready_at0,
    preds_left0,
    n_left0,
    fmax0,
    finish0,
    pool0,
    ht0,
    hm0,
    hj0,
    hd0,
    hc0,
    # candidates
    assign,
    row_of,
    row_ptr,
    row_j,
    row_x,
    rate_rows,
    rate_idx,
    # outputs
    makespan,
    n_success,
    w_success,
    finish_out,
    keep_finish,
):
    """Run every candidate k to the end from the state and write its makespan (over the tasks whose finish
    is known; NaN if none), on-time count and weight, and (``keep_finish``) its per-task finish times (NaN:
    never finished, e.g. held back).

    Candidate k senses unstarted task m with UAV ``assign[k, m]`` and splits it by the row
    ``row_of[k, m]`` (``(row_j, row_x)[row_ptr[r]:row_ptr[r + 1]]``); transmitter i's rates are the row
    ``rate_rows[rate_idx[k, i]]``. Started tasks keep what the state holds.
    """
    n_cand, m_tasks = assign.shape
    n_uavs = posx0.shape[0]
    cap = ht0.shape[0] + m_tasks * n_uavs + 1
    heap = (np.empty(cap), np.empty(cap, np.int64), np.empty(cap))  # arrival, key m N + j, compute time
    ht, hk, hc = heap
    hk0 = hm0 * n_uavs + hj0  # hd0 (the block's data) is not needed: its compute time hc0 is
    posx, posy, osen, ocmp = np.empty(n_uavs), np.empty(n_uavs), np.empty(n_uavs), np.empty(n_uavs)
    ready, ready_at, fmax, finish = np.empty(m_tasks), np.empty(m_tasks), np.empty(m_tasks), np.empty(m_tasks)
    preds_left, n_left = np.empty(m_tasks, np.int64), np.empty(m_tasks, np.int64)
    pool = np.empty(m_tasks + 1, np.int64)
    consts = (tx, ty, trad, tdata, vmax, amax, sense, cmp, trapezoid)
    n_heap0, n_pool0 = ht0.shape[0], pool0.shape[0]
    for k in range(n_cand):
        posx[:], posy[:], osen[:], ocmp[:] = posx0, posy0, osen0, ocmp0
        ready[:], ready_at[:], fmax[:], finish[:] = ready0, ready_at0, fmax0, finish0
        preds_left[:], n_left[:] = preds_left0, n_left0
        nh = n_heap0
        ht[:nh], hk[:nh], hc[:nh] = ht0, hk0, hc0
        npool = n_pool0
        pool[:npool] = pool0
        now = now0
        a_k = assign[k]
        cand = (True, False, 0.0, 0.0, 0)  # (dirty, has, S, r_m, m)
        while True:
            if cand[0]:
                has_c, c_s, c_r, c_m = _next_start(pool, npool, ready, osen, a_k, now)
                cand = (False, has_c, c_s, c_r, c_m)
            has_c, s_next = cand[1], cand[2] if cand[1] else math.inf
            a_next = ht[0] if nh > 0 else math.inf
            if has_c and s_next <= a_next:  # ---- sensing of task m by its UAV starts at S
                m = cand[4]
                npool = _remove(pool, npool, m)
                now = s_next
                c_sen, nh, nb = _sense(
                    k, m, s_next, a_k, consts, posx, posy, osen, row_of, row_ptr, row_j, row_x, rate_rows,
                    rate_idx, heap, nh, n_left,
                )  # fmt: skip
                cand = (True, has_c, cand[2], cand[3], cand[4])
                if nb == 0:  # nothing to compute: done when sensed
                    fmax[m] = c_sen
                    npool, cand = _finished(
                        m, c_sen, succ_ptr, succ_idx, ready_at, preds_left, ready, finish, pool, npool, cand,
                        osen, a_k,
                    )  # fmt: skip
            elif nh > 0:  # ---- a block arrives at UAV j: FCFS compute; its task may finish
                now, key, t_cmp = ht[0], hk[0], hc[0]
                mb = key // n_uavs
                j = key - mb * n_uavs
                nh = _pop(ht, hk, hc, nh)
                o = ocmp[j]
                fin = (now if now > o else o) + t_cmp
                ocmp[j] = fin
                if fin > fmax[mb]:
                    fmax[mb] = fin
                n_left[mb] -= 1
                if n_left[mb] == 0:
                    npool, cand = _finished(
                        mb, fmax[mb], succ_ptr, succ_idx, ready_at, preds_left, ready, finish, pool, npool,
                        cand, osen, a_k,
                    )  # fmt: skip
            else:
                break
        _summary(k, finish, deadline, weight, makespan, n_success, w_success, finish_out, keep_finish)
