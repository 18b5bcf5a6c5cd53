"""The ``exact`` and ``sca`` allocators on cvxpy + Clarabel (internal to :mod:`dualgraph.physics.allocation`).

``exact``: the convex problem of eq. eqPowerLowerBound by exponential cones (verification of ``kkt``).
``sca``: the paper's successive convex approximation (eqs. eqLinearizedPowerBound, eqScaSubproblem,
eqDampingUpdate), one cached DPP LP for all transmitters. cvxpy is imported inside the functions only, so
importing :mod:`dualgraph.physics.allocation` (and the default ``kkt``) does not load it.
"""

from __future__ import annotations

import warnings
from collections import OrderedDict

import numpy as np

from dualgraph.physics.allocation.kkt import Segments
from dualgraph.physics.channel import LN2, pmin, pmin_derivative

EXACT_TOLS = (1e-10, 1e-9, 1e-8, 1e-7, 1e-6)  # Clarabel tolerances tried in turn by ``exact``
PROBLEMS: OrderedDict[tuple, tuple] = OrderedDict()  # cvxpy problems by (method, n_tx, n_links)


class SolverFailure(RuntimeError):
    """A cvxpy solve that gave no usable optimum."""


def cached(key: tuple, build):
    if key not in PROBLEMS:
        PROBLEMS[key] = build()
        if len(PROBLEMS) > 32:
            PROBLEMS.popitem(last=False)
    PROBLEMS.move_to_end(key)
    return PROBLEMS[key]


def clarabel(problem, var, what: str, **settings) -> np.ndarray:
    """Solve with Clarabel (a fresh solver each time: its data update keeps stale equilibration)."""
    import cvxpy as cp

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        problem.solve(solver=cp.CLARABEL, warm_start=False, **settings)
    if problem.status != cp.OPTIMAL:
        raise SolverFailure(f"{what}: Clarabel status {problem.status!r}")
    if var.value is None or not np.all(np.isfinite(var.value)):
        raise SolverFailure(f"{what}: non-finite solution")
    return np.asarray(var.value)


def clean(b: np.ndarray, sg: Segments) -> np.ndarray:
    """Solver bandwidths made positive (``>= 1e-12 B_i``) and within budget."""
    b = np.maximum(b, 1e-12 * sg.B[sg.seg])
    return b / np.maximum(sg.sum(b) / sg.B, 1.0)[sg.seg]


def exact_bandwidth(g: np.ndarray, sg: Segments, n0: float, r_min: float) -> tuple[np.ndarray, list[str]]:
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
    g, sg = g[multi], Segments(sg.tx[multi], sg.b_max, sg.p_max)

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

    problem, y, par = cached(("exact", sg.n, len(g)), build)
    b_eq = sg.B[sg.seg] / sg.counts[sg.seg]
    u, cb = LN2 * r_min / b_eq, n0 / g * b_eq
    scale = cb / sg.sum(cb * (np.expm1(u) - u))[sg.seg]
    values = {"u": u, "w_s": scale * np.exp(u), "w_y": scale * (np.exp(u) * (1.0 - u) - 1.0)}
    for k, v in {**values, "inc": sg.matrix(), "cap": sg.counts.astype(float)}.items():
        par[k].value = v
    missed: list[str] = []
    for tol, extra in ((tol, extra) for tol in EXACT_TOLS for extra in ({}, {"equilibrate_enable": False})):
        what = f"tolerance {tol:g}" + (" without equilibration" if extra else "")
        try:
            y_opt = clarabel(
                problem, y, what, tol_gap_abs=tol, tol_gap_rel=tol, tol_feas=tol, max_iter=200, **extra
            )
            break
        except (cp.error.SolverError, SolverFailure) as exc:
            missed.append(str(exc) if isinstance(exc, SolverFailure) else f"{what}: {exc}")
    else:
        raise SolverFailure("; ".join(missed))
    b[multi] = clean(y_opt * b_eq, sg)
    return b, ([f"exact: optimal only at {what} ({'; '.join(missed)})"] if missed else [])


def sca_bandwidth(
    g: np.ndarray, sg: Segments, n0: float, r_min: float, rho: float, max_iter: int, tol: float, decay: float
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

    problem, beta, par = cached(("sca", sg.n, n_links), build)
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
            raise SolverFailure(f"sca: non-finite tangent at iteration {it}")
        norm = np.maximum(sg.P, sg.sum(pm))  # the power rows are scaled by max(P_i, sum pmin)
        par["beta_q"].value, par["kappa"].value, par["w"].value = b / b_link, pm / sigma, sigma / sigma.sum()
        par["inc_p"].value = inc * (sigma / norm[sg.seg])[None, :]
        par["rhs_p"].value = (sg.P - sg.sum(pm)) / norm
        b_star = np.clip(clarabel(problem, beta, f"sca iteration {it}"), 0.0, 1.0) * b_link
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
    return clean(best_b, sg), best_p, it, messages
