"""Application case in a rigid-body engine (pybullet): text -> task graph -> decision -> 3-D flight.

    python scripts/sim3d.py                                 # the example text, Greedy, frames saved
    python scripts/sim3d.py quick=true                      # the 5-UAV, 3-task CI scenario
    python scripts/sim3d.py checkpoint=checkpoints/default.pt "text='A at (10, 10); then B at (80, 70)'"
    python scripts/sim3d.py graph=graph.json                # a task-graph file instead of text
    python scripts/sim3d.py mode=experiment                 # makespan vs complexity, all methods
    python scripts/sim3d.py mode=plot                       # redraw its figure from results/sim3d

mode=run writes ``execution.json``, ``frames/`` (PNG), ``trajectories_3d.png`` and ``gantt.png`` into the
Hydra run directory; mode=experiment writes ``runs.csv``, ``summary.csv`` and ``metadata.json`` into
``results_dir`` and the figure to ``figure``; existing results or a figure are replaced only with
``overwrite=true``. The backend is :mod:`dualgraph.app.sim3d`.

The whole configuration is checked first (:func:`dualgraph.app.sim3d.config.check_sim3d`): a bad key,
value, graph file, text or checkpoint exits with code 2 and one line naming it, before any simulation;
``sim.hz`` <= 2000, ``sim.t_max`` <= 3600 s and at most 20,000 frames per plan. ``execution.json`` is
strict JSON: a non-finite result is an error naming the quantity.
"""

from __future__ import annotations

import json
import os
import platform
import sys
import time
from pathlib import Path

import hydra
import matplotlib
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate, to_absolute_path
from omegaconf import DictConfig, OmegaConf

matplotlib.use("Agg")

from dualgraph.app.output import find_nonfinite  # noqa: E402
from dualgraph.app.sim3d import ColourDetector, SimConfig, run_plan  # noqa: E402
from dualgraph.app.sim3d import experiment as exp  # noqa: E402
from dualgraph.app.sim3d.config import check_sim3d  # noqa: E402
from dualgraph.app.sim3d.plots import fig_experiment, plot_trajectories_3d  # noqa: E402
from dualgraph.experiments.application import plan, plot_gantt  # noqa: E402
from dualgraph.experiments.config_groups import refuse_foreign_groups, register_help_resolver  # noqa: E402
from dualgraph.experiments.configs import check_frames, exit_on_error, fail  # noqa: E402
from dualgraph.experiments.provenance import write_json, write_text  # noqa: E402
from dualgraph.language import TaskGraph, text_to_graph  # noqa: E402
from dualgraph.physics.errors import ValidationError, read_json  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]


def _plain(node) -> dict:
    return OmegaConf.to_container(node, resolve=True)  # type: ignore[return-value]


def load_graph(cfg: DictConfig) -> TaskGraph:
    """The task graph: ``graph`` (a JSON file, the schema of `python -m dualgraph nl2graph`) or the text."""
    if cfg.graph is not None:
        path = to_absolute_path(cfg.graph)
        try:
            return TaskGraph.from_dict(read_json(path))
        except ValidationError as e:
            where = e.field if e.field.startswith(path) else f"{path}: {e.field}"
            raise ValidationError(f"graph: {where}", e.reason) from None
    client = None if cfg.llm.base_url is None else instantiate(cfg.llm)
    return text_to_graph(cfg.quick_text if cfg.quick else cfg.text, client)


def check_checkpoint(path: str | None, key: str = "checkpoint") -> None:
    """A policy checkpoint that does not load is an error naming ``key``, before any simulation."""
    if path is not None:
        from dualgraph.nn.policy import DualGraphPolicy

        try:
            DualGraphPolicy.from_checkpoint(to_absolute_path(path))
        except ValidationError as e:
            raise ValidationError(key, str(e)) from None


def run(cfg: DictConfig, sim: SimConfig, detector: ColourDetector) -> None:
    check_checkpoint(cfg.checkpoint)
    graph = load_graph(cfg)
    sc, dec, source, out = plan(graph, cfg.scenario, cfg.seed, cfg.method, cfg.checkpoint, cfg.allocator)
    check_frames(sc, cfg.frame_size)
    run_dir = Path(HydraConfig.get().runtime.output_dir)
    ex = run_plan(
        sc,
        dec,
        out,
        control=instantiate(cfg.control),
        config=sim,
        frame_size=cfg.frame_size,
        detector=detector,
        frames_dir=run_dir / "frames" if cfg.save_frames else None,
    )
    names = [t.name for t in graph.tasks]
    summary = ex.to_dict(names, [int(i) for i in out.sensing_uav])
    summary.update(task_graph=graph.to_dict(), decision=dec.to_dict(), decision_source=source)
    summary = json.loads(json.dumps(summary, default=float))  # numpy scalars as floats
    hit = find_nonfinite(summary)
    if hit is not None:
        fail(
            f"execution.json: {hit[0]}: the result is not finite ({hit[1]}; faults "
            f"{[f['kind'] for f in ex.faults]}); nothing was written"
        )
    write_text(run_dir / "execution.json", json.dumps(summary, indent=1, allow_nan=False))
    plot_trajectories_3d(str(run_dir / "trajectories_3d.png"), sc, ex, names)
    plot_gantt(str(run_dir / "gantt.png"), names, out, ex, label="3-D simulation")
    print(f"decision ({source}): assign {list(dec.assign)}")
    print(
        f"{'task':>6} {'UAV':>4} {'start':>7} {'arrive':>7} {'sensed':>7} {'finish':>7} {'frames':>6} found"
    )
    for m, t in enumerate(summary["tasks"]):
        print(
            f"{t['name']:>6} {t['uav']:>4} {t['start']:7.2f} {t['arrive']:7.2f} {t['sensing_done']:7.2f} "
            f"{t['finish']:7.2f} {t['n_frames']:6d} {ex.found[m]}"
        )
    det_ms = 1e3 * summary["detector_seconds_per_frame"]
    model_ms = 1e3 * summary["model_seconds_per_frame"]
    print(
        f"makespan: timeline {out.makespan:.2f} s, 3-D simulation {ex.makespan:.2f} s; min separation "
        f"{ex.min_separation:.2f} m; relaxed CBF steps {ex.n_relaxed}; "
        f"faults {[f['kind'] for f in ex.faults]}"
    )
    print(
        f"frames {sum(ex.n_frames)}, detections {summary['n_detections']}, all targets found "
        f"{all(ex.found)}; detector {det_ms:.2f} ms/frame (measured) vs model compute kappa c L / f "
        f"{model_ms:.0f} ms/frame; wall {ex.wall_seconds:.1f} s "
        f"(render {ex.render_seconds:.2f} s)"
    )
    frames = "frames/, " if cfg.save_frames else ""
    print(f"wrote execution.json, {frames}trajectories_3d.png, gantt.png to {run_dir}")


