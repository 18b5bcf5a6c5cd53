"""Pinned rules of the UAV dynamics and control of Sec. II-B (``dualgraph.physics.control``).

Each test states one rule with hand-worked numbers and fails if that rule is changed (the mutants of the
mutation run, ``make mutation``).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

from dualgraph.physics.control.dynamics import (
    ControlConfig,
    Reference,
    cbf_halfplanes,
    integrate,
    nominal_control,
)

CFG = ControlConfig()


def test_pd_law_feeds_the_reference_velocity_forward():
    """Eq. eqNominalControl: ``u0 = kp (p_ref - p) + kv (v_ref - v)``, kp = 9, kv = 6.
    - on the reference, moving with it (p = p_ref, v = v_ref = (2, 0)): u0 = 0;
    - on the reference at rest, reference moving at (2, -1): u0 = 6 (2, -1) = (12, -6);
    - 1 m behind in x, v = (1, 0), v_ref = (3, 0): u0 = (9 * 1 + 6 * 2, 0) = (21, 0)."""
    p = np.array([[0.0, 0.0], [5.0, 5.0], [-1.0, 0.0]])
    p_ref = np.array([[0.0, 0.0], [5.0, 5.0], [0.0, 0.0]])
    v = np.array([[2.0, 0.0], [0.0, 0.0], [1.0, 0.0]])
    v_ref = np.array([[2.0, 0.0], [2.0, -1.0], [3.0, 0.0]])
    u0 = nominal_control(p, v, p_ref, v_ref, CFG.kp, CFG.kv)
    np.testing.assert_allclose(u0, [[0.0, 0.0], [12.0, -6.0], [21.0, 0.0]], rtol=0, atol=1e-12)


def test_reference_velocity_is_the_trapezoid_speed():
    """The reference is a rest-to-rest trapezoid at ``v_max`` and acceleration ``a`` (here 3 m/s^2, v_max =
    6 m/s, 30 m along x): at t = 1 s it moves at 3 m/s (accelerating, 1.5 m done); at t = 4 s at 6 m/s
    (t_a = 2 s, 6 (4 - 1) = 18 m done); after its end (30 / 6 + 2 = 7 s) it hovers at the goal."""
    ref = Reference(np.zeros((1, 2)), np.array([6.0]), np.array([3.0]))
    ref.go(0, (0.0, 0.0), (30.0, 0.0))
    for tau, s, sd, done in [(1.0, 1.5, 3.0, False), (4.0, 18.0, 6.0, False), (8.0, 30.0, 0.0, True)]:
        ref.tau[:] = tau
        p_ref, v_ref, finished = ref.at()
        np.testing.assert_allclose(p_ref, [[s, 0.0]], atol=1e-12)
        np.testing.assert_allclose(v_ref, [[sd, 0.0]], atol=1e-12)
        assert bool(finished[0]) is done


def test_cbf_share_is_own_a_max_over_the_sum():
    """Reciprocal CBF (module docstring): UAV i enforces ``2 p_ij . u_i >= -s_ij psi`` with
    ``s_ij = a_i / (a_i + a_j)``: the more agile UAV takes the larger part. UAV0 (a = 1) at (0, 0), UAV1
    (a = 3) at (4, 0), both at rest: h = 16 - 4 = 12, psi = k0 h = 12; normalised by ``2 ||p_ij|| = 8``
    the half-planes are ``n . u >= b`` with n0 = (-1, 0), b0 = -(1/4) 12 / 8 = -0.375 and n1 = (1, 0),
    b1 = -(3/4) 12 / 8 = -1.125 (together: -psi / 8 = -1.5, the full eq. eqCbfConstraint)."""
    p = np.array([[0.0, 0.0], [4.0, 0.0]])
    halfs = cbf_halfplanes(p, np.zeros((2, 2)), np.array([1.0, 3.0]), CFG)
    (nx0, ny0, b0), (nx1, ny1, b1) = halfs[0][0], halfs[1][0]
    assert (nx0, ny0) == pytest.approx((-1.0, 0.0)) and (nx1, ny1) == pytest.approx((1.0, 0.0))
    assert b0 == pytest.approx(-0.375, rel=1e-14) and b1 == pytest.approx(-1.125, rel=1e-14)


def test_double_integrator_step_is_exact():
    """``p += v dt + u dt^2 / 2``, ``v += u dt`` (exact for a control held over dt). p = (1, 2),
    v = (1, 0), u = (2, -4), dt = 0.5: p = (1 + 0.5 + 0.25, 2 + 0 - 0.5) = (1.75, 1.5), v = (2, -2).
    Ten steps of dt = 0.1 from rest under u = (1, 0) cover exactly 1 * 1^2 / 2 = 0.5 m."""
    p, v = integrate(np.array([[1.0, 2.0]]), np.array([[1.0, 0.0]]), np.array([[2.0, -4.0]]), 0.5)
    np.testing.assert_allclose(p, [[1.75, 1.5]], rtol=0, atol=1e-15)
    np.testing.assert_allclose(v, [[2.0, -2.0]], rtol=0, atol=1e-15)
    p, v = np.zeros((1, 2)), np.zeros((1, 2))
    for _ in range(10):
        p, v = integrate(p, v, np.array([[1.0, 0.0]]), 0.1)
    np.testing.assert_allclose(p, [[0.5, 0.0]], atol=1e-12)
    np.testing.assert_allclose(v, [[1.0, 0.0]], atol=1e-12)


def test_fly_tracks_the_trapezoid_reference_of_its_limits():
    """fly: a lone UAV (a_max 4, v_max 6) from rest to 30 m along x follows the reference of acceleration
    ref_accel a_max = 0.75 x 4 = 3 m/s^2, which ends at 30 / 6 + 6 / 3 = 7 s (previous test): by 8 s it
    hovers within the arrival tolerance of the goal, never faster than v_max, nothing relaxed; the samples
    are at t = k dt, one per state."""
    from dualgraph.physics.control import fly

    cfg = ControlConfig()
    tr = fly(np.zeros((1, 2)), np.zeros((1, 2)), np.array([[30.0, 0.0]]), np.array([4.0]), np.array([6.0]),
             9.0, cfg)  # fmt: skip
    k8 = int(round(8.0 / cfg.dt))
    assert len(tr.t) == len(tr.p) == len(tr.v) == len(tr.u) == int(round(9.0 / cfg.dt)) + 1
    np.testing.assert_allclose(tr.t, np.arange(len(tr.t)) * cfg.dt, rtol=0, atol=1e-12)
    assert np.linalg.norm(tr.p[k8, 0] - [30.0, 0.0]) <= cfg.arrive_tol
    assert np.linalg.norm(tr.p[int(round(2.0 / cfg.dt)), 0] - [6.0, 0.0]) <= 1.0  # the reference: 6 m at 2 s
    assert np.max(np.linalg.norm(tr.v[:, 0], axis=-1)) <= 6.0 * (1 + 1e-9) and tr.n_relaxed == 0


# ---------------------------------------------------------------------------------------------- QP geometry
def _check_points(c1, c2, want, atol=1e-9):
    from dualgraph.physics.control.dynamics import _boundary_points

    got = np.array(_boundary_points(c1, c2), dtype=float).reshape(-1, 2)
    np.testing.assert_allclose(got, np.reshape(want, (-1, 2)), rtol=0, atol=atol, err_msg=str((c1, c2)))


def test_boundary_points_of_two_lines():
    """Two lines ``n_k . u = b_k`` meet at the solution of the 2 x 2 system (Cramer); parallel lines
    (``|det| < 1e-12``) give none. x = 1 and y = 2 meet at (1, 2); x = 0 and x + 1e-12 y = 1e-12 (det exactly
    1e-12, not below the threshold) meet at (0, 1)."""
    _check_points(("h", 1.0, 0.0, 1.0), ("h", 0.0, 1.0, 2.0), [(1.0, 2.0)], atol=1e-12)
    _check_points(("h", 1.0, 0.0, 0.0), ("h", 1.0, 1e-12, 1e-12), [(0.0, 1.0)])
    _check_points(("h", 1.0, 0.0, 0.0), ("h", 1.0, 0.0, 3.0), [])


def test_boundary_points_of_two_circles():
    """Two circles ``(cx, cy, r)`` meet at ``m -/+ hh (-e_y, e_x)``, ``m = c1 + a e``, ``a = (r1^2 - r2^2 +
    d^2) / 2d``, ``hh = sqrt(r1^2 - a^2)``. (1, 1, 13) and (7, 9, 13): d = 10, e = (0.6, 0.8), a = 5, hh = 12,
    m = (4, 5): (4 - 9.6, 5 + 7.2) = (-5.6, 12.2) and (13.6, -2.2). Centres 0.5 apart, r = 1: a = 0.25,
    hh = sqrt(15) / 4. Tangent circles (outside: (0, 0, 3), (5, 0, 2); inside: (0, 0, 5), (2, 0, 3)) meet
    once, twice listed; the tolerance is 1e-12, inclusive: circles 2 + 1e-12 apart (r = 1) still touch at
    (1, 0), as (0, 0, 3) and (2 - 1e-12, 0, 1) at (3, 0), and centres exactly 1e-12 apart are not concentric.
    Apart by 0.5, one inside the other by 0.5, or concentric: none."""
    h15 = 15**0.5 / 4
    cases = [
        ((1.0, 1.0, 13.0), (7.0, 9.0, 13.0), [(-5.6, 12.2), (13.6, -2.2)]),
        ((0.0, 0.0, 1.0), (0.5, 0.0, 1.0), [(0.25, h15), (0.25, -h15)]),
        ((0.0, 0.0, 3.0), (5.0, 0.0, 2.0), [(3.0, 0.0), (3.0, 0.0)]),
        ((0.0, 0.0, 5.0), (2.0, 0.0, 3.0), [(5.0, 0.0), (5.0, 0.0)]),
        ((0.0, 0.0, 1.0), (2.0 + 1e-12, 0.0, 1.0), [(1.0, 0.0), (1.0, 0.0)]),
        ((0.0, 0.0, 3.0), (2.0 - 1e-12, 0.0, 1.0), [(3.0, 0.0), (3.0, 0.0)]),
        ((0.0, 0.0, 1.0), (1e-12, 0.0, 1.0), [(0.0, 1.0), (0.0, -1.0)]),
        ((0.0, 0.0, 1.0), (2.5, 0.0, 1.0), []),
        ((0.0, 0.0, 5.0), (1.5, 0.0, 3.0), []),
        ((3.0, 4.0, 2.0), (3.0, 4.0, 2.0), []),
    ]
    for c1, c2, want in cases:
        _check_points(("d", *c1), ("d", *c2), want)


def test_boundary_points_of_a_circle_and_a_line():
    """Circle (c, r) and line ``n . u = b`` (unit n): ``off = b - n . c``, foot ``q = c + off n``, points
    ``q -/+ sqrt(r^2 - off^2) (-n_y, n_x)``, none if ``|off| > r + 1e-12``; either argument order. Circle
    (1, 2, 5), line (0.6, 0.8) . u = 5.2: off = 5.2 - 2.2 = 3, q = (2.8, 4.4), hh = 4: (-0.4, 6.8) and (6, 2).
    Circle (0, 0, 2): the tangent x = 2 touches at (2, 0), x = 2.5 misses; circle (0, 0, 1) and x = 1 + 1e-12
    (exactly at the tolerance) still touch at (1, 0)."""
    cases = [
        ((1.0, 2.0, 5.0), (0.6, 0.8, 5.2), [(-0.4, 6.8), (6.0, 2.0)]),
        ((0.0, 0.0, 2.0), (1.0, 0.0, 2.0), [(2.0, 0.0), (2.0, 0.0)]),
        ((0.0, 0.0, 1.0), (1.0, 0.0, 1.0 + 1e-12), [(1.0, 0.0), (1.0, 0.0)]),
        ((0.0, 0.0, 2.0), (1.0, 0.0, 2.5), []),
    ]
    for disc, line, want in cases:
        for c1, c2 in ((("d", *disc), ("h", *line)), (("h", *line), ("d", *disc))):
            _check_points(c1, c2, want)


def test_feasibility_tolerance_is_relative():
    """A point is feasible within ``1e-9 (1 + r)`` outside a disc and ``1e-9 (1 + |b|)`` below a half-plane,
    bounds inclusive. Unit disc: distance 1 + 2e-9 (exactly the bound) and 1 + 1.5e-9 pass, 1 + 2.5e-9 fails;
    half-plane x >= 1: x = 1 - 2e-9 (the bound) and 1 - 1.5e-9 pass, 1 - 2.5e-9 fails."""
    from dualgraph.physics.control.dynamics import _feasible

    disc, half = [(0.0, 0.0, 1.0)], [(1.0, 0.0, 1.0)]
    assert [_feasible(1.0 + d, 0.0, disc, ()) for d in (2e-9, 1.5e-9, 2.5e-9)] == [True, True, False]
    assert [_feasible(1.0 - d, 5.0, (), half) for d in (2e-9, 1.5e-9, 2.5e-9)] == [True, True, False]


def test_projection_brakes_when_already_too_fast():
    """project_control: if ``||v|| > v_max + a_max dt`` the two discs do not meet (no control brings the speed
    back within v_max in one step): the UAV brakes at a_max against its velocity, slack inf. v = (30, 40)
    (50 m/s), v_max = 10, a_max = 4: u = -4 (0.6, 0.8) = (-2.4, -3.2), half-planes or not."""
    from dualgraph.physics.control.dynamics import project_control

    for halfs in ([], [(1.0, 0.0, 0.0)]):
        u, slack = project_control((1.0, 2.0), (30.0, 40.0), 4.0, 10.0, CFG.dt, halfs)
        assert u == pytest.approx((-2.4, -3.2), abs=1e-12) and slack == math.inf


def test_relaxation_at_top_speed_uses_the_least_slack():
    """At top speed v = (10, 0) = v_max the speed disc ``||v + u dt|| <= v_max`` only allows u_x <= 0: asked
    for u_x >= 1 the half-plane is relaxed by the least slack 1 and the UAV holds u = 0 (not the disc
    point u0 = (-0.5, 0) it starts the bisection from); the same turned by 90 degrees (v = (0, 10), u_y >= 1,
    u0 = (0, -0.5))."""
    from dualgraph.physics.control.dynamics import project_control

    for v, u0, n in [((10.0, 0.0), (-0.5, 0.0), (1.0, 0.0)), ((0.0, 10.0), (0.0, -0.5), (0.0, 1.0))]:
        u, slack = project_control(u0, v, 4.0, 10.0, CFG.dt, [(*n, 1.0)])
        assert slack == pytest.approx(1.0, abs=1e-6) and u == pytest.approx((0.0, 0.0), abs=1e-6)


def test_relaxation_bisection_stops_at_its_tolerance(monkeypatch):
    """The least slack is bisected on [0, hi0], ``hi0 = max_k (b_k - n_k . u_disc) + 1e-9``, until ``hi - lo
    <= 1e-9 (1 + hi)``. One UAV at rest, u0 = 0, a_max = 0.5, asked for -u_x >= b: b = 0.75 (slack 0.25):
    30 halvings (0.75 / 2^30 = 7.0e-10 <= 1.25e-9 < 0.75 / 2^29); b = 3.5 (slack 3): 30 as well (3.3e-9 <=
    4e-9 < 6.5e-9); with the two projections before and the one after, 33 exact projections."""
    import dualgraph.physics.control.dynamics as dyn

    calls, exact = [], dyn._project_exact
    monkeypatch.setattr(dyn, "_project_exact", lambda *args: calls.append(1) or exact(*args))
    for b, want in [(0.75, 0.25), (3.5, 3.0)]:
        calls.clear()
        u, slack = dyn.project_control((0.0, 0.0), (0.0, 0.0), 0.5, 5.0, CFG.dt, [(-1.0, 0.0, b)])
        assert len(calls) == 33 and slack == pytest.approx(want, abs=1e-8) and u == pytest.approx((-0.5, 0.0))


# ---------------------------------------------------------------------------------------------- CBF
def test_cbf_neighbours_within_range_and_apart():
    """Only neighbours with ``1e-12 < ||p_ij||^2 <= sensing_range^2`` (60 m, inclusive) enter UAV i's QP; all
    at rest, equal a_max (share 1/2), so ``b = -(1/2) k0 (d^2 - 4) / 2d``. At exactly 60 m: b = -(3600 - 4) /
    240 = -14.98333; at 0.5 m (inside d_min): h = 0.25 - 4, b = 3.75 / 2 = 1.875 (UAV0 must push away,
    n = (-1, 0)); 1e-6 m apart (||p_ij||^2 = 1e-12, no direction): no half-plane."""
    a_max = np.full(2, 4.0)
    for q, b in [((60.0, 0.0), -3596.0 / 240.0), ((0.5, 0.0), 1.875)]:
        halfs = cbf_halfplanes(np.array([[0.0, 0.0], q]), np.zeros((2, 2)), a_max, CFG)
        assert len(halfs[0]) == 1 and halfs[0][0] == pytest.approx((-1.0, 0.0, b), rel=1e-12)
    assert cbf_halfplanes(np.array([[0.0, 0.0], [1e-6, 0.0]]), np.zeros((2, 2)), a_max, CFG) == [[], []]


def test_cbf_offset_uses_d_min_squared():
    """eqSafetyFunction ``h = ||p_ij||^2 - d_min^2``: with d_min = 3, UAVs 4 m apart at rest (equal a_max):
    h = 16 - 9 = 7, b = -(1/2) 7 / 8 = -0.4375."""
    halfs = cbf_halfplanes(np.array([[0.0, 0.0], [4.0, 0.0]]), np.zeros((2, 2)), np.full(2, 4.0),
                           ControlConfig(d_min=3.0))  # fmt: skip
    assert halfs[0][0] == pytest.approx((-1.0, 0.0, -0.4375), rel=1e-12)


def test_safety_filter_counts_relaxed_uavs():
    """Two UAVs 1 m apart at rest (inside d_min = 2), a_max = 0.5, u0 = 0: h = 1 - 4 = -3, each must push
    away with ``n . u >= 0.5 x 3 / 2 = 0.75 > a_max``: both are relaxed by the slack 0.25 and brake away at
    a_max, u = (-0.5, 0) and (0.5, 0); relaxed = 2 (UAVs, each counted once)."""
    from dualgraph.physics.control.dynamics import project_control, safety_filter

    p = np.array([[0.0, 0.0], [1.0, 0.0]])
    halfs = cbf_halfplanes(p, np.zeros((2, 2)), np.full(2, 0.5), CFG)
    u, slack = project_control((0.0, 0.0), (0.0, 0.0), 0.5, 5.0, CFG.dt, halfs[0])
    assert slack == pytest.approx(0.25, abs=1e-8) and u == pytest.approx((-0.5, 0.0), abs=1e-7)
    u, relaxed = safety_filter(p, np.zeros((2, 2)), np.zeros((2, 2)), np.full(2, 0.5), np.full(2, 5.0), CFG)
    assert relaxed == 2
    np.testing.assert_allclose(u, [[-0.5, 0.0], [0.5, 0.0]], atol=1e-7)


def test_fly_sums_relaxed_uav_steps():
    """fly: ``n_relaxed`` sums the relaxed UAVs over every step. The pair above with a_max = 0.1, hovering:
    over 0.25 s (5 steps) they barely separate (< 0.01 m), so both are relaxed every step: 2 x 5 = 10."""
    from dualgraph.physics.control import fly

    p0 = np.array([[0.0, 0.0], [1.0, 0.0]])
    tr = fly(p0, np.zeros((2, 2)), p0, np.full(2, 0.1), np.full(2, 5.0), 0.25)
    assert len(tr.t) == 6 and tr.n_relaxed == 10


# ---------------------------------------------------------------------------------------------- deadlock bias
def test_deadlock_bias_right_hand_rule():
    """deadlock_bias: for a neighbour j with ``1e-9 < d_ij < bias_range`` (15 m), ``d_ij < ||goal_i - p_i||``
    and ``u0_i . e_ij > bias_cone ||u0_i||`` (0.9, strict), ``u0_i += bias (u0_i . e_ij) (e_y, -e_x)`` (turn
    right). UAV0 at 0 with u0 = (2, 0), goal (20, 0): a neighbour at (5, 0) or (0.5, 0) gives (2, -2); none at
    exactly 15 m, at exactly the goal distance (goal (0, 5), neighbour at 5 m), at 45 degrees ((4, 4): cosine
    0.707), or 1e-9 m away. UAV1 (u0 = 0, at its goal) never changes."""
    from dualgraph.physics.control.dynamics import deadlock_bias

    u0 = np.array([[2.0, 0.0], [0.0, 0.0]])
    for q, goal0, want in [
        ((5.0, 0.0), (20.0, 0.0), (2.0, -2.0)),
        ((0.5, 0.0), (20.0, 0.0), (2.0, -2.0)),
        ((15.0, 0.0), (30.0, 0.0), (2.0, 0.0)),
        ((5.0, 0.0), (0.0, 5.0), (2.0, 0.0)),
        ((4.0, 4.0), (20.0, 0.0), (2.0, 0.0)),
        ((1e-9, 0.0), (20.0, 0.0), (2.0, 0.0)),
    ]:
        p = np.array([[0.0, 0.0], q])
        out = deadlock_bias(p, u0, np.array([goal0, q]), CFG)
        np.testing.assert_allclose(out, [want, [0.0, 0.0]], rtol=0, atol=1e-12, err_msg=str(q))


def test_deadlock_bias_cone_is_strict():
    """The cone test is strict: with bias_cone = 0.8, u0 = (4, 3) and a neighbour at (5, 0): u0 . e = 4 =
    0.8 x 5 exactly, so no bias; u0 = (4, 2) (cosine 0.894 > 0.8): + 4 (0, -1) = (4, -2)."""
    from dualgraph.physics.control.dynamics import deadlock_bias

    cfg = ControlConfig(bias_cone=0.8)
    p, goal = np.array([[0.0, 0.0], [5.0, 0.0]]), np.array([[20.0, 0.0], [5.0, 0.0]])
    for u, want in [((4.0, 3.0), (4.0, 3.0)), ((4.0, 2.0), (4.0, -2.0))]:
        out = deadlock_bias(p, np.array([u, [0.0, 0.0]]), goal, cfg)
        np.testing.assert_allclose(out[0], want, rtol=0, atol=1e-12)


# ---------------------------------------------------------------------------------------------- reference
def test_reference_decelerates_and_ends_on_time():
    """The trapezoid of the reference test above (a = 3, v_max = 6, 30 m, t_a = 2 s, end 7 s): at t = 0.5 s
    s = 3 x 0.25 / 2 = 0.375, s' = 1.5; braking at t = 6.5 s (0.5 s left): s = 30 - 0.375 = 29.625, s' = 1.5;
    at exactly 7 s it has ended (finished), at the goal, at rest."""
    ref = Reference(np.zeros((1, 2)), np.array([6.0]), np.array([3.0]))
    ref.go(0, (0.0, 0.0), (30.0, 0.0))
    for tau, s, sd, done in [(0.5, 0.375, 1.5, False), (6.5, 29.625, 1.5, False), (7.0, 30.0, 0.0, True)]:
        ref.tau[:] = tau
        p_ref, v_ref, finished = ref.at()
        np.testing.assert_allclose(p_ref, [[s, 0.0]], rtol=0, atol=1e-12)
        np.testing.assert_allclose(v_ref, [[sd, 0.0]], rtol=0, atol=1e-12)
        assert bool(finished[0]) is done


def test_reference_short_segment_is_a_triangle():
    """A segment too short for v_max peaks at ``sqrt(a L)``: a = 2, L = 0.32 m (along y from (1, 1)):
    peak 0.8 m/s at t_a = 0.4 s, end 0.32 / 0.8 + 0.4 = 0.8 s. At t = 0.6 s (0.2 s left): s = 0.32 - 0.04 =
    0.28, s' = 0.4; not finished at 0.75 s, finished at 0.81 s."""
    ref = Reference(np.zeros((1, 2)), np.array([6.0]), np.array([2.0]))
    ref.go(0, (1.0, 1.0), (1.0, 1.32))
    ref.tau[:] = 0.6
    p_ref, v_ref, _ = ref.at()
    np.testing.assert_allclose(p_ref, [[1.0, 1.28]], rtol=0, atol=1e-12)
    np.testing.assert_allclose(v_ref, [[0.0, 0.4]], rtol=0, atol=1e-12)
    for tau, done in [(0.75, False), (0.81, True)]:
        ref.tau[:] = tau
        assert bool(ref.at()[2][0]) is done


