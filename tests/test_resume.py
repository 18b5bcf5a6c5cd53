"""Exact resume (issue 22): a training killed at any point and resumed from its last checkpoint ends with
the same weights (and evaluation) as the uninterrupted run with the same seed; the model store never keeps
a key whose weights differ from what the key promises."""

from __future__ import annotations

import dataclasses
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
import torch

from dualgraph.nn.policy import PolicyConfig
from dualgraph.physics.errors import ValidationError
from dualgraph.rl.checkpoint import CheckpointError, load_checkpoint
from dualgraph.rl.ppo import PPOConfig
from dualgraph.rl.stages import TrainConfig, Trainer

ROOT = Path(__file__).resolve().parents[1]


class Killed(Exception):
    """Stands for the process being killed at a logged step."""


def tiny(out_dir: Path, baseline: str = "critic", **kw) -> tuple[TrainConfig, PolicyConfig, PPOConfig]:
    env = {"n_uavs": 3, "n_tasks": [1, 3], "complexity": [0.2, 0.8]}
    tc = TrainConfig(
        seed=3, pretrain_rollouts=1, pretrain_epochs=1, assign_updates=1, joint_updates=3, checkpoint_every=2,
        validate_seeds=1, validate_n_tasks=(2,), validate_complexity=(0.5,), select_initial=True,
        out_dir=str(out_dir), env=env, **kw,
    )  # fmt: skip
    pc = PolicyConfig(hidden=16, rounds=1, layers=1, heads=2)
    group = {"baseline": "shared", "group_size": 2} if baseline == "shared" else {}
    return tc, pc, PPOConfig(n_envs=2, n_steps=2, epochs=1, minibatches=1, **group)


def weights(policy) -> dict[str, torch.Tensor]:
    return {k: v.detach().clone() for k, v in policy.state_dict().items()}


def run_killed(out_dir: Path, baseline: str, kill_at: int | None) -> Trainer:
    """Train; with ``kill_at``, raise at the ``kill_at``-th logged scalar, then resume from the checkpoint
    (again and again if it is killed before the first checkpoint: then it starts over)."""
    tc, pc, ppo = tiny(out_dir, baseline)
    calls = [0]

    def log(tag, value, step):
        calls[0] += 1
        if kill_at is not None and calls[0] == kill_at:
            raise Killed

    try:
        t = Trainer(tc, pc, ppo, log=log, progress=False)
        t.run()
        t.resumed_from = None
        return t
    except Killed:
        pass
    ck = out_dir / "checkpoint.pt"
    t = Trainer(tc, pc, ppo, resume=str(ck) if ck.exists() else None, progress=False)
    t.resumed_from = load_checkpoint(str(ck))["stage"] if ck.exists() else None
    t.run()
    return t


@pytest.mark.parametrize("baseline", ["critic", pytest.param("shared", marks=pytest.mark.slow)])
def test_killed_and_resumed_training_ends_with_the_same_weights(tmp_path, baseline):
    torch.set_num_threads(1)
    ref = run_killed(tmp_path / "ref", baseline, None)
    ref_w = weights(ref.policy)
    resumed = []
    # killed in stage 2 (last checkpoint: pretrain's), early in stage 3 (stage 2's) and in stage 3's last
    # update (after its first checkpoint and model-selection score)
    for kill_at in (4, 20, 55):
        t = run_killed(tmp_path / f"k{kill_at}", baseline, kill_at)
        resumed.append(t.resumed_from)
        assert t.step == ref.step
        w = weights(t.policy)
        assert w.keys() == ref_w.keys()
        diff = [k for k in w if not torch.equal(w[k], ref_w[k])]
        assert not diff, f"killed at log call {kill_at}: {len(diff)} tensors differ, e.g. {diff[:2]}"
        assert t.selection == ref.selection
    assert resumed == ["pretrain", "assign_rl", "joint_rl"], resumed


