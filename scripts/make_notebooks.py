"""Write ``notebooks/<group>.ipynb``, one notebook per figure group (nbformat).

    python scripts/make_notebooks.py            # rewrite every notebook (outputs empty)
    python scripts/make_notebooks.py --execute  # rewrite, run each (nbclient) and save it with its outputs
    python scripts/make_notebooks.py --check    # exit 1 when a notebook's cells differ from what this writes

``make notebooks`` is ``--execute`` (about a minute); ``jupyter execute`` alone saves nothing. The notebooks
only read ``results/`` (or ``$DUALGRAPH_RESULTS``) and draw with :mod:`dualgraph.experiments.plotting`; they
never train or evaluate. ``--check`` compares cell types and sources only, so executed notebooks pass.
``tests/test_experiments.py`` executes each against a tiny results set.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import nbformat
from nbformat.v4 import new_code_cell, new_markdown_cell, new_notebook

ROOT = Path(__file__).resolve().parents[1]

SETUP = """\
%matplotlib inline
import os
from pathlib import Path

from IPython.display import Markdown, display

from dualgraph.experiments import plotting
from dualgraph.experiments.merging import read_rows

# Results root: $DUALGRAPH_RESULTS, default results/ (relative to the repository root or to notebooks/).
RESULTS = Path(os.environ.get("DUALGRAPH_RESULTS", "results"))
if not RESULTS.is_absolute() and not RESULTS.exists() and (Path("..") / RESULTS).exists():
    RESULTS = Path("..") / RESULTS
EXP = RESULTS / "{experiment}"
plotting.ensure_merged(EXP)  # merges the finished jobs only if the summary files are missing
print(EXP)"""

SETUP_SIM3D = """\
%matplotlib inline
import os
from pathlib import Path

from IPython.display import Markdown, display

from dualgraph.app.sim3d.experiment import markdown_table, read_csv
from dualgraph.app.sim3d.plots import fig_experiment

# Results: $DUALGRAPH_RESULTS/sim3d when it holds this experiment's runs, else the committed results/sim3d.
EXP = Path(os.environ.get("DUALGRAPH_RESULTS", "results")) / "sim3d"
if not (EXP / "summary.csv").exists():
    EXP = next(p for p in (Path("results/sim3d"), Path("../results/sim3d")) if (p / "summary.csv").exists())
summary = read_csv(EXP / "summary.csv")
print(EXP)"""

SETUP_QUALITY = """\
%matplotlib inline
import os
from pathlib import Path

from IPython.display import Markdown, display

from dualgraph.experiments import plotting

# Results: $DUALGRAPH_RESULTS/quality_time when it holds a run, else the committed results/quality_time.
EXP = Path(os.environ.get("DUALGRAPH_RESULTS", "results")) / "quality_time"
if not (EXP / "summary.csv").exists():
    EXP = next(p for p in (Path("results/quality_time"), Path("../results/quality_time"))
               if (p / "summary.csv").exists())