def test_reference_takes_integer_positions_as_float():
    """Reference keeps positions as floats: built from integer positions [[1, 2]] it hovers there; sent from
    (0.5, 0.5) to (30.5, 0.5) (a = 3, v_max = 6: ends at 7 s) it starts at (0.5, 0.5) and ends at
    (30.5, 0.5)."""
    ref = Reference(np.array([[1, 2]]), np.array([6.0]), np.array([3.0]))
    p_ref, v_ref, finished = ref.at()
    assert p_ref.tolist() == [[1.0, 2.0]] and v_ref.tolist() == [[0.0, 0.0]] and finished[0]
    ref.go(0, (0.5, 0.5), (30.5, 0.5))
    np.testing.assert_allclose(ref.at()[0], [[0.5, 0.5]], rtol=0, atol=1e-12)
    ref.tau[:] = 7.0
    np.testing.assert_allclose(ref.at()[0], [[30.5, 0.5]], rtol=0, atol=1e-12)


def test_reference_clock_pauses_only_beyond_the_lag():
    """advance: a UAV's clock stops while ``(p_ref - p) . d > lag ||d||`` (its own segment d, lag 1.5 m,
    strict). UAV0 on a 30 m segment exactly 1.5 m behind: runs (tau += dt); UAV1 on a 3 m segment 2 m behind:
    stops (tau stays 0)."""
    ref = Reference(np.zeros((2, 2)), np.full(2, 6.0), np.full(2, 3.0))
    ref.go(0, (0.0, 0.0), (30.0, 0.0))
    ref.go(1, (0.0, 10.0), (0.0, 13.0))
    ref.advance(np.array([[8.5, 0.0], [0.0, 10.0]]), np.array([[10.0, 0.0], [0.0, 12.0]]), 0.05, 1.5)
    assert ref.tau.tolist() == [0.05, 0.0]


