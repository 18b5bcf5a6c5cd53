"""Figures of the 3-D application case: trajectories in 3-D, the Gantt chart (timeline vs simulation) and the
experiment's makespan and gap against task-graph complexity."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from dualgraph.app.sim3d.records import Sim3dExecution
    from dualgraph.physics.scenario import Scenario
    from dualgraph.physics.timeline import Outcome


def plot_trajectories_3d(path: str, sc: Scenario, ex: Sim3dExecution, names: Sequence[str]) -> None:
    """The UAVs' simulated 3-D paths over the task regions (discs) and their targets, saved to ``path``."""
    import matplotlib.pyplot as plt

    fig = plt.figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    colors = plt.cm.tab10(np.arange(sc.n_uavs) % 10)
    ang = np.linspace(0, 2 * np.pi, 60)
    for m, t in enumerate(sc.tasks):
        cx, cy = t.center
        ax.plot(cx + t.radius * np.cos(ang), cy + t.radius * np.sin(ang), 0 * ang, color="goldenrod", lw=1)
        ax.scatter([cx], [cy], [0], color="red", marker="s", s=25)
        ax.text(cx, cy, 0.5, names[m], fontsize=9, weight="bold")
    for i in range(sc.n_uavs):
        p = ex.p[:, i]
        ax.plot(p[:, 0], p[:, 1], p[:, 2], color=colors[i], lw=1.2, label=f"UAV {i}")
        ax.scatter(*p[0], color=colors[i], marker="^", s=30)
    ax.set(xlabel="x (m)", ylabel="y (m)", zlabel="z (m)")
    ax.set_title(f"3-D simulation (pybullet): makespan {ex.makespan:.1f} s")
    ax.legend(loc="upper left", fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)


def plot_gantt_3d(path: str, names: Sequence[str], out: Outcome, ex: Sim3dExecution) -> None:
    """Gantt charts of the timeline and of the 3-D simulation (flight, sensing, computing), saved to
    ``path``."""
    import matplotlib.pyplot as plt

    n = out.n_uavs
    fig, axes = plt.subplots(2, 1, figsize=(9, 1.0 + 0.9 * n), sharex=True)
    arrive_tl = [s + f for s, f in zip(out.start, out.fly_time, strict=True)]
    runs = (
        ("timeline (constant speed)", out.start, arrive_tl, out.sensing_done, out.blocks),
        ("3-D simulation", ex.start, ex.arrive, ex.sensing_done, ex.blocks),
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


def fig_experiment(summary: Sequence[dict[str, Any]]):
    """Makespan in the 3-D simulation (solid), on the timeline (dashed) and in the 2-D kinematic executor
    (dotted) against complexity per method, and the gap simulation - timeline. ``summary``: rows of
    ``summary.csv``. Returns the figure (drawn by :func:`dualgraph.experiments.plotting.sim3d_figure`, the
    one the figures of ``make figures`` use)."""
    from dualgraph.experiments.plotting import sim3d_figure

    return sim3d_figure(summary)
