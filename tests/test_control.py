from __future__ import annotations

import json
import math
import warnings

import numpy as np
import pytest

from dualgraph import generate_scenario, simulate
from dualgraph.physics.control import (
    ControlConfig,
    cbf_halfplanes,
    fly,
    nominal_control,
    project_control,
    project_control_cvxpy,
    safety_filter,
)
from dualgraph.physics.control.execution import assign_frames, execute
from dualgraph.physics.decision import Decision, mean_split_decision

CFG = ControlConfig()
DT = CFG.dt


def _separated(rng, n, lo=0.0, hi=100.0, gap=CFG.d_min + 1.0):
    while True:
        p = rng.uniform(lo, hi, (n, 2))
        d = np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(n) * 1e9
        if d.min() > gap:
            return p


def _check_flight(tr, targets, a_max, v_max, tol_pos=0.3):
    assert tr.min_separation >= CFG.d_min - 0.02
    assert (np.linalg.norm(tr.v, axis=-1) <= v_max * (1 + 1e-9)).all()
    assert (np.linalg.norm(tr.u, axis=-1) <= a_max * (1 + 1e-9)).all()
    assert np.linalg.norm(tr.p[-1] - targets, axis=-1).max() <= tol_pos


# ---------------------------------------------------------------------------------------------- the QP
def _random_instance(rng):
    v = rng.uniform(-10, 10, 2)
    v_max = max(np.linalg.norm(v), 1.0) * rng.uniform(1.0, 1.3)
    a_max = rng.uniform(2, 6)
    u0 = rng.normal(0, 8, 2)
    halfs = []
    for _ in range(rng.integers(0, 5)):
        ang = rng.uniform(0, 2 * np.pi)
        halfs.append((math.cos(ang), math.sin(ang), rng.uniform(-5, 3)))
    return u0, v, a_max, v_max, halfs


def test_fast_projection_agrees_with_cvxpy():
    rng = np.random.default_rng(0)
    n_checked = n_active = 0
    while n_checked < 60:
        u0, v, a_max, v_max, halfs = _random_instance(rng)
        u, slack = project_control(u0, v, a_max, v_max, DT, halfs)
        if slack > 0:
            continue
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # Clarabel at tight tolerances may warn "inaccurate"
            ref = project_control_cvxpy(u0, v, a_max, v_max, DT, halfs)
        u = np.array(u)
        assert np.linalg.norm(u) <= a_max * (1 + 1e-9)
        assert np.linalg.norm(v + DT * u) <= v_max * (1 + 1e-9)
        assert all(ax * u[0] + ay * u[1] >= b - 1e-9 for ax, ay, b in halfs)
        obj, obj_ref = np.sum((u - u0) ** 2), np.sum((ref - u0) ** 2)
        assert obj <= obj_ref + 1e-7 * (1 + obj_ref)  # the exact optimum is never worse than the reference
        assert np.linalg.norm(u - ref) <= 1e-4 * (1 + np.linalg.norm(ref))
        n_checked += 1
        n_active += np.linalg.norm(u - u0) > 1e-9
    assert n_active > 30  # most instances have active constraints


def test_projection_special_cases():
    v = np.array([3.0, 0.0])
    u, slack = project_control([1.0, 0.5], v, 4.0, 10.0, DT, [])
    assert u == (1.0, 0.5) and slack == 0.0  # feasible nominal is kept
    u, _ = project_control([30.0, 0.0], v, 4.0, 10.0, DT, [])
    assert u == pytest.approx((4.0, 0.0))  # acceleration disc
    u, _ = project_control([0.0, 30.0], np.array([10.0, 0.0]), 4.0, 10.0, DT, [])
    assert np.linalg.norm(np.array([10.0, 0.0]) + DT * np.array(u)) <= 10.0 * (1 + 1e-12)
    halfs = [(1.0, 0.0, 10.0)]  # asks for u_x >= 10 > a_max: relaxed by the least slack, discs kept
    u, slack = project_control([0.0, 0.0], v, 4.0, 10.0, DT, halfs)
    assert slack == pytest.approx(6.0, abs=1e-6) and u == pytest.approx((4.0, 0.0), abs=1e-6)


