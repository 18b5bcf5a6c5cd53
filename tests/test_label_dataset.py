"""Imitation labels on disk (`dualgraph.rl.dataset`, `scripts/make_labels.py`) and fits across sizes."""

from __future__ import annotations

import os
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest
import torch

from dualgraph.evaluation.seeds import TRAIN_SEED_LIMIT
from dualgraph.nn.policy import DualGraphPolicy
from dualgraph.physics.errors import ValidationError
from dualgraph.rl.dataset import ShardSpec, load_dataset, read_shard, shard_paths, write_shard
from dualgraph.rl.imitation import ImitationConfig, Labelled, by_shape, collect, fit, regret_groups

ROOT = Path(__file__).resolve().parents[1]
TINY = dict(n_uavs=3, n_tasks=(1, 3), complexity=(0.2, 0.8), episodes=3, labels="exhaustive")


def test_shard_seeds_are_disjoint_stable_and_split_by_range():
    a0, a1 = ShardSpec(**TINY, shard=0).seeds(), ShardSpec(**TINY, shard=1).seeds()
    assert len(a0) == len(a1) == 3 and not set(a0) & set(a1)
    assert ShardSpec(**TINY, shard=0).seeds() == a0  # a pure function of the spec
    # shard 1 of a stream of 3-episode shards is draws 3..5: the same as the tail of a 6-episode shard 0
    assert ShardSpec(**{**TINY, "episodes": 6}).seeds()[3:] == a1
    half = TRAIN_SEED_LIMIT // 2
    assert all(0 <= s < half for s in a0)
    val = ShardSpec(**TINY, split="val").seeds()
    assert all(half <= s < TRAIN_SEED_LIMIT for s in val)
    assert ShardSpec(**{**TINY, "n_uavs": 4}).seeds() != a0  # another size, another stream


@pytest.mark.parametrize(
    "field,value,why",
    [("split", "test", "must be one of"), ("max_states", -1, ">= 0"), ("n_tasks", (3, 1), "low <= high"),
     ("labels", "best", "must be one of"), ("episodes", 0, ">= 1")],
)  # fmt: skip
def test_shard_spec_names_the_bad_field(field, value, why):
    with pytest.raises(ValidationError, match=why) as e:
        ShardSpec(**{**TINY, field: value})
    assert e.value.field == field


def test_write_read_round_trip_keep_and_refuse(tmp_path):
    spec = ShardSpec(**TINY)
    path, written = write_shard(spec, str(tmp_path))
    assert written and os.path.basename(path) == spec.name + ".npz"
    data, meta = read_shard(path)
    ref = collect(spec.env_kwargs(), spec.seeds(), None, 1, 0, labels=("exhaustive", 4, 1))
    assert len(data) == len(ref) == meta["states"] > 0
    assert meta["seeds"] == spec.seeds() and meta["n_uavs"] == 3
    for o, o_ref, q, q_ref in zip(data.obs, ref.obs, data.q, ref.q, strict=True):
        assert o.keys() == o_ref.keys()
        for k in o:
            np.testing.assert_array_equal(o[k], o_ref[k])
        np.testing.assert_array_equal(q, q_ref)
    mtime = os.path.getmtime(path)
    assert write_shard(spec, str(tmp_path)) == (path, False)  # same spec: kept
    assert os.path.getmtime(path) == mtime
    other = replace(spec, refine=0)  # same file name, another spec
    with pytest.raises(ValidationError, match="another spec"):
        write_shard(other, str(tmp_path))
    assert write_shard(other, str(tmp_path), overwrite=True)[1]
    assert read_shard(path)[1]["refine"] == 0


def test_max_states_labels_the_first_epochs_only():
    env = dict(n_uavs=3, n_tasks=[4, 4], complexity=[0.0, 0.0])
    full = collect(env, [11, 12], None, 1, 0)
    capped = collect(env, [11, 12], None, 1, 0, max_states=1)
    assert max(full.epoch) >= 1  # an episode with more than one epoch
    assert capped.epoch == [0, 0] and capped.episode == [11, 12]
    first = [i for i, e in enumerate(full.epoch) if e < 1]
    for i, j in zip(first, range(2), strict=True):
        np.testing.assert_array_equal(full.q[i], capped.q[j])


def test_a_malformed_shard_names_the_file(tmp_path):
    bad = tmp_path / "train-x.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(ValidationError) as e:
        read_shard(str(bad))
    assert str(bad) in e.value.field and "not a label shard" in str(e.value)
    with pytest.raises(ValidationError, match="holds no train shards"):
        shard_paths([str(tmp_path / "empty*")])


def test_load_dataset_groups_sizes_and_fit_uses_both(tmp_path):
    for n in (3, 4):
        write_shard(ShardSpec(**{**TINY, "n_uavs": n}), str(tmp_path))
        write_shard(ShardSpec(**{**TINY, "n_uavs": n, "split": "val"}), str(tmp_path))
    train, metas = load_dataset([str(tmp_path)])
    val, _ = load_dataset([str(tmp_path)], "val")
    assert len(metas) == 2 and len(train) == 2 and len(val) == 2
    assert {d.obs[0]["uav_mask"].shape for d in train} == {(3,), (4,)}
    assert by_shape(train[0] + train[1])[0].q[0].shape == train[0].q[0].shape
    torch.manual_seed(0)
    pol = DualGraphPolicy(features="heft", split_prior="aware")
    groups = [d.tensors() for d in train]
    before = [regret_groups(pol, [g])[1] for g in groups]
    cfg = ImitationConfig(epochs=15, batch=8)
    fit(pol, train, val, cfg, torch.Generator().manual_seed(0))
    after = [regret_groups(pol, [g])[1] for g in groups]
    assert after[0] < before[0] and after[1] < before[1], (before, after)