def test_resume_file_with_bad_rng_or_config_is_a_named_error(tmp_path):
    tc, pc, ppo = tiny(tmp_path)
    t = Trainer(dataclasses.replace(tc, joint_updates=0, assign_updates=0), pc, ppo, progress=False)
    path = t.save("pretrain")
    ck = torch.load(path, weights_only=True)
    for key, bad in (("torch_rng", torch.zeros(3, dtype=torch.uint8)), ("numpy_rng", {"state": 1})):
        torch.save({**ck, key: bad}, tmp_path / "bad.pt")
        with pytest.raises(CheckpointError, match=key):
            load_checkpoint(str(tmp_path / "bad.pt"))
    torch.save({**ck, "policy_config": {**ck["policy_config"], "hidden": -1}}, tmp_path / "bad.pt")
    with pytest.raises(CheckpointError, match="policy_config"):
        load_checkpoint(str(tmp_path / "bad.pt"))


def test_store_drops_a_checkpoint_of_other_settings_and_refuses_a_foreign_spec(tmp_path):
    from dualgraph.experiments.store import check_spec, resumable

    tc, pc, ppo = tiny(tmp_path)
    t = Trainer(tc, pc, ppo, progress=False)
    path = Path(t.save("pretrain"))
    assert resumable(path, tc, ppo)
    assert not resumable(path, dataclasses.replace(tc, joint_updates=99), ppo)
    assert not resumable(path, tc, dataclasses.replace(ppo, lr=1e-2))
    (tmp_path / "spec.json").write_text(json.dumps({"seed": 1}))
    check_spec(tmp_path, {"seed": 1})
    with pytest.raises(ValidationError, match="spec.json differs"):
        check_spec(tmp_path, {"seed": 2})


def _train(run_dir: Path, *extra: str) -> subprocess.Popen:
    cmd = [
        sys.executable, str(ROOT / "scripts" / "train.py"), "train=quick", "eval.n_seeds=2", "progress=false",
        f"hydra.run.dir={run_dir}", *extra,
    ]  # fmt: skip
    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "OMP_NUM_THREADS": "1"}
    return subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)


def _result(run_dir: Path) -> tuple[dict, list[dict]]:
    """Final weights and the evaluation's episodes without their wall-clock column (decision time)."""
    import csv

    ck = torch.load(run_dir / "final.pt", weights_only=True)
    with open(run_dir / "evaluation.csv", newline="") as fh:
        rows = [{k: v for k, v in r.items() if not k.startswith("decision_time")} for r in csv.DictReader(fh)]
    return ck["model"], rows


@pytest.mark.slow
def test_train_quick_killed_at_several_points_resumes_exactly(tmp_path):
    """``scripts/train.py train=quick`` killed (SIGKILL) once each checkpoint stage appears, then resumed
    from its checkpoint: the same final weights and evaluation episodes (makespan, completed tasks, reward;
    not the measured decision time) as the uninterrupted run."""
    ref_dir = tmp_path / "ref"
    p = _train(ref_dir)
    assert p.wait(timeout=600) == 0, p.stderr.read()[-2000:]
    ref_w, ref_table = _result(ref_dir)
    for stage in ("pretrain", "assign_rl", "joint_rl"):
        run = tmp_path / f"kill-{stage}"
        p = _train(run)
        deadline = time.time() + 600
        while time.time() < deadline and p.poll() is None:
            ck = run / "checkpoint.pt"
            try:
                if ck.exists() and torch.load(ck, weights_only=True)["stage"] == stage:
                    break
            except Exception:  # noqa: BLE001  (being replaced right now)
                pass
            time.sleep(0.05)
        if p.poll() is None:
            p.send_signal(signal.SIGKILL)
        p.wait()
        again = tmp_path / f"resume-{stage}"
        q = _train(again, f"resume={run / 'checkpoint.pt'}")
        assert q.wait(timeout=600) == 0, q.stderr.read()[-2000:]
        w, table = _result(again)
        assert all(torch.equal(w[k], ref_w[k]) for k in ref_w), f"killed after {stage}: other weights"
        assert table == ref_table and len(table) > 0, f"killed after {stage}"
