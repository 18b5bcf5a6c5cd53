"""The application case (paper Sec. IV-B): the decision for a scenario built from text, the printed report and
the two figures (trajectories, Gantt chart of timeline vs kinematic execution) of ``scripts/nl2exec.py``;
:func:`plot_gantt` also draws the 3-D case's."""

from __future__ import annotations

import json
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    from dualgraph.language import TaskGraph
    from dualgraph.physics.control.execution import Execution, PlanTimes
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.scenario import Scenario
    from dualgraph.physics.timeline import Outcome


def decide(
    scenario: Scenario, method: str, checkpoint: str | None, plan: str = "rollout"
) -> tuple[Decision, str]:
    """The decision and a label saying where it came from: the trained policy when ``checkpoint`` is given
    (greedy decision, K = 1, with ``plan``: the plan is flown as decided at t = 0, so ``rollout`` as in
    one-shot ``solve``), else the baseline ``method`` (Greedy by default)."""
    if checkpoint is not None:
        from dualgraph.nn.method import PolicyMethod  # torch only when a policy is asked for

        policy = PolicyMethod.from_checkpoint(checkpoint, mode="greedy", k=1, plan=plan)
        return policy.decide(scenario), f"policy {checkpoint}"
    from dualgraph.baselines import make_method

    return make_method(method).decide(scenario), f"dualgraph.baselines:{method}"


def plan(graph: TaskGraph, scene, seed: int, method: str, checkpoint: str | None, allocator: str):
    """The application case's plan: ``graph``'s scenario (``scene``: a config with ``n_uavs``,
    ``formation``, ``spacing``; UAV positions from ``seed``), its decision (:func:`decide`) and the
    timeline's outcome. Returns ``(scenario, decision, source, outcome)``."""
    from dualgraph.language import build_scenario
    from dualgraph.physics.timeline.simulate import simulate

    sc = build_scenario(
        graph,
        n_uavs=scene.n_uavs,
        rng=np.random.default_rng(seed),
        formation=scene.formation,
        spacing=scene.spacing,
    )
    dec, source = decide(sc, method, checkpoint)
    return sc, dec, source, simulate(sc, dec, allocator=allocator)


def report(
    graph: TaskGraph, sc: Scenario, dec: Decision, out: Outcome, trap: Outcome, ex: Execution, source: str
) -> str:
    """The text printed by the script."""
    d = graph.to_dict()
    lines = ["task graph:", *(f"  {json.dumps(t)}" for t in d["tasks"]), f"  deps: {json.dumps(d['deps'])}"]
    lines.append(f"decision ({source}):")
    n = out.n_uavs
    lines.append(
        f"{'task':>8} {'UAV':>4} " + " ".join(f"x_{j:<4}" for j in range(n)) + "  frames (UAV: range)"
    )
    x = dec.split_matrix(n)
    for m, t in enumerate(graph.tasks):
        frames = ", ".join(f"{r.j}: {r.start}-{r.stop - 1}" for r in ex.frames[m])
        row = " ".join(f"{v:6.3f}" for v in x[m])
        lines.append(f"{t.name:>8} {dec.assign[m]:>4} {row}  {frames}")
    lines.append(f"topology: {list(dec.topology)}")
    on_time = sum(f <= t.deadline for f, t in zip(ex.finish, graph.tasks, strict=True))
    lines.append(
        f"makespan: timeline {out.makespan:.2f} s (constant speed), {trap.makespan:.2f} s (trapezoid), "
        f"kinematic {ex.makespan:.2f} s; on time {out.n_success}/{len(out.finish)} (timeline), "
        f"{on_time}/{len(ex.finish)} (kinematic)"
    )
    lines.append(
        f"flight: min separation {ex.min_separation:.2f} m, max speed/v_max "
        f"{max(s / u.v_max for s, u in zip(ex.max_speed, sc.uavs, strict=True)):.3f}, "
        f"relaxed CBF steps {ex.n_relaxed}, {len(ex.trajectory.t)} steps"
    )
    return "\n".join(lines)


