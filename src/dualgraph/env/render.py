"""Rendering of the env: ``ansi`` (the timeline as a text table) and ``rgb_array`` (map and Gantt chart,
matplotlib imported on first use)."""

from __future__ import annotations

from typing import TYPE_CHECKING

import numpy as np

from dualgraph.physics.scenario import UavCol

if TYPE_CHECKING:
    from dualgraph.physics.decision import Decision
    from dualgraph.physics.timeline import Timeline


# ---------------------------------------------------------------------------------------------- rendering
def render_ansi(tl: Timeline, decision: Decision | None, step: int) -> str:
    """The timeline as a text table: per task its state, sensing UAV, S, C_sen, F, deadline and blocks."""
    sc = tl.scenario
    topo = "-" if decision is None else " ".join(f"{i}-{j}" for i, j in decision.topology) or "(none)"
    lines = [f"t = {tl.now:.3f} s   decisions: {step}   epoch: {tl.epoch}   topology: {topo}"]
    lines.append(
        f"{'task':>4} {'state':<8} {'uav':>3} {'S':>8} {'C_sen':>8} {'F':>8} {'tau':>7} ok  "
        "blocks j:D@start-finish"
    )

    def fmt(v: float | None) -> str:
        return f"{v:8.3f}" if v is not None else f"{'-':>8}"

    for m, t in enumerate(sc.tasks):
        s, f = tl.start[m], tl.finish[m]
        state = "pending" if s is None else ("done" if f is not None and f <= tl.now else "active")
        uav = str(tl.assign[m]) if s is not None else "-"
        ok = "-" if f is None else ("y" if f <= t.deadline else "n")
        blocks = " ".join(f"{b.j}:{b.data:.2f}@{b.start:.2f}-{b.finish:.2f}" for b in sorted(tl.blocks[m]))
        lines.append(
            f"{m:>4} {state:<8} {uav:>3} {fmt(s)} {fmt(tl.sensing_done[m])} {fmt(f)} {t.deadline:7.2f} "
            f"{ok:<3} {blocks}"
        )
    return "\n".join(lines) + "\n"


def render_rgb(tl: Timeline, decision: Decision | None) -> np.ndarray:
    """An ``H x W x 3`` uint8 image: map (UAVs, tasks, candidate / retained links, assignment) and a Gantt
    chart (sensing bars and compute blocks per UAV, the current time as a line); matplotlib Agg backend."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    sc = tl.scenario
    fig = Figure(figsize=(10, 4.5), dpi=80)
    canvas = FigureCanvasAgg(fig)
    ax_map, ax_g = fig.subplots(1, 2, gridspec_kw={"width_ratios": [1, 1.4]})
    colors = [f"C{m % 10}" for m in range(sc.n_tasks)]
    ua = sc.uav_array
    X, Y = UavCol.X, UavCol.Y
    for i, j in sc.candidate_pairs:
        ax_map.plot(ua[[i, j], X], ua[[i, j], Y], color="0.85", lw=0.8, zorder=1)
    for i, j in decision.topology if decision is not None else ():
        ax_map.plot(ua[[i, j], X], ua[[i, j], Y], color="0.3", lw=2.0, zorder=2)
    for m, t in enumerate(sc.tasks):
        ax_map.add_patch(Circle(t.center, max(t.radius, 1.0), color=colors[m], alpha=0.4, zorder=3))
        ax_map.annotate(f"T{m}", t.center, ha="center", va="center", fontsize=8, zorder=5)
        if decision is not None:
            i = tl.assign[m] if tl.start[m] is not None else decision.assign[m]
            ax_map.plot(
                [ua[i, X], t.center[0]], [ua[i, Y], t.center[1]], "--", color=colors[m], lw=1, zorder=2
            )
    ax_map.scatter(ua[:, X], ua[:, Y], marker="^", s=60, color="k", zorder=4)
    pos = np.asarray(tl.pos)
    ax_map.scatter(pos[:, 0], pos[:, 1], marker="^", s=30, facecolors="none", edgecolors="r", zorder=4)
    for i in range(sc.n_uavs):
        ax_map.annotate(f"U{i}", ua[i, [X, Y]], xytext=(4, 4), textcoords="offset points", fontsize=8)
    ax_map.set_aspect("equal")
    ax_map.set_title("map (black: start, red: current)", fontsize=9)
    for m in range(sc.n_tasks):
        start, sensed = tl.start[m], tl.sensing_done[m]
        if start is not None and sensed is not None:
            ax_g.barh(tl.assign[m] - 0.2, sensed - start, left=start, height=0.35, color=colors[m])
        for b in tl.blocks[m]:
            ax_g.barh(b.j + 0.2, b.finish - b.start, left=b.start, height=0.35, color=colors[m], hatch="//")
    ax_g.axvline(tl.now, color="r", lw=1)
    ax_g.set_yticks(range(sc.n_uavs), [f"U{i}" for i in range(sc.n_uavs)])
    ax_g.set_ylim(sc.n_uavs - 0.5, -0.5)
    ax_g.set_xlabel("time (s)")
    ax_g.set_title("Gantt (upper: sensing, lower hatched: computing)", fontsize=9)
    fig.tight_layout()
    canvas.draw()
    return np.asarray(canvas.buffer_rgba())[..., :3].copy()
