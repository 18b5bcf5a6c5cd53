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
from dualgraph.physics.control import ControlConfig, Reference, assign_frames, control_step
from dualgraph.physics.control.execution import frame_counts
from dualgraph.physics.scenario import TaskCol, UavCol
from dualgraph.physics.timeline.engine import Timeline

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
        return _fly(world, scenario, decision, outcome, cfg, sim, frame_size, detector, out_dir, wall0)
    finally:
        world.close()


def _fly(
    world: World,
    scenario: Scenario,
    decision: Decision,
    outcome: Outcome,
    cfg: ControlConfig,
    sim: SimConfig,
    frame_size: float,
    detector: Detector,
    out_dir: Path | None,
    wall0: float,
) -> Sim3dExecution:
    """The flight of :func:`run_plan` in ``world`` (closed by the caller): the control loop at ``cfg.dt``,
    the inner loops and frame rendering at ``sim.hz``, detection at each sensing completion."""
    n, m_count = scenario.n_uavs, scenario.n_tasks
    ua, ta = scenario.uav_array, scenario.task_array
    a_max, v_max = ua[:, UavCol.A_MAX].copy(), ua[:, UavCol.V_MAX].copy()
    n_sub = round(cfg.dt * sim.hz)
    t_max = 3.0 * outcome.makespan + 120.0 if sim.t_max is None else sim.t_max
    plan = [
        sorted((m for m in range(m_count) if decision.assign[m] == i), key=lambda m: (outcome.start[m], m))
        for i in range(n)
    ]
    n_frames = frame_counts(scenario, frame_size)
    frame_ranges = tuple(assign_frames(n_frames[m], decision.split[m]) for m in range(m_count))
    nan = math.nan
    start, arrive, sen_done = ([nan] * m_count for _ in range(3))
    compute = Timeline(scenario)
    ready = compute.ready
    p, v, rot, w_b = world.state()
    ref = Reference(p[:, :2], v_max, cfg.ref_accel * a_max)
    current: list[int | None] = [None] * n
    nxt = [0] * n
    climbed = [False] * n
    landing, landed = False, [False] * n
    z_ref = p[:, 2].copy()
    z_goal = np.full(n, sim.cruise_altitude)
    ground_z = sim.quad.size[2]
    u_h = np.zeros((n, 2))
    faults = _Faults()
    frames: list[list[np.ndarray]] = [[] for _ in range(m_count)]
    eyes: list[list[np.ndarray]] = [[] for _ in range(m_count)]
    files: list[list[str]] = [[] for _ in range(m_count)]
    detections: list[list[Detection]] = [[] for _ in range(m_count)]
    detect_s: list[dict[int, float]] = [{} for _ in range(m_count)]
    targets = world.targets
    render_s, relaxed, sensed = 0.0, 0, 0
    min_sep = math.inf
    cos_tilt = math.cos(math.radians(sim.tilt_limit))
    iu, ju = np.triu_indices(n, 1)
    ts, ps, vs = [], [], []
    k_ctrl, t = 0, 0.0
    dt_phys = 1.0 / sim.hz

    def process(m: int) -> None:
        """Detect on task m's frames, each computing UAV its own range; save the frames."""
        for r in frame_ranges[m]:
            t0 = time.perf_counter()
            found = [(k, detector.detect(frames[m][k])) for k in range(r.start, r.stop)]
            detect_s[m][r.j] = time.perf_counter() - t0
            for k, blobs in found:
                for b in blobs:
                    x, y = sim.camera.ground_point(eyes[m][k], b.row, b.col, sim.target_height)
                    dist = [math.hypot(x - g.x, y - g.y) for g in targets]
                    g = int(np.argmin(dist))
                    hit = g if dist[g] <= sim.match_tol else None
                    detections[m].append(Detection(k, r.j, round(x, 3), round(y, 3), b.area, hit))
        if out_dir is not None:
            from PIL import Image

            for k, img in enumerate(frames[m]):
                path = out_dir / f"task{m}_{k:03d}.png"
                Image.fromarray(img).save(path)
                files[m].append(path.name)
        frames[m] = []

    while t <= t_max:
        for i in range(n):  # sensing completions -> detection and block arrivals
            m = current[i]
            if m is not None and sen_done[m] <= t:
                current[i] = None
                sensed += 1
                process(m)
                shift = sen_done[m] - outcome.sensing_done[m]
                blocks = [(b.arrival + shift, b.j, b.data, b.finish - b.start) for b in outcome.blocks[m]]
                compute.sensed(m, sen_done[m], blocks)
        compute.compute_until(t)
        if sensed == m_count and not landing:
            landing = True
            z_goal[:] = ground_z
        if landing and all(landed):
            break
        for i in range(n):  # departures
            if climbed[i] and current[i] is None and nxt[i] < len(plan[i]):
                m = plan[i][nxt[i]]
                if ready[m] is not None and ready[m] <= t:  # type: ignore[operator]
                    current[i], nxt[i], start[m] = m, nxt[i] + 1, t
                    ref.go(i, p[i, :2], outcome.waypoint[m])
        p_ref, v_ref, ref_done = ref.at()
        for i in range(n):  # arrivals
            m = current[i]
            at_alt = abs(p[i, 2] - sim.cruise_altitude) <= sim.alt_tol
            if (
                m is not None
                and math.isnan(arrive[m])
                and at_alt
                and math.hypot(*v[i, :2]) <= cfg.arrive_speed
            ):
                gap = np.linalg.norm(p[:, :2] - ref.goal[i], axis=-1)
                tol = cfg.arrive_tol if ref_done[i] else -1.0
                if np.delete(gap, i).min(initial=math.inf) < cfg.d_min:
                    tol = cfg.arrive_tol + cfg.d_min
                if gap[i] <= tol:
                    arrive[m] = t
                    sen_done[m] = t + ta[m, TaskCol.DATA] / ua[i, UavCol.SENSE_RATE]
        air = np.array([not landed[i] for i in range(n)])
        u_h[:] = 0.0
        if air.any():
            idx = np.nonzero(air)[0]
            u, r = control_step(
                p[idx, :2], v[idx, :2], p_ref[idx], v_ref[idx], ref.goal[idx], a_max[idx], v_max[idx], cfg
            )
            u_h[idx] = u
            relaxed += r
        ref.advance(p[:, :2], p_ref, cfg.dt, cfg.lag)
        ts.append(t), ps.append(p.copy()), vs.append(v.copy())
        for sub in range(n_sub):  # the inner loops at the physics rate
            step = np.clip(z_goal - z_ref, -sim.climb_speed * dt_phys, sim.climb_speed * dt_phys)
            z_ref += step
            vz_ref = step / dt_phys
            a_z = sim.kp_z * (z_ref - p[:, 2]) + sim.kv_z * (vz_ref - v[:, 2])
            a_des = np.column_stack([u_h, np.clip(a_z, -a_max, a_max)])
            f, tau_z = rotor_thrusts(a_des, rot, w_b, sim.quad)
            for i in range(n):
                if landed[i]:
                    f[i], tau_z[i] = 0.0, 0.0
            world.actuate(p, rot, f, tau_z)
            world.step()
            p, v, rot, w_b = world.state()
            t_phys = k_ctrl * cfg.dt + (sub + 1) * dt_phys  # time after this physics step
            for i in range(n):
                m = current[i]
                if m is not None and not math.isnan(arrive[m]):  # frames evenly over the sensing time
                    k = len(frames[m])
                    t_sen = sen_done[m] - arrive[m]
                    while k < n_frames[m] and t_phys >= arrive[m] + (k + 0.5) * t_sen / n_frames[m]:
                        r0 = time.perf_counter()
                        frames[m].append(world.render_down(p[i]))
                        eyes[m].append(world.eye(p[i]))
                        render_s += time.perf_counter() - r0
                        k += 1
            if n > 1:
                d = np.linalg.norm(p[iu] - p[ju], axis=-1)
                k = int(np.argmin(d))
                if d[k] < min_sep:
                    min_sep = float(d[k])
                if d[k] < cfg.d_min:
                    faults.add(
                        "separation", [int(iu[k]), int(ju[k])], t_phys, f"{d[k]:.2f} m < d_min {cfg.d_min} m"
                    )
        for i in range(n):  # faults and state changes, at the control rate
            if not climbed[i] and p[i, 2] >= sim.cruise_altitude - sim.alt_tol:
                climbed[i] = True
            if rot[i, 2, 2] < cos_tilt:
                faults.add("fall", i, t, f"tilt {math.degrees(math.acos(max(-1.0, rot[i, 2, 2]))):.0f} deg")
            if climbed[i] and not landing and world.touches_ground(i):
                faults.add("fall", i, t, "ground contact in flight")
            if landing and not landed[i] and p[i, 2] <= ground_z + 0.05 and abs(v[i, 2]) < 0.3:
                landed[i] = True
        for i, j in world.uav_contacts():
            faults.add("collision", [i, j], t, "UAV bodies in contact")
        k_ctrl += 1
        t = k_ctrl * cfg.dt
    else:
        faults.add("timeout", None, t, f"stopped at t_max = {t_max:.1f} s")
    ts.append(t), ps.append(p.copy()), vs.append(v.copy())
    for m in range(m_count):
        if math.isnan(arrive[m]):
            faults.add("not_reached", int(decision.assign[m]), t, f"task {m} region not reached by {t:.1f} s")
    compute.compute_until(math.inf)
    finish = [nan if f is None else f for f in compute.finish]
    blocks = tuple(tuple(sorted(b)) for b in compute.blocks)
    model_s = tuple({int(b.j): float(b.finish - b.start) for b in blocks[m]} for m in range(m_count))
    found = tuple(any(d.target == m for d in detections[m]) for m in range(m_count))
    completed = not any(math.isnan(f) for f in finish)
    return Sim3dExecution(
        start=tuple(start),
        arrive=tuple(arrive),
        sensing_done=tuple(sen_done),
        finish=tuple(finish),
        blocks=blocks,
        makespan=float(max(finish)) if completed else math.inf,
        timeline_makespan=outcome.makespan,
        frames=frame_ranges,
        n_frames=n_frames,
        frame_files=tuple(tuple(f) for f in files),
        detections=tuple(tuple(d) for d in detections),
        targets=tuple((g.task, g.x, g.y) for g in targets),
        found=found,
        detect_seconds=tuple(detect_s),
        model_seconds=model_s,
        t=np.array(ts),
        p=np.stack(ps),
        v=np.stack(vs),
        min_separation=min_sep,
        n_relaxed=relaxed,
        faults=tuple(faults.items),
        wall_seconds=time.perf_counter() - wall0,
        render_seconds=render_s,
    )
