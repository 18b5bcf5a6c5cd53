"""Application case (paper Sec. IV-B): text -> task graph -> decision -> kinematic execution.

    python scripts/nl2exec.py                                   # the example text, offline parser
    python scripts/nl2exec.py "text='A at (10, 10); then B at (80, 70)'" method=heft
    python scripts/nl2exec.py llm.base_url=http://127.0.0.1:8000/v1 "text='Survey the bridge, then ...'"

(Hydra's override grammar needs the quotes inside the argument when the text holds "(", "," or ";".)

Prints the task graph, the assignment and split table and the makespans (timeline with the paper's constant
speed flights, timeline with trapezoid flights, kinematic execution); writes ``trajectories.png``,
``gantt.png`` and ``execution.json`` into the Hydra run directory.

The decision is a baseline's (``method=``, Greedy by default) or the trained policy's (``checkpoint=``); the
decision, report and figures are :mod:`dualgraph.experiments.application`.

The whole configuration is checked first (:func:`dualgraph.experiments.configs.check_application`): a bad
key, value, text or checkpoint exits with code 2 and one line naming it, before any execution (at most
20,000 image frames per plan). ``execution.json`` is written atomically.
"""

from __future__ import annotations

import json
import os

import hydra
import matplotlib
from hydra.core.hydra_config import HydraConfig
from hydra.utils import instantiate
from omegaconf import DictConfig, OmegaConf

matplotlib.use("Agg")

from dualgraph.experiments.application import plan, plot_gantt, plot_trajectories, report  # noqa: E402
from dualgraph.experiments.config_groups import refuse_foreign_groups, register_help_resolver  # noqa: E402
from dualgraph.experiments.configs import check_application, check_frames, exit_on_error, fail  # noqa: E402
from dualgraph.experiments.provenance import write_text  # noqa: E402
from dualgraph.language import text_to_graph  # noqa: E402
from dualgraph.physics.control.execution import execute  # noqa: E402
from dualgraph.physics.timeline.simulate import simulate  # noqa: E402

register_help_resolver(os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "configs"))


@hydra.main(version_base="1.3", config_path="../configs", config_name="nl2exec")
@exit_on_error
def main(cfg: DictConfig) -> None:
    refuse_foreign_groups("nl2exec")  # --help: configs/hydra/help/groups.yaml
    try:
        plain = OmegaConf.to_container(cfg, resolve=True)
    except Exception as e:  # an interpolation that does not resolve
        fail(f"config: {e}")
    check_application(plain)
    if cfg.checkpoint is not None:  # a bad file: one line naming it, before any work
        from dualgraph.nn.policy import DualGraphPolicy
        from dualgraph.physics.errors import ValidationError

        try:
            DualGraphPolicy.from_checkpoint(cfg.checkpoint)
        except ValidationError as e:
            fail(f"checkpoint: {e}")
    client = None if cfg.llm.base_url is None else instantiate(cfg.llm)
    graph = text_to_graph(cfg.text, client)
    sc, dec, source, out = plan(graph, cfg.scenario, cfg.seed, cfg.method, cfg.checkpoint, cfg.allocator)
    check_frames(sc, cfg.frame_size)
    trap = simulate(sc, dec, allocator=cfg.allocator, flight_model="trapezoid")
    ex = execute(sc, dec, out, dt=cfg.control.dt, config=instantiate(cfg.control), frame_size=cfg.frame_size)
    print(report(graph, sc, dec, out, trap, ex, source))
    run_dir = HydraConfig.get().runtime.output_dir
    plot_trajectories(os.path.join(run_dir, "trajectories.png"), graph, sc, dec, ex)
    plot_gantt(os.path.join(run_dir, "gantt.png"), [t.name for t in graph.tasks], out, ex)
    summary = {
        "task_graph": graph.to_dict(),
        "decision": dec.to_dict(),
        "decision_source": source,
        "timeline": out.to_dict(),
        "timeline_trapezoid_makespan": trap.makespan,
        "execution": ex.to_dict(),
    }
    write_text(os.path.join(run_dir, "execution.json"), json.dumps(summary, indent=1))
    print(f"wrote trajectories.png, gantt.png, execution.json to {run_dir}")


if __name__ == "__main__":
    main()
