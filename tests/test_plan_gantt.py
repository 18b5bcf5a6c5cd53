"""The one Gantt chart of a plan (timeline vs an execution) and the one plan walk both executors share."""

from __future__ import annotations

import dataclasses
import math

import matplotlib
import numpy as np

from dualgraph import generate_scenario
from dualgraph.experiments.application import plot_gantt
from dualgraph.physics.control import Execution, PlanTimes, PlanWalk, execute
from dualgraph.physics.decision import mean_split_decision
from dualgraph.physics.timeline.simulate import simulate

matplotlib.use("Agg")


def _plan(seed: int = 0):
    sc = generate_scenario(np.random.default_rng(seed), 4, 5, 0.5)
    dec = mean_split_decision(sc, np.random.default_rng(seed + 1).integers(0, 4, sc.n_tasks))
    return sc, dec, simulate(sc, dec)


def test_gantt_draws_an_execution_and_leaves_out_unreached_tasks(tmp_path):
    from PIL import Image

    sc, dec, out = _plan()
    ex = execute(sc, dec, out)
    assert isinstance(ex, PlanTimes)
    plot_gantt(str(tmp_path / "kin.png"), [f"T{m}" for m in range(sc.n_tasks)], out, ex)
    nan = (math.nan,) * sc.n_tasks
    unreached = dataclasses.replace(ex, arrive=nan, sensing_done=nan, blocks=((),) * sc.n_tasks)
    plot_gantt(str(tmp_path / "none.png"), ["x"] * sc.n_tasks, out, unreached, label="3-D simulation")
    full, empty = (np.asarray(Image.open(tmp_path / f)) for f in ("kin.png", "none.png"))
    assert full.shape == empty.shape
    # the lower panel of the unreached run holds no bars: fewer non-white pixels than the flown one
    assert (empty[empty.shape[0] // 2 :] < 250).sum() < (full[full.shape[0] // 2 :] < 250).sum()


def test_the_walk_orders_each_uavs_tasks_by_the_outcomes_start_times():
    sc, dec, out = _plan(3)
    walk = PlanWalk(sc, dec, out, frame_size=0.5)
    for i, tasks in enumerate(walk.plan):
        assert sorted(tasks) == [m for m in range(sc.n_tasks) if dec.assign[m] == i]
        assert [out.start[m] for m in tasks] == sorted(out.start[m] for m in tasks)
    assert walk.current == [None] * sc.n_uavs and not walk.all_sensed
    assert walk.end_sensing(0.0) == []  # nothing sensed yet; no block computed
    times = walk.times()
    assert all(math.isnan(f) for f in times.finish) and times.makespan == math.inf
    assert [f.name for f in dataclasses.fields(PlanTimes)] == [
        f.name for f in dataclasses.fields(Execution)[: len(dataclasses.fields(PlanTimes))]
    ]