# ---------------------------------------------------------------------------------------------- plan walk
def _one_task(*uavs):
    """Task A at (50, 30) (radius 4, 10 Mbit) sensed by UAV0; the UAVs as given (default: one at (50, 10))."""
    from dualgraph import simulate
    from dualgraph.language import build_scenario, parse_text
    from dualgraph.physics.decision import mean_split_decision
    from dualgraph.physics.scenario import UAV

    sc = build_scenario(parse_text("A at (50, 30) data 10"), uavs=uavs or (UAV(pos=(50.0, 10.0)),))
    dec = mean_split_decision(sc, [0])
    return sc, dec, simulate(sc, dec)


def _walk_at(offset0, offset1, vel0=(0.0, 0.0), ref_done=True, t=2.0):
    """A PlanWalk of :func:`_one_task` with a second UAV, UAV0 sent to its waypoint w at t = 0; then
    check_arrivals at t with UAV0 at w + offset0 (speed vel0), UAV1 at w + offset1, arrive_tol = 0.25."""
    from dualgraph.physics.control.execution import PlanWalk
    from dualgraph.physics.scenario import UAV

    sc, dec, out = _one_task(UAV(pos=(50.0, 10.0)), UAV(pos=(90.0, 90.0)))
    walk = PlanWalk(sc, dec, out, 0.5)
    pos = sc.uav_array[:, :2].copy()
    ref = Reference(pos, np.full(2, 10.0), np.full(2, 3.0))
    walk.depart(0.0, ref, pos)
    w = ref.goal[0].copy()
    pos = np.array([w + offset0, w + offset1])
    assert np.linalg.norm(pos - w, axis=-1).tolist() == [np.hypot(*offset0), np.hypot(*offset1)]  # exact
    cfg = ControlConfig(arrive_tol=0.25)
    walk.check_arrivals(t, pos, np.array([vel0, (0.0, 0.0)]), ref, np.array([ref_done, True]), cfg)
    return sc, walk


