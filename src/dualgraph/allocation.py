"""Communication resource allocation (paper Sec. "Communication Resource Allocation", DESIGN.md §3).

Per transmitter ``i`` over its retained directed out-links (eq. eqActiveTxLinkSet):
``min sum_j p_ij  s.t.  p_ij >= pmin(b_ij) (eq. eqPowerLowerBound),  sum_j b_ij <= B_i,  sum_j p_ij <= P_i``.
``pmin`` is convex and decreasing, so the optimum has ``sum b = B_i``, ``p = pmin(b)``; the power budget never
binds it and only decides feasibility (``kkt`` / ``exact`` check it afterwards, ``sca`` keeps it in its LP as
eq. eqScaSubproblem does). The residual budgets then go to the data-carrying links (eq.
eqResidualDistribution) and the final rates follow from eq. eqScaCommRate. Methods: ``kkt`` (default; exact
optimum from stationarity by a joint Newton iteration, no cvxpy: in plain Python floats up to
``_SMALL_LINKS`` directed links, where numpy's per-call overhead would dominate, vectorised over all links in
numpy above; both paths agree to ~1e-13), ``exact`` (cvxpy + Clarabel, exponential cones; verification) and
``sca`` (the paper's SCA, one cached DPP LP for all transmitters).

Pinned choices: a transmitter without retained out-links has no entry anywhere. An infeasible transmitter
(optimal ``sum pmin > P_i``) never raises: its powers are scaled down proportionally to ``sum p = P_i``
(rates fall below ``R_min``), it gets no residual, is marked infeasible and its ``min_power`` is still the
optimal ``sum pmin``. Solver failures of ``exact`` / ``sca`` are reported in ``messages`` and fall back to
``kkt``. cvxpy is imported only by ``exact`` / ``sca``. Units (DESIGN.md §1): MHz, W, W/MHz, Mbit, Mbit/s.
"""

from __future__ import annotations

import math
import operator
import warnings
from collections import OrderedDict
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from dualgraph.channel import LN2, pmin, pmin_derivative, rate

if TYPE_CHECKING:
    from dualgraph.decision import Decision
    from dualgraph.scenario import Scenario

METHODS = ("kkt", "exact", "sca")
DEFAULT_EPS = 1e-12
_OPTIONS = {"kkt": {"eps"}, "exact": {"eps"}, "sca": {"eps", "rho", "max_iter", "tol", "decay"}}
_Q_SERIES = (1 / 2, -1 / 6, 1 / 24, -1 / 120, 1 / 720, -1 / 5040, 1 / 40320)  # q(u) / u^2 for u < 0.01
_SMALL_LINKS = 96  # kkt in plain floats up to this many directed links (numpy above: faster there)
_EXACT_TOLS = (1e-10, 1e-9, 1e-8, 1e-7, 1e-6)  # Clarabel tolerances tried in turn by ``exact``
_PROBLEMS: OrderedDict[tuple, tuple] = OrderedDict()  # cvxpy problems by (method, n_tx, n_links)


@dataclass(frozen=True)
class AllocationArrays:
    """Raw result of :func:`allocate_arrays`, aligned with its links ``[L]`` and UAVs ``[N]``.

    ``bandwidth`` / ``power`` / ``rates`` are final (after eq. eqResidualDistribution); ``base_*`` are before
    it; ``min_power`` is 0 and ``feasible`` True for UAVs without links (``has_links`` False).
    """

    bandwidth: np.ndarray
    power: np.ndarray
    rates: np.ndarray
    base_bandwidth: np.ndarray
    base_power: np.ndarray
    min_power: np.ndarray
    feasible: np.ndarray
    has_links: np.ndarray
    method: str
    messages: tuple[str, ...] = ()
    iterations: int = 0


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
        """Rates in the DESIGN.md §9 format ``[{"i", "j", "rate"}]``, sorted by ``(i, j)``."""
        return [{"i": i, "j": j, "rate": r} for (i, j), r in sorted(self.rates.items())]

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


class _SolverFailure(RuntimeError):
    """A cvxpy solve that gave no usable optimum."""


def link_loads(scenario: Scenario, decision: Decision) -> np.ndarray:
    """Implements eq. eqLinkDataAmount: ``D[i, j]`` (Mbit) sent by sensing UAV i to computing UAV j != i.

    ``D[i, j] = sum over tasks m with assign[m] == i of x_{m,j} L_m``; the diagonal is 0. Shape ``[N, N]``.
    """
    n, m = scenario.n_uavs, scenario.n_tasks
    y = np.zeros((m, n))
    y[np.arange(m), np.asarray(decision.assign, dtype=int)] = 1.0
    d = y.T @ (_split_matrix(decision, n) * scenario.task_array[:, 3][:, None])
    np.fill_diagonal(d, 0.0)
    return d


