"""Benchmark infrastructure (issue 5): experiment configs, sweeps on joblib and submitit_local, skip / force,
aggregation, figures and notebooks, on a tiny budget in a tmp results directory."""

from __future__ import annotations

import json
import math
import os
import shutil
import subprocess
import sys
from concurrent.futures import ThreadPoolExecutor
from pathlib import Path

import pytest

from dualgraph import experiments as ex
from dualgraph.evaluation import paired
from dualgraph.experiments import merging as mg
from dualgraph.experiments.claims import final_rewards

ROOT = Path(__file__).resolve().parents[1]
EXPERIMENTS = sorted(p.stem for p in (ROOT / "configs" / "experiment").glob("*.yaml") if p.stem != "base")
EVALUATING = ["reward_convergence", "completion", "prediction_accuracy", "rounds", "generalisation"]
GRIDS = "[{n_uavs:[5],n_tasks:[2,3],complexity:[0.5]},{n_uavs:[5],n_tasks:[3],complexity:[0.25]}]"


def tiny(results: Path, *, force: bool = True) -> list[str]:
    """Overrides of a tiny budget (`++` so they apply when the sweep spans experiments)."""
    p = "++" if force else ""
    budget = ["train=quick", "env.n_tasks=[1,3]", "algo.n_envs=4", "algo.n_steps=4"]
    paths = [f"{p}results_dir={results}", f"{p}models_dir={results.parent / 'models'}"]
    return budget + paths + [f"{p}bench.n_eval_seeds=2", f"{p}bench.grids={GRIDS}"]


def bench(*args: str, timeout: int = 240) -> subprocess.CompletedProcess:
    p = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "benchmark.py"), *args],
        capture_output=True, text=True, timeout=timeout, cwd=ROOT,
    )  # fmt: skip
    assert p.returncode == 0, p.stdout[-3000:] + p.stderr[-3000:]
    return p


# ---------------------------------------------------------------------------------------------- configs
@pytest.mark.parametrize("name", EXPERIMENTS)
def test_experiment_config_composes(name):
    from hydra import compose, initialize_config_dir

    with initialize_config_dir(str(ROOT / "configs"), version_base="1.3"):
        cfg = compose("config", overrides=[f"experiment={name}"], return_hydra_config=True)
    assert cfg.bench.name == name
    params = cfg.hydra.sweeper.params
    seeds = [int(s) for s in str(params.seed).split(",")]
    for v in str(params.variant).split(","):
        assert v in cfg.variants, v
        var = ex.Variant.from_dict(v, dict(cfg.variants[v]))
        if var.learned and var.checkpoint is None:  # a loaded checkpoint is not trained: one job
            assert len(seeds) >= 3, "learned variants need >= 3 training seeds"
            for group in var.overrides:
                assert group in cfg, group  # overrides only change existing config keys
        if "oracle" in var.methods:
            assert var.max_tasks is not None and var.max_tasks <= 6
    for grid in cfg.bench.get("grids", []):
        assert set(grid) == {"n_uavs", "n_tasks", "complexity"}


def test_launcher_configs_compose():
    from hydra import compose, initialize_config_dir

    for launcher, target in (("joblib", "JoblibLauncher"), ("submitit_local", "LocalLauncher"),
                             ("submitit_slurm", "SlurmLauncher")):  # fmt: skip
        with initialize_config_dir(str(ROOT / "configs"), version_base="1.3"):
            cfg = compose(
                "config", overrides=["experiment=completion", f"hydra/launcher={launcher}"],
                return_hydra_config=True,
            )  # fmt: skip
        assert cfg.hydra.launcher._target_.endswith(target)
    assert cfg.hydra.launcher.cpus_per_task == 1


