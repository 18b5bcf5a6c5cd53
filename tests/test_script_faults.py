"""Fault and fuzz cases of the scripts (issue 22): every bad input exits 2 with one line naming the key, in
seconds (no traceback, no hang, no run with a bad value); committed files are not overwritten; outputs of
one command never collide; concurrent writers of one folder never clash. The cases are
``tests/fault_cases.py`` (``python tests/fault_cases.py`` prints the counts); the fast ones run by default."""

from __future__ import annotations

import importlib.util
import json
import os
import subprocess
import sys
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import pytest
from fault_cases import CASES, ROOT, make_fixtures, run_case

from dualgraph.evaluation.files import atomic_path
from dualgraph.experiments.configs import (
    MAX_K,
    check_algo,
    check_env,
    check_eval,
    check_model,
    check_train,
    check_train_script,
    training_bytes,
)
from dualgraph.experiments.provenance import write_json
from dualgraph.physics.errors import ValidationError


@pytest.fixture(scope="module")
def scratch(tmp_path_factory) -> Path:
    tmp = tmp_path_factory.mktemp("faults")
    make_fixtures(tmp)
    return tmp


@pytest.mark.parametrize(
    "case", [c if c.fast else pytest.param(c, marks=pytest.mark.slow) for c in CASES], ids=lambda c: c.id
)
def test_bad_input_is_one_line_naming_the_key(case, scratch):
    category, err = run_case(case, scratch)
    assert category == "clean", f"{category}: {err[-800:]}"


# ---------------------------------------------------------------------------------------------- checks
def _compose(*overrides: str) -> dict:
    from hydra import compose, initialize_config_dir
    from omegaconf import OmegaConf

    with initialize_config_dir(str(ROOT / "configs"), version_base="1.3"):
        cfg = compose("config", overrides=list(overrides))
    return OmegaConf.to_container(cfg, resolve=True)


@pytest.mark.parametrize("budget", ["quick", "default", "long", "paper"])
def test_shipped_configs_pass_the_checks(budget):
    recipe = "paper" if budget == "paper" else "default"
    check_train_script(_compose(f"train={budget}", f"recipe={recipe}"))


def test_group_checks_name_the_key_and_the_range():
    cases = [
        (check_env, {"n_uavs": 0}, "env.n_uavs: must be an integer in [1, 64], got 0"),
        (check_env, {"omega2": float("nan")}, "env.omega2: must be a finite number in [0, 1000000]"),
        (check_env, {"n_tasks": [4, 2]}, "env.n_tasks: must be a [low, high] range with low <= high"),
        (check_env, {"allocator": "magic"}, "env.allocator: must be one of kkt, exact, sca"),
        (check_train, {"checkpoint_every": 0}, "train.checkpoint_every: must be an integer in [1,"),
        (check_train, {"joint_updates": -5}, "train.joint_updates: must be an integer in [0,"),
        (check_train, {"bogus": 1}, "train.bogus: unknown key"),
        (check_model, {"hidden": 30, "heads": 4}, "model.heads: must divide model.hidden = 30"),
        (check_algo, {"n_envs": 4, "baseline": "shared", "group_size": 8}, "algo.group_size: must be in [2,"),
        (check_eval, {"k": MAX_K + 1}, f"eval.k: must be an integer in [1, {MAX_K}]"),
        (check_eval, {"baselines": ["greedy", "foo"]}, "eval.baselines[1]: must be one of"),
        (check_train, {"pretrain_lr": True}, "train.pretrain_lr: must be a finite number"),
    ]
    for check, data, message in cases:
        with pytest.raises(ValidationError) as e:
            check(data)
        assert str(e.value).startswith(message), (str(e.value), message)


def test_memory_estimate_refuses_what_does_not_fit_and_passes_the_default():
    env = {"n_uavs": 5, "n_tasks": [1, 6]}
    small = training_bytes({"hidden": 64, "rounds": 5, "layers": 2, "heads": 4}, {"n_envs": 64}, env)
    assert small < 2**30
    cfg = _compose("train=quick", "model.hidden=4096", "model.rounds=64")
    with pytest.raises(ValidationError, match=r"would need about [0-9.]+ GiB"):
        check_train_script(cfg)