def test_plan_walk_departs_when_ready_and_arrives_within_tolerances():
    """PlanWalk: a task without predecessors is ready at 0, so its UAV departs at t = 0 (start 0, its
    reference to the waypoint w). Arrival (inclusive bounds): reference ended, within arrive_tol (0.25 m)
    of w and at most arrive_speed (0.5 m/s): at exactly 0.25 m and 0.5 m/s it has arrived at t = 2, sensing
    until 2 + 10 / 8 = 3.25; at w itself with its reference still running it has not. If another UAV is
    closer than d_min (2 m, strict) to w, the tolerance is 0.25 + 2, reference ended or not: UAV1 1 m from w,
    UAV0 2 m away -> arrived; UAV1 exactly 2 m from w, UAV0 1 m away -> not."""
    sc, walk = _walk_at((0.25, 0.0), (0.0, 40.0), vel0=(0.5, 0.0))
    assert walk.start[0] == 0.0 and walk.current == [0, None]
    assert walk.arrive[0] == 2.0 and walk.sensing_done[0] == 2.0 + 10.0 / 8.0
    for off0, off1, done, arrived in [
        ((0.0, 0.0), (0.0, 40.0), False, False),
        ((2.0, 0.0), (0.0, 1.0), False, True),
        ((1.0, 0.0), (0.0, 2.0), True, False),
    ]:
        _, walk = _walk_at(off0, off1, ref_done=done)
        assert (walk.arrive[0] == 2.0) is arrived and math.isnan(walk.arrive[0]) is not arrived, (off0, off1)


