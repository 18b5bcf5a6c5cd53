"""The pybullet world of the 3-D application case: ground, task regions with targets, quadrotor bodies and
their downward cameras. Headless (``DIRECT``), software renderer (TinyRenderer): no display, no GPU.

Frames: x east, y north, z up (m). Each quadrotor is one rigid box (mass and inertia of
:class:`~dualgraph.app.sim3d.quadrotor.QuadParams`, no damping) driven by four rotor forces along its body z
axis, applied at the rotor positions, and the rotors' yaw drag torque. Gravity acts on every body.

Each task region is a flat disc (visual only) with one red box target at its centre; the camera is
gimbal-stabilised (nadir, image top = north) below the body, so a pixel maps to the ground by the pinhole
model of :meth:`Camera.ground_point`.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np
import pybullet as pb

from dualgraph.app.sim3d.quadrotor import QuadParams

TARGET_RGBA = (0.85, 0.08, 0.08, 1.0)
GROUND_RGBA = (0.42, 0.52, 0.36, 1.0)
REGION_RGBA = (0.95, 0.88, 0.55, 1.0)
UAV_RGBA = (0.15, 0.2, 0.45, 1.0)


@dataclass(frozen=True)
class Camera:
    """Pinhole downward camera: image ``width x height`` pixels, vertical field of view ``fov`` (degrees)."""

    width: int = 128
    height: int = 96
    fov: float = 70.0
    near: float = 0.1
    far: float = 200.0

    def __post_init__(self) -> None:
        if self.width < 8 or self.height < 8:
            raise ValueError(
                f"Camera: width and height must be >= 8 pixels, got {self.width} x {self.height}"
            )
        if not 10.0 <= self.fov <= 150.0:
            raise ValueError(f"Camera.fov: must be in [10, 150] degrees, got {self.fov}")

    @property
    def focal(self) -> float:
        """Focal length in pixels."""
        return 0.5 * self.height / math.tan(math.radians(self.fov) / 2.0)

    def ground_point(
        self, eye: Sequence[float] | np.ndarray, row: float, col: float, plane_z: float = 0.0
    ) -> tuple:
        """The point ``(x, y)`` on the plane ``z = plane_z`` seen at pixel ``(row, col)`` (0-based, centre of
        the top-left pixel at (0, 0)) from a nadir camera at ``eye``."""
        h = eye[2] - plane_z
        dx = (col + 0.5 - self.width / 2.0) / self.focal * h
        dy = -(row + 0.5 - self.height / 2.0) / self.focal * h
        return eye[0] + dx, eye[1] + dy


@dataclass(frozen=True)
class Target:
    """A red box target on the ground at task ``task``'s region (m)."""

    task: int
    x: float
    y: float
    size: float
    height: float


