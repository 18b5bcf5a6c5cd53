"""The 3-D experiment (paper Fig. Sim2Real_Res): makespan against task-graph complexity in the pybullet
simulation for the proposed policy, HEFT and Greedy, and the gap between the simulated and the timeline's
makespan, per method (with the 2-D kinematic executor's makespan of the same plan beside it: the part of the
gap that acceleration limits alone explain).

Scenario ``s`` of the sweep is ``generate_scenario(default_rng(seed0 + s), N, M, C)`` at every complexity C:
the UAV and task draws come before the DAG's, so one seed gives the same UAVs and tasks at every C and only
the task graph changes (a paired design). The proposed policy is a checkpoint's greedy decision (K = 1).
"""

from __future__ import annotations

import csv
import time
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from dualgraph.app.sim3d.executor import run_plan
from dualgraph.app.sim3d.records import SimConfig
from dualgraph.evaluation.stats import mean_ci
from dualgraph.physics.control import ControlConfig, execute
from dualgraph.physics.generator import generate_scenario
from dualgraph.physics.timeline.simulate import simulate

RUN_FIELDS = (
    "complexity", "seed", "method", "n_edges", "timeline_makespan", "kinematic_makespan", "sim_makespan",
    "gap", "rel_gap",
    "completed", "reached", "all_targets_found", "faults", "min_separation", "n_relaxed", "n_frames",
    "detector_ms_per_frame", "decision_s", "wall_s",
)  # fmt: skip
SUMMARY_FIELDS = (
    "method", "complexity", "n", "sim_mean", "sim_ci", "timeline_mean", "timeline_ci", "kinematic_mean",
    "gap_mean", "gap_ci", "rel_gap_mean", "n_completed", "n_faulty",
)  # fmt: skip


@dataclass(frozen=True)
class Sweep:
    """The experiment's grid: ``n_uavs``, ``n_tasks``, the ``complexity`` values, ``n_seeds`` scenarios from
    ``seed0``, the ``methods`` (``proposed`` is the ``checkpoint``'s policy deciding with ``plan``: a
    plan held to the end, so ``rollout`` as in one-shot ``solve``; others dualgraph.baselines names) and
    the frame size (Mbit)."""

    n_uavs: int = 5
    n_tasks: int = 6
    complexity: tuple[float, ...] = (0.0, 0.25, 0.5, 0.75, 1.0)
    n_seeds: int = 3
    seed0: int = 1000
    methods: tuple[str, ...] = ("proposed", "heft", "greedy")
    checkpoint: str = "checkpoints/default.pt"
    frame_size: float = 0.5
    plan: str = "rollout"

    def __post_init__(self) -> None:
        if self.n_uavs < 1 or self.n_tasks < 1:
            raise ValueError(f"Sweep: n_uavs and n_tasks must be >= 1, got {self.n_uavs}, {self.n_tasks}")
        if self.n_seeds < 1:
            raise ValueError(f"Sweep.n_seeds: must be >= 1, got {self.n_seeds}")
        if not self.methods:
            raise ValueError("Sweep.methods: at least one method")
        bad = [c for c in self.complexity if not 0.0 <= c <= 1.0]
        if bad or not self.complexity:
            raise ValueError(f"Sweep.complexity: values in [0, 1], got {list(self.complexity)}")


def _methods(sweep: Sweep) -> dict[str, Any]:
    from dualgraph.baselines import make_method

    out: dict[str, Any] = {}
    for name in sweep.methods:
        if name == "proposed":
            from dualgraph.nn.method import PolicyMethod

            out[name] = PolicyMethod.from_checkpoint(sweep.checkpoint, mode="greedy", k=1, plan=sweep.plan)
        else:
            out[name] = make_method(name)
    return out