def test_cbf_halfplanes_reciprocal_split():
    p = np.array([[0.0, 0.0], [10.0, 0.0], [200.0, 0.0]])
    v = np.array([[2.0, 0.0], [-1.0, 0.0], [0.0, 0.0]])
    a_max = np.array([4.0, 4.0, 4.0])
    halfs = cbf_halfplanes(p, v, a_max, CFG)
    assert len(halfs[0]) == 1 and len(halfs[1]) == 1 and halfs[2] == []  # out of sensing range
    (nx0, ny0, b0), (nx1, ny1, b1) = halfs[0][0], halfs[1][0]
    dp, dv = p[0] - p[1], v[0] - v[1]
    psi = 2 * dv @ dv + CFG.k1 * 2 * dp @ dv + CFG.k0 * (dp @ dp - CFG.d_min**2)
    # the two halves add up to eq. eqCbfConstraint: psi + 2 dp . (u_0 - u_1) >= 0
    assert (nx0, ny0) == pytest.approx((-1.0, 0.0)) and (nx1, ny1) == pytest.approx((1.0, 0.0))
    assert b0 == pytest.approx(-0.5 * psi / (2 * 10.0)) and b1 == pytest.approx(b0)


# ---------------------------------------------------------------------------------------------- flights
@pytest.mark.parametrize("seed", range(8))
def test_safety_filter_random_starts(seed):
    rng = np.random.default_rng(seed)
    n = 5
    p0 = _separated(rng, n)
    targets = p0[rng.permutation(n)] if seed % 2 else _separated(rng, n)
    v_max, a_max = rng.uniform(7, 14, n), np.full(n, 4.0)
    tr = fly(p0, np.zeros((n, 2)), targets, a_max, v_max, 45.0)
    _check_flight(tr, targets, a_max, v_max)


@pytest.mark.parametrize(
    ("p0", "targets"),
    [
        ([[0.0, 50.0], [100.0, 50.0]], [[100.0, 50.0], [0.0, 50.0]]),  # exact head-on at top speed
        (
            50 + 45 * np.c_[np.cos(np.arange(5) * 2 * np.pi / 5), np.sin(np.arange(5) * 2 * np.pi / 5)],
            50 - 45 * np.c_[np.cos(np.arange(5) * 2 * np.pi / 5), np.sin(np.arange(5) * 2 * np.pi / 5)],
        ),  # five-way swap through the centre
    ],
)
def test_safety_filter_symmetric_encounters(p0, targets):
    p0, targets = np.asarray(p0), np.asarray(targets)
    n = len(p0)
    a_max, v_max = np.full(n, 4.0), np.full(n, 14.0)
    tr = fly(p0, np.zeros((n, 2)), targets, a_max, v_max, 45.0)
    _check_flight(tr, targets, a_max, v_max)


def test_nominal_control_and_filter_shapes():
    p, v = np.zeros((3, 2)), np.ones((3, 2))
    u0 = nominal_control(p, v, np.ones((3, 2)), 0.0, 2.0, 3.0)
    assert u0 == pytest.approx(np.full((3, 2), -1.0))
    p = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 10.0]])
    u, relaxed = safety_filter(p, np.zeros((3, 2)), u0, np.full(3, 4.0), np.full(3, 10.0), CFG)
    assert u.shape == (3, 2) and relaxed == 0 and u == pytest.approx(u0)


# ---------------------------------------------------------------------------------------------- frames
@pytest.mark.parametrize("seed", range(20))
def test_frames_cover_each_index_once(seed):
    rng = np.random.default_rng(seed)
    n_frames = int(rng.integers(1, 60))
    members = sorted(rng.choice(5, size=int(rng.integers(1, 6)), replace=False).tolist())
    x = rng.dirichlet(np.ones(len(members)))
    ranges = assign_frames(n_frames, list(zip(members, x.tolist(), strict=True)))
    covered = [k for r in ranges for k in range(r.start, r.stop)]
    assert covered == list(range(n_frames))  # contiguous, in UAV order, each index exactly once
    counts = {r.j: r.stop - r.start for r in ranges}
    for j, xj in zip(members, x, strict=True):
        assert abs(counts.get(j, 0) - n_frames * xj) < 1.0  # largest-remainder rounding
    assert [r.j for r in ranges] == sorted(counts)


def test_frames_examples():
    assert assign_frames(20, [(2, 1.0)]) == ((2, 0, 20),)
    assert assign_frames(10, [(0, 1 / 3), (1, 1 / 3), (3, 1 / 3)]) == ((0, 0, 4), (1, 4, 7), (3, 7, 10))
    assert assign_frames(3, [(0, 0.9), (1, 0.1)]) == ((0, 0, 3),)  # a UAV with no frame is left out


