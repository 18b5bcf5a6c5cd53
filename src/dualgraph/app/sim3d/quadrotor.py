"""Quadrotor rigid body constants and the inner loops of the cascaded controller (3-D application case).

The position loop is the project's own (PD + CBF safety filter,
:func:`dualgraph.physics.control.control_step`, in the horizontal plane) plus an altitude PD; it yields a
desired acceleration ``a_des``. This module turns ``a_des`` into four rotor thrusts: thrust direction and
collective thrust from ``m (a_des + g e3)``, a geometric attitude controller on SO(3) (Lee, Leok and
McClamroch, CDC 2010) for the body torques, and the X-configuration mixer with per-rotor saturation
``0 <= f_k <= f_max``. Everything is vectorised over UAVs.

Constants (:class:`QuadParams`) are those of a 1.5 kg, 450 mm-class quadrotor; the scenario's UAV records have
no mass or inertia (docs/design.md#scenario lists kinematic limits only), so these are documented constants.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

GRAVITY = 9.81  # m/s^2


@dataclass(frozen=True)
class QuadParams:
    """Rigid-body and rotor constants of every simulated quadrotor (SI units).

    Attributes:
        mass: kg. inertia: principal moments ``(J_xx, J_yy, J_zz)`` in kg m^2. arm: rotor distance from the
            centre (m). thrust_to_weight: the four rotors' maximum thrust over the weight. yaw_coeff: rotor
            drag torque per newton of thrust (m). size: half extents of the box body (m) used for collisions.
        k_att, k_rate: attitude and rate gains as natural frequency (rad/s) and damping ratio of the
            attitude loop (``k_R = J w^2``, ``k_w = 2 zeta J w``).
    """

    mass: float = 1.5
    inertia: tuple[float, float, float] = (0.029, 0.029, 0.055)
    arm: float = 0.225
    thrust_to_weight: float = 2.2
    yaw_coeff: float = 0.016
    size: tuple[float, float, float] = (0.25, 0.25, 0.06)
    k_att: float = 18.0
    k_rate: float = 0.9

    def __post_init__(self) -> None:
        for name in ("mass", "arm", "thrust_to_weight", "yaw_coeff", "k_att", "k_rate"):
            if not getattr(self, name) > 0:
                raise ValueError(f"QuadParams.{name}: must be > 0, got {getattr(self, name)!r}")
        if len(self.inertia) != 3 or min(self.inertia) <= 0:
            raise ValueError(f"QuadParams.inertia: three positive moments, got {self.inertia!r}")
        if self.thrust_to_weight <= 1.0:
            raise ValueError(
                f"QuadParams.thrust_to_weight: must be > 1 to hover, got {self.thrust_to_weight}"
            )

    @property
    def f_max(self) -> float:
        """Maximum thrust of one rotor (N)."""
        return self.thrust_to_weight * self.mass * GRAVITY / 4.0

    @property
    def rotors(self) -> np.ndarray:
        """Rotor positions in the body frame ``[4, 3]`` (X configuration; spin signs in :attr:`spins`)."""
        s = self.arm / math.sqrt(2.0)
        return np.array([[s, s, 0.0], [-s, s, 0.0], [-s, -s, 0.0], [s, -s, 0.0]])

    @property
    def spins(self) -> np.ndarray:
        """Rotor spin directions ``[4]`` (+1 / -1: the sign of each rotor's drag torque about body z)."""
        return np.array([1.0, -1.0, 1.0, -1.0])

    @property
    def mixer(self) -> np.ndarray:
        """``[T, tau_x, tau_y, tau_z] = A f`` for rotor thrusts ``f``: the 4 x 4 matrix ``A``."""
        r = self.rotors
        return np.stack([np.ones(4), r[:, 1], -r[:, 0], self.yaw_coeff * self.spins])


def _vee(m: np.ndarray) -> np.ndarray:
    """The vector of skew-symmetric matrices ``[N, 3, 3] -> [N, 3]``."""
    return np.stack([m[:, 2, 1], m[:, 0, 2], m[:, 1, 0]], axis=-1)


def desired_rotation(a_des: np.ndarray, yaw: float = 0.0) -> np.ndarray:
    """Attitude ``R_d [N, 3, 3]`` whose body z axis is along ``a_des + g e3`` with heading ``yaw``."""
    f = a_des + np.array([0.0, 0.0, GRAVITY])
    b3 = f / np.linalg.norm(f, axis=-1, keepdims=True)
    b1c = np.array([math.cos(yaw), math.sin(yaw), 0.0])
    b2 = np.cross(b3, b1c)
    b2 /= np.linalg.norm(b2, axis=-1, keepdims=True)
    b1 = np.cross(b2, b3)
    return np.stack([b1, b2, b3], axis=-1)


def rotor_thrusts(
    a_des: np.ndarray, rot: np.ndarray, omega_body: np.ndarray, params: QuadParams
) -> tuple[np.ndarray, np.ndarray]:
    """The cascade's inner loops: rotor thrusts for a desired acceleration.

    Args:
        a_des: desired acceleration ``[N, 3]`` (world frame, m/s^2). rot: body-to-world rotations
            ``[N, 3, 3]``.
        omega_body: body angular velocities ``[N, 3]`` (rad/s). params: the rigid body.

    Returns:
        ``(f [N, 4], tau_z [N])``: saturated rotor thrusts (N) and the resulting yaw drag torque (N m).
    """
    m, j = params.mass, np.asarray(params.inertia)
    r_d = desired_rotation(a_des)
    f_world = m * (a_des + np.array([0.0, 0.0, GRAVITY]))
    thrust = np.einsum("ij,ij->i", f_world, rot[:, :, 2])  # projected on the current body z axis
    e_r = 0.5 * _vee(np.einsum("nji,njk->nik", r_d, rot) - np.einsum("nji,njk->nik", rot, r_d))
    w = params.k_att
    k_r, k_w = j * w * w, 2.0 * params.k_rate * j * w
    tau = -k_r * e_r - k_w * omega_body + np.cross(omega_body, omega_body * j)
    wrench = np.column_stack([np.maximum(thrust, 0.0), tau])
    f = np.clip(np.linalg.solve(params.mixer, wrench.T).T, 0.0, params.f_max)
    return f, f @ (params.yaw_coeff * params.spins)