# ---------------------------------------------------------------------------------------------- library
def test_variant_job_name_and_finish_mark(tmp_path):
    v = ex.Variant.from_dict("greedy", {"label": "Greedy", "methods": ["greedy"], "seeds": [0]})
    assert v.runs_for(0) and not v.runs_for(1) and v.label_of("greedy") == "Greedy"
    assert v.test_seeds([10, 11, 12], 0) == [10, 11, 12]
    o = ex.Variant.from_dict("oracle", {"methods": ["oracle"], "seeds": [0, 1], "shard": True})
    assert o.test_seeds([10, 11, 12], 0) == [10, 12] and o.test_seeds([10, 11, 12], 1) == [11]
    with pytest.raises(ValueError, match="shard"):
        ex.Variant.from_dict("p", {"learned": True, "shard": True})
    with pytest.raises(ValueError, match="unknown keys"):
        ex.Variant.from_dict("x", {"learnd": True})
    spec = {"learned": True, "checkpoint": "checkpoints/default.pt", "policy": {"k": 2}}
    c = ex.Variant.from_dict("c", spec)
    assert c.checkpoint == "checkpoints/default.pt" and dict(c.policy) == {"k": 2}
    for bad, match in (
        ({"checkpoint": "a.pt"}, "checkpoint needs a learned variant"),
        ({"learned": True, "checkpoint": "a.pt", "recipe": "default"}, "loaded as it is"),
        ({"learned": True, "checkpoint": "a.pt", "overrides": {"model": {"rounds": 2}}}, "loaded as it is"),
        ({"methods": ["heft"], "policy": {"k": 2}}, "policy needs a learned variant"),
        ({"learned": True, "policy": {"plann": "search"}}, r"variants.x.policy: unknown keys \['plann'\]"),
    ):
        with pytest.raises(ValueError, match=match):
            ex.Variant.from_dict("x", bad)
    assert ex.job_name("r3", 2) == "r3-s2"
    with pytest.raises(ValueError):
        ex.job_name("a/b", 0)
    d = tmp_path / "job"
    d.mkdir()
    (d / "episodes.csv").write_text("x\n")
    assert not ex.is_finished(d)
    ex.write_metadata(d, job="job", seed=0)
    meta = json.loads((d / "metadata.json").read_text())
    assert ex.is_finished(d) and meta["versions"]["numpy"] and "commit" in meta["git"]
    ex.clear_job(d)
    assert not ex.is_finished(d) and not (d / "episodes.csv").exists()


def test_model_key_is_stable_and_readable():
    spec = {"model": {"encoder": "gnn", "rounds": 3}, "split": "learn", "seed": 1, "train": {"a": 1}}
    key = ex.model_key(spec)
    assert key.startswith("gnn-r3-learn-s1-") and key == ex.model_key(json.loads(json.dumps(spec)))
    assert key != ex.model_key({**spec, "seed": 2})


def test_scalar_log_keeps_last_value_and_builds_curve(tmp_path):
    log = ex.ScalarLog(tmp_path / "log.csv")
    log("assign_rl/charts/episodic_reward", 1.0, 128)
    log("assign_rl/losses/policy_loss", 0.5, 128)
    log("pretrain/losses/pred", 2.0, 0)
    log.close()
    log = ex.ScalarLog(tmp_path / "log.csv")  # a resumed run logs the same step again
    log("assign_rl/charts/episodic_reward", 3.0, 128)
    log("joint_rl/charts/success_rate", 0.9, 256)
    log.close()
    rows = ex.curve_rows(ex.read_scalar_log(tmp_path / "log.csv"))
    assert [(r["stage"], r["step"]) for r in rows] == [("pretrain", 0), ("assign_rl", 128), ("joint_rl", 256)]
    assert rows[1]["reward"] == 3.0 and rows[1]["policy_loss"] == 0.5 and math.isnan(rows[1]["makespan"])
    assert rows[0]["pred"] == 2.0 and rows[2]["success_rate"] == 0.9


def test_dag_examples_and_stats():
    assert ex.dag_layers(4, [(0, 1), (1, 2), (0, 3)]) == [0, 1, 2, 1]
    exs = ex.task_graph_examples([0.05, 0.75], 6, seed=0)
    assert [len(e["edges"]) for e in exs] == [1, 11]  # round(C * 15)
    assert all(e["depth"] == max(e["layers"]) + 1 for e in exs)
    stats = ex.task_graph_stats([0.0, 1.0], [5], n_draws=3, seed=0)
    assert stats[0]["edges_mean"] == 0 and stats[0]["source_fraction_mean"] == 1.0
    assert stats[1]["edges_mean"] == 10 and stats[1]["depth_mean"] == 5


def test_oracle_gap_and_accuracy_summary():
    base = {"n_uavs": 5, "n_tasks": 3, "complexity": 0.5}
    eps = [
        {**base, "method": "Oracle", "seed": 1, "makespan": 10.0, "n_success": 3},
        {**base, "method": "Oracle", "seed": 2, "makespan": 20.0, "n_success": 2},
        {**base, "method": "Greedy", "seed": 1, "makespan": 11.0, "n_success": 3},
        {**base, "method": "Greedy", "seed": 2, "makespan": 24.0, "n_success": 1},
    ]
    (gap,) = mg.oracle_gap(eps)
    assert gap["method"] == "Greedy" and gap["n"] == 2
    assert math.isclose(gap["makespan_gap_mean"], 0.15) and gap["success_diff_mean"] == -0.5
    rows = [{**base, "variant": "p", "method": "P", "epoch": e, "rel_error": r}
            for e, r in ((0, 0.1), (1, 0.3), (0, 0.2))]  # fmt: skip
    acc = {r["epochs"]: r for r in ex.accuracy_summary(rows)}
    assert math.isclose(acc["all"]["accuracy_mean"], 0.8) and math.isclose(
        acc["first"]["accuracy_mean"], 0.85
    )
    assert acc["all"]["n"] == 3 and acc["first"]["n"] == 2