print(EXP)"""

GROUPS = {
    "reward_convergence": {
        "title": "Reward convergence (Fig. figRewardConvergence)",
        "text": "Episode reward during stages 2-3 of training: (a) R = 1..6 message-passing rounds, (b) the "
        "proposed policy against No Split, Mean Split, GNN PPO and MLP PPO. A moving average over 10 "
        "updates per training seed: thick lines are the median over the seeds, thin lines the seeds "
        "themselves (no band: with 3 seeds one collapsed seed would set it).",
        "cells": [
            "display(plotting.fig_reward_convergence(EXP, window=10))",
            "rows = read_rows(EXP / 'curve_summary.csv')\n"
            "last = {}\n"
            "for r in rows:\n"
            "    last[r['label']] = r  # the last logged update of each variant\n"
            "lines = [f\"| {k} | {v['reward_mean']:.3f} ± {v['reward_ci']:.3f} | {v['n']} |\"\n"
            "         for k, v in last.items()]\n"
            "head = '| variant | final reward | n seeds |\\n|---|---|---|\\n'\n"
            "display(Markdown(head + '\\n'.join(lines)))",
        ],
    },
    "completion": {
        "title": "Task completion performance (Fig. figCompletionPerformance)",
        "text": "Makespan vs the number of tasks M (C = 0.5) and vs the task-graph complexity (M = 6), and "
        "completed tasks vs the complexity, for the main methods (bands: 95 % CI over episodes, test "
        "scenarios x training seeds); below, their paired differences to HEFT (mean +- 95 % CI per cell). "
        "Then the same four panels (with completed tasks vs M) for the ablations and for the simple "
        "baselines, decision time and the paired gap to the oracle of the main methods, and the table of "
        "every method.",
        "cells": [
            "display(plotting.fig_completion(EXP))",
            "display(plotting.fig_completion_group(EXP, 'ablations'))",
            "display(plotting.fig_completion_group(EXP, 'baselines'))",
            "display(plotting.fig_decision_time(EXP))",
            "fig = plotting.fig_oracle_gap(EXP)\nif fig is not None:\n    display(fig)",
            "display(Markdown((EXP / 'table.md').read_text()))",
        ],
    },
    "prediction_accuracy": {
        "title": "Prediction accuracy vs complexity (Fig. figPredictionAccuracyComplexity)",
        "text": "Accuracy 1 - mean relative error of the predicted T_total against the makespan of the "
        "executed decision, at every decision epoch, for the Proposed, GNN and MLP predictors (M = 6).",
        "cells": [
            "display(plotting.fig_prediction_accuracy(EXP))",
            "rows = [r for r in read_rows(EXP / 'prediction_summary.csv') if r['epochs'] == 'all']\n"
            "lines = [f\"| {r['method']} | {r['complexity']:.2f} | {r['accuracy_mean']:.3f}\"\n"
            "         f\" ± {r['accuracy_ci']:.3f} | {r['n']} |\" for r in rows]\n"
            "display(Markdown('| method | C | accuracy | n |\\n|---|---|---|---|\\n' + '\\n'.join(lines)))",
        ],
    },
    "rounds": {
        "title": "Message-passing rounds (Fig. figMessagePassingRounds)",
        "text": "Makespan, completed tasks and prediction accuracy vs R = 1..6 (R = 5 is the proposed "
        "policy), one line per task-graph complexity (M = 6).",
        "cells": [
            "display(plotting.fig_rounds(EXP))",
            "display(Markdown((EXP / 'table.md').read_text()))",
        ],
    },
    "task_graphs": {
        "title": "Task-graph examples (Fig. figTaskGraphExamples)",
        "text": "DAGs drawn by `dualgraph.physics.generator.random_dag` at complexity 0.05..0.75 (yellow: no "
        "predecessor), and the edge count, longest chain and source fraction over many draws.",
        "cells": [
            "display(plotting.fig_task_graphs(EXP))",
            "display(plotting.fig_task_graph_stats(EXP))",
        ],
    },
    "generalisation": {
        "title": "Size generalisation (beyond the paper)",
        "text": "The proposed policy trained on N = 5, M <= 6, tested on M up to 20 and N up to 10 against "
        "the baselines; the shaded range is the training range.",
        "cells": [
            "display(plotting.fig_generalisation(EXP))",
            "display(plotting.fig_decision_time(EXP))",
            "display(Markdown((EXP / 'table.md').read_text()))",
        ],
    },
    "generalisation_large": {
        "title": "Size generalisation at N = 20, M = 50 (beyond the paper)",
        "text": "Whole episodes (every decision epoch re-planned) at 20 UAVs and 50 tasks: the policies "
        "trained at N = 5 (the sweeps' and the shipped checkpoint), the one trained across sizes (its "
        "single forward pass and its learned search with 2,000 simulations per epoch), against HEFT, HEFT "
        "on all links, local search from HEFT and Greedy: makespan against decision time, then the table.",
        "cells": [
            "display(plotting.fig_generalisation_large(EXP))",
            "display(Markdown((EXP / 'table.md').read_text()))",
        ],
    },
    "sim3d": {
        "title": "Application case in 3-D (pybullet; Fig. Sim2Real_Res)",
        "text": "Makespan against task-graph complexity when the decisions of Proposed (checkpoint), HEFT "
        "and Greedy are flown by rigid-body quadrotors in pybullet (take-off, climb, cameras, detection), "
        "beside the timeline's makespan, and the gap simulation - timeline per method (M = 6, N = 5). Bands "
        "and bars: 95 % CI over scenarios.",
        "command": "python scripts/sim3d.py mode=experiment",
        "setup": SETUP_SIM3D,
        "cells": [
            "display(fig_experiment([r for r in summary if r['complexity'] != 'all']))",
            "display(Markdown(markdown_table(summary)))",
        ],
    },
    "quality_time": {
        "title": "Quality vs decision time (beyond the paper)",
        "text": "Makespan gap against mean CPU time per decision, one decision at t = 0 on held-out "
        "scenarios: at 5 x 1..6 to the strong oracle, above to the best known solution. Each anytime search "
        "(local_search, the learned search with either prior) is a line over its simulation budgets, its "
        "unbudgeted search a star; then the paired comparisons behind the targets and every row.",
        "command": "python scripts/bench_quality_time.py --groups 5x1-6:60,10x20:12,20x50:30,50x100:3 "
        "--out results/quality_time",
        "where": "docs/benchmarks.md",
        "setup": SETUP_QUALITY,
        "cells": [
            "display(plotting.fig_quality_time(EXP))",
            "targets = EXP / 'targets.txt'\n"
            "if targets.exists():\n"
            "    display(Markdown('```\\n' + targets.read_text() + '```'))",
            "display(Markdown((EXP / 'table.md').read_text()))",
        ],
    },
}


def build(name: str, spec: dict) -> nbformat.NotebookNode:
    nb = new_notebook()
    nb.metadata["kernelspec"] = {"name": "python3", "display_name": "Python 3", "language": "python"}
    nb.metadata["language_info"] = {"name": "python"}
    cmd = spec.get("command", f"python scripts/benchmark.py -m experiment={name} hydra/launcher=joblib")
    where = spec.get("where", "docs/application.md") if "command" in spec else "see docs/experiments.md"
    head = f"# {spec['title']}\n\n{spec['text']}\n\nResults come from `{cmd}` ({where});"
    head += " this notebook only reads them. Re-run and save every notebook with `make notebooks`; the"
    head += " figures alone (`figures/`) with `make figures`."
    cells = [new_markdown_cell(head), new_code_cell(spec.get("setup", SETUP).format(experiment=name))]
    cells += [new_code_cell(src) for src in spec["cells"]]
    for i, c in enumerate(cells):
        c["id"] = f"{name[:20]}-{i}"
    nb.cells = cells
    return nb


def cells_of(nb: nbformat.NotebookNode) -> list[tuple[str, str]]:
    """``(cell type, source)`` of each cell: what ``--check`` compares (outputs and metadata may differ)."""
    return [(c["cell_type"], c["source"]) for c in nb.cells]


def execute(nb: nbformat.NotebookNode, path: Path, timeout: int = 600) -> None:
    """Run ``nb`` in place in a fresh kernel with ``path``'s folder as working directory."""
    from nbclient import NotebookClient

    NotebookClient(
        nb, timeout=timeout, kernel_name="python3", record_timing=False,
        resources={"metadata": {"path": str(path.parent)}},
    ).execute()  # fmt: skip


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default=str(ROOT / "notebooks"))
    p.add_argument("--check", action="store_true", help="exit 1 when a notebook's cells are out of date")
    p.add_argument("--execute", action="store_true", help="run each notebook and save it with its outputs")
    args = p.parse_args(argv)
    out = Path(args.out)
    if out.exists() and not out.is_dir():
        print(f"error: --out: {out}: not a directory", file=sys.stderr)
        return 2
    out.mkdir(parents=True, exist_ok=True)
    stale = []
    for name, spec in GROUPS.items():
        nb = build(name, spec)
        path = out / f"{name}.ipynb"
        if args.check:
            if not path.exists() or cells_of(nbformat.read(path, as_version=4)) != cells_of(nb):
                stale.append(path)
            continue
        if args.execute:
            print(f"executing {path} ...", file=sys.stderr, flush=True)
            execute(nb, path)
        path.write_text(nbformat.writes(nb) + "\n")
        print(path)
    for path in stale:
        print(f"out of date: {path} (run python scripts/make_notebooks.py)")
    return 1 if stale else 0


if __name__ == "__main__":
    sys.exit(main())
