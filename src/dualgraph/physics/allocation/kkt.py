"""The ``kkt`` allocator's kernels (internal to :mod:`dualgraph.physics.allocation`;
docs/design.md#allocation).

The exact optimum of ``min sum_j pmin(b_ij) s.t. sum_j b_ij = B_i`` per transmitter from stationarity
``pmin'(b_ij) = -mu_i`` (eq. eqPowerLowerBound under the budgets of eq. eqScaSubproblem): vectorised over all
links in numpy (:func:`kkt_bandwidth`) and in plain Python floats for small instances (:func:`kkt_scalar`,
:func:`allocate_scalar`), where numpy's per-call overhead would dominate. Both agree to ~1e-13. No cvxpy.
"""

from __future__ import annotations

import math

import numpy as np

from dualgraph.physics.channel import LN2

Q_SERIES = (1 / 2, -1 / 6, 1 / 24, -1 / 120, 1 / 720, -1 / 5040, 1 / 40320)  # q(u) / u^2 for u < 0.01


class Segments:
    """Links sorted by transmitter: segment id ``seg`` per link, ``starts`` for ``reduceat``, budgets."""

    def __init__(self, tx_sorted: np.ndarray, b_max: np.ndarray, p_max: np.ndarray):
        self.tx, self.b_max, self.p_max = tx_sorted, b_max, p_max
        self.uav, self.starts, self.counts = np.unique(tx_sorted, return_index=True, return_counts=True)
        self.n = len(self.uav)
        self.seg = np.repeat(np.arange(self.n), self.counts)
        self.B, self.P = b_max[self.uav], p_max[self.uav]

    def sum(self, v: np.ndarray) -> np.ndarray:
        return np.bincount(self.seg, weights=v, minlength=self.n)

    def matrix(self) -> np.ndarray:
        m = np.zeros((self.n, len(self.seg)))
        m[self.seg, np.arange(len(self.seg))] = 1.0
        return m


