"""Each script's Hydra config groups: ``--help`` lists only its own, a group of another script is an error
naming that script, and train.py's ``+baseline=NAME`` adds that baseline to its final evaluation."""

from __future__ import annotations

import importlib.util
import os
import subprocess
import sys
from pathlib import Path

import pytest

from dualgraph.experiments.config_groups import SCRIPT_GROUPS, foreign_groups, group_listing

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


def run_script(name: str, *args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "CI": "true"}
    return subprocess.run(
        [sys.executable, str(ROOT / "scripts" / f"{name}.py"), *args],
        capture_output=True, text=True, timeout=300, cwd=ROOT, env=env,
    )  # fmt: skip


def test_every_group_of_a_script_is_a_config_directory():
    for script, groups in SCRIPT_GROUPS.items():
        for g in groups:
            assert any((CONFIGS / g).glob("*.yaml")), (script, g)


def test_the_listing_names_the_scripts_own_groups_and_options_only():
    text = group_listing("train", CONFIGS)
    own, _, refused = text.partition("Not train.py's")
    assert "train: default, long, paper, quick" in own and "baseline: greedy, heft" in own
    assert "experiment" not in own and "experiment (scripts/benchmark.py)" in refused
    bench = group_listing("benchmark", CONFIGS)
    assert "experiment: completion" in bench and "base," not in bench  # base holds shared settings only
    assert "baseline (scripts/train.py)" in bench


def test_a_group_of_another_script_is_named_with_its_owner():
    (note,) = foreign_groups("train", {"env": "default", "experiment": "completion", "baseline": None})
    assert "experiment=completion" in note and "scripts/benchmark.py" in note
    assert foreign_groups("train", {"train": "quick", "baseline": "heft", "hydra/launcher": "joblib"}) == []
    (note,) = foreign_groups("benchmark", {"experiment": "completion", "baseline": "heft"})
    assert "baseline=heft" in note and "scripts/train.py" in note


def test_train_help_lists_its_groups_and_refuses_an_experiment(tmp_path):
    p = run_script("train", "--help")
    assert p.returncode == 0, p.stderr[-2000:]
    out = p.stdout
    groups = out[out.index("== Configuration groups of train.py ==") : out.index("== Config ==")]
    assert "recipe: default, paper" in groups and "experiment:" not in groups
    p = run_script("train", "experiment=completion", "train=quick", f"hydra.run.dir={tmp_path}")
    assert p.returncode == 2
    assert "experiment=completion" in p.stderr and "scripts/benchmark.py" in p.stderr
    assert "Traceback" not in p.stderr


def test_train_plus_baseline_adds_that_baseline_to_the_final_evaluation(tmp_path):
    from hydra import compose, initialize_config_dir

    spec = importlib.util.spec_from_file_location("script_train", ROOT / "scripts" / "train.py")
    train = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(train)
    from dualgraph.nn.policy import DualGraphPolicy

    overrides = ["+baseline=nearest", "eval.baselines=[]", "eval.n_seeds=1", "eval.n_tasks=[2]"]
    with initialize_config_dir(str(CONFIGS), version_base="1.3"):
        cfg = compose("config", overrides=[*overrides, "eval.complexity=[0.5]", "env.n_uavs=3"])
    table, rows = train.evaluate_policy(DualGraphPolicy(hidden=16, rounds=1).eval(), cfg, str(tmp_path))
    assert [r["method"] for r in rows] == ["policy", "nearest"] and "nearest" in table
    assert (tmp_path / "evaluation.csv").is_file()


@pytest.mark.parametrize("bad", ["+baseline=heft"])
def test_benchmark_refuses_a_train_group(bad, tmp_path):
    p = run_script("benchmark", "experiment=completion", bad, f"hydra.run.dir={tmp_path}")
    assert p.returncode != 0
    assert "baseline=heft" in p.stderr and "scripts/train.py" in p.stderr


def test_scripts_without_groups_say_so_and_refuse_one(tmp_path):
    text = group_listing("sim3d", CONFIGS)
    assert text.startswith("(none: sim3d.py's settings are plain keys")
    assert "experiment (scripts/benchmark.py)" in text
    p = run_script("nl2exec", "+model=gnn", f"hydra.run.dir={tmp_path}")
    assert p.returncode == 2 and "model=gnn" in p.stderr and "scripts/train.py" in p.stderr