def plot_trajectories(path: str, graph: TaskGraph, sc: Scenario, dec: Decision, ex: Execution) -> None:
    """The UAVs' kinematic trajectories over the task circles and dependency arrows, saved to ``path``.

    The legend names every mark: one line per UAV (its trajectory), the start triangles, the task circles
    (filled in the colour of the UAV that senses the task) and the dashed dependency arrows (A → B: B's
    sensing waits for A)."""
    import matplotlib.pyplot as plt
    from matplotlib.lines import Line2D
    from matplotlib.patches import Patch

    fig, ax = plt.subplots(figsize=(6.5, 6.5))
    colors = plt.cm.tab10(np.arange(sc.n_uavs) % 10)
    for m, t in enumerate(graph.tasks):
        ax.add_patch(plt.Circle(t.center, t.radius, color=colors[dec.assign[m]], alpha=0.2))
        ax.annotate(t.name, t.center, ha="center", va="center", fontsize=10, weight="bold")
    for a, b in graph.index_deps():
        ax.annotate(
            "",
            xy=graph.tasks[b].center,
            xytext=graph.tasks[a].center,
            arrowprops={"arrowstyle": "->", "color": "grey", "ls": "--", "lw": 0.8},
        )
    p = ex.trajectory.p
    for i in range(sc.n_uavs):
        ax.plot(p[:, i, 0], p[:, i, 1], color=colors[i], lw=1.2, label=f"UAV {i}")
        ax.plot(*p[0, i], marker="^", color=colors[i], ms=8)
    ax.set(xlabel="x (m)", ylabel="y (m)", aspect="equal", title="kinematic execution (PD + CBF)")
    handles, _ = ax.get_legend_handles_labels()
    handles += [
        Line2D([], [], color="0.3", marker="^", ls="", ms=8, label="start position"),
        Patch(facecolor="0.5", alpha=0.3, label="task area (colour: sensing UAV)"),
        Line2D([], [], color="grey", ls="--", lw=0.8, marker=">", ms=5, label="dependency A → B (B after A)"),
    ]
    ax.legend(handles=handles, loc="upper right", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_gantt(
    path: str, names: Sequence[str], out: Outcome, ex: PlanTimes, label: str = "kinematic"
) -> None:
    """Gantt charts of a plan on the timeline and as executed (``ex``: the kinematic executor's
    :class:`~dualgraph.physics.control.Execution` or the 3-D case's ``Sim3dExecution``, named ``label``):
    flight, sensing and computing per UAV, saved to ``path``. A task never reached is left out."""
    import matplotlib.pyplot as plt

    n = out.n_uavs
    fig, axes = plt.subplots(2, 1, figsize=(9, 1.0 + 0.9 * n), sharex=True)
    arrive_tl = [s + f for s, f in zip(out.start, out.fly_time, strict=True)]
    runs = (
        ("timeline (constant speed)", out.start, arrive_tl, out.sensing_done, out.blocks),
        (label, ex.start, ex.arrive, ex.sensing_done, ex.blocks),
    )
    for ax, (title, start, arrive, done, blocks) in zip(axes, runs, strict=True):
        for m, name in enumerate(names):
            i = out.sensing_uav[m]
            if np.isnan(arrive[m]):
                continue
            ax.barh(
                2 * i + 1, arrive[m] - start[m], left=start[m], color="lightsteelblue", edgecolor="k", lw=0.3
            )
            ax.barh(2 * i + 1, done[m] - arrive[m], left=arrive[m], color="steelblue", edgecolor="k", lw=0.3)
            ax.text(arrive[m], 2 * i + 1, name, va="center", ha="left", fontsize=7, color="w")
            for b in blocks[m]:
                ax.barh(2 * b.j, b.finish - b.start, left=b.start, color="darkorange", edgecolor="k", lw=0.3)
                ax.text(b.start, 2 * b.j, name, va="center", ha="left", fontsize=7)
        ax.set_yticks(range(2 * n), [f"UAV {k // 2} {'sense' if k % 2 else 'compute'}" for k in range(2 * n)])
        finish = [b.finish for bl in blocks for b in bl]
        ax.set_title(f"{title}: makespan {max(finish, default=float('nan')):.1f} s")
        ax.invert_yaxis()
    axes[-1].set_xlabel("time (s)  [light: flight, blue: sensing, orange: computing]")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