def plot(cfg: DictConfig, summary: list | None = None) -> Path:
    """Draw the experiment's figure from ``summary`` (default: ``results_dir``/summary.csv) to ``figure``."""
    if summary is None:
        summary = exp.read_csv(Path(to_absolute_path(cfg.results_dir)) / "summary.csv")
    fig = fig_experiment([r for r in summary if str(r["complexity"]) != "all"])
    fig_path = Path(to_absolute_path(cfg.figure))
    fig_path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(fig_path, dpi=120)
    return fig_path


def refuse_overwrite(cfg: DictConfig, paths: list[Path]) -> None:
    """Existing output files are replaced only with ``overwrite=true`` (results and figures are committed)."""
    if not cfg.get("overwrite", False):
        for p in paths:
            if p.exists():
                fail(f"overwrite: {p} exists; pass overwrite=true to replace it")


def experiment(cfg: DictConfig) -> None:
    bench = OmegaConf.load(ROOT / "configs" / "experiment" / "sim3d.yaml").bench.sim3d
    grid = _plain(OmegaConf.merge(bench, cfg.sweep))
    if cfg.quick:
        grid.update(complexity=grid["complexity"][:: max(1, len(grid["complexity"]) - 1)], n_seeds=1)
    grid["checkpoint"] = to_absolute_path(grid["checkpoint"])
    try:
        sweep = exp.Sweep(**{k: tuple(v) if isinstance(v, list) else v for k, v in grid.items()})
    except (TypeError, ValueError) as e:
        raise ValidationError("sweep", str(e).removeprefix("Sweep.")) from None
    if "proposed" in sweep.methods:
        check_checkpoint(grid["checkpoint"], "sweep.checkpoint")
    out = Path(to_absolute_path(cfg.results_dir))
    refuse_overwrite(cfg, [out / n for n in ("runs.csv", "summary.csv", "metadata.json")])
    refuse_overwrite(cfg, [Path(to_absolute_path(cfg.figure))])
    t0 = time.perf_counter()
    rows = exp.run_sweep(sweep, instantiate(cfg.control), SimConfig.from_dict(_plain(cfg.sim)), progress=True)
    wall = time.perf_counter() - t0
    summary = exp.summarise(rows)
    out.mkdir(parents=True, exist_ok=True)
    exp.write_csv(out / "runs.csv", rows, exp.RUN_FIELDS)
    exp.write_csv(out / "summary.csv", summary, exp.SUMMARY_FIELDS)
    meta = {
        "sweep": {**grid, "checkpoint": str(cfg.sweep.get("checkpoint", bench.checkpoint))},
        "wall_seconds": wall,
        "runs": len(rows),
        "python": platform.python_version(),
        "overrides": [a for a in sys.argv[1:] if not a.startswith(("hydra.", "results_dir=", "figure="))],
    }
    write_json(out / "metadata.json", meta)
    fig_path = plot(cfg, summary)
    for r in summary:
        if r["complexity"] == "all":
            print(
                f"{r['method']:>8}: sim {r['sim_mean']:.2f} s, timeline {r['timeline_mean']:.2f} s, gap "
                f"{r['gap_mean']:.2f} +- {r['gap_ci']:.2f} s ({100 * r['rel_gap_mean']:.0f} %), "
                f"{r['n_completed']} completed, {r['n_faulty']} with faults"
            )
    print(
        f"{len(rows)} runs in {wall:.0f} s; wrote {out}/runs.csv, summary.csv, metadata.json and {fig_path}"
    )


register_help_resolver(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "configs"))


@hydra.main(version_base="1.3", config_path="../configs", config_name="sim3d")
@exit_on_error
def main(cfg: DictConfig) -> None:
    refuse_foreign_groups("sim3d")  # --help: configs/hydra/help/groups.yaml
    try:
        plain = OmegaConf.to_container(cfg, resolve=True)
    except Exception as e:  # an interpolation that does not resolve
        fail(f"config: {e}")
    sim, detector = check_sim3d(plain)
    if cfg.mode == "run":
        run(cfg, sim, detector)
    elif cfg.mode == "experiment":
        experiment(cfg)
    else:
        refuse_overwrite(cfg, [Path(to_absolute_path(cfg.figure))])
        print(f"wrote {plot(cfg)}")


if __name__ == "__main__":
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    main()
