"""Records of the 3-D application case: the simulation settings (:class:`SimConfig`), a detection
(:class:`Detection`) and the result of a flight (:class:`Sim3dExecution`, ``execution.json``)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np

from dualgraph.app.sim3d.quadrotor import QuadParams
from dualgraph.app.sim3d.world import Camera
from dualgraph.physics.control import PlanTimes


@dataclass(frozen=True)
class SimConfig:
    """Settings of the 3-D simulation (units: m, s, m/s, degrees).

    Attributes:
        hz: physics rate; ``control.dt * hz`` must be a whole number of physics steps per control step.
        cruise_altitude: flight and sensing altitude. climb_speed: vertical reference speed (take-off,
            landing). kp_z, kv_z: altitude PD gains (1/s^2, 1/s). alt_tol: climbed / at altitude within it.
        tilt_limit: a larger tilt is a fall. t_max: time limit (default ``3 T_timeline + 120`` as the
            kinematic executor). camera: the downward camera. target_size, target_height: the red boxes.
        match_tol: a detection within it of a target (on the ground) finds that target.
        quad: the rigid body.
    """

    hz: float = 240.0
    cruise_altitude: float = 15.0
    climb_speed: float = 3.0
    kp_z: float = 4.0
    kv_z: float = 4.0
    alt_tol: float = 1.0
    tilt_limit: float = 60.0
    t_max: float | None = None
    camera: Camera = field(default_factory=Camera)
    target_size: float = 1.6
    target_height: float = 0.3
    match_tol: float = 1.0
    quad: QuadParams = field(default_factory=QuadParams)

    def __post_init__(self) -> None:
        for name in ("hz", "cruise_altitude", "climb_speed", "kp_z", "kv_z", "alt_tol", "match_tol"):
            if not getattr(self, name) > 0:
                raise ValueError(f"SimConfig.{name}: must be > 0, got {getattr(self, name)!r}")
        if self.cruise_altitude < 3.0:
            raise ValueError(f"SimConfig.cruise_altitude: must be >= 3 m, got {self.cruise_altitude}")
        if not 0 < self.tilt_limit < 90:
            raise ValueError(f"SimConfig.tilt_limit: must be in (0, 90) degrees, got {self.tilt_limit}")

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> SimConfig:
        """Build from a plain mapping (a config's ``sim``; ``camera`` and ``quad`` nested mappings); unknown
        keys raise ``ValueError`` naming them."""
        known = {f.name for f in fields(cls)}
        bad = sorted(set(d) - known)
        if bad:
            raise ValueError(f"sim: unknown keys {bad} (known: {sorted(known)})")
        kw = dict(d)
        for key, typ in (("camera", Camera), ("quad", QuadParams)):
            if isinstance(kw.get(key), dict):
                sub = kw[key]
                names = {f.name for f in fields(typ)}
                extra = sorted(set(sub) - names)
                if extra:
                    raise ValueError(f"sim.{key}: unknown keys {extra} (known: {sorted(names)})")
                sub_kw: dict[str, Any] = {k: tuple(v) if isinstance(v, list) else v for k, v in sub.items()}
                kw[key] = typ(**sub_kw)
        return cls(**kw)


@dataclass(frozen=True)
class Detection:
    """A detected object: frame index of its task, computing UAV, ground point (m), area (pixels), and the
    index of the scene target it matches (``None``: no target within ``match_tol``)."""

    frame: int
    uav: int
    x: float
    y: float
    area: int
    target: int | None


@dataclass(frozen=True)
class Sim3dExecution(PlanTimes):
    """The result of :func:`run_plan`: its :class:`~dualgraph.physics.control.PlanTimes` (start, arrive,
    sensing_done, finish, blocks, makespan, timeline_makespan, frames, n_frames; ``start`` is the departure,
    ``arrive`` the arrival over the region) and what the 3-D simulation adds. Per-task tuples are in task
    order; times in simulated seconds.

    Attributes:
        frame_files: saved PNGs per task (empty when not saved).
        detections: per task. targets: scene targets ``(task, x, y)``. found: per task, whether its own
            target was detected in its frames. detect_seconds / model_seconds: per task and computing UAV,
            measured detector wall time on its frames and the model's ``kappa c L / f``.
        t, p, v: control-rate samples ``[T]``, ``[T, N, 3]``. min_separation: smallest UAV distance at the
            physics rate (m). n_relaxed: UAV-steps with relaxed CBF. faults: physics faults (see
            :mod:`~dualgraph.app.sim3d.executor`).
        wall_seconds: wall time of the run; render_seconds: of which rendering.
    """

    frame_files: tuple[tuple[str, ...], ...]
    detections: tuple[tuple[Detection, ...], ...]
    targets: tuple[tuple[int, float, float], ...]
    found: tuple[bool, ...]
    detect_seconds: tuple[dict[int, float], ...]
    model_seconds: tuple[dict[int, float], ...]
    t: np.ndarray
    p: np.ndarray
    v: np.ndarray
    min_separation: float
    n_relaxed: int
    faults: tuple[dict[str, Any], ...]
    wall_seconds: float
    render_seconds: float

    @property
    def completed(self) -> bool:
        """Every task finished."""
        return not any(math.isnan(f) for f in self.finish)

    @property
    def reached(self) -> bool:
        """Every task's region was reached."""
        return not any(math.isnan(a) for a in self.arrive)

    def to_dict(self, names: list[str] | None = None, uavs: list[int] | None = None) -> dict[str, Any]:
        """``execution.json``: makespans, faults, and per task its name, sensing UAV, times, frames and
        detections (``names`` default to ``T0, T1, ...``; ``uavs`` are the sensing UAVs)."""
        names = names or [f"T{m}" for m in range(len(self.start))]
        n_det = sum(len(d) for d in self.detections)
        n_frames = sum(self.n_frames)
        det_total = sum(sum(d.values()) for d in self.detect_seconds)
        return {
            "makespan": self.makespan,
            "timeline_makespan": self.timeline_makespan,
            "completed": self.completed,
            "reached": self.reached,
            "all_targets_found": all(self.found),
            "min_separation": self.min_separation,
            "n_relaxed": self.n_relaxed,
            "faults": list(self.faults),
            "detector_seconds_per_frame": det_total / max(n_frames, 1),
            "model_seconds_per_frame": sum(sum(d.values()) for d in self.model_seconds) / max(n_frames, 1),
            "n_detections": n_det,
            "wall_seconds": self.wall_seconds,
            "render_seconds": self.render_seconds,
            "tasks": [
                {
                    "name": names[m],
                    "uav": None if uavs is None else uavs[m],
                    "start": self.start[m],
                    "arrive": self.arrive[m],
                    "sensing_done": self.sensing_done[m],
                    "finish": self.finish[m],
                    "n_frames": self.n_frames[m],
                    "frames": [
                        {
                            "uav": r.j,
                            "start": r.start,
                            "stop": r.stop,
                            "files": list(self.frame_files[m][r.start : r.stop]),
                        }
                        for r in self.frames[m]
                    ],
                    "target": {"x": self.targets[m][1], "y": self.targets[m][2], "found": self.found[m]},
                    "detections": [d.__dict__ for d in self.detections[m]],
                    "compute": [
                        {
                            "uav": j,
                            "detector_s": self.detect_seconds[m][j],
                            "model_s": self.model_seconds[m].get(j),
                        }
                        for j in sorted(self.detect_seconds[m])
                    ],
                }
                for m in range(len(self.start))
            ],
        }