def stationarity(ell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``F(u) = ln((u - 1) e^u + 1)`` and ``dF / d ln u`` at ``u = e^ell``, without overflow or cancellation.

    With ``u = ln2 R_min / b``, ``-pmin'(b) = (N0 / g_bar) ((u - 1) e^u + 1)``, so ``pmin'(b) = -mu`` reads
    ``F(u) = ln mu - ln(N0 / g_bar)``. With ``q(u) = u - 1 + e^-u``: ``F = u + ln q`` and
    ``dF / d ln u = u^2 / q`` (increasing: ``F(e^ell)`` is convex); ``q / u^2`` is a Taylor series below 0.01.
    """
    u = np.exp(ell)
    small = u < 1e-2
    if small.all():  # the usual regime R_min << b: series only
        s = Q_SERIES[-1] * u + Q_SERIES[-2]
        for coef in Q_SERIES[-3::-1]:
            s = s * u + coef
        return u + 2.0 * ell + np.log(s), 1.0 / s
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 1.0 + np.expm1(-u) / u  # q(u) / u
        f, dfdl = u + ell + np.log(r), u / r
    if small.any():
        f[small], dfdl[small] = stationarity(ell[small])
    return f, dfdl


def kkt_joint(g: np.ndarray, sg: Segments, n0: float, r_min: float) -> np.ndarray | None:
    """The optimum of :func:`kkt_bandwidth` by the joint Newton iteration of :func:`kkt_scalar`, vectorised.

    The same start, steps and stop (``max |step| <= 1e-9`` over all links) on all transmitters at once, so
    2-3 evaluations of :func:`stationarity` instead of ~15 for the nested search. ``None`` if 40 steps do
    not get there or a value is not finite (then the safeguarded nested search runs).
    """
    a = LN2 * r_min
    c = n0 / g
    log_c, root = np.log(c), np.sqrt(c)
    b_seg, n_seg = sg.B[sg.seg], sg.counts[sg.seg]
    u = (a * sg.sum(root) / sg.B)[sg.seg] / root
    small = (np.maximum.reduceat(u, sg.starts) < 1.0)[sg.seg]
    ell = np.log(u) + np.where(small, (a * n_seg / b_seg - u) / 3.0, 0.0)
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        for _ in range(40):
            f, dfdl = stationarity(ell)
            b, r = a / np.exp(ell), f + log_c
            w = b / dfdl
            t = (sg.sum(b) - sg.B + sg.sum(w * r)) / sg.sum(w)
            step = np.clip((t[sg.seg] - r) / dfdl, -2.0, 2.0)
            ell = np.minimum(ell + step, 700.0)
            if np.max(np.abs(step)) <= 1e-9:
                break
        else:
            return None
        b = a * np.exp(-ell)
        if not (np.all(np.isfinite(b)) and np.all(b > 0)):  # pragma: no cover - defensive
            return None
        return b * (sg.B / sg.sum(b))[sg.seg]


def kkt_bandwidth(g: np.ndarray, sg: Segments, n0: float, r_min: float) -> tuple[np.ndarray, list[str]]:
    """Exact optimum of ``min sum pmin(b) s.t. sum b = B_i`` from stationarity ``pmin'(b_ij) = -mu_i``.

    Implements the KKT solution of eq. eqPowerLowerBound under the budgets of eq. eqScaSubproblem. First by
    the joint Newton iteration :func:`kkt_joint`; if that does not converge, by a safeguarded nested search:
    per transmitter, ``t = ln mu_i`` solves ``G(t) = sum_j b_ij(t) - B_i = 0`` (convex, decreasing) by Newton,
    safeguarded by bisection in ``[min_j t_j, max_j t_j]`` (``t_j``: link j's multiplier at the equal split);
    ``b_ij(t) = ln2 R_min / u`` with ``F(u) = t - ln(N0 / g_bar)`` solved by Newton in ``ln u`` (warm-started
    by the first-order step ``dt / (dF / d ln u)``). Start: ``b_ij ~ sqrt(N0 / g_bar_ij)``, exact for
    ``R_min << b``. All links of all transmitters at once; stops at ``|G| <= 1e-14 B_i`` (``mu`` ~1e-13).
    """
    b = kkt_joint(g, sg, n0, r_min)
    if b is not None:
        return b, []
    a = LN2 * r_min
    log_c = np.log(n0) - np.log(g)
    b_seg = sg.B[sg.seg]
    t_link = log_c + stationarity(np.log(a * sg.counts[sg.seg] / b_seg))[0]
    lo, hi = np.minimum.reduceat(t_link, sg.starts), np.maximum.reduceat(t_link, sg.starts)
    root_c = np.exp(0.5 * log_c)
    ell = np.log(a * sg.sum(root_c)[sg.seg] / (b_seg * root_c))
    f, dfdl = stationarity(ell)
    t = np.clip(sg.sum(log_c + f) / sg.counts, lo, hi)
    ell = ell + (t[sg.seg] - log_c - f) / dfdl
    messages: list[str] = []
    for _ in range(100):
        for _ in range(60):  # inner Newton on F(e^ell) = t - ln c (convex: monotone after one step)
            f, dfdl = stationarity(ell)
            step = np.clip((f - (t[sg.seg] - log_c)) / dfdl, -2.0, 2.0)
            ell = np.minimum(ell - step, 700.0)
            if not np.max(np.abs(step)) > 1e-9:  # quadratic convergence: remaining error ~ step^2
                break
        b = a * np.exp(-ell)
        gap = sg.sum(b) - sg.B
        with np.errstate(divide="ignore", invalid="ignore"):
            step = gap / -sg.sum(b / dfdl)  # dG/dt = -sum b / (dF / d ln u)
        lo, hi = np.where(gap > 0, t, lo), np.where(gap > 0, hi, t)
        tol = 1e-16 * (1.0 + np.abs(t))
        done = (np.abs(gap) <= 1e-14 * sg.B) | (hi - lo <= 4.0 * tol) | (np.abs(step) <= tol)
        if done.all():
            break
        t_new = t - step
        t_new = np.where((t_new > lo) & (t_new < hi), t_new, 0.5 * (lo + hi))
        dt = np.where(done, 0.0, t_new - t)
        t, ell = t + dt, ell + dt[sg.seg] / dfdl
    else:
        messages.append(
            f"kkt: multiplier search stopped at max |sum b - B| / B = {np.max(np.abs(gap) / sg.B):.2e}"
        )
    if not (np.all(np.isfinite(b)) and np.all(b > 0)):  # type: ignore[arg-type, operator]  # pragma: no cover - defensive
        messages.append("kkt: non-finite bandwidth; equal split used instead")
        b = b_seg / sg.counts[sg.seg]
    return b * (sg.B / sg.sum(b))[sg.seg], messages  # type: ignore[arg-type]


def kkt_scalar(lc: list[float], root: list[float], budget: float, a: float) -> list[float] | None:
    """One transmitter's optimum of ``min sum pmin(b) s.t. sum b = B`` in plain floats (>= 2 links).

    The same optimum as :func:`kkt_bandwidth` (``lc = ln(N0 / g_bar)``, ``root = sqrt(N0 / g_bar)``,
    ``a = ln2 R_min``), by Newton on the joint system ``F(u_j) + lc_j = t``, ``sum_j a / u_j = B`` in
    ``(ln u, t)``: eliminating ``t`` gives ``t = (sum b - B + sum w (F + lc)) / sum w`` with
    ``w = b / (dF / d ln u)`` and the steps ``(t - F - lc) / (dF / d ln u)`` (clipped to +-2). Start: the
    closed form ``b_j = B root_j / sum root`` (exact for ``R_min << b``) and, when every ``u < 1``, its
    first-order correction from ``F(u) = 2 ln u - ln 2 + 2u / 3 + O(u^2)``:
    ``ln u_j += (n a / B - u_j) / 3``; then 2 Newton steps typically reach ``|step| <= 1e-9`` (error
    ~1e-18). Returns ``None`` after 40 steps without (the caller then uses the vectorised path); overflow
    raises ``OverflowError``.
    """
    exp, log, expm1 = math.exp, math.log, math.expm1
    c6, c5, c4, c3, c2, c1, c0 = Q_SERIES[::-1]
    n = len(lc)
    k = a * sum(root) / budget
    ell = [0.0] * n
    if k < min(root):  # every u < 1
        shift = n * a / budget
        for j in range(n):
            u = k / root[j]
            ell[j] = log(u) + (shift - u) / 3.0
    else:
        for j in range(n):
            ell[j] = log(k / root[j])
    rs, ids = [0.0] * n, [0.0] * n  # F + lc and 1 / (dF / d ln u) per link
    for _ in range(40):
        sb = sw = swr = 0.0
        for j in range(n):
            el = ell[j]
            u = exp(el)
            if u < 1e-2:  # q(u) / u^2 by its series, as in stationarity
                s = (((((c6 * u + c5) * u + c4) * u + c3) * u + c2) * u + c1) * u + c0
                r = u + 2.0 * el + log(s) + lc[j]
            else:
                s = 1.0 + expm1(-u) / u
                r = u + el + log(s) + lc[j]
                s /= u
            w = a / u  # b, then b / (dF / d ln u)
            sb += w
            w *= s
            sw += w
            swr += w * r
            rs[j] = r
            ids[j] = s
        t = (sb - budget + swr) / sw
        big = 0.0
        for j in range(n):
            step = (t - rs[j]) * ids[j]
            if step > 2.0:
                step = 2.0
            elif step < -2.0:
                step = -2.0
            ell[j] += step
            if step > big:
                big = step
            elif -step > big:
                big = -step
        if big <= 1e-9:
            break
    else:
        return None
    bs = [a * exp(-el) for el in ell]
    scale = budget / sum(bs)
    return [b * scale for b in bs]


def scalar_base(c, lc, root, group, a: float):
    """One transmitter's load-independent part of :func:`allocate_scalar`: the optimal bandwidths ``bs``, the
    powers ``ps`` (``pmin(b)``, scaled down to ``P_i`` if infeasible), the minimum power, feasibility, the
    residual budgets ``(b_res, p_res)`` and the infeasibility message (or ``None``). ``None`` when the
    iteration does not converge. ``group = (tx, start, stop, B, P)`` slices the per-link lists."""
    tx, s, e, bud, pw = group
    bs = [bud] if e - s == 1 else kkt_scalar(lc[s:e], root[s:e], bud, a)
    if bs is None:
        return None
    expm1 = math.expm1
    ps = [cj * bj * expm1(a / bj) for cj, bj in zip(c[s:e], bs, strict=True)]
    total = sum(ps)
    if not 0.0 < total < math.inf:
        return None
    message = None
    if total <= pw:
        b_res, p_res = max(bud - sum(bs), 0.0), max(pw - total, 0.0)
    else:
        ps = [pw * (p / total) for p in ps]
        b_res = p_res = 0.0
        message = (
            f"UAV {tx}: infeasible, minimum power {total:.6g} W > p_max {pw:.6g} W; "
            f"powers scaled by {pw / total:.3g} (rates below R_min)"
        )
    return bs, ps, total, total <= pw, b_res, p_res, message


def scalar_finalize(bs, ps, b_res: float, p_res: float, gs, ds, n0: float, eps: float):
    """One transmitter's load-dependent part of :func:`allocate_scalar` (eqs. eqResidualDistribution,
    eqScaCommRate): the residual budgets go to its data links by ``w = D g_bar``. Returns per-link lists
    ``(b_fin, p_fin, rates)``."""
    log2 = math.log2
    b_fin, p_fin, r_fin = [], [], []
    denom = sum([dj * gj for dj, gj in zip(ds, gs, strict=True) if dj > 0]) + eps
    for b, p, dj, gj in zip(bs, ps, ds, gs, strict=True):
        if dj > 0:
            share = dj * gj / denom
            b, p = b + b_res * share, p + p_res * share
        b_fin.append(b)
        p_fin.append(p)
        r_fin.append(b * log2(1.0 + p * gj / (n0 * b)))
    return b_fin, p_fin, r_fin


def allocate_scalar(g, c, lc, root, loads, groups, n0: float, r_min: float, eps: float):
    """The whole ``kkt`` allocation (:func:`kkt_bandwidth` then :func:`_finalize`) in plain floats.

    For small instances, where numpy's per-call overhead dominates. Links are sorted by transmitter, with
    ``g_bar``, ``c = N0 / g_bar``, ``ln c``, ``sqrt c`` and the loads per link; ``groups`` holds
    ``(tx, start, stop, B, P)`` per transmitter (slices of the link lists). Same formulas (``p = pmin(b)``
    directly instead of in log space); per transmitter :func:`scalar_base` then :func:`scalar_finalize`.
    Returns ``(b_fin, p_fin, rates, b, p, min_power, feasible, messages)`` (lists per link / per group) or
    ``None`` when an iteration does not converge or a value overflows (the caller then uses the vectorised
    path).
    """
    a = LN2 * r_min
    b_fin: list = []
    p_fin: list = []
    r_fin: list = []
    b_all: list = []
    p_all: list = []
    mins: list = []
    oks: list = []
    messages: list = []
    try:
        for group in groups:
            base = scalar_base(c, lc, root, group, a)
            if base is None:
                return None
            bs, ps, total, ok, b_res, p_res, message = base
            mins.append(total)
            oks.append(ok)
            if message is not None:
                messages.append(message)
            b_all += bs
            p_all += ps
            s, e = group[1], group[2]
            bf, pf, rf = scalar_finalize(bs, ps, b_res, p_res, g[s:e], loads[s:e], n0, eps)
            b_fin += bf
            p_fin += pf
            r_fin += rf
    except (OverflowError, ZeroDivisionError, ValueError):  # pragma: no cover - extreme inputs
        return None
    return b_fin, p_fin, r_fin, b_all, p_all, mins, oks, messages