def test_plan_walk_ends_sensing_at_its_end_time():
    """end_sensing(t) ends the sensing jobs with ``C_m^sen <= t`` (inclusive) and returns their tasks; the
    UAV becomes idle. Before that, times() reports the task unfinished: finish NaN, makespan inf. Arrived at
    t = 2: nothing ends at 3.25 - 1e-9, task 0 ends at 3.25 and finishes its compute time later."""
    _, walk = _walk_at((0.0, 0.0), (0.0, 40.0))
    sen = walk.sensing_done[0]
    assert walk.end_sensing(sen - 1e-9) == [] and walk.current[0] == 0
    assert walk.end_sensing(sen) == [0] and walk.current[0] is None and walk.all_sensed
    times = walk.times()
    assert times.finish[0] > sen and times.makespan == times.finish[0]
    _, fresh = _walk_at((1.0, 0.0), (0.0, 40.0))  # not arrived
    times = fresh.times()
    assert math.isnan(times.finish[0]) and times.makespan == math.inf


def test_frame_counts_at_least_one_per_task():
    """frame_counts: ``max(1, round(L_m / frame_size))`` frames: a 10 Mbit task has 20 frames of 0.5 Mbit,
    2 of 4 Mbit (round half to even of 2.5) and still 1 of 100 Mbit."""
    from dualgraph.physics.control.execution import frame_counts

    sc, _, _ = _one_task()
    assert [frame_counts(sc, size) for size in (0.5, 4.0, 100.0)] == [(20,), (2,), (1,)]


