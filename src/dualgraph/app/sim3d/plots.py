"""Figures of the 3-D application case: trajectories in 3-D and the experiment's makespan and gap against
task-graph complexity (its Gantt chart, timeline vs simulation, is
:func:`dualgraph.experiments.application.plot_gantt`'s)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

if TYPE_CHECKING:
    from dualgraph.app.sim3d.records import Sim3dExecution
    from dualgraph.physics.scenario import Scenario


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


def fig_experiment(summary: Sequence[dict[str, Any]]):
    """Makespan in the 3-D simulation (solid), on the timeline (dashed) and in the 2-D kinematic executor
    (dotted) against complexity per method, and the gap simulation - timeline. ``summary``: rows of
    ``summary.csv``. Returns the figure (drawn by :func:`dualgraph.experiments.plotting.sim3d_figure`, the
    one the figures of ``make figures`` use)."""
    from dualgraph.experiments.plotting import sim3d_figure

    return sim3d_figure(summary)
