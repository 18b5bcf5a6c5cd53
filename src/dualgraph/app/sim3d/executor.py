"""Fly an allocation's plan with rigid-body quadrotors in pybullet, render and process the sensing frames.

The plan and its timing rules are those of the kinematic executor
(:func:`dualgraph.physics.control.execute`): each UAV visits its tasks' waypoints ``q_{i->m}`` in the order of
the outcome's start times, leaves for task m once idle, climbed and m is ready, has arrived when its reference
has ended and it is within ``arrive_tol`` m and ``arrive_speed`` m/s of the waypoint (horizontally, and within
``alt_tol`` m of the cruise altitude), then hovers for ``T_sen = L_m / rho_i``. The compute stage is the
timeline's own, fed the simulated sensing times (:meth:`dualgraph.physics.timeline.Timeline.sensed`), so
``F_m`` and the makespan follow eq. eqTaskFinishTimeSystemEn on the physical times.

What the physics adds: all UAVs take off from the ground at t = 0 and climb to ``cruise_altitude``; the
horizontal position loop is the PD + CBF safety filter of :func:`dualgraph.physics.control.control_step`
(filter active for every airborne UAV), the altitude loop a PD; the inner loops (attitude, rotor thrusts,
:mod:`~dualgraph.app.sim3d.quadrotor`) fly the bodies at ``hz``; once every task has been sensed, every UAV
lands where it is. While sensing, the UAV renders ``round(L_m / frame_size)`` frames
(:func:`dualgraph.physics.control.execution.frame_counts`) evenly over ``T_sen`` from its downward camera;
the frames are split by the plan's ratios (:func:`dualgraph.physics.control.assign_frames`) and each computing
UAV's range is run through the detector, whose measured time is reported beside the model's ``kappa c L / f``.

Physics faults are recorded, never hidden: ``fall`` (tilt beyond ``tilt_limit`` or ground contact in flight),
``collision`` (two UAV bodies in contact), ``separation`` (distance below the CBF's ``d_min``),
``not_reached`` (a task's region not reached by the time limit) and ``timeout`` (the run stopped at
``t_max``).
"""

from __future__ import annotations

import math
import time
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from dualgraph.app.sim3d.detect import ColourDetector, Detector
from dualgraph.app.sim3d.quadrotor import rotor_thrusts
from dualgraph.app.sim3d.records import Detection, Sim3dExecution, SimConfig
from dualgraph.app.sim3d.world import World
from dualgraph.physics.control import ControlConfig, PlanWalk, Reference, control_step
from dualgraph.physics.scenario import TaskCol, UavCol

if TYPE_CHECKING:
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.scenario import Scenario
    from dualgraph.physics.timeline.outcome import Outcome


class _Faults:
    """Physics faults, the first of each (kind, UAV) only."""

    def __init__(self) -> None:
        self.items: list[dict[str, Any]] = []
        self._seen: set[tuple[str, Any]] = set()

    def add(self, kind: str, uav: Any, t: float, detail: str) -> None:
        if (kind, uav) not in self._seen:
            self._seen.add((kind, uav))
            self.items.append({"kind": kind, "uav": uav, "t": round(t, 4), "detail": detail})


