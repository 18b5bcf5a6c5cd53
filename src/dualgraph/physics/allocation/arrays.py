"""The allocation on arrays (all transmitters at once): kkt / exact / sca on the segments of the directed
links, then the residual distribution (eqs. eqResidualDistribution, eqScaCommRate); see
:mod:`dualgraph.physics.allocation`."""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from dualgraph.physics.allocation.cvx import SolverFailure, exact_bandwidth, sca_bandwidth
from dualgraph.physics.allocation.kkt import Segments, allocate_scalar, kkt_bandwidth
from dualgraph.physics.channel import LN2, pmin, rate

if TYPE_CHECKING:
    pass


ALLOCATORS = ("kkt", "exact", "sca")  # the allocation methods, by name (the one list: CLI choices, checks)
METHODS = ALLOCATORS  # the older name


DEFAULT_EPS = 1e-12


_OPTIONS = {"kkt": {"eps"}, "exact": {"eps"}, "sca": {"eps", "rho", "max_iter", "tol", "decay"}}


_SMALL_LINKS = 96  # kkt in plain floats up to this many directed links (numpy above: faster there)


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


# ---------------------------------------------------------------------------------------------- assembly
def _finalize(b, g, loads, sg: Segments, n0: float, r_min: float, eps: float, p_floor=None) -> tuple:
    """Implements eqs. eqResidualResourceSca, eqEnhancementWeight, eqResidualDistribution,
    eqFinalResourceSca and eqScaCommRate, after the powers and the infeasibility scaling.

    ``p = pmin(b)`` (``max(p_floor, pmin(b))`` for sca); a transmitter with ``sum p > P_i`` gets
    ``p <- P_i p / sum p`` (log space: no overflow) and no residual. Otherwise ``B_res = B_i - sum b`` and
    ``P_res = P_i - sum p`` go to the data links (``D_ij > 0``) by ``w = D_ij g_bar_ij``:
    ``Delta = res w / (sum w + eps)``. Returns final b, p, R, base p, min power and feasibility per segment.
    The load-independent part is :func:`finalize_base`, the rest :func:`finalize_loads`.
    """
    p, b_res, p_res, min_power, ok = finalize_base(b, g, sg, n0, r_min, p_floor)
    b_fin, p_fin, r_fin = finalize_loads(b, p, g, loads, b_res[sg.seg], p_res[sg.seg], sg.seg, sg.n, n0, eps)
    return b_fin, p_fin, r_fin, p, min_power, ok


def finalize_base(b, g, sg: Segments, n0: float, r_min: float, p_floor=None) -> tuple:
    """The load-independent part of :func:`_finalize`: powers ``p`` per link, residual budgets ``b_res``,
    ``p_res``, minimum power and feasibility per segment."""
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
    return p, b_res, p_res, np.exp(log_total), ok


def finalize_loads(b, p, g, loads, b_res_link, p_res_link, seg, n_seg: int, n0: float, eps: float) -> tuple:
    """The load-dependent part of :func:`_finalize` on links ``[L]`` in segments ``seg`` (``b_res`` /
    ``p_res`` given per link): ``w = D g_bar`` on the data links, ``Delta = res w / (sum w + eps)``, the
    final bandwidths, powers and rates (eq. eqScaCommRate)."""
    w = np.where(loads > 0, loads * g, 0.0)
    with np.errstate(divide="ignore", invalid="ignore"):
        share = np.where(w > 0, w / (np.bincount(seg, weights=w, minlength=n_seg) + eps)[seg], 0.0)
    b_fin, p_fin = b + b_res_link * share, p + p_res_link * share
    return b_fin, p_fin, rate(b_fin, p_fin, g, n0)


def _check_options(method: str, options: dict[str, Any]) -> None:
    if method not in ALLOCATORS:
        raise ValueError(f"method: must be one of {ALLOCATORS}, got {method!r}")
    if set(options) - _OPTIONS[method]:
        raise ValueError(
            f"options {sorted(set(options) - _OPTIONS[method])} not accepted by method {method!r}"
        )


def _arrays_small(g: np.ndarray, d: np.ndarray, sg: Segments, n0: float, r_min: float, eps: float):
    """:func:`allocate_scalar` on links sorted by transmitter, as arrays; ``None`` where it gives up."""
    gl = g.tolist()
    c = [n0 / v for v in gl]
    bounds = [*sg.starts.tolist(), len(gl)]
    groups = [
        (i, bounds[k], bounds[k + 1], bud, pw)
        for k, (i, bud, pw) in enumerate(zip(sg.uav.tolist(), sg.B.tolist(), sg.P.tolist(), strict=True))
    ]
    log, sqrt = math.log, math.sqrt
    out = allocate_scalar(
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
    gs, ds, sg = g[order], d[order], Segments(txa[order].astype(int), bm, pm)
    messages: list[str] = []
    used, iterations, p_floor, b = method, 0, None, None
    if method != "kkt":
        import cvxpy as cp

        try:
            if method == "exact":
                b, msgs = exact_bandwidth(gs, sg, n0, r_min)
            else:
                rho, max_iter = float(options.get("rho", 0.5)), int(options.get("max_iter", 50))
                tol, decay = float(options.get("tol", 1e-6)), float(options.get("decay", 0.0))
                if not (0.0 < rho <= 1.0 and max_iter >= 1 and tol > 0 and decay >= 0):
                    raise ValueError(
                        f"sca options: need 0 < rho <= 1, max_iter >= 1, tol > 0, decay >= 0; {options}"
                    )
                b, p_floor, iterations, msgs = sca_bandwidth(gs, sg, n0, r_min, rho, max_iter, tol, decay)
            messages += msgs
        except (cp.error.SolverError, SolverFailure, ArithmeticError, np.linalg.LinAlgError) as exc:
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
        b, msgs = kkt_bandwidth(gs, sg, n0, r_min)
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