class World:
    """A pybullet physics client with the scene of one plan (see the module docstring).

    Args:
        uav_xy: take-off positions ``[N, 2]`` (m); the bodies start resting on the ground.
        regions: ``(x, y, radius)`` per task. params: the quadrotor body. camera: the downward camera.
        hz: physics rate (steps per second). target_size, target_height: the red boxes (m).
    """

    def __init__(
        self,
        uav_xy: np.ndarray,
        regions: Sequence[tuple[float, float, float]],
        params: QuadParams,
        camera: Camera,
        hz: float = 240.0,
        target_size: float = 1.6,
        target_height: float = 0.3,
    ):
        self.params, self.camera, self.dt = params, camera, 1.0 / hz
        self.client = pb.connect(pb.DIRECT)
        c = self.client
        pb.setGravity(0, 0, -9.81, physicsClientId=c)
        pb.setTimeStep(self.dt, physicsClientId=c)
        lo = np.min(np.vstack([uav_xy, [(x, y) for x, y, _ in regions]]), axis=0) - 50.0
        hi = np.max(np.vstack([uav_xy, [(x, y) for x, y, _ in regions]]), axis=0) + 50.0
        mid, half = (lo + hi) / 2.0, (hi - lo) / 2.0
        ground = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=[half[0], half[1], 0.5], physicsClientId=c)
        g_vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=[half[0], half[1], 0.5], rgbaColor=GROUND_RGBA, physicsClientId=c
        )
        self.ground = pb.createMultiBody(0, ground, g_vis, [mid[0], mid[1], -0.5], physicsClientId=c)
        self.targets: list[Target] = []
        for m, (x, y, r) in enumerate(regions):
            disc = pb.createVisualShape(
                pb.GEOM_CYLINDER, radius=r, length=0.02, rgbaColor=REGION_RGBA, physicsClientId=c
            )
            pb.createMultiBody(0, -1, disc, [x, y, 0.01], physicsClientId=c)
            half_t = [target_size / 2, target_size / 2, target_height / 2]
            col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=half_t, physicsClientId=c)
            vis = pb.createVisualShape(
                pb.GEOM_BOX, halfExtents=half_t, rgbaColor=TARGET_RGBA, physicsClientId=c
            )
            pb.createMultiBody(0, col, vis, [x, y, target_height / 2], physicsClientId=c)
            self.targets.append(Target(m, float(x), float(y), target_size, target_height))
        col = pb.createCollisionShape(pb.GEOM_BOX, halfExtents=list(params.size), physicsClientId=c)
        vis = pb.createVisualShape(
            pb.GEOM_BOX, halfExtents=list(params.size), rgbaColor=UAV_RGBA, physicsClientId=c
        )
        self.uavs: list[int] = []
        for x, y in np.asarray(uav_xy, float):
            b = pb.createMultiBody(params.mass, col, vis, [x, y, params.size[2] + 1e-3], physicsClientId=c)
            pb.changeDynamics(
                b,
                -1,
                localInertiaDiagonal=list(params.inertia),
                linearDamping=0.0,
                angularDamping=0.0,
                physicsClientId=c,
            )
            self.uavs.append(b)
        self._rotors, self._proj = params.rotors, None

    # ------------------------------------------------------------------ state and actuation
    def state(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
        """``(p [N, 3], v [N, 3], R [N, 3, 3] body-to-world, omega_body [N, 3])``."""
        c = self.client
        ps, vs, rs, ws = [], [], [], []
        for b in self.uavs:
            pos, quat = pb.getBasePositionAndOrientation(b, physicsClientId=c)
            lin, ang = pb.getBaseVelocity(b, physicsClientId=c)
            ps.append(pos), vs.append(lin), ws.append(ang)
            rs.append(pb.getMatrixFromQuaternion(quat))
        rot = np.asarray(rs).reshape(-1, 3, 3)
        return np.asarray(ps), np.asarray(vs), rot, np.einsum("nji,nj->ni", rot, np.asarray(ws))

    def actuate(self, p: np.ndarray, rot: np.ndarray, thrusts: np.ndarray, tau_z: np.ndarray) -> None:
        """Apply rotor thrusts ``[N, 4]`` along each body z axis at the rotor positions and the yaw torques
        ``[N]`` for the next step (pybullet clears external forces after every step)."""
        c = self.client
        at = p[:, None, :] + np.einsum("nij,kj->nki", rot, self._rotors)  # rotor positions [N, 4, 3]
        force = thrusts[:, :, None] * rot[:, None, :, 2]  # [N, 4, 3]
        torque = tau_z[:, None] * rot[:, :, 2]
        at_l, force_l, torque_l = at.tolist(), force.tolist(), torque.tolist()
        for i, b in enumerate(self.uavs):
            for k in range(4):
                pb.applyExternalForce(b, -1, force_l[i][k], at_l[i][k], pb.WORLD_FRAME, physicsClientId=c)
            pb.applyExternalTorque(b, -1, torque_l[i], pb.WORLD_FRAME, physicsClientId=c)

    def step(self) -> None:
        pb.stepSimulation(physicsClientId=self.client)

    def uav_contacts(self) -> list[tuple[int, int]]:
        """Pairs ``(i, j)``, ``i < j``, of UAV bodies in contact now."""
        out = []
        for i, a in enumerate(self.uavs):
            for j in range(i + 1, len(self.uavs)):
                if pb.getContactPoints(a, self.uavs[j], physicsClientId=self.client):
                    out.append((i, j))
        return out

    def touches_ground(self, i: int) -> bool:
        """Whether UAV i is in contact with the ground or a target box."""
        pts = pb.getContactPoints(self.uavs[i], physicsClientId=self.client)
        return any(pt[2] not in self.uavs for pt in pts)

    # ------------------------------------------------------------------ camera
    def eye(self, p: np.ndarray) -> np.ndarray:
        """The camera position of a UAV at ``p`` (just below the body)."""
        return np.asarray(p, float) - np.array([0.0, 0.0, self.params.size[2] + 0.05])

    def render_down(self, p: np.ndarray) -> np.ndarray:
        """RGB frame ``[height, width, 3]`` (uint8) of the nadir camera of a UAV at ``p``."""
        cam, c = self.camera, self.client
        eye = self.eye(p).tolist()
        view = pb.computeViewMatrix(eye, [eye[0], eye[1], eye[2] - 1.0], [0.0, 1.0, 0.0], physicsClientId=c)
        if self._proj is None:
            self._proj = pb.computeProjectionMatrixFOV(
                cam.fov, cam.width / cam.height, cam.near, cam.far, physicsClientId=c
            )
        _, _, rgba, _, _ = pb.getCameraImage(
            cam.width,
            cam.height,
            view,
            self._proj,
            shadow=0,
            renderer=pb.ER_TINY_RENDERER,
            physicsClientId=c,
        )
        return np.asarray(rgba, dtype=np.uint8).reshape(cam.height, cam.width, 4)[:, :, :3].copy()

    def close(self) -> None:
        if self.client is not None and pb.isConnected(self.client):
            pb.disconnect(self.client)
        self.client = None

    def __enter__(self) -> World:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
