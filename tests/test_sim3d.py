"""The application case in pybullet (issue 13): rigid-body flight of the quick plan, cameras, frames,
detection, the CBF under real dynamics, reported faults, and the script's outputs."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from dualgraph.app.sim3d import Camera, ColourDetector, QuadParams, SimConfig, World, rotor_thrusts, run_plan
from dualgraph.app.sim3d.quadrotor import GRAVITY
from dualgraph.language import build_scenario, parse_text
from dualgraph.physics.control import ControlConfig
from dualgraph.physics.control.execution import frame_counts
from dualgraph.physics.decision import mean_split_decision
from dualgraph.physics.scenario import UAV
from dualgraph.physics.timeline.simulate import simulate

ROOT = Path(__file__).resolve().parents[1]
CFG = ControlConfig()
SIM = SimConfig()


# ---------------------------------------------------------------------------------------------- units
def test_hover_thrust_is_the_weight_shared_by_four_rotors():
    qp = QuadParams()
    f, tau_z = rotor_thrusts(np.zeros((2, 3)), np.stack([np.eye(3)] * 2), np.zeros((2, 3)), qp)
    assert f == pytest.approx(np.full((2, 4), qp.mass * GRAVITY / 4))
    assert tau_z == pytest.approx(np.zeros(2), abs=1e-12)
    # a commanded acceleration to +x tilts the thrust: more thrust on the rear rotors pitches the nose down
    f, _ = rotor_thrusts(np.array([[3.0, 0.0, 0.0]]), np.eye(3)[None], np.zeros((1, 3)), qp)
    rear, front = f[0, [1, 2]].sum(), f[0, [0, 3]].sum()
    assert rear > front and (f >= 0).all() and (f <= qp.f_max).all()


def test_bad_settings_name_the_field():
    with pytest.raises(ValueError, match="QuadParams.thrust_to_weight"):
        QuadParams(thrust_to_weight=0.9)
    with pytest.raises(ValueError, match="Camera.fov"):
        Camera(fov=200.0)
    with pytest.raises(ValueError, match=r"sim: unknown keys \['altitude'\]"):
        SimConfig.from_dict({"altitude": 10.0})
    with pytest.raises(ValueError, match="sim.camera: unknown keys"):
        SimConfig.from_dict({"camera": {"w": 10}})
    with pytest.raises(ValueError, match="SimConfig.cruise_altitude"):
        SimConfig(cruise_altitude=1.0)
    with pytest.raises(ValueError, match="ColourDetector.ratio"):
        ColourDetector(ratio=0.5)
    sc, dec, out = _quick_plan()
    with pytest.raises(ValueError, match="control.dt"):
        run_plan(sc, dec, out, control=ControlConfig(dt=0.013))


def test_colour_detector_finds_each_blob():
    img = np.full((40, 50, 3), (90, 120, 80), dtype=np.uint8)
    img[5:10, 5:9] = (200, 30, 20)  # 20 pixels
    img[20:30, 30:33] = (150, 40, 60)  # 30 pixels
    img[35, 45] = (255, 0, 0)  # one pixel: below min_area
    img[2:6, 40:44] = (240, 220, 140)  # the region's yellow: not a target
    blobs = sorted(ColourDetector(min_area=4).detect(img), key=lambda b: b.area)
    assert [b.area for b in blobs] == [20, 30]
    assert (blobs[0].row, blobs[0].col) == pytest.approx((7.0, 6.5))
    assert blobs[1].bbox == (20, 30, 30, 33)
    assert ColourDetector().detect(np.zeros((8, 8, 3), np.uint8)) == []


def test_rendered_target_maps_back_to_its_ground_position():
    cam = Camera()
    with World(np.array([[0.0, 0.0]]), [(3.0, -4.0, 4.0)], QuadParams(), cam) as w:
        for eye_xy in [(0.0, 0.0), (6.0, -1.0)]:
            p = np.array([*eye_xy, 12.0])
            blobs = ColourDetector().detect(w.render_down(p))
            assert len(blobs) == 1
            x, y = cam.ground_point(w.eye(p), blobs[0].row, blobs[0].col, 0.3)
            assert math.hypot(x - 3.0, y + 4.0) < 0.3
            side = 1.6 / (w.eye(p)[2] - 0.3) * cam.focal  # pixels across the 1.6 m box
            assert blobs[0].area == pytest.approx(side * side, rel=0.35)


# ---------------------------------------------------------------------------------------------- flights
def _quick_plan():
    """The quick scenario of configs/sim3d.yaml: 5 UAVs on a take-off line, 3 tasks (A, B in parallel, then
    C), Greedy: two UAVs fly."""
    from dualgraph.baselines import make_method

    graph = parse_text("survey A at (20, 30) radius 5; analyse B at (80, 40); C at (50, 70) after A and B")
    sc = build_scenario(graph, n_uavs=5, rng=np.random.default_rng(0), formation="line", spacing=10.0)
    dec = make_method("greedy").decide(sc)
    return sc, dec, simulate(sc, dec)


def _check_flight(sc, dec, out, ex):
    """The physics facts of a completed plan."""
    assert ex.faults == () and ex.reached and ex.completed and all(ex.found)
    assert ex.min_separation >= CFG.d_min
    z = ex.p[:, :, 2]
    assert (z[0] < 0.2).all() and (z.max(axis=0) >= SIM.cruise_altitude - SIM.alt_tol).all()  # took off
    assert (z[-1] < 0.2).all()  # and landed
    speed = np.linalg.norm(ex.v[:, :, :2], axis=-1).max(axis=0)
    # the QP bounds the commanded next velocity by v_max; the tilting body lags it (measured <= 6 % over)
    assert (speed <= sc.uav_array[:, 9] * 1.1).all()
    for m in range(sc.n_tasks):
        i = dec.assign[m]
        assert ex.start[m] <= ex.arrive[m] < ex.sensing_done[m] <= ex.finish[m]
        assert ex.sensing_done[m] - ex.arrive[m] == pytest.approx(sc.tasks[m].data / sc.uavs[i].sense_rate)
        assert all(ex.start[m] >= ex.finish[q] for q in sc.preds[m])
        k = int(np.argmin(np.abs(ex.t - ex.arrive[m])))
        assert np.linalg.norm(ex.p[k, i, :2] - out.waypoint[m]) <= CFG.arrive_tol + 1e-9  # over its region
        assert abs(ex.p[k, i, 2] - SIM.cruise_altitude) <= SIM.alt_tol
        hits = [d for d in ex.detections[m] if d.target == m]
        assert hits and all(
            math.hypot(d.x - sc.tasks[m].center[0], d.y - sc.tasks[m].center[1]) <= 1.0 for d in hits
        )
        assert sum(r.stop - r.start for r in ex.frames[m]) == ex.n_frames[m]
        assert set(ex.detect_seconds[m]) == {r.j for r in ex.frames[m]} == set(ex.model_seconds[m])
    assert ex.n_frames == frame_counts(sc, 0.5)
    # the timeline flies at v_max from the ground at t = 0; the bodies climb and accelerate first
    assert ex.makespan > out.makespan and ex.makespan == max(ex.finish)


def test_quick_plan_flies_senses_and_detects(tmp_path):
    sc, dec, out = _quick_plan()
    assert sorted(set(dec.assign)) == [2, 4]  # two sensing UAVs, A and B in parallel
    ex = run_plan(sc, dec, out, frames_dir=tmp_path)
    _check_flight(sc, dec, out, ex)
    pngs = sorted(tmp_path.glob("*.png"))
    assert len(pngs) == sum(ex.n_frames) == sum(len(f) for f in ex.frame_files)
    from PIL import Image

    img = np.asarray(Image.open(pngs[0]))
    assert img.shape == (SIM.camera.height, SIM.camera.width, 3) and ColourDetector().detect(img)


def test_head_on_swap_keeps_the_cbf_distance():
    """Two bodies sent through each other at the same altitude: the CBF filter (active in the position loop)
    keeps them apart under the rigid-body dynamics, and both still reach their regions."""
    graph = parse_text("A at (90, 50) radius 2; B at (10, 50) radius 2")
    sc = build_scenario(graph, uavs=(UAV(pos=(5.0, 50.0)), UAV(pos=(95.0, 50.0)), UAV(pos=(50.0, 0.0))))
    dec = mean_split_decision(sc, [0, 1])
    out = simulate(sc, dec)
    ex = run_plan(sc, dec, out)
    _check_flight(sc, dec, out, ex)
    p = ex.p[:, :2, :2]
    assert (p[-1, 0, 0] > 80) and (p[-1, 1, 0] < 20)  # they did pass each other


def test_faults_are_reported():
    sc, dec, out = _quick_plan()
    ex = run_plan(sc, dec, out, config=SimConfig(t_max=8.0, tilt_limit=5.0))
    kinds = {f["kind"] for f in ex.faults}
    assert {"timeout", "not_reached", "fall"} <= kinds  # a 5 degree tilt limit is exceeded while accelerating
    assert not ex.completed and not ex.reached and ex.makespan == math.inf
    d = ex.to_dict()
    assert d["faults"] == list(ex.faults) and d["completed"] is False


# ---------------------------------------------------------------------------------------------- script
def test_script_quick_writes_its_outputs(tmp_path):
    p = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "sim3d.py"), "quick=true", f"hydra.run.dir={tmp_path}"],
        capture_output=True, text=True, cwd=ROOT, timeout=180,
    )  # fmt: skip
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    d = json.loads((tmp_path / "execution.json").read_text())
    assert {"makespan", "timeline_makespan", "tasks", "faults"} <= set(d)
    assert d["faults"] == [] and d["all_targets_found"] and d["min_separation"] >= CFG.d_min
    assert d["makespan"] > d["timeline_makespan"] > 0
    assert [t["name"] for t in d["tasks"]] == ["A", "B", "C"]
    for t in d["tasks"]:
        assert {"name", "uav", "start", "sensing_done", "finish", "frames", "detections"} <= set(t)
        assert t["start"] < t["sensing_done"] <= t["finish"] <= d["makespan"]
        assert sum(r["stop"] - r["start"] for r in t["frames"]) == t["n_frames"]
        assert t["target"]["found"] and any(x["target"] is not None for x in t["detections"])
        for r in t["frames"]:
            assert all((tmp_path / "frames" / f).is_file() for f in r["files"])
    assert len(list((tmp_path / "frames").glob("*.png"))) == sum(t["n_frames"] for t in d["tasks"])
    assert (tmp_path / "trajectories_3d.png").stat().st_size > 0 and (
        tmp_path / "gantt.png"
    ).stat().st_size > 0


# ---------------------------------------------------------------------------------------------- experiment
def test_sweep_flies_each_method_and_summarises():
    from dualgraph.app.sim3d import experiment as exp
    from dualgraph.app.sim3d.plots import fig_experiment

    sweep = exp.Sweep(n_tasks=2, complexity=(0.5,), n_seeds=1, methods=("proposed", "greedy"),
                      checkpoint=str(ROOT / "checkpoints" / "default.pt"))  # fmt: skip
    rows = exp.run_sweep(sweep)
    assert [r["method"] for r in rows] == ["proposed", "greedy"] and set(rows[0]) == set(exp.RUN_FIELDS)
    for r in rows:
        assert r["completed"] and r["reached"] and r["all_targets_found"] and r["faults"] == ""
        assert r["gap"] == pytest.approx(r["sim_makespan"] - r["timeline_makespan"]) and r["gap"] > 0
        assert r["n_frames"] > 0 and r["min_separation"] >= CFG.d_min
    summary = exp.summarise(rows)
    assert [(s["method"], s["complexity"]) for s in summary] == [
        ("proposed", 0.5), ("greedy", 0.5), ("proposed", "all"), ("greedy", "all"),
    ]  # fmt: skip
    assert summary[1]["sim_mean"] == rows[1]["sim_makespan"] and math.isnan(summary[1]["sim_ci"])
    assert exp.markdown_table(summary).count("\n") == 3
    import matplotlib.pyplot as plt

    fig = fig_experiment(summary[:2])
    assert len(fig.axes) == 2 and fig.axes[0].lines
    plt.close(fig)
    with pytest.raises(ValueError, match="Sweep.complexity"):
        exp.Sweep(complexity=(1.5,))