def run_plan(
    scenario: Scenario,
    decision: Decision,
    outcome: Outcome,
    control: ControlConfig | None = None,
    config: SimConfig | None = None,
    frame_size: float = 0.5,
    detector: Detector | None = None,
    frames_dir: str | Path | None = None,
) -> Sim3dExecution:
    """Fly the plan of ``outcome`` in pybullet (module docstring) and return what happened.

    Args:
        scenario, decision, outcome: the plan (``outcome`` from :func:`dualgraph.physics.timeline.simulate`).
        control: the horizontal PD + CBF gains and the control step (its ``dt``). config: the simulation.
        frame_size: Mbit per image frame. detector: default :class:`ColourDetector`.
        frames_dir: save every frame as ``<task>_<frame>.png`` there (``None``: not saved).
    """
    cfg, sim = control or ControlConfig(), config or SimConfig()
    if frame_size <= 0:
        raise ValueError(f"frame_size: must be > 0 Mbit, got {frame_size}")
    n_sub = round(cfg.dt * sim.hz)
    if n_sub < 1 or abs(n_sub - cfg.dt * sim.hz) > 1e-6:
        raise ValueError(f"control.dt: must be a whole number of physics steps (1/{sim.hz} s), got {cfg.dt}")
    detector = detector or ColourDetector()
    out_dir = None if frames_dir is None else Path(frames_dir)
    if out_dir is not None:
        out_dir.mkdir(parents=True, exist_ok=True)
    ta = scenario.task_array
    regions = [
        (float(ta[m, TaskCol.X]), float(ta[m, TaskCol.Y]), float(ta[m, TaskCol.RADIUS]))
        for m in range(scenario.n_tasks)
    ]
    wall0 = time.perf_counter()
    world = World(
        scenario.uav_array[:, 0:2], regions, sim.quad, sim.camera, sim.hz, sim.target_size, sim.target_height
    )
    try:
        return _Flight(world, scenario, decision, outcome, cfg, sim, frame_size, detector, out_dir).run(wall0)
    finally:
        world.close()