# ---------------------------------------------------------------------------------------------- outputs
def _evaluate_module():
    spec = importlib.util.spec_from_file_location("evaluate_script", ROOT / "scripts" / "evaluate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_checkpoints_with_the_same_stem_get_distinct_labels(tmp_path):
    ev = _evaluate_module()
    assert ev.labels(["a/x.pt", "b/y.pt"]) == {"a/x.pt": "x", "b/y.pt": "y"}
    assert ev.labels(["a/default.pt", "b/default.pt"]) == {
        "a/default.pt": "a/default",
        "b/default.pt": "b/default",
    }
    with pytest.raises(ev.UsageError, match="given twice"):
        ev.labels(["a/x.pt", "./a/x.pt"])
    with pytest.raises(ev.UsageError, match=r"must not end in \.txt"):
        ev.output_paths(str(tmp_path / "x.txt"), overwrite=True)


def test_train_save_to_refuses_existing_files_before_training(scratch):
    shipped = scratch / "shipped" / "default.pt"
    before = shipped.read_bytes()
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src")}
    cmd = [sys.executable, str(ROOT / "scripts" / "train.py"), "train=quick", f"save_to={shipped.parent}",
           f"hydra.run.dir={scratch / 'run-save'}"]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True, timeout=120, env=env, cwd=scratch)
    assert p.returncode == 2 and "pass overwrite=true" in p.stderr, p.stderr[-500:]
    assert shipped.read_bytes() == before
    assert not (scratch / "run-save" / "final.pt").exists()  # refused before training


# ---------------------------------------------------------------------------------------------- writers
def _hammer(args: tuple[str, int]) -> int:
    path, worker = args
    for i in range(60):
        write_json(path, {"worker": worker, "i": i, "pad": "x" * (i * 97)})
    return worker


def test_concurrent_writers_of_one_file_never_clash(tmp_path):
    path = str(tmp_path / "metadata.json")
    with ProcessPoolExecutor(2) as ex:
        assert sorted(ex.map(_hammer, [(path, 0), (path, 1), (path, 2)])) == [0, 1, 2]
    data = json.loads(Path(path).read_text())
    assert data["i"] == 59
    assert [p.name for p in tmp_path.iterdir()] == ["metadata.json"]  # no temporary file left


def test_atomic_path_keeps_the_old_file_on_an_error(tmp_path):
    target = tmp_path / "episodes.csv"
    target.write_text("old\n")
    with pytest.raises(RuntimeError), atomic_path(target) as tmp:
        Path(tmp).write_text("half")
        raise RuntimeError
    assert target.read_text() == "old\n" and [p.name for p in tmp_path.iterdir()] == ["episodes.csv"]


@pytest.mark.slow
def test_two_sweeps_into_one_results_directory(tmp_path):
    """Two ``benchmark.py -m`` sweeps of the same jobs at once (force=true) into one results directory: both
    exit 0 and every job's files are whole (the metadata parses, the CSV has its rows)."""
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "OMP_NUM_THREADS": "1"}
    grids = "[{n_uavs:[3],n_tasks:[2],complexity:[0.5]}]"
    cmd = [
        sys.executable, str(ROOT / "scripts" / "benchmark.py"), "-m", "experiment=completion",
        "variant=greedy,nearest,resource", "seed=0", "force=true", f"results_dir={tmp_path / 'res'}",
        "bench.n_eval_seeds=1", f"bench.grids={grids}", f"hydra.sweep.dir={tmp_path / 'sweep'}",
    ]  # fmt: skip
    pipe = subprocess.PIPE
    procs = [subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=pipe, stderr=pipe, text=True) for _ in range(2)]
    for p in procs:
        _, err = p.communicate(timeout=600)
        assert p.returncode == 0, err[-2000:]
    for job in ("greedy-s0", "nearest-s0", "resource-s0"):
        d = tmp_path / "res" / "completion" / job
        assert json.loads((d / "metadata.json").read_text())["job"] == job
        assert len((d / "episodes.csv").read_text().splitlines()) == 2  # header + 1 episode
        assert not [p for p in d.iterdir() if p.name.startswith(".")]
