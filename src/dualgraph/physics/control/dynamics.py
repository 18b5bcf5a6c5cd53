"""Double-integrator UAVs, PD tracking and the CBF safety filter of Sec. II-B (executor:
dualgraph.physics.control.execution).

Model: ``p' = v``, ``v' = u`` per UAV, integrated exactly for a control held over one step ``dt``
(``p += v dt + u dt^2 / 2``, ``v += u dt``).

Pinned choices (the paper leaves them open; defaults in :class:`ControlConfig`):

- **Nominal control** (eq. eqNominalControl): PD with ``kp = 9 /s^2``, ``kv = 6 /s`` (critically damped,
  3 rad/s) tracking a reference ``p_ref(t), v_ref(t)`` (:class:`Reference`): a straight rest-to-rest
  trapezoid to the waypoint at ``v_max`` and ``0.75 a_max`` (headroom for the feedback), whose clock pauses
  while the UAV is more than 1.5 m behind it; then a hover (``v_ref = 0``) at the waypoint.
- **Deadlock breaking** (beyond the paper, :func:`deadlock_bias`, ``bias = 0`` turns it off): a right-hand
  rule on ``u0`` for a neighbour straight ahead and nearer than the UAV's goal; without it symmetric head-on
  encounters and position swaps stall for ever in front of each other, as with any CBF filter.
- **Speed limit**: enforced exactly on the next velocity, ``||v + u dt|| <= v_max`` (a disc in ``u``), so the
  recorded speed never exceeds ``v_max``.
- **CBF** (eqSafetyFunction, eqCbfConstraint): ``h = ||p_i - p_j||^2 - d_min^2``, ``d_min = 2 m``,
  ``k_{h,0} = 1``, ``k_{h,1} = 2`` (a double real pole at 1 /s: ``s^2 + k1 s + k0`` must have real
  negative roots for the exponential CBF to be safe); only neighbours within ``sensing_range = 60 m`` (the
  candidate-link range) enter the QP. ``u_j`` is handled **reciprocally** (decentralised): with
  ``psi = 2||v_ij||^2 + k1 h' + k0 h``, UAV i enforces ``2 p_ij . u_i >= -s_ij psi`` with share
  ``s_ij = a_i / (a_i + a_j)`` (one half for equal ``a_max``); when both UAVs satisfy theirs, the full
  condition ``psi + 2 p_ij . (u_i - u_j) >= 0`` holds whatever the two controls are.
- **Projection** (eq. eqControlProjection) per UAV: ``min ||u - u0||^2`` over two discs (acceleration, speed)
  and the CBF half-planes. Solved exactly in 2-D by :func:`project_control`: the optimum is ``u0``, the
  projection onto one violated constraint, or an intersection of two constraint boundaries; the feasible
  candidate nearest ``u0`` is the optimum. :func:`project_control_cvxpy` is the Clarabel reference. If the
  half-planes are infeasible together with the discs, they are relaxed by the smallest common slack (found by
  bisection) and the step is counted in ``n_relaxed``; the discs (physical limits) are never relaxed.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

_TOL = 1e-9


@dataclass(frozen=True)
class ControlConfig:
    """Gains and safety constants (units: 1/s^2, 1/s, m, s, m/s). See the module docstring for the choices.

    Attributes:
        kp, kv: PD gains (eq. eqNominalControl). d_min: safety distance. k0, k1: ``k_{h,0}``, ``k_{h,1}``
            (eq. eqCbfConstraint). sensing_range: neighbours within it enter the QP. dt: control step.
        arrive_tol, arrive_speed: a UAV has reached its waypoint within this distance and speed.
        ref_accel: reference acceleration as a fraction of ``a_max``. lag: the reference clock pauses while
            the UAV is more than this behind. bias, bias_range, bias_cone: :func:`deadlock_bias`.
    """

    kp: float = 9.0
    kv: float = 6.0
    d_min: float = 2.0
    k0: float = 1.0
    k1: float = 2.0
    sensing_range: float = 60.0
    dt: float = 0.05
    arrive_tol: float = 0.3
    arrive_speed: float = 0.5
    ref_accel: float = 0.75
    lag: float = 1.5
    bias: float = 1.0
    bias_range: float = 15.0
    bias_cone: float = 0.9


def nominal_control(p, v, p_ref, v_ref, kp: float, kv: float) -> np.ndarray:
    """Implements eq. eqNominalControl: ``u0 = kp (p_ref - p) + kv (v_ref - v)``. Shapes: all [N, 2]."""
    return kp * (np.asarray(p_ref) - p) + kv * (np.asarray(v_ref) - v)


def cbf_halfplanes(p: np.ndarray, v: np.ndarray, a_max: np.ndarray, cfg: ControlConfig) -> list[list[tuple]]:
    """Implements eqs. eqSafetyFunction and eqCbfConstraint with the reciprocal split (module docstring).

    Returns, per UAV i, the half-planes ``n . u_i >= b`` (``n`` a unit vector) of its neighbours within
    ``sensing_range``. Shapes: ``p``, ``v`` [N, 2]; ``a_max`` [N].
    """
    n = len(p)
    dp = p[:, None, :] - p[None, :, :]  # [N, N, 2]
    dv = v[:, None, :] - v[None, :, :]
    d2 = np.einsum("ijk,ijk->ij", dp, dp)
    psi = 2.0 * np.einsum("ijk,ijk->ij", dv, dv) + 2.0 * cfg.k1 * np.einsum("ijk,ijk->ij", dp, dv)
    psi += cfg.k0 * (d2 - cfg.d_min**2)  # psi = 2||dv||^2 + k1 h' + k0 h
    share = a_max[:, None] / (a_max[:, None] + a_max[None, :])
    near = (d2 <= cfg.sensing_range**2) & (d2 > 1e-12) & ~np.eye(n, dtype=bool)
    out: list[list[tuple]] = [[] for _ in range(n)]
    if not near.any():
        return out
    norm = 2.0 * np.sqrt(np.where(near, d2, 1.0))
    nx, ny, b = (2.0 * dp[..., 0] / norm).tolist(), (2.0 * dp[..., 1] / norm).tolist(), (-share * psi / norm)
    b = b.tolist()
    for i, j in zip(*np.nonzero(near), strict=True):
        out[i].append((nx[i][j], ny[i][j], b[i][j]))
    return out


# ---------------------------------------------------------------------------------------------- the QP
def _feasible(x: float, y: float, discs, halfs) -> bool:
    for cx, cy, r in discs:
        if math.hypot(x - cx, y - cy) > r + _TOL * (1.0 + r):
            return False
    for ax, ay, b in halfs:
        if ax * x + ay * y < b - _TOL * (1.0 + abs(b)):
            return False
    return True


def _boundary_points(c1, c2) -> list[tuple[float, float]]:
    """Intersections of two constraint boundaries: ``("d", cx, cy, r)`` discs, ``("h", ax, ay, b)`` lines."""
    if c1[0] == "h" and c2[0] == "h":
        _, a1, b1, e1 = c1
        _, a2, b2, e2 = c2
        det = a1 * b2 - a2 * b1
        if abs(det) < 1e-12:
            return []
        return [((e1 * b2 - e2 * b1) / det, (a1 * e2 - a2 * e1) / det)]
    if c1[0] == "d" and c2[0] == "d":
        _, x1, y1, r1 = c1
        _, x2, y2, r2 = c2
        d = math.hypot(x2 - x1, y2 - y1)
        if d < 1e-12 or d > r1 + r2 + 1e-12 or d < abs(r1 - r2) - 1e-12:
            return []
        a = (r1 * r1 - r2 * r2 + d * d) / (2 * d)
        hh = math.sqrt(max(r1 * r1 - a * a, 0.0))
        ex, ey = (x2 - x1) / d, (y2 - y1) / d
        mx, my = x1 + a * ex, y1 + a * ey
        return [(mx - hh * ey, my + hh * ex), (mx + hh * ey, my - hh * ex)]
    disc, line = (c1, c2) if c1[0] == "d" else (c2, c1)
    _, cx, cy, r = disc
    _, ax, ay, b = line  # unit normal
    off = b - (ax * cx + ay * cy)
    if abs(off) > r + 1e-12:
        return []
    hh = math.sqrt(max(r * r - off * off, 0.0))
    qx, qy = cx + off * ax, cy + off * ay
    return [(qx - hh * ay, qy + hh * ax), (qx + hh * ay, qy - hh * ax)]


def _project_exact(x0: float, y0: float, discs, halfs) -> tuple[float, float] | None:
    """Euclidean projection of ``(x0, y0)`` onto discs ∩ half-planes by enumeration; ``None`` if empty."""
    if _feasible(x0, y0, discs, halfs):
        return x0, y0
    cons = [("d", *c) for c in discs] + [("h", *c) for c in halfs]
    for c in cons:  # a violated constraint whose own projection is feasible gives the optimum
        if c[0] == "d":
            _, cx, cy, r = c
            dist = math.hypot(x0 - cx, y0 - cy)
            if dist <= r:
                continue
            px, py = cx + (x0 - cx) * r / dist, cy + (y0 - cy) * r / dist
        else:
            _, ax, ay, b = c
            gap = b - (ax * x0 + ay * y0)
            if gap <= 0:
                continue
            px, py = x0 + gap * ax, y0 + gap * ay
        if _feasible(px, py, discs, halfs):
            return px, py
    best, best_d = None, math.inf
    for k in range(len(cons)):
        for m in range(k + 1, len(cons)):
            for px, py in _boundary_points(cons[k], cons[m]):
                dd = (px - x0) ** 2 + (py - y0) ** 2
                if dd < best_d and _feasible(px, py, discs, halfs):
                    best, best_d = (px, py), dd
    return best


def project_control(
    u0: Sequence[float],
    v: Sequence[float],
    a_max: float,
    v_max: float,
    dt: float,
    halfplanes: Sequence[tuple],
) -> tuple[tuple[float, float], float]:
    """Implements eq. eqControlProjection for one UAV, exactly (2-D enumeration; module docstring).

    ``min ||u - u0||^2  s.t.  ||u|| <= a_max,  ||v + u dt|| <= v_max,  n_k . u >= b_k``.

    Args:
        u0: nominal control (eq. eqNominalControl). v: current velocity. a_max, v_max, dt: limits and step.
        halfplanes: ``(n_x, n_y, b)`` with unit normals, from :func:`cbf_halfplanes`.

    Returns:
        ``(u, slack)``: the control and the common slack subtracted from every ``b_k`` (0 unless the
        half-planes had to be relaxed to stay within the discs).
    """
    vx, vy = float(v[0]), float(v[1])
    discs = [(0.0, 0.0, a_max), (-vx / dt, -vy / dt, v_max / dt)]
    x0, y0 = float(u0[0]), float(u0[1])
    sol = _project_exact(x0, y0, discs, halfplanes)
    if sol is not None:
        return sol, 0.0
    sol = _project_exact(x0, y0, discs, ())
    if sol is None:  # already faster than v_max + a_max dt: brake as hard as allowed
        s = math.hypot(vx, vy)
        return (-a_max * vx / s, -a_max * vy / s), math.inf
    ux, uy = sol  # a point of the discs; it satisfies every half-plane at slack hi
    lo, hi = 0.0, max(b - ax * ux - ay * uy for ax, ay, b in halfplanes) + 1e-9
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        if _project_exact(x0, y0, discs, [(ax, ay, b - mid) for ax, ay, b in halfplanes]) is None:
            lo = mid
        else:
            hi = mid
        if hi - lo <= 1e-9 * (1.0 + hi):
            break
    relaxed = _project_exact(x0, y0, discs, [(ax, ay, b - hi) for ax, ay, b in halfplanes])
    return (relaxed if relaxed is not None else (ux, uy)), hi


def project_control_cvxpy(u0, v, a_max: float, v_max: float, dt: float, halfplanes) -> np.ndarray:
    """Reference for :func:`project_control` (feasible instances): eq. eqControlProjection via Clarabel."""
    import cvxpy as cp

    u = cp.Variable(2)
    cons = [cp.norm(u) <= a_max, cp.norm(np.asarray(v, float) + dt * u) <= v_max]
    cons += [np.array([ax, ay]) @ u >= b for ax, ay, b in halfplanes]
    prob = cp.Problem(cp.Minimize(cp.sum_squares(u - np.asarray(u0, float))), cons)
    prob.solve(solver=cp.CLARABEL, tol_gap_abs=1e-12, tol_gap_rel=1e-12, tol_feas=1e-12)  # agrees to ~1e-5
    return np.asarray(u.value, dtype=float)


def safety_filter(p, v, u0, a_max, v_max, cfg: ControlConfig) -> tuple[np.ndarray, int]:
    """Apply eq. eqControlProjection to every UAV. Shapes: ``p, v, u0`` [N, 2]; ``a_max, v_max`` [N].

    Returns ``(u [N, 2], number of UAVs whose CBF constraints had to be relaxed)``.
    """
    halfs = cbf_halfplanes(p, v, a_max, cfg)
    u = np.empty_like(u0)
    relaxed = 0
    for i in range(len(p)):
        ui, slack = project_control(u0[i], v[i], float(a_max[i]), float(v_max[i]), cfg.dt, halfs[i])
        u[i] = ui
        relaxed += slack > 0
    return u, relaxed


def deadlock_bias(p: np.ndarray, u0: np.ndarray, goal: np.ndarray, cfg: ControlConfig) -> np.ndarray:
    """Right-hand rule (beyond the paper) against the symmetric deadlocks of CBF filters (head-on, swaps).

    For each UAV j within ``bias_range`` that is nearer than UAV i's own goal and ahead of it (the cosine
    between ``u0_i`` and the direction to j above ``bias_cone``), the part of ``u0_i`` pointing at j is added
    again, scaled by ``bias`` and rotated 90 degrees clockwise. A UAV close to its goal gets no bias;
    ``bias = 0`` turns it off. Shapes: ``p``, ``u0``, ``goal`` [N, 2].
    """
    if cfg.bias == 0.0 or len(p) < 2:
        return u0
    dp = p[None, :, :] - p[:, None, :]  # [N, N, 2], from i to j
    dist = np.linalg.norm(dp, axis=-1)
    to_goal = np.linalg.norm(goal - p, axis=-1)
    near = (dist < cfg.bias_range) & (dist > 1e-9) & (dist < to_goal[:, None])
    if not near.any():
        return u0
    e = dp / np.where(near, dist, 1.0)[..., None]
    along = np.einsum("ik,ijk->ij", u0, e)  # [N, N]
    ahead = along > cfg.bias_cone * np.linalg.norm(u0, axis=-1)[:, None]  # j within the cone around u0_i
    push = np.where(near & ahead, along, 0.0)
    right = np.stack([e[..., 1], -e[..., 0]], axis=-1)
    return u0 + cfg.bias * np.einsum("ij,ijk->ik", push, right)


def control_step(p, v, p_ref, v_ref, goal, a_max, v_max, cfg: ControlConfig) -> tuple[np.ndarray, int]:
    """PD (eq. eqNominalControl), :func:`deadlock_bias`, then the safety filter (eq. eqControlProjection)."""
    u0 = deadlock_bias(p, nominal_control(p, v, p_ref, v_ref, cfg.kp, cfg.kv), goal, cfg)
    return safety_filter(p, v, u0, a_max, v_max, cfg)


class Reference:
    """``p_ref``, ``v_ref`` of eq. eqNominalControl for every UAV.

    A straight rest-to-rest trapezoid (top speed ``v_max``, acceleration ``ref_accel * a_max``) from where the
    UAV was at :meth:`go` to its goal, then a hover there. Each UAV's reference clock stops while the UAV is
    more than ``lag`` m behind its reference along the path (a time-scaling governor: a UAV held back by the
    safety filter is not left behind by a reference that runs away, which a saturated PD would overshoot).
    Shapes: ``p`` [N, 2]; ``v_max``, ``a`` [N].
    """

    def __init__(self, p: np.ndarray, v_max: np.ndarray, a: np.ndarray):
        self.start, self.goal = np.array(p, float), np.array(p, float)
        self.tau, self.v_max, self.a = np.zeros(len(p)), np.asarray(v_max, float), np.asarray(a, float)

    def go(self, i: int, start, goal) -> None:
        """Start UAV i's reference from ``start`` to ``goal`` now."""
        self.start[i], self.goal[i], self.tau[i] = start, goal, 0.0

    def at(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Returns ``(p_ref [N, 2], v_ref [N, 2], finished [N])`` at the current reference clocks."""
        d = self.goal - self.start
        length = np.linalg.norm(d, axis=-1)
        e = d / np.where(length > 0, length, 1.0)[:, None]
        a, vm = self.a, np.minimum(self.v_max, np.sqrt(self.a * length))  # peak speed (triangle if short)
        t_a = vm / a
        total = length / np.where(vm > 0, vm, 1.0) + t_a
        tau = np.minimum(self.tau, total)
        rem = total - tau
        s = np.where(
            tau < t_a,
            0.5 * a * tau**2,
            np.where(rem < t_a, length - 0.5 * a * rem**2, vm * (tau - 0.5 * t_a)),
        )
        sd = np.where(tau < t_a, a * tau, np.where(rem < t_a, a * rem, vm))
        return self.start + s[:, None] * e, sd[:, None] * e, self.tau >= total

    def advance(self, p: np.ndarray, p_ref: np.ndarray, dt: float, lag: float) -> None:
        """Run by ``dt`` the clocks of the UAVs that are not more than ``lag`` m behind their reference."""
        d = self.goal - self.start
        behind = np.einsum("ik,ik->i", p_ref - p, d) > lag * np.linalg.norm(d, axis=-1)
        self.tau += dt * ~behind


def integrate(p: np.ndarray, v: np.ndarray, u: np.ndarray, dt: float) -> tuple[np.ndarray, np.ndarray]:
    """Exact double-integrator step for a control held over ``dt``."""
    return p + v * dt + 0.5 * dt * dt * u, v + u * dt


@dataclass(frozen=True)
class Trajectory:
    """Sampled flight. Shapes: ``t`` [T]; ``p``, ``v``, ``u`` [T, N, 2] (``u[k]`` acts on [t_k, t_k+1))."""

    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    u: np.ndarray
    n_relaxed: int = 0

    @property
    def min_separation(self) -> float:
        """Smallest pairwise distance over all samples (``inf`` for one UAV)."""
        n = self.p.shape[1]
        if n < 2:
            return math.inf
        iu, ju = np.triu_indices(n, 1)
        return float(np.linalg.norm(self.p[:, iu] - self.p[:, ju], axis=-1).min())


def fly(p0, v0, targets, a_max, v_max, duration: float, cfg: ControlConfig | None = None) -> Trajectory:
    """Fly every UAV from rest-to-rest references to its target under PD + safety filter for ``duration`` s.

    Shapes: ``p0``, ``v0``, ``targets`` [N, 2]; ``a_max``, ``v_max`` [N].
    """
    cfg = cfg or ControlConfig()
    p, v = np.array(p0, dtype=float), np.array(v0, dtype=float)
    tgt, am, vm = np.asarray(targets, float), np.asarray(a_max, float), np.asarray(v_max, float)
    steps = int(round(duration / cfg.dt))
    ref = Reference(p, vm, cfg.ref_accel * am)
    for i in range(len(p)):
        ref.go(i, p[i], tgt[i])
    ps, vs, us, relaxed = [p], [v], [], 0
    for _ in range(steps):
        p_ref, v_ref, _ = ref.at()
        u, r = control_step(p, v, p_ref, v_ref, tgt, am, vm, cfg)
        ref.advance(p, p_ref, cfg.dt, cfg.lag)
        relaxed += r
        p, v = integrate(p, v, u, cfg.dt)
        ps.append(p), vs.append(v), us.append(u)
    us.append(np.zeros_like(p))
    return Trajectory(np.arange(steps + 1) * cfg.dt, np.stack(ps), np.stack(vs), np.stack(us), relaxed)