def _split_matrix(decision: Decision, n: int) -> np.ndarray:
    """``decision.split_matrix(n)`` by one ``np.add.at`` (same sums, same order) for integer keys."""
    rows = decision.split
    js = np.asarray([j for row in rows for j, _ in row])
    if js.dtype.kind != "i":  # no entries, or keys that are not integers: numpy's own indexing rules
        return decision.split_matrix(n)
    x = np.zeros((len(rows), n))
    np.add.at(x, ([m for m, row in enumerate(rows) for _ in row], js), [v for row in rows for _, v in row])
    return x


def directed_links(decision: Decision) -> np.ndarray:
    """Implements eq. eqActiveTxLinkSet: both directions of every retained link, sorted, ``[L, 2]``."""
    pairs = np.asarray(decision.topology, dtype=int).reshape(-1, 2)
    base = int(pairs.max(initial=0)) + 1
    keys = np.unique(np.concatenate([pairs[:, 0] * base + pairs[:, 1], pairs[:, 1] * base + pairs[:, 0]]))
    keys = keys[keys // base != keys % base]
    return np.column_stack([keys // base, keys % base]).astype(int)


class _Segments:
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


# ---------------------------------------------------------------------------------------------- kkt
def _stationarity(ell: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``F(u) = ln((u - 1) e^u + 1)`` and ``dF / d ln u`` at ``u = e^ell``, without overflow or cancellation.

    With ``u = ln2 R_min / b``, ``-pmin'(b) = (N0 / g_bar) ((u - 1) e^u + 1)``, so ``pmin'(b) = -mu`` reads
    ``F(u) = ln mu - ln(N0 / g_bar)``. With ``q(u) = u - 1 + e^-u``: ``F = u + ln q`` and
    ``dF / d ln u = u^2 / q`` (increasing: ``F(e^ell)`` is convex); ``q / u^2`` is a Taylor series below 0.01.
    """
    u = np.exp(ell)
    small = u < 1e-2
    if small.all():  # the usual regime R_min << b: series only
        s = _Q_SERIES[-1] * u + _Q_SERIES[-2]
        for coef in _Q_SERIES[-3::-1]:
            s = s * u + coef
        return u + 2.0 * ell + np.log(s), 1.0 / s
    with np.errstate(divide="ignore", invalid="ignore"):
        r = 1.0 + np.expm1(-u) / u  # q(u) / u
        f, dfdl = u + ell + np.log(r), u / r
    if small.any():
        f[small], dfdl[small] = _stationarity(ell[small])
    return f, dfdl


def _kkt_joint(g: np.ndarray, sg: _Segments, n0: float, r_min: float) -> np.ndarray | None:
    """The optimum of :func:`_kkt_bandwidth` by the joint Newton iteration of :func:`_kkt_scalar`, vectorised.

    The same start, steps and stop (``max |step| <= 1e-9`` over all links) on all transmitters at once, so
    2-3 evaluations of :func:`_stationarity` instead of ~15 for the nested search. ``None`` if 40 steps do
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
            f, dfdl = _stationarity(ell)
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


def _kkt_bandwidth(g: np.ndarray, sg: _Segments, n0: float, r_min: float) -> tuple[np.ndarray, list[str]]:
    """Exact optimum of ``min sum pmin(b) s.t. sum b = B_i`` from stationarity ``pmin'(b_ij) = -mu_i``.

    Implements the KKT solution of eq. eqPowerLowerBound under the budgets of eq. eqScaSubproblem. First by
    the joint Newton iteration :func:`_kkt_joint`; if that does not converge, by a safeguarded nested search:
    per transmitter, ``t = ln mu_i`` solves ``G(t) = sum_j b_ij(t) - B_i = 0`` (convex, decreasing) by Newton,
    safeguarded by bisection in ``[min_j t_j, max_j t_j]`` (``t_j``: link j's multiplier at the equal split);
    ``b_ij(t) = ln2 R_min / u`` with ``F(u) = t - ln(N0 / g_bar)`` solved by Newton in ``ln u`` (warm-started
    by the first-order step ``dt / (dF / d ln u)``). Start: ``b_ij ~ sqrt(N0 / g_bar_ij)``, exact for
    ``R_min << b``. All links of all transmitters at once; stops at ``|G| <= 1e-14 B_i`` (``mu`` ~1e-13).
    """
    b = _kkt_joint(g, sg, n0, r_min)
    if b is not None:
        return b, []
    a = LN2 * r_min
    log_c = np.log(n0) - np.log(g)
    b_seg = sg.B[sg.seg]
    t_link = log_c + _stationarity(np.log(a * sg.counts[sg.seg] / b_seg))[0]
    lo, hi = np.minimum.reduceat(t_link, sg.starts), np.maximum.reduceat(t_link, sg.starts)
    root_c = np.exp(0.5 * log_c)
    ell = np.log(a * sg.sum(root_c)[sg.seg] / (b_seg * root_c))
    f, dfdl = _stationarity(ell)
    t = np.clip(sg.sum(log_c + f) / sg.counts, lo, hi)
    ell = ell + (t[sg.seg] - log_c - f) / dfdl
    messages: list[str] = []
    for _ in range(100):
        for _ in range(60):  # inner Newton on F(e^ell) = t - ln c (convex: monotone after one step)
            f, dfdl = _stationarity(ell)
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
    if not (np.all(np.isfinite(b)) and np.all(b > 0)):  # pragma: no cover - defensive
        messages.append("kkt: non-finite bandwidth; equal split used instead")
        b = b_seg / sg.counts[sg.seg]
    return b * (sg.B / sg.sum(b))[sg.seg], messages


# ---------------------------------------------------------------------------------------------- kkt, scalar
def _kkt_scalar(lc: list[float], root: list[float], budget: float, a: float) -> list[float] | None:
    """One transmitter's optimum of ``min sum pmin(b) s.t. sum b = B`` in plain floats (>= 2 links).

    The same optimum as :func:`_kkt_bandwidth` (``lc = ln(N0 / g_bar)``, ``root = sqrt(N0 / g_bar)``,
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
    c6, c5, c4, c3, c2, c1, c0 = _Q_SERIES[::-1]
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
            if u < 1e-2:  # q(u) / u^2 by its series, as in _stationarity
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


def _allocate_scalar(g, c, lc, root, loads, groups, n0: float, r_min: float, eps: float):
    """The whole ``kkt`` allocation (:func:`_kkt_bandwidth` then :func:`_finalize`) in plain floats.

    For small instances, where numpy's per-call overhead dominates. Links are sorted by transmitter, with
    ``g_bar``, ``c = N0 / g_bar``, ``ln c``, ``sqrt c`` and the loads per link; ``groups`` holds
    ``(tx, start, stop, B, P)`` per transmitter (slices of the link lists). Same formulas (``p = pmin(b)``
    directly instead of in log space). Returns ``(b_fin, p_fin, rates, b, p, min_power, feasible,
    messages)`` (lists per link / per group) or ``None`` when an iteration does not converge or a value
    overflows (the caller then uses the vectorised path).
    """
    a = LN2 * r_min
    log2, expm1, inf = math.log2, math.expm1, math.inf
    b_fin, p_fin, r_fin, b_all, p_all, mins, oks, messages = [], [], [], [], [], [], [], []
    try:
        for tx, s, e, bud, pw in groups:
            bs = [bud] if e - s == 1 else _kkt_scalar(lc[s:e], root[s:e], bud, a)
            if bs is None:
                return None
            ps = [cj * bj * expm1(a / bj) for cj, bj in zip(c[s:e], bs, strict=True)]
            total = sum(ps)
            if not 0.0 < total < inf:
                return None
            mins.append(total)
            oks.append(total <= pw)
            if total <= pw:
                b_res, p_res = max(bud - sum(bs), 0.0), max(pw - total, 0.0)
            else:
                ps = [pw * (p / total) for p in ps]
                b_res = p_res = 0.0
                messages.append(
                    f"UAV {tx}: infeasible, minimum power {total:.6g} W > p_max {pw:.6g} W; "
                    f"powers scaled by {pw / total:.3g} (rates below R_min)"
                )
            b_all += bs
            p_all += ps
            gs, ds = g[s:e], loads[s:e]
            denom = sum([dj * gj for dj, gj in zip(ds, gs, strict=True) if dj > 0]) + eps
            for b, p, dj, gj in zip(bs, ps, ds, gs, strict=True):
                if dj > 0:
                    share = dj * gj / denom
                    b, p = b + b_res * share, p + p_res * share
                b_fin.append(b)
                p_fin.append(p)
                r_fin.append(b * log2(1.0 + p * gj / (n0 * b)))
    except (OverflowError, ZeroDivisionError, ValueError):  # pragma: no cover - extreme inputs
        return None
    return b_fin, p_fin, r_fin, b_all, p_all, mins, oks, messages


# ---------------------------------------------------------------------------------------------- cvxpy
def _cached(key: tuple, build):
    if key not in _PROBLEMS:
        _PROBLEMS[key] = build()
        if len(_PROBLEMS) > 32:
            _PROBLEMS.popitem(last=False)
    _PROBLEMS.move_to_end(key)
    return _PROBLEMS[key]


def _clarabel(problem, var, what: str, **settings) -> np.ndarray:
    """Solve with Clarabel (a fresh solver each time: its data update keeps stale equilibration)."""
    import cvxpy as cp

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        problem.solve(solver=cp.CLARABEL, warm_start=False, **settings)
    if problem.status != cp.OPTIMAL:
        raise _SolverFailure(f"{what}: Clarabel status {problem.status!r}")
    if var.value is None or not np.all(np.isfinite(var.value)):
        raise _SolverFailure(f"{what}: non-finite solution")
    return np.asarray(var.value)


def _clean(b: np.ndarray, sg: _Segments) -> np.ndarray:
    """Solver bandwidths made positive (``>= 1e-12 B_i``) and within budget."""
    b = np.maximum(b, 1e-12 * sg.B[sg.seg])
    return b / np.maximum(sg.sum(b) / sg.B, 1.0)[sg.seg]


def _exact_bandwidth(g: np.ndarray, sg: _Segments, n0: float, r_min: float) -> tuple[np.ndarray, list[str]]:
    """Optimum of ``min sum pmin(b) s.t. sum b <= B_i`` (eq. eqPowerLowerBound) by exponential cones.

    One-link transmitters take ``b = B_i``. Otherwise, with ``c = N0 / g``, ``a = ln2 R_min``, each link is
    scaled by its equal split ``b_eq`` (``u = a / b_eq``, ``y = b / b_eq``): ``b e^(a/b) <= t`` is
    ``(u (1 - y), y, y + u (1 - y) + s) in K_exp`` (``y e^(x/y) <= z``) with ``s >= 0`` the excess over the
    cone's tangent plane, and ``pmin / (c b_eq) = u e^u + e^u s + (e^u (1 - u) - 1) y``: every entry is O(1)
    and the objective holds only the curvature part, which is normalised per transmitter (separable, so the
    optimum does not move). The optimum is flat when ``R_min << b`` (``b`` is resolved to ~sqrt(tolerance)):
    Clarabel runs at tolerance 1e-10 and, if that is not "optimal", again without its equilibration (which
    can stall short of the optimum: "optimal_inaccurate" at every tolerance, seen on a plain 2-link
    instance), then at 1e-9 ... 1e-6 with and without it (reported).
    """
    import cvxpy as cp

    b = sg.B[sg.seg].copy()
    multi = sg.counts[sg.seg] > 1
    if not multi.any():
        return b, []
    g, sg = g[multi], _Segments(sg.tx[multi], sg.b_max, sg.p_max)

    def build():
        y, s = cp.Variable(len(g), nonneg=True), cp.Variable(len(g))
        par = {k: cp.Parameter(len(g), nonneg=k != "w_y") for k in ("u", "w_s", "w_y")}
        par["inc"] = cp.Parameter((sg.n, len(g)), nonneg=True)
        par["cap"] = cp.Parameter(sg.n, nonneg=True)
        x = cp.multiply(par["u"], 1.0 - y)
        cons = [cp.ExpCone(x, y, y + x + s), par["inc"] @ y <= par["cap"]]
        problem = cp.Problem(cp.Minimize(par["w_s"] @ s + par["w_y"] @ y), cons)
        if not problem.is_dpp():  # pragma: no cover - programming error
            raise RuntimeError("exact allocation problem is not DPP")
        return problem, y, par

    problem, y, par = _cached(("exact", sg.n, len(g)), build)
    b_eq = sg.B[sg.seg] / sg.counts[sg.seg]
    u, cb = LN2 * r_min / b_eq, n0 / g * b_eq
    scale = cb / sg.sum(cb * (np.expm1(u) - u))[sg.seg]
    values = {"u": u, "w_s": scale * np.exp(u), "w_y": scale * (np.exp(u) * (1.0 - u) - 1.0)}
    for k, v in {**values, "inc": sg.matrix(), "cap": sg.counts.astype(float)}.items():
        par[k].value = v
    missed: list[str] = []
    for tol, extra in ((tol, extra) for tol in _EXACT_TOLS for extra in ({}, {"equilibrate_enable": False})):
        what = f"tolerance {tol:g}" + (" without equilibration" if extra else "")
        try:
            y_opt = _clarabel(
                problem, y, what, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, max_iter=200, **extra
            )
            break
        except (cp.error.SolverError, _SolverFailure) as exc:
            missed.append(str(exc) if isinstance(exc, _SolverFailure) else f"{what}: {exc}")
    else:
        raise _SolverFailure("; ".join(missed))
    b[multi] = _clean(y_opt * b_eq, sg)
    return b, ([f"exact: optimal only at {what} ({'; '.join(missed)})"] if missed else [])


def _sca_bandwidth(
    g: np.ndarray, sg: _Segments, n0: float, r_min: float, rho: float, max_iter: int, tol: float, decay: float
) -> tuple[np.ndarray, np.ndarray, int, list[str]]:
    """The paper's SCA: eqs. eqLinearizedPowerBound, eqScaSubproblem and eqDampingUpdate.

    At ``b^(q)`` the LP of eq. eqScaSubproblem (tangent ``p >= pmin(b^q) + d^q (b - b^q)``, ``p, b >= 0``,
    both budgets) is solved for all transmitters at once, in the rescaled variables ``beta = b / B_i`` and
    ``delta = (p - pmin(b^q)) / sigma``, ``sigma = -d^q B_i`` (the tangent reads ``delta + beta >= beta^q``;
    all coefficients O(1)). Then ``b <- rho_q b* + (1 - rho_q) b^q`` with ``rho_q = rho / (1 + decay q)``
    (eq. eqDampingUpdate; the paper's constant ``rho`` for ``decay = 0``) until ``max |db| / B_i < tol`` or
    ``max_iter``, from ``b = B_i / n_i``. The LP optimum is a vertex (a transmitter's whole budget on its
    steepest tangent), so with a constant ``rho`` the iterates keep circling the optimum (Frank-Wolfe with a
    fixed step): the iterate of least true ``sum_j pmin(b_ij)`` is kept per transmitter (separable).

    Returns:
        ``b``, the linearised power at it (``pmin`` for the start), the LPs solved and messages.
    """
    import cvxpy as cp

    n_links = len(g)

    def build():
        beta, delta = cp.Variable(n_links, nonneg=True), cp.Variable(n_links)
        par = {k: cp.Parameter(n_links, nonneg=True) for k in ("beta_q", "kappa", "w")}
        par.update(
            inc=cp.Parameter((sg.n, n_links), nonneg=True), inc_p=cp.Parameter((sg.n, n_links), nonneg=True)
        )
        par["rhs_p"] = cp.Parameter(sg.n)
        cons = [delta + beta >= par["beta_q"], delta >= -par["kappa"], par["inc"] @ beta <= 1.0]
        problem = cp.Problem(cp.Minimize(par["w"] @ delta), [*cons, par["inc_p"] @ delta <= par["rhs_p"]])
        if not problem.is_dpp():  # pragma: no cover - programming error
            raise RuntimeError("sca subproblem is not DPP")
        return problem, beta, par

    problem, beta, par = _cached(("sca", sg.n, n_links), build)
    b_link, inc = sg.B[sg.seg], sg.matrix()
    par["inc"].value = inc
    b = b_link / sg.counts[sg.seg]
    pm = pmin(b, g, n0, r_min)
    best_b, best_p, best_obj, best_it = b, pm, sg.sum(pm), np.zeros(sg.n, dtype=int)
    messages: list[str] = []
    change, it = np.inf, 0
    for it in range(1, max_iter + 1):
        d = pmin_derivative(b, g, n0, r_min)
        sigma = -d * b_link
        if not (np.all(np.isfinite(pm)) and np.all(np.isfinite(sigma)) and np.all(sigma > 0)):
            raise _SolverFailure(f"sca: non-finite tangent at iteration {it}")
        norm = np.maximum(sg.P, sg.sum(pm))  # the power rows are scaled by max(P_i, sum pmin)
        par["beta_q"].value, par["kappa"].value, par["w"].value = b / b_link, pm / sigma, sigma / sigma.sum()
        par["inc_p"].value = inc * (sigma / norm[sg.seg])[None, :]
        par["rhs_p"].value = (sg.P - sg.sum(pm)) / norm
        b_star = np.clip(_clarabel(problem, beta, f"sca iteration {it}"), 0.0, 1.0) * b_link
        rho_q = rho / (1.0 + decay * (it - 1))
        b_new = rho_q * b_star + (1.0 - rho_q) * b
        p_lin = np.maximum(pm + d * (b_new - b), 0.0)
        change, b = float(np.max(np.abs(b_new - b) / b_link)), b_new
        pm = pmin(b, g, n0, r_min)
        obj = sg.sum(pm)
        better = obj < best_obj
        best_obj, best_it = np.where(better, obj, best_obj), np.where(better, it, best_it)
        best_b, best_p = np.where(better[sg.seg], b, best_b), np.where(better[sg.seg], p_lin, best_p)
        if change < tol:
            break
    else:
        messages.append(f"sca: not converged after {max_iter} iterations (last relative change {change:.2e})")
    if np.any(best_it != it):
        kept = ", ".join(f"UAV {int(i)}: {int(q)}" for i, q in zip(sg.uav, best_it, strict=True))
        messages.append(f"sca: kept the best iterate per transmitter ({kept}; last {it})")
    return _clean(best_b, sg), best_p, it, messages


# ---------------------------------------------------------------------------------------------- assembly
def _finalize(b, g, loads, sg: _Segments, n0: float, r_min: float, eps: float, p_floor=None) -> tuple:
    """Implements eqs. eqResidualResourceSca, eqEnhancementWeight, eqResidualDistribution,
    eqFinalResourceSca and eqScaCommRate, after the powers and the infeasibility scaling.

    ``p = pmin(b)`` (``max(p_floor, pmin(b))`` for sca); a transmitter with ``sum p > P_i`` gets
    ``p <- P_i p / sum p`` (log space: no overflow) and no residual. Otherwise ``B_res = B_i - sum b`` and
    ``P_res = P_i - sum p`` go to the data links (``D_ij > 0``) by ``w = D_ij g_bar_ij``:
    ``Delta = res w / (sum w + eps)``. Returns final b, p, R, base p, min power and feasibility per segment.
    """
    u = LN2 * r_min / b
    with np.errstate(over="ignore", divide="ignore", invalid="ignore"):
        log_em1 = np.where(u > 30.0, u + np.log1p(-np.exp(-u)), np.log(np.expm1(u)))
        log_p = np.log(n0 / g) + np.log(b) + log_em1  # ln pmin(b), finite for any b > 0
        if p_floor is not None:
            log_p = np.maximum(log_p, np.log(p_floor))
        peak = np.maximum.reduceat(log_p, sg.starts)
        log_total = peak + np.log(sg.sum(np.exp(log_p - peak[sg.seg])))
        ok = log_total <= np.log(sg.P)
    p = np.where(ok[sg.seg], np.exp(log_p), sg.P[sg.seg] * np.exp(log_p - log_total[sg.seg]))
    b_res = np.where(ok, np.maximum(sg.B - sg.sum(b), 0.0), 0.0)
    p_res = np.where(ok, np.maximum(sg.P - sg.sum(p), 0.0), 0.0)
    w = np.where(loads > 0, loads * g, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(w > 0, w / (sg.sum(w) + eps)[sg.seg], 0.0)
    b_fin, p_fin = b + b_res[sg.seg] * share, p + p_res[sg.seg] * share
    return b_fin, p_fin, rate(b_fin, p_fin, g, n0), p, np.exp(log_total), ok


def _check_options(method: str, options: dict[str, Any]) -> None:
    if method not in METHODS:
        raise ValueError(f"method: must be one of {METHODS}, got {method!r}")
    if set(options) - _OPTIONS[method]:
        raise ValueError(
            f"options {sorted(set(options) - _OPTIONS[method])} not accepted by method {method!r}"
        )


def _arrays_small(g: np.ndarray, d: np.ndarray, sg: _Segments, n0: float, r_min: float, eps: float):
    """:func:`_allocate_scalar` on links sorted by transmitter, as arrays; ``None`` where it gives up."""
    gl = g.tolist()
    c = [n0 / v for v in gl]
    bounds = [*sg.starts.tolist(), len(gl)]
    groups = [
        (i, bounds[k], bounds[k + 1], bud, pw)
        for k, (i, bud, pw) in enumerate(zip(sg.uav.tolist(), sg.B.tolist(), sg.P.tolist(), strict=True))
    ]
    log, sqrt = math.log, math.sqrt
    out = _allocate_scalar(
        gl, c, [log(v) for v in c], [sqrt(v) for v in c], d.tolist(), groups, n0, r_min, eps
    )
    if out is None:
        return None
    *per_link, mins, oks, messages = out
    return (*(np.array(v) for v in per_link), np.array(mins), np.array(oks, dtype=bool), messages)


def allocate_arrays(
    g_bar, tx, b_max, p_max, n0: float, r_min: float, loads, method: str = "kkt", **options: Any
) -> AllocationArrays:
    """Allocate bandwidth and power over flat arrays of directed links (the vectorised core).

    Args:
        g_bar: equivalent gain per directed link (eq. eqEquivalentChannelGain), ``[L]``, > 0.
        tx: transmitter UAV index per link, ``[L]`` (any order).
        b_max: bandwidth budget ``B_i`` per UAV (MHz), ``[N]``.
        p_max: power budget ``P_i`` per UAV (W), ``[N]``.
        n0: noise PSD (W/MHz).
        r_min: minimum rate (Mbit/s).
        loads: data ``D_ij`` per link (Mbit, eq. eqLinkDataAmount), ``[L]``, >= 0.
        method: ``"kkt"`` (default), ``"exact"`` or ``"sca"``.
        **options: ``eps`` (1e-12, eq. eqResidualDistribution); for ``sca`` also ``rho`` (0.5), ``max_iter``
            (50), ``tol`` (1e-6) and ``decay`` (0: the paper's constant damping).

    Returns:
        :class:`AllocationArrays` aligned with the inputs.

    Raises:
        ValueError: unknown ``method`` or option, or malformed inputs; never for infeasibility or solver
            failures (those are in ``messages``).
    """
    _check_options(method, options)
    eps = float(options.get("eps", DEFAULT_EPS))
    g, d = np.asarray(g_bar, dtype=float).reshape(-1), np.asarray(loads, dtype=float).reshape(-1)
    txa = np.asarray(tx).reshape(-1)
    bm, pm = np.asarray(b_max, dtype=float).reshape(-1), np.asarray(p_max, dtype=float).reshape(-1)
    n, n_links = len(bm), len(g)
    if len(txa) != n_links or len(d) != n_links or len(pm) != n:
        raise ValueError(f"tx / loads / p_max: need {n_links} / {n_links} / {n} entries")
    if n_links and not (np.issubdtype(txa.dtype, np.integer) and 0 <= txa.min() and txa.max() < n):
        raise ValueError(f"tx: must hold UAV indices in 0..{n - 1}")
    if not (np.all(np.isfinite(g) & (g > 0)) and np.all(np.isfinite(d) & (d >= 0))):
        raise ValueError("g_bar / loads: must be finite, g_bar > 0 and loads >= 0")
    if not (n0 > 0 and r_min > 0 and eps >= 0):
        raise ValueError(f"n0, r_min, eps: need > 0, > 0, >= 0; got {n0!r}, {r_min!r}, {eps!r}")
    if n_links and not np.all(np.isfinite(bm[txa]) & (bm[txa] > 0) & np.isfinite(pm[txa]) & (pm[txa] >= 0)):
        raise ValueError("b_max / p_max: transmitters need finite b_max > 0 and p_max >= 0")
    min_power, feasible, has_links = np.zeros(n), np.ones(n, dtype=bool), np.zeros(n, dtype=bool)
    if n_links == 0:
        z = np.zeros(0)
        return AllocationArrays(z, z, z, z, z, min_power, feasible, has_links, method)

    order = np.argsort(txa, kind="stable")
    gs, ds, sg = g[order], d[order], _Segments(txa[order].astype(int), bm, pm)
    messages: list[str] = []
    used, iterations, p_floor, b = method, 0, None, None
    if method != "kkt":
        import cvxpy as cp

        try:
            if method == "exact":
                b, msgs = _exact_bandwidth(gs, sg, n0, r_min)
            else:
                rho, max_iter = float(options.get("rho", 0.5)), int(options.get("max_iter", 50))
                tol, decay = float(options.get("tol", 1e-6)), float(options.get("decay", 0.0))
                if not (0.0 < rho <= 1.0 and max_iter >= 1 and tol > 0 and decay >= 0):
                    raise ValueError(
                        f"sca options: need 0 < rho <= 1, max_iter >= 1, tol > 0, decay >= 0; {options}"
                    )
                b, p_floor, iterations, msgs = _sca_bandwidth(gs, sg, n0, r_min, rho, max_iter, tol, decay)
            messages += msgs
        except (cp.error.SolverError, _SolverFailure, ArithmeticError, np.linalg.LinAlgError) as exc:
            messages.append(f"{method}: solver failed ({type(exc).__name__}: {exc}); fell back to kkt")
            used, iterations, p_floor, b = "kkt", 0, None, None
    inv = np.empty(n_links, dtype=int)
    inv[order] = np.arange(n_links)
    if b is None and n_links <= _SMALL_LINKS:  # kkt (asked for, or the fallback) in plain floats
        fast = _arrays_small(gs, ds, sg, n0, r_min, eps)
        if fast is not None:
            b_fin, p_fin, r_fin, b, p_base, mp, ok, msgs = fast
            min_power[sg.uav], feasible[sg.uav], has_links[sg.uav] = mp, ok, True
            arrays = (b_fin[inv], p_fin[inv], r_fin[inv], b[inv], p_base[inv])
            return AllocationArrays(*arrays, min_power, feasible, has_links, used, (*messages, *msgs))
    if b is None:
        b, msgs = _kkt_bandwidth(gs, sg, n0, r_min)
        messages += msgs

    b_fin, p_fin, r_fin, p_base, mp, ok = _finalize(b, gs, ds, sg, n0, r_min, eps, p_floor)
    if p_floor is not None:
        short = np.maximum(pmin(b, gs, n0, r_min) - p_floor, 0.0)
        n_rep = int(np.sum(short > 1e-12 * p_floor))
        messages.append(f"sca: p <- max(p, pmin(b)) raised {n_rep} of {n_links} links (+{short.sum():.3e} W)")
    for s in np.flatnonzero(~ok):
        messages.append(
            f"UAV {int(sg.uav[s])}: infeasible, minimum power {mp[s]:.6g} W > p_max {sg.P[s]:.6g} W; "
            f"powers scaled by {sg.P[s] / mp[s]:.3g} (rates below R_min)"
        )
    min_power[sg.uav], feasible[sg.uav], has_links[sg.uav] = mp, ok, True
    arrays = (b_fin[inv], p_fin[inv], r_fin[inv], b[inv], p_base[inv])
    return AllocationArrays(*arrays, min_power, feasible, has_links, used, tuple(messages), iterations)


class _Static:
    """Per-scenario plain-float views for the scalar ``kkt`` path (cached on the scenario, see `_static`)."""

    def __init__(self, scenario: Scenario):
        prm, ua = scenario.params, scenario.uav_array
        self.n, self.m = scenario.n_uavs, scenario.n_tasks
        self.n0, self.r_min = float(prm.N0), float(prm.R_min)
        self.b_max, self.p_max = ua[:, 6].tolist(), ua[:, 5].tolist()
        self.tx_ok = [
            0 < b < math.inf and 0 <= p < math.inf for b, p in zip(self.b_max, self.p_max, strict=True)
        ]
        self.data = scenario.task_array[:, 3].tolist()
        finite = [self.n0, self.r_min, *self.data]
        self.usable = self.n0 > 0 and self.r_min > 0 and all(-math.inf < v < math.inf for v in finite)
        self.g = scenario.eq_gain_matrix.tolist()
        # per candidate link (g_bar > 0, finite): N0 / g_bar, its log and square root; None elsewhere
        self.c = [[self.n0 / v if 0 < v < math.inf else None for v in row] for row in self.g]
        self.lc = [[None if v is None else math.log(v) for v in row] for row in self.c]
        self.root = [[None if v is None else math.sqrt(v) for v in row] for row in self.c]


def _static(scenario: Scenario) -> _Static:
    st = scenario.__dict__.get("_allocation_static")
    if st is None:
        st = _Static(scenario)
        scenario.__dict__["_allocation_static"] = st  # same mechanism as functools.cached_property
    return st


def _prepare(scenario: Scenario, decision: Decision) -> tuple | None:
    """Directed links (eq. eqActiveTxLinkSet) and their loads (eq. eqLinkDataAmount) in plain Python.

    The same values as :func:`directed_links` / :func:`link_loads` from the decision's tuples, without numpy.
    Returns ``(links, g, c, lc, root, loads, groups, total, kept)``: links sorted, their ``g_bar``,
    ``N0 / g_bar``, its log and square root, loads, ``(tx, start, stop, B, P)`` per transmitter, the data sent
    over all (also non-retained) pairs and over the retained links; or ``None`` for anything unusual
    (indices out of range or not integers, non-candidate links, negative or non-finite loads, budgets or
    parameters): the numpy path then handles it and raises the errors.
    """
    st = _static(scenario)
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
    """Allocate bandwidth and power on both directions of every retained link of ``decision`` (DESIGN.md §3).

    Args:
        scenario: gains ``eq_gain_matrix``, budgets ``b_max`` / ``p_max``, ``N0``, ``R_min``, task data.
        decision: assignment and split (for the loads of eq. eqLinkDataAmount) and the retained topology.
        method: ``"kkt"`` (default), ``"exact"`` or ``"sca"``.
        **options: see :func:`allocate_arrays`.

    Returns:
        :class:`Allocation` with an entry per directed retained link and per transmitting UAV.

    Raises:
        ValueError: unknown ``method`` / option, or a retained link that is not a candidate link.
    """
    _check_options(method, options)
    prep = _prepare(scenario, decision) if 2 * len(decision.topology) <= _SMALL_LINKS else None
    if prep is None:  # large or unusual input: the numpy path (which also raises the errors)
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
        if method == "kkt" and len(keys) <= _SMALL_LINKS:
            st, eps = _static(scenario), options.get("eps", DEFAULT_EPS)
            if isinstance(eps, (int, float)) and eps >= 0:
                out = _allocate_scalar(g, c, lc, root, loads, groups, st.n0, st.r_min, float(eps))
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
    raw = allocate_arrays(g, tx, ua[:, 6], ua[:, 5], prm.N0, prm.R_min, loads, method, **options)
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


def _stray(total: float, kept: float) -> tuple[str, ...]:
    """The message on data split over pairs that are not retained links (``total`` vs ``kept`` Mbit)."""
    stray = total - kept
    if stray > 1e-9 * max(1.0, total):
        return (f"decision: {stray:.6g} Mbit split over links that are not retained (ignored)",)
    return ()