# ---------------------------------------------------------------------------------------------- end to end
@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    """A tiny results set: every evaluating experiment (variant proposed, 2 training seeds) on joblib, the
    completion baselines and the no-reconfiguration variant on submitit_local, the task graphs, and HEFT
    and the shipped checkpoint of the large generalisation."""
    tmp = tmp_path_factory.mktemp("bench")
    res = tmp / "results"
    bench("-m", f"experiment={','.join(EVALUATING)}", "hydra/launcher=joblib", "++variant=proposed",
          "seed=0,1", f"hydra.sweep.dir={tmp / 'sweep_joblib'}", *tiny(res))  # fmt: skip
    bench("-m", "experiment=completion", "hydra/launcher=submitit_local", "variant=greedy,oracle,no_reconf",
          "seed=0", f"hydra.sweep.dir={tmp / 'sweep_submitit'}", *tiny(res, force=False))  # fmt: skip
    bench("-m", "experiment=completion", "variant=default,strong_oracle", "seed=0",
          "bench.recipe_train.default=quick", f"hydra.sweep.dir={tmp / 'sweep_basic'}",
          *tiny(res, force=False))  # fmt: skip
    bench("experiment=task_graphs", f"results_dir={res}", f"hydra.run.dir={tmp / 'run'}")
    bench("-m", "experiment=generalisation_large", "variant=heft,shipped", "seed=0",
          f"hydra.sweep.dir={tmp / 'sweep_large'}", *tiny(res, force=False))  # fmt: skip
    return res


def test_joblib_sweep_writes_jobs_with_metadata(results):
    for name in EVALUATING:
        for seed in (0, 1):
            d = results / name / f"proposed-s{seed}"
            meta = json.loads((d / "metadata.json").read_text())
            assert meta["seed"] == seed and meta["experiment"] == name and meta["wall_seconds"] > 0
            assert meta["config"]["bench"]["n_eval_seeds"] == 2 and meta["eval_seeds"] == [
                10_000_000,
                10_000_001,
            ]
            assert (
                meta["versions"]["torch"] and "commit" in meta["git"] and meta["choices"]["train"] == "quick"
            )
            assert (d / "episodes.csv").exists() and (d / "curve.csv").exists()
            assert len(mg.read_rows(d / "episodes.csv")) == 2 * 3  # 2 seeds x 3 cells
    assert (results / "prediction_accuracy" / "proposed-s0" / "prediction.csv").exists()
    models = sorted((results.parent / "models").iterdir())
    # shared by the experiments: the paper recipe's 2 seeds, and the default recipe's seed 0 (completion only)
    assert len(models) == 3 and all((m / "final.pt").exists() for m in models)
    trained = [
        json.loads((results / n / "proposed-s0" / "metadata.json").read_text())["trained"] for n in EVALUATING
    ]
    assert sum(trained) == 1  # one job trained the seed-0 policy, the others loaded it


def test_submitit_local_sweep_runs_baselines_and_reuses_policies(results):
    c = results / "completion"
    assert ex.is_finished(c / "greedy-s0") and ex.is_finished(c / "oracle-s0")
    meta = json.loads((c / "no_reconf-s0" / "metadata.json").read_text())
    assert meta["reconfigure"] is False and meta["trained"] is False  # the proposed policy, from the store
    assert {r["reconfigure"] for r in mg.read_rows(c / "no_reconf-s0" / "episodes.csv")} == {"False"}


def test_rerun_skips_finished_jobs_and_force_reruns(results, tmp_path):
    meta = results / "completion" / "proposed-s0" / "metadata.json"
    before = meta.stat().st_mtime_ns
    p = bench("-m", "experiment=completion", "hydra/launcher=joblib", "variant=proposed,greedy", "seed=0,1",
              f"hydra.sweep.dir={tmp_path / 'sweep'}", *tiny(results, force=False))  # fmt: skip
    assert p.stdout.count("finished, skipped") == 3 and meta.stat().st_mtime_ns == before
    assert "completion/greedy-s1: not run" in p.stdout  # deterministic baselines run for seed 0 only
    p = bench("experiment=completion", "variant=proposed", "seed=0", "force=true",
              f"hydra.run.dir={tmp_path / 'run'}", *tiny(results, force=False))  # fmt: skip
    assert "done in" in p.stdout and meta.stat().st_mtime_ns > before
    assert json.loads(meta.read_text())["trained"] is False  # the policy comes from the model store


