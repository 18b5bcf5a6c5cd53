"""Pinned rules of the UAV dynamics and control of Sec. II-B (``dualgraph.physics.control``).

Each test states one rule with hand-worked numbers and fails if that rule is changed (the mutants of the
mutation run, ``make mutation``).
"""

from __future__ import annotations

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