def run_sweep(
    sweep: Sweep, control: ControlConfig | None = None, sim: SimConfig | None = None, progress: bool = False
) -> list[dict[str, Any]]:
    """Fly every (complexity, seed, method) of ``sweep`` in pybullet; one row (:data:`RUN_FIELDS`) per run."""
    methods = _methods(sweep)
    rows = []
    for c in sweep.complexity:
        for s in range(sweep.n_seeds):
            sc = generate_scenario(np.random.default_rng(sweep.seed0 + s), sweep.n_uavs, sweep.n_tasks, c)
            for name, method in methods.items():
                t0 = time.perf_counter()
                dec = method.decide(sc)
                t_dec = time.perf_counter() - t0
                out = simulate(sc, dec)
                ex = run_plan(sc, dec, out, control, sim, sweep.frame_size)
                kin = execute(sc, dec, out, dt=(control or ControlConfig()).dt, config=control)
                gap = ex.makespan - out.makespan
                n_fr = sum(ex.n_frames)
                det = sum(sum(d.values()) for d in ex.detect_seconds)
                rows.append(
                    {
                        "complexity": c,
                        "seed": sweep.seed0 + s,
                        "method": name,
                        "n_edges": len(sc.deps),
                        "timeline_makespan": out.makespan,
                        "kinematic_makespan": kin.makespan,
                        "sim_makespan": ex.makespan,
                        "gap": gap,
                        "rel_gap": gap / out.makespan,
                        "completed": ex.completed,
                        "reached": ex.reached,
                        "all_targets_found": all(ex.found),
                        "faults": ";".join(sorted({f["kind"] for f in ex.faults})),
                        "min_separation": ex.min_separation,
                        "n_relaxed": ex.n_relaxed,
                        "n_frames": n_fr,
                        "detector_ms_per_frame": 1e3 * det / max(n_fr, 1),
                        "decision_s": t_dec,
                        "wall_s": ex.wall_seconds,
                    }
                )
                if progress:
                    r = rows[-1]
                    print(
                        f"C={c:.2f} seed={r['seed']} {name:>8}: timeline {out.makespan:6.2f} s, sim "
                        f"{ex.makespan:6.2f} s, faults [{r['faults']}], wall {ex.wall_seconds:.1f} s",
                        flush=True,
                    )
    return rows


def summarise(rows: Sequence[dict[str, Any]]) -> list[dict[str, Any]]:
    """Per (method, complexity): means and 95 % CI half-widths (NaN for one run) over the seeds
    (:data:`SUMMARY_FIELDS`), over the runs that completed; then one row per method with
    ``complexity = "all"``."""
    out = []
    methods = list(dict.fromkeys(r["method"] for r in rows))
    cells = [(m, c) for m in methods for c in dict.fromkeys(r["complexity"] for r in rows)]
    cells += [(m, "all") for m in methods]
    for meth, c in cells:
        sel = [r for r in rows if r["method"] == meth and (c == "all" or r["complexity"] == c)]
        ok = [r for r in sel if r["completed"]]
        if not ok:
            continue
        keys = ("sim_makespan", "timeline_makespan", "kinematic_makespan", "gap")
        stats = {k: mean_ci([float(r[k]) for r in ok]) for k in keys}
        out.append(
            {
                "method": meth,
                "complexity": c,
                "n": len(ok),
                "sim_mean": stats["sim_makespan"][0],
                "sim_ci": stats["sim_makespan"][1],
                "timeline_mean": stats["timeline_makespan"][0],
                "timeline_ci": stats["timeline_makespan"][1],
                "kinematic_mean": stats["kinematic_makespan"][0],
                "gap_mean": stats["gap"][0],
                "gap_ci": stats["gap"][1],
                "rel_gap_mean": float(np.mean([r["rel_gap"] for r in ok])),
                "n_completed": len(ok),
                "n_faulty": sum(bool(r["faults"]) for r in sel),
            }
        )
    return out


def markdown_table(summary: Sequence[dict[str, Any]]) -> str:
    """The per-method rows (``complexity == "all"``) of ``summary`` (dicts or ``summary.csv`` rows) as a
    Markdown table: simulated and timeline makespan, their gap, completed runs and runs with faults."""
    lines = [
        "| method | 3-D sim (s) | timeline (s) | 2-D kinematic (s) | gap (s) | gap / timeline | completed "
        "| faulty |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in summary:
        if str(r["complexity"]) == "all":
            keys = ("sim_mean", "timeline_mean", "kinematic_mean", "gap_mean", "gap_ci", "rel_gap_mean")
            f = {k: float(r[k]) for k in keys}
            lines.append(
                f"| {r['method']} | {f['sim_mean']:.2f} | {f['timeline_mean']:.2f} | "
                f"{f['kinematic_mean']:.2f} | {f['gap_mean']:.2f} ± {f['gap_ci']:.2f} | "
                f"{100 * f['rel_gap_mean']:.0f} % | {r['n_completed']} | {r['n_faulty']} |"
            )
    return "\n".join(lines)


def write_csv(path: str | Path, rows: Sequence[dict[str, Any]], fields: Sequence[str]) -> None:
    """Rows to CSV with the given column order (floats with 6 significant digits)."""
    with open(path, "w", newline="", encoding="utf-8") as fh:
        w = csv.DictWriter(fh, fieldnames=list(fields))
        w.writeheader()
        for r in rows:
            w.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in r.items()})


def read_csv(path: str | Path) -> list[dict[str, str]]:
    with open(path, newline="", encoding="utf-8") as fh:
        return list(csv.DictReader(fh))