def test_a_variant_with_its_own_recipe_keeps_the_command_line_settings(results):
    vc = json.loads((results / "completion" / "default-s0" / "metadata.json").read_text())["variant_config"]
    assert vc["recipe_name"] == "default" and vc["model"]["features"] == "heft"  # the default recipe
    assert vc["algo"]["baseline"] == "shared" and vc["algo"]["n_envs"] == 4  # algo.n_envs=4 still applies
    assert vc["train"]["joint_updates"] == 2  # bench.recipe_train.default=quick, not bench.train
    paper = json.loads((results / "completion" / "proposed-s0" / "metadata.json").read_text())[
        "variant_config"
    ]
    assert paper["recipe_name"] == "paper" and paper["algo"].get("baseline", "critic") == "critic"
    assert paper["model"].get("features", "paper") != "heft"


def test_aggregate_merges_jobs(results, tmp_path):
    bench("aggregate=true", "experiment=completion", f"results_dir={results}", f"hydra.run.dir={tmp_path}")
    rows = mg.read_rows(results / "completion" / "summary.csv")
    by = {(r["method"], r["n_tasks"], r["complexity"]): r for r in rows}
    prop = by[("Proposed (paper recipe)", 3, 0.5)]
    assert prop["n"] == 4 and prop["n_train_seeds"] == 2  # 2 test seeds x 2 training seeds
    assert prop["makespan_lo"] <= prop["makespan_mean"] <= prop["makespan_hi"]
    assert {"Greedy", "Oracle", "Oracle (Greedy rule)", "No reconfiguration"} <= {r["method"] for r in rows}
    assert by[("Proposed", 3, 0.5)]["n_train_seeds"] == 1  # the default recipe's policy, seed 0
    assert (results / "completion" / "table.md").read_text().startswith("| method |")
    assert mg.read_rows(results / "completion" / "oracle_gap.csv")
    written = mg.merge_experiment(results / "reward_convergence")
    curves = mg.read_rows(written["curve_summary.csv"])
    assert curves and all(r["n"] == 2 for r in curves if r["stage"] != "pretrain")


def test_plot_writes_png_and_pdf(results, tmp_path):
    from dualgraph.experiments.plotting import FIGURES

    res = tmp_path / "results"
    shutil.copytree(results, res)
    (res / "sim3d").mkdir()  # the 3-D experiment writes its own summary (scripts/sim3d.py): the committed one
    shutil.copy(ROOT / "results" / "sim3d" / "summary.csv", res / "sim3d" / "summary.csv")
    (res / "quality_time").mkdir()  # so does the quality-time benchmark: the committed one
    shutil.copy(ROOT / "results" / "quality_time" / "summary.csv", res / "quality_time" / "summary.csv")
    cmd = [
        sys.executable,
        str(ROOT / "scripts" / "plot.py"),
        "--results",
        str(res),
        "--figures",
        str(tmp_path),
    ]
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, cwd=ROOT)
    assert p.returncode == 0, p.stderr[-3000:]
    for name in FIGURES:
        for ext in ("png", "pdf"):
            f = tmp_path / f"{name}.{ext}"
            assert f.exists() and f.stat().st_size > 1000, f


def test_claims_pairs_scenarios_and_averages_training_seeds():
    base = {"n_uavs": 5, "n_tasks": 3, "complexity": 0.5}
    rows = [{**base, "method": "P", "seed": 1, "makespan": v} for v in (9.0, 11.0)]  # two training seeds
    rows += [{**base, "method": "P", "seed": 2, "makespan": 20.0}]
    rows += [{**base, "method": "G", "seed": s, "makespan": v} for s, v in ((1, 12.0), (2, 21.0), (3, 5.0))]
    mean, _, n = paired(rows, "P", "G", "makespan")
    assert n == 2 and math.isclose(mean, -1.5)  # (10 - 12 + 20 - 21) / 2; seed 3 has no pair
    curves = [
        {"stage": "joint_rl", "step": s, "reward": float(s), "label": "P", "train_seed": 0} for s in range(5)
    ]
    curves.append({"stage": "assign_rl", "step": 9, "reward": 99.0, "label": "P", "train_seed": 0})
    assert final_rewards(curves, last=2) == {"P": {0: 3.5}}