# ---------------------------------------------------------------------------------------------- executor
def _plan(seed):
    sc = generate_scenario(np.random.default_rng(seed), 5, 5, 0.5)
    p = sc.uav_array[:, :2]
    assert (np.linalg.norm(p[:, None] - p[None], axis=-1) + np.eye(5) * 1e9).min() > CFG.d_min
    assign = np.random.default_rng(seed + 100).integers(0, 5, sc.n_tasks)
    dec = mean_split_decision(sc, assign)
    return sc, dec, simulate(sc, dec)


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_executor_flies_the_plan(seed):
    sc, dec, out = _plan(seed)
    ex = execute(sc, dec, out)
    assert ex.completed and ex.timeline_makespan == out.makespan
    # The timeline flies at v_max from t = 0 with no acceleration: kinematics can only be slower, up to the
    # arrival tolerance and FCFS re-orderings (documented bound: >= 0.9 x the timeline's makespan).
    assert ex.makespan >= 0.9 * out.makespan
    assert ex.min_separation >= CFG.d_min - 0.02
    assert all(s <= u.v_max * (1 + 1e-9) for s, u in zip(ex.max_speed, sc.uavs, strict=True))
    assert all(a <= u.a_max * (1 + 1e-9) for a, u in zip(ex.max_accel, sc.uavs, strict=True))
    for m in range(sc.n_tasks):
        i = dec.assign[m]
        assert ex.start[m] <= ex.arrive[m] < ex.sensing_done[m] <= ex.finish[m]
        assert ex.sensing_done[m] - ex.arrive[m] == pytest.approx(sc.tasks[m].data / sc.uavs[i].sense_rate)
        assert all(ex.start[m] >= ex.finish[q] for q in sc.preds[m])  # precedence holds kinematically
        k = int(round((ex.arrive[m] - ex.trajectory.t[0]) / DT))
        assert np.linalg.norm(ex.trajectory.p[k, i] - out.waypoint[m]) <= CFG.arrive_tol + 1e-9
        assert sum(r.stop - r.start for r in ex.frames[m]) == ex.n_frames[m] == round(sc.tasks[m].data / 0.5)
        assert [b.j for b in ex.blocks[m]] == [b.j for b in out.blocks[m]]
    assert ex.makespan == max(ex.finish)
    d = ex.to_dict()
    assert d["makespan"] == ex.makespan and len(d["tasks"]) == sc.n_tasks
    assert json.loads(json.dumps(d)) == d  # JSON as it stands
    summary = {"timeline_makespan": ex.timeline_makespan, "completed": ex.completed,
               "min_separation": ex.min_separation, "max_speed": list(ex.max_speed),
               "max_accel": list(ex.max_accel), "n_relaxed": ex.n_relaxed}  # fmt: skip
    assert {k: d[k] for k in summary} == summary
    for m, task in enumerate(d["tasks"]):
        assert task == {
            "start": ex.start[m], "arrive": ex.arrive[m], "sensing_done": ex.sensing_done[m],
            "finish": ex.finish[m], "n_frames": ex.n_frames[m], "frames": [list(f) for f in ex.frames[m]],
            "blocks": [b._asdict() for b in ex.blocks[m]],
        }  # fmt: skip
        assert task["frames"] and task["blocks"] and set(task["blocks"][0]) >= {"j"}


def test_executor_local_split_and_lazy_import():
    sc, _, _ = _plan(3)
    dec = Decision(assign=(0,) * sc.n_tasks, topology=sc.candidate_pairs, split=(((0, 1.0),),) * sc.n_tasks)
    out = simulate(sc, dec)
    ex = execute(sc, dec, out, frame_size=1.0)
    assert ex.completed and ex.makespan >= 0.9 * out.makespan
    assert all(f == (((0, 0, round(t.data)),)) for f, t in zip(ex.frames, sc.tasks, strict=True))
    from dualgraph.physics.control import execute as lazy

    assert lazy is execute


def test_executor_occupied_waypoint_completes():
    from dualgraph.language import build_scenario, parse_text
    from dualgraph.physics.scenario import UAV

    graph = parse_text("A at (50, 50); B at (50, 50) data 30")  # two UAVs sent to nearly the same waypoint
    sc = build_scenario(graph, uavs=(UAV(pos=(50.0, 10.0)), UAV(pos=(52.5, 10.0)), UAV(pos=(90.0, 90.0))))
    dec = mean_split_decision(sc, [0, 1])
    out = simulate(sc, dec)
    assert math.dist(*out.waypoint) < CFG.d_min
    ex = execute(sc, dec, out)
    assert ex.completed and ex.makespan >= 0.9 * out.makespan and ex.min_separation >= CFG.d_min - 0.02