def test_fit_of_one_shape_is_the_plain_fit():
    env = dict(n_uavs=3, n_tasks=[1, 3], complexity=[0.2, 0.8])
    data = collect(env, [1, 2, 3, 4, 5], None, 1, 0)
    val = collect(env, [6, 7], None, 1, 1)
    weights = []
    for train in (data, [data], [Labelled([], []), data]):
        torch.manual_seed(0)
        pol = DualGraphPolicy(features="heft", split_prior="aware")
        fit(pol, train, val, ImitationConfig(epochs=3, batch=4), torch.Generator().manual_seed(0))
        weights.append(torch.cat([p.detach().flatten() for p in pol.parameters()]))
    assert torch.equal(weights[0], weights[1]) and torch.equal(weights[0], weights[2])


def _labels(*args: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONHASHSEED": "0"}
    flags = [a for a in args if a.startswith("-")]  # Hydra's flags go before the overrides
    cmd = [sys.executable, str(ROOT / "scripts" / "make_labels.py"), *flags, "progress=false"]
    cmd += [a for a in args if not a.startswith("-")]
    return subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300, env=env)


def test_make_labels_multirun_writes_shards_and_refills_only_missing(tmp_path):
    out = tmp_path / "labels"
    common = ["n_uavs=3", "n_tasks=[1,3]", "episodes=2", "labels=exhaustive", f"out={out}",
              f"hydra.sweep.dir={tmp_path / 'multirun'}"]  # fmt: skip
    p = _labels("-m", "shard=0,1", *common)
    assert p.returncode == 0, p.stderr[-3000:]
    names = sorted(os.listdir(out))
    assert names == ["train-n3-m1-3-seed0-shard0000.npz", "train-n3-m1-3-seed0-shard0001.npz"]
    before, _ = read_shard(str(out / names[0]))
    os.remove(out / names[0])
    p = _labels("-m", "shard=0,1", *common)
    assert p.returncode == 0, p.stderr[-3000:]
    assert "kept" in p.stdout + p.stderr and sorted(os.listdir(out)) == names
    after, _ = read_shard(str(out / names[0]))  # the refilled shard: the same labels (seeded)
    assert len(after) == len(before) and all(
        np.array_equal(a, b, equal_nan=True) for a, b in zip(after.q, before.q)
    )


def test_make_labels_bad_key_is_one_line(tmp_path):
    p = _labels("max_states=-2", f"out={tmp_path}", f"hydra.run.dir={tmp_path / 'run'}")
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "max_states" in lines[0], p.stderr[-2000:]


def test_trainer_fits_disk_data_from_init_weights(tmp_path):
    from dualgraph.nn.checkpoint import CheckpointError
    from dualgraph.nn.policy import PolicyConfig
    from dualgraph.rl.ppo import PPOConfig
    from dualgraph.rl.stages import TrainConfig, Trainer

    write_shard(ShardSpec(**{**TINY, "n_uavs": 4}), str(tmp_path / "d"))
    ck = ROOT / "checkpoints" / "default.pt"
    pc = PolicyConfig(**torch.load(ck, weights_only=True)["policy_config"])
    tc = TrainConfig(imitation_data=(str(tmp_path / "d"),), init_weights=str(ck), imitation_val_episodes=2,
                     imitation_epochs=2, imitation_jobs=1, pretrain_rollouts=1, pretrain_epochs=1,
                     assign_updates=0, joint_updates=0, out_dir=str(tmp_path),
                     env=dict(n_uavs=3, n_tasks=[1, 2]))  # fmt: skip
    tr = Trainer(tc, pc, PPOConfig(n_envs=2, n_steps=2), progress=False)
    start = {k: v.clone() for k, v in tr.policy.state_dict().items()}
    shipped = DualGraphPolicy.from_checkpoint(str(ck)).state_dict()
    assert all(torch.equal(start[k], shipped[k]) for k in shipped)
    hist = tr.imitate()
    assert len(hist) == 1 and hist[0]["states"] > 0  # one round: the disk data alone
    with pytest.raises(CheckpointError, match="init_weights"):
        small = PolicyConfig(hidden=32, heads=4)
        Trainer(replace(tc, init_weights=str(ck)), small, PPOConfig(n_envs=2, n_steps=2), progress=False)


@pytest.mark.parametrize(
    "key,value,why",
    [("imitation_data", ["/nonexistent/labels"], "matches no file"),
     ("init_weights", "/nonexistent.pt", "no such"),
     ("imitation_dagger_epochs", 0, "integer"), ("imitation_lr", 0.0, r"in \(0, 1\]")],
)  # fmt: skip
def test_train_config_names_bad_dataset_keys(key, value, why):
    from dualgraph.experiments.configs import check_train

    with pytest.raises(ValidationError, match=why) as e:
        check_train({key: value})
    assert e.value.field.startswith(f"train.{key}")


def test_train_refuses_init_weights_of_another_model_in_one_line(tmp_path):
    """``train.init_weights`` of another architecture (the paper recipe's checkpoint under the default
    recipe's model) exits 2 with one line before any work."""
    paper = ROOT / "checkpoints" / "paper.pt"
    cmd = [sys.executable, str(ROOT / "scripts" / "train.py"), "progress=false",
           f"train.init_weights={paper}", f"hydra.run.dir={tmp_path}"]  # fmt: skip
    p = subprocess.run(cmd, capture_output=True, text=True, cwd=ROOT, timeout=300)
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2 and len(lines) == 1 and "train.init_weights" in lines[0], p.stderr[-2000:]