def test_claims_report_every_experiment(results, tmp_path):
    for name in EVALUATING:
        mg.merge_experiment(results / name)
    out = tmp_path / "claims.md"
    cmd = [sys.executable, str(ROOT / "scripts" / "claims.py"), "--results", str(results), "--out", str(out)]
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert p.returncode == 0, p.stderr[-3000:]
    text = out.read_text()
    assert "not measured" not in text
    assert "| M = 3, C = 0.5 |" in text and "| Greedy |" in text  # (a): cells and paired differences
    assert "Measured order" in text and "| R = 5 |" in text  # (b), (c)
    assert "| 0.25 |" in text and "Size generalisation" in text  # (d) per complexity, beyond


def test_notebooks_execute(results, monkeypatch):
    import nbformat
    from nbclient import NotebookClient

    mg.merge_experiment(results / "task_graphs")
    monkeypatch.setenv("DUALGRAPH_RESULTS", str(results))
    paths = sorted((ROOT / "notebooks").glob("*.ipynb"))
    assert {p.stem for p in paths} == set(EXPERIMENTS) | {"quality_time"}  # plus a benchmark's notebook

    def run(path: Path) -> None:
        nb = nbformat.read(path, as_version=4)
        NotebookClient(
            nb, timeout=120, kernel_name="python3", resources={"metadata": {"path": str(path.parent)}}
        ).execute()
        figures = [o for c in nb.cells for o in c.get("outputs", []) if "image/png" in o.get("data", {})]
        assert figures, f"{path.name} drew no figure"

    with ThreadPoolExecutor(2) as pool:
        list(pool.map(run, paths))


def test_notebooks_match_generator():
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "make_notebooks.py"), "--check"],
                       capture_output=True, text=True, cwd=ROOT)  # fmt: skip
    assert p.returncode == 0, p.stdout


def test_benchmark_needs_an_experiment(tmp_path):
    p = subprocess.run([sys.executable, str(ROOT / "scripts" / "benchmark.py"), f"hydra.run.dir={tmp_path}"],
                       capture_output=True, text=True, cwd=ROOT, timeout=60, env={**os.environ})  # fmt: skip
    assert p.returncode != 0 and "choose an experiment" in p.stderr + p.stdout


def test_a_checkpoint_variant_loads_the_policy_and_records_its_digest(tmp_path):
    """generalisation_large's learned variants load a committed checkpoint (no training, no model store):
    the job records the file's SHA-256 and the PolicyMethod arguments (``policy``: the learned search with
    a budget) and writes one episode per test seed."""
    import hashlib

    grids = "[{n_uavs:[3],n_tasks:[2],complexity:[0.5]}]"
    common = [f"results_dir={tmp_path}", f"models_dir={tmp_path / 'models'}", "bench.n_eval_seeds=2",
              f"bench.grids={grids}", f"hydra.run.dir={tmp_path / 'run'}",
              "experiment=generalisation_large"]  # fmt: skip
    bench(*common, "variant=sizes_search")
    job = tmp_path / "generalisation_large" / "sizes_search-s0"
    meta = json.loads((job / "metadata.json").read_text())
    digest = hashlib.sha256((ROOT / "checkpoints" / "sizes.pt").read_bytes()).hexdigest()
    assert meta["checkpoint"] == "checkpoints/sizes.pt" and meta["checkpoint_sha256"] == digest
    assert meta["policy_method"] == {"mode": "greedy", "k": 1, "selector": "predictor", "plan": "search",
                                     "max_evals": 2000}  # fmt: skip
    assert meta["variant_config"] is None and not (tmp_path / "models").exists()
    rows = (job / "episodes.csv").read_text().strip().splitlines()
    assert len(rows) == 3 and rows[1].startswith("Learned search (across sizes),")


@pytest.mark.parametrize(
    "override, message",
    [("variants.shipped.checkpoint=checkpoints/none.pt", "variants.shipped.checkpoint:"),
     ("+variants.shipped.policy.k=0", "variants.shipped.policy: k: must be a positive int, got 0")],
)  # fmt: skip
def test_a_bad_checkpoint_variant_fails_before_any_work(tmp_path, override, message):
    p = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "benchmark.py"), "experiment=generalisation_large",
         "variant=shipped", override, f"results_dir={tmp_path}", f"hydra.run.dir={tmp_path / 'run'}"],
        capture_output=True, text=True, cwd=ROOT, timeout=120,
    )  # fmt: skip
    assert p.returncode == 2 and message in p.stderr, p.stderr[-2000:]
    assert not (tmp_path / "generalisation_large").exists()