# ---------------------------------------------------------------------------------------------- executor
def test_execute_lone_uav_arrives_at_the_reference_end():
    """execute, one UAV (a_max 4, v_max 10) 16 m from its waypoint (50, 26): it departs at t = 0 and its
    reference (acceleration ref_accel a_max = 3 m/s^2) is a triangle peaking at sqrt(3 x 16) = 6.93 m/s and
    ending at 2 sqrt(16 / 3) = 4.62 s; the UAV arrives within 0.5 s after that, senses 10 / 8 = 1.25 s."""
    from dualgraph.physics.control.execution import execute

    sc, dec, out = _one_task()
    ex = execute(sc, dec, out)
    t_ref = 2.0 * (16.0 / 3.0) ** 0.5
    assert ex.completed and ex.start == (0.0,) and t_ref <= ex.arrive[0] <= t_ref + 0.5
    assert ex.sensing_done[0] == pytest.approx(ex.arrive[0] + 1.25, abs=1e-12)


def test_execute_samples_every_step_up_to_t_max():
    """execute: the steps run at t = k dt for every t <= t_max, ``dt`` overriding config.dt, and the state
    after the last is recorded: dt = 0.25, t_max = 1 -> t = 0, 0.25, ..., 1, 1.25; unfinished: makespan inf.
    The default t_max is ``3 T_timeline + 120`` s: a UAV that never counts as arrived (arrive_speed < 0)
    flies until the first step past it (dt = 0.5)."""
    from dualgraph.physics.control.execution import execute

    sc, dec, out = _one_task()
    ex = execute(sc, dec, out, dt=0.25, config=ControlConfig(dt=0.1), t_max=1.0)
    assert ex.trajectory.t.tolist() == [0.0, 0.25, 0.5, 0.75, 1.0, 1.25]
    assert not ex.completed and ex.makespan == math.inf
    ex = execute(sc, dec, out, dt=0.5, config=ControlConfig(arrive_speed=-1.0))
    t_max = 3.0 * out.makespan + 120.0
    assert not ex.completed and t_max < ex.trajectory.t[-1] <= t_max + 0.5