class _Flight:
    """One flight of :func:`run_plan` in ``world`` (closed by the caller): the control loop at ``cfg.dt``,
    the inner loops and frame rendering at ``sim.hz``, detection at each sensing completion. Its state: the
    plan walk (:class:`~dualgraph.physics.control.PlanWalk`, shared with the kinematic executor), the bodies,
    the altitude references, frames, detections and faults."""

    def __init__(
        self,
        world: World,
        scenario: Scenario,
        decision: Decision,
        outcome: Outcome,
        cfg: ControlConfig,
        sim: SimConfig,
        frame_size: float,
        detector: Detector,
        out_dir: Path | None,
    ):
        n, m_count = scenario.n_uavs, scenario.n_tasks
        ua = scenario.uav_array
        self.world, self.decision, self.cfg, self.sim = world, decision, cfg, sim
        self.detector, self.out_dir = detector, out_dir
        self.n, self.m_count = n, m_count
        self.a_max, self.v_max = ua[:, UavCol.A_MAX].copy(), ua[:, UavCol.V_MAX].copy()
        self.n_sub = round(cfg.dt * sim.hz)
        self.dt_phys = 1.0 / sim.hz
        self.t_max = 3.0 * outcome.makespan + 120.0 if sim.t_max is None else sim.t_max
        self.walk = PlanWalk(scenario, decision, outcome, frame_size)
        self.p, self.v, self.rot, self.w_b = world.state()
        self.ref = Reference(self.p[:, :2], self.v_max, cfg.ref_accel * self.a_max)
        self.climbed = [False] * n
        self.landing, self.landed = False, [False] * n
        self.z_ref = self.p[:, 2].copy()
        self.z_goal = np.full(n, sim.cruise_altitude)
        self.ground_z = sim.quad.size[2]
        self.u_h = np.zeros((n, 2))
        self.faults = _Faults()
        self.frames: list[list[np.ndarray]] = [[] for _ in range(m_count)]
        self.eyes: list[list[np.ndarray]] = [[] for _ in range(m_count)]
        self.files: list[list[str]] = [[] for _ in range(m_count)]
        self.detections: list[list[Detection]] = [[] for _ in range(m_count)]
        self.detect_s: list[dict[int, float]] = [{} for _ in range(m_count)]
        self.render_s, self.relaxed = 0.0, 0
        self.min_sep = math.inf
        self.cos_tilt = math.cos(math.radians(sim.tilt_limit))
        self.iu, self.ju = np.triu_indices(n, 1)

    def run(self, wall0: float) -> Sim3dExecution:
        """The control loop until every UAV has landed after the last sensing job (or ``t_max``)."""
        walk, cfg, sim = self.walk, self.cfg, self.sim
        ts: list[float] = []
        ps: list[np.ndarray] = []
        vs: list[np.ndarray] = []
        k_ctrl, t = 0, 0.0
        while t <= self.t_max:
            for m in walk.end_sensing(t):  # sensing completions -> detection and block arrivals
                self._process(m)
            if walk.all_sensed and not self.landing:
                self.landing = True
                self.z_goal[:] = self.ground_z
            if self.landing and all(self.landed):
                break
            walk.depart(t, self.ref, self.p[:, :2], can_leave=self.climbed)
            p_ref, v_ref, ref_done = self.ref.at()
            at_alt = [abs(self.p[i, 2] - sim.cruise_altitude) <= sim.alt_tol for i in range(self.n)]
            walk.check_arrivals(t, self.p[:, :2], self.v[:, :2], self.ref, ref_done, cfg, can_arrive=at_alt)
            self._control(p_ref, v_ref)
            self.ref.advance(self.p[:, :2], p_ref, cfg.dt, cfg.lag)
            ts.append(t), ps.append(self.p.copy()), vs.append(self.v.copy())
            for sub in range(self.n_sub):  # the inner loops at the physics rate
                self._physics_step(k_ctrl * cfg.dt + (sub + 1) * self.dt_phys)  # the time after the step
            self._check_bodies(t)
            k_ctrl += 1
            t = k_ctrl * cfg.dt
        else:
            self.faults.add("timeout", None, t, f"stopped at t_max = {self.t_max:.1f} s")
        ts.append(t), ps.append(self.p.copy()), vs.append(self.v.copy())
        return self._result(t, ts, ps, vs, wall0)

    def _process(self, m: int) -> None:
        """Detect on task m's frames, each computing UAV its own range; save the frames."""
        sim, frames, eyes = self.sim, self.frames, self.eyes
        for r in self.walk.frames[m]:
            t0 = time.perf_counter()
            found = [(k, self.detector.detect(frames[m][k])) for k in range(r.start, r.stop)]
            self.detect_s[m][r.j] = time.perf_counter() - t0
            for k, blobs in found:
                for b in blobs:
                    x, y = sim.camera.ground_point(eyes[m][k], b.row, b.col, sim.target_height)
                    dist = [math.hypot(x - g.x, y - g.y) for g in self.world.targets]
                    g = int(np.argmin(dist))
                    hit = g if dist[g] <= sim.match_tol else None
                    self.detections[m].append(Detection(k, r.j, round(x, 3), round(y, 3), b.area, hit))
        if self.out_dir is not None:
            from PIL import Image

            for k, img in enumerate(frames[m]):
                path = self.out_dir / f"task{m}_{k:03d}.png"
                Image.fromarray(img).save(path)
                self.files[m].append(path.name)
        frames[m] = []

    def _control(self, p_ref: np.ndarray, v_ref: np.ndarray) -> None:
        """The horizontal command ``u_h`` of every airborne UAV: PD + CBF filter (landed UAVs: zero)."""
        air = np.array([not landed for landed in self.landed])
        self.u_h[:] = 0.0
        if air.any():
            idx = np.nonzero(air)[0]
            p, v = self.p, self.v
            u, r = control_step(
                p[idx, :2],
                v[idx, :2],
                p_ref[idx],
                v_ref[idx],
                self.ref.goal[idx],
                self.a_max[idx],
                self.v_max[idx],
                self.cfg,
            )
            self.u_h[idx] = u
            self.relaxed += r

    def _physics_step(self, t_phys: float) -> None:
        """One physics step: the altitude PD, rotor thrusts, the bodies; then the frames due by ``t_phys``
        and the separation check."""
        sim, dt_phys, a_max = self.sim, self.dt_phys, self.a_max
        step = np.clip(self.z_goal - self.z_ref, -sim.climb_speed * dt_phys, sim.climb_speed * dt_phys)
        self.z_ref += step
        vz_ref = step / dt_phys
        a_z = sim.kp_z * (self.z_ref - self.p[:, 2]) + sim.kv_z * (vz_ref - self.v[:, 2])
        a_des = np.column_stack([self.u_h, np.clip(a_z, -a_max, a_max)])
        f, tau_z = rotor_thrusts(a_des, self.rot, self.w_b, sim.quad)
        for i in range(self.n):
            if self.landed[i]:
                f[i], tau_z[i] = 0.0, 0.0
        self.world.actuate(self.p, self.rot, f, tau_z)
        self.world.step()
        self.p, self.v, self.rot, self.w_b = self.world.state()
        self._render_frames(t_phys)
        self._check_separation(t_phys)

    def _render_frames(self, t_phys: float) -> None:
        """Render each sensing UAV's frames due by ``t_phys`` (evenly spread over its sensing time)."""
        walk, n_frames = self.walk, self.walk.n_frames
        arrive, sen_done = walk.arrive, walk.sensing_done
        for i, m in enumerate(walk.current):
            if m is not None and not math.isnan(arrive[m]):
                k = len(self.frames[m])
                t_sen = sen_done[m] - arrive[m]
                while k < n_frames[m] and t_phys >= arrive[m] + (k + 0.5) * t_sen / n_frames[m]:
                    r0 = time.perf_counter()
                    self.frames[m].append(self.world.render_down(self.p[i]))
                    self.eyes[m].append(self.world.eye(self.p[i]))
                    self.render_s += time.perf_counter() - r0
                    k += 1

    def _check_separation(self, t_phys: float) -> None:
        """Track the smallest UAV distance; one below ``d_min`` is a ``separation`` fault."""
        if self.n > 1:
            iu, ju, d_min = self.iu, self.ju, self.cfg.d_min
            d = np.linalg.norm(self.p[iu] - self.p[ju], axis=-1)
            k = int(np.argmin(d))
            if d[k] < self.min_sep:
                self.min_sep = float(d[k])
            if d[k] < d_min:
                self.faults.add(
                    "separation", [int(iu[k]), int(ju[k])], t_phys, f"{d[k]:.2f} m < d_min {d_min} m"
                )

    def _check_bodies(self, t: float) -> None:
        """Faults and state changes at the control rate: climbed, falls (tilt, ground contact in flight),
        landed, and body contacts (``collision``)."""
        sim, p, v, rot, landing = self.sim, self.p, self.v, self.rot, self.landing
        for i in range(self.n):
            if not self.climbed[i] and p[i, 2] >= sim.cruise_altitude - sim.alt_tol:
                self.climbed[i] = True
            if rot[i, 2, 2] < self.cos_tilt:
                self.faults.add(
                    "fall", i, t, f"tilt {math.degrees(math.acos(max(-1.0, rot[i, 2, 2]))):.0f} deg"
                )
            if self.climbed[i] and not landing and self.world.touches_ground(i):
                self.faults.add("fall", i, t, "ground contact in flight")
            if landing and not self.landed[i] and p[i, 2] <= self.ground_z + 0.05 and abs(v[i, 2]) < 0.3:
                self.landed[i] = True
        for i, j in self.world.uav_contacts():
            self.faults.add("collision", [i, j], t, "UAV bodies in contact")

    def _result(
        self, t: float, ts: list[float], ps: list[np.ndarray], vs: list[np.ndarray], wall0: float
    ) -> Sim3dExecution:
        walk, m_count = self.walk, self.m_count
        for m in range(m_count):
            if math.isnan(walk.arrive[m]):
                self.faults.add(
                    "not_reached",
                    int(self.decision.assign[m]),
                    t,
                    f"task {m} region not reached by {t:.1f} s",
                )
        times = walk.times()
        blocks = times.blocks
        model_s = tuple({int(b.j): float(b.finish - b.start) for b in blocks[m]} for m in range(m_count))
        detections = self.detections
        targets = self.world.targets
        return Sim3dExecution(
            **vars(times),
            frame_files=tuple(tuple(f) for f in self.files),
            detections=tuple(tuple(d) for d in detections),
            targets=tuple((g.task, g.x, g.y) for g in targets),
            found=tuple(any(d.target == m for d in detections[m]) for m in range(m_count)),
            detect_seconds=tuple(self.detect_s),
            model_seconds=model_s,
            t=np.array(ts),
            p=np.stack(ps),
            v=np.stack(vs),
            min_separation=self.min_sep,
            n_relaxed=self.relaxed,
            faults=tuple(self.faults.items),
            wall_seconds=time.perf_counter() - wall0,
            render_seconds=self.render_s,
        )