def test_physical_model_imports_without_torch_gymnasium_hydra():
    import subprocess
    import sys

    code = (
        "import importlib, pkgutil, sys, dualgraph.physics, dualgraph.language\n"
        "for pkg in (dualgraph.physics, dualgraph.language):\n"
        "    for m in pkgutil.walk_packages(pkg.__path__, pkg.__name__ + '.'):\n"
        "        importlib.import_module(m.name)\n"
        "bad = [m for m in ('torch', 'gymnasium', 'hydra') if m in sys.modules]; assert not bad, bad"
    )
    subprocess.run([sys.executable, "-c", code], check=True)


def _run_nl2exec(tmp_path, *overrides: str):
    import subprocess
    import sys
    from pathlib import Path

    script = Path(__file__).parents[1] / "scripts" / "nl2exec.py"
    cmd = [sys.executable, str(script), f"hydra.run.dir={tmp_path}", *overrides]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, res.stderr
    return res.stdout


def test_nl2exec_script_smoke(tmp_path):
    out = _run_nl2exec(tmp_path, "text='A at (10, 10); then B at (60, 70)'")
    assert "kinematic" in out and "makespan" in out
    assert {"trajectories.png", "gantt.png", "execution.json"} <= {p.name for p in tmp_path.iterdir()}


def test_nl2exec_with_trained_policy(tmp_path):
    from pathlib import Path

    ckpt = Path(__file__).parents[1] / "checkpoints" / "default.pt"
    out = _run_nl2exec(
        tmp_path, f"checkpoint={ckpt}", "text='A at (10, 10); then B at (60, 70); C at (20, 80) after A'"
    )
    assert "decision (policy" in out and "kinematic" in out


@pytest.mark.parametrize("seed", [0, 3])
def test_execution_keeps_each_blocks_compute_time(seed):
    """The compute stage on kinematic times: a block arrives its transmit time after the task's kinematic
    sensing end and keeps its compute time. With one task per UAV, computed locally (no queue is shared),
    each task finishes exactly its timeline compute time after its kinematic sensing end."""
    from dualgraph.physics.decision import local_decision

    sc = generate_scenario(np.random.default_rng(seed), 5, 4, 0.5)
    dec = local_decision(sc, [0, 1, 2, 3])
    out = simulate(sc, dec)
    ex = execute(sc, dec, out)
    assert ex.completed and ex.n_relaxed == ex.trajectory.n_relaxed == 0  # far apart: nothing relaxed
    for m in range(sc.n_tasks):
        compute = out.finish[m] - out.sensing_done[m]
        assert compute > 0 and ex.finish[m] - ex.sensing_done[m] == pytest.approx(compute, rel=1e-9, abs=1e-9)
        assert ex.sensing_done[m] > out.sensing_done[m] - 1.0  # kinematics: not earlier than the tolerance


@pytest.mark.parametrize(
    "n, row, want",
    [(8, [(0, 1.0), (2, 3.0)], [(0, 0, 2), (2, 2, 8)]),  # ratios need not sum to 1: 8 x 1/4, 8 x 3/4
     (3, [(0, 0.8), (1, 0.2)], [(0, 0, 2), (1, 2, 3)]),  # quotas 2.4 / 0.6: the larger remainder (UAV1)
     (4, [(0, 0.625), (1, 0.375)], [(0, 0, 3), (1, 3, 4)]),  # quotas 2.5 / 1.5: a tie, to the lower UAV
     (1, [(0, 0.5), (1, 0.5)], [(0, 0, 1)]),  # one frame
     (3, [(0, 0.0)], []), (3, [], []), (0, [(0, 1.0)], []), (-1, [(0, 1.0), (1, 1.0)], [])],
)  # fmt: skip
def test_frames_by_largest_remainder(n, row, want):
    """assign_frames: n frames split by the ratios (largest remainder, ties to the lower UAV index) into
    contiguous ranges in increasing j; zero ratios and no frames give nothing."""
    assert [(r.j, r.start, r.stop) for r in assign_frames(n, row)] == want


def test_execution_stops_at_t_max_and_records_increasing_times():
    sc, dec, out = _plan(0)
    short = execute(sc, dec, out, t_max=1.0)
    assert not short.completed and short.trajectory.t[-1] <= 1.0 + DT + 1e-9
    ex = execute(sc, dec, out)
    t = ex.trajectory.t
    assert t.dtype == float and np.all(np.diff(t) > 0) and ex.completed