def test_execute_sums_relaxed_uav_steps():
    """execute: ``n_relaxed`` (also the trajectory's) sums the relaxed UAVs over every step. Two UAVs 1 m
    apart (inside d_min), a_max = 0.1: both relaxed at each of the 6 steps t = 0, 0.05, ..., 0.25 (t_max):
    2 x 6 = 12."""
    from dualgraph.physics.control.execution import execute
    from dualgraph.physics.scenario import UAV

    sc, dec, out = _one_task(UAV(pos=(10.0, 10.0), a_max=0.1), UAV(pos=(11.0, 10.0), a_max=0.1))
    ex = execute(sc, dec, out, t_max=0.25)
    assert len(ex.trajectory.t) == 7 and ex.n_relaxed == ex.trajectory.n_relaxed == 12


def test_relaxation_bisection_starts_just_above_the_disc_points_slack(monkeypatch):
    """The bisection's bracket is ``[0, hi0]``, ``hi0 = max_k (b_k - n_k . u_disc) + 1e-9`` (strictly above
    the slack at which the disc point is feasible). At rest with u0 = 0 inside the discs, u_disc = 0, so
    for -u_x >= 0.75 (a_max = 0.5) hi0 = 0.75 + 1e-9 and the first relaxed projection asks for
    -u_x >= 0.75 - (0.75 + 1e-9) / 2 (feasible: the least slack is 0.25), the second for 0.75 - hi0 / 4."""
    import dualgraph.physics.control.dynamics as dyn

    asked, exact = [], dyn._project_exact
    monkeypatch.setattr(dyn, "_project_exact", lambda x, y, d, h: asked.append(list(h)) or exact(x, y, d, h))
    dyn.project_control((0.0, 0.0), (0.0, 0.0), 0.5, 5.0, CFG.dt, [(-1.0, 0.0, 0.75)])
    hi0 = 0.75 + 1e-9
    assert asked[2] == [(-1.0, 0.0, 0.75 - 0.5 * (0.0 + hi0))]
    assert asked[3] == [(-1.0, 0.0, 0.75 - 0.5 * (0.0 + 0.5 * (0.0 + hi0)))]
