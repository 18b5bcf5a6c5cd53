"""What a person sees of a training run: TensorBoard tags with CleanRL's names and one step per stage, the
HParams record of train.py, and progress bars that are quiet in CI and without a terminal."""

from __future__ import annotations

import importlib.util
import io
import math
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from dualgraph.nn.policy import PolicyConfig
from dualgraph.rl.ppo import PPOConfig
from dualgraph.rl.progress import progress_bar, progress_enabled
from dualgraph.rl.stages import TrainConfig, Trainer

ROOT = Path(__file__).resolve().parents[1]
CLEANRL = (
    "charts/episodic_return", "charts/episodic_length", "charts/SPS", "charts/learning_rate",
    "losses/policy_loss", "losses/value_loss", "losses/entropy", "losses/old_approx_kl", "losses/approx_kl",
    "losses/clipfrac", "losses/explained_variance",
)  # fmt: skip


def load_script(name: str):
    spec = importlib.util.spec_from_file_location(f"script_{name}", ROOT / "scripts" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_rl_stages_log_cleanrl_names_at_the_global_step(tmp_path):
    logged: list[tuple[str, float, int]] = []
    tc = TrainConfig(
        pretrain_rollouts=1, pretrain_epochs=2, assign_updates=2, joint_updates=2, out_dir=str(tmp_path),
        env={"n_uavs": 3, "n_tasks": [1, 3]},
    )  # fmt: skip
    ppo = PPOConfig(n_envs=2, n_steps=3, lr=2e-4)
    tr = Trainer(tc, PolicyConfig(hidden=16, rounds=1), ppo, log=lambda *a: logged.append(a), progress=False)
    tr.run()
    tags = {t for t, _, _ in logged}
    for stage in ("assign_rl", "joint_rl"):
        assert {f"{stage}/{t}" for t in CLEANRL} <= tags, sorted(tags)
    rl = [(t, v, s) for t, v, s in logged if t.startswith(("assign_rl/", "joint_rl/"))]
    steps = sorted({s for _, _, s in rl})
    assert steps == [6, 12, 18, 24]  # decisions: 2 envs x 3 steps per update, continued into stage 3
    by = {(t, s): v for t, v, s in rl}
    assert by["assign_rl/charts/learning_rate", 6] == pytest.approx(2e-4)
    assert by["joint_rl/charts/SPS", 24] > 0
    lengths = [v for (t, _), v in by.items() if t.endswith("episodic_length")]
    assert lengths and all(1.0 <= v <= 3.0 for v in lengths)  # at most M decisions per episode
    kl = [(by[f"{st}/losses/old_approx_kl", s], s) for st in ("assign_rl", "joint_rl") for s in steps
          if (f"{st}/losses/old_approx_kl", s) in by]  # fmt: skip
    assert len(kl) == 4 and all(math.isfinite(v) for v, _ in kl)
    pre = sorted(s for t, _, s in logged if t == "pretrain/losses/pred")
    assert pre == [0, 1]  # stage 1's step: the fitting epoch


def test_curve_rows_read_the_cleanrl_return_as_the_reward(tmp_path):
    from dualgraph.experiments.store import curve_rows

    rows = curve_rows({("joint_rl/charts/episodic_return", 64): 1.5, ("joint_rl/losses/approx_kl", 64): 0.01})
    assert rows[0]["reward"] == 1.5 and rows[0]["approx_kl"] == 0.01


def test_train_hparams_are_flat_scalars_and_the_evaluation_is_their_metric():
    train = load_script("train")
    cfg = {"env": {"n_uavs": 5, "n_tasks": [1, 6]}, "resume": None, "split": "learn", "lr": 1e-4}
    hp = train.hparams(cfg)
    assert hp == {"env.n_uavs": 5, "env.n_tasks": "[1, 6]", "resume": "None", "split": "learn", "lr": 1e-4}
    rows = [
        {"method": m, **{f"{k}_mean": float(i) for k in ("makespan", "n_success", "objective", "reward",
                                                          "decision_time")}}
        for i, m in enumerate(("policy", "greedy"))
    ]  # fmt: skip
    metrics = train.eval_metrics(rows)
    assert metrics["eval/policy/makespan"] == 0.0 and metrics["eval/greedy/decision_time"] == 1.0
    assert len(metrics) == 10


# ---------------------------------------------------------------------------------------------- progress
class _Tty(io.StringIO):
    def isatty(self) -> bool:
        return True


def test_progress_is_quiet_when_asked_in_ci_and_without_a_terminal(monkeypatch):
    monkeypatch.setattr(sys, "stderr", _Tty())
    monkeypatch.delenv("CI", raising=False)
    assert progress_enabled(True) and not progress_enabled(False)
    for value in ("true", "1", "yes"):
        monkeypatch.setenv("CI", value)
        assert not progress_enabled(True)
    monkeypatch.setenv("CI", "false")
    assert progress_enabled(True)
    monkeypatch.setattr(sys, "stderr", io.StringIO())  # a pipe or a log file
    assert not progress_enabled(True)


def test_progress_bar_draws_with_an_eta_on_a_terminal(monkeypatch):
    tty = _Tty()
    monkeypatch.setattr(sys, "stderr", tty)
    monkeypatch.delenv("CI", raising=False)
    bar = progress_bar(4, "labelling", unit="episode")
    for _ in range(4):
        bar.update(1)
    bar.close()
    text = tty.getvalue()
    assert "labelling" in text and "4/4" in text and "<" in text  # tqdm's "elapsed<remaining"
    monkeypatch.setenv("CI", "true")
    quiet = _Tty()
    monkeypatch.setattr(sys, "stderr", quiet)
    bar = progress_bar(4, "labelling")
    bar.update(4)
    bar.close()
    assert quiet.getvalue() == ""


@pytest.mark.parametrize("jobs", [1, 2])
def test_labelling_reports_each_episode_and_gives_the_same_labels(jobs):
    from dualgraph.rl.imitation import collect

    env = {"n_uavs": 2, "n_tasks": [1, 2]}
    ticks: list[int] = []
    seeds = [3, 5, 8, 13, 21]
    with_bar = collect(env, seeds, None, jobs, torch_seed=0, progress=ticks.append)
    plain = collect(env, seeds, None, jobs, torch_seed=0)
    assert sum(ticks) == len(seeds)
    assert len(with_bar) == len(plain) > 0
    assert all(np.array_equal(a, b, equal_nan=True) for a, b in zip(with_bar.q, plain.q, strict=True))


def test_imitation_shows_a_bar_per_labelling_and_fitting_phase():
    from dualgraph.nn.policy import DualGraphPolicy
    from dualgraph.rl.imitation import ImitationConfig, imitate

    bars: list[tuple[str, int, str, list[int]]] = []

    class Bar:
        def __init__(self, total, desc, unit):
            self.record = (desc, total, unit, [])
            bars.append(self.record)

        def update(self, n):
            self.record[3].append(n)

        def close(self):
            pass

    cfg = ImitationConfig(episodes=3, rounds=1, val_episodes=2, epochs=2, jobs=1)
    torch.manual_seed(0)
    imitate(
        DualGraphPolicy(hidden=16, rounds=1), {"n_uavs": 2, "n_tasks": [1, 2]}, cfg,
        np.random.default_rng(0), torch.Generator().manual_seed(0), 1000, bar=Bar,
    )  # fmt: skip
    assert [(d.split(":")[-1].split()[0], t, u) for d, t, u, _ in bars] == [
        ("labelling", 2, "episode"), ("labelling", 3, "episode"), ("fitting", 2, "epoch"),
        ("labelling", 3, "episode"), ("fitting", 2, "epoch"),
    ]  # fmt: skip
    assert all(sum(ticks) == total for _, total, _, ticks in bars)


# ---------------------------------------------------------------------------------------------- sweeps
def test_sweep_job_count_follows_the_basic_sweepers_rule():
    from omegaconf import OmegaConf

    from dualgraph.experiments.sweep_progress import count_jobs, eta_text

    cfg = OmegaConf.create(
        {"hydra": {"sweeper": {"params": {"variant": "a,b,c", "seed": "0,1"}},
                   "overrides": {"task": ["seed=0,1,2,3", "train=quick"]}}}
    )  # fmt: skip
    assert count_jobs(cfg) == 12  # the command line's seed wins over the params'
    assert eta_text(0, 4, 10.0).endswith("ETA ?")
    assert eta_text(1, 4, 10.0) == "1/4 jobs, 0:00:10 elapsed, ETA 0:00:30"


def test_a_sweep_prints_one_line_per_job_with_the_eta(tmp_path):
    import os
    import subprocess

    env = {**os.environ, "PYTHONPATH": str(ROOT / "src"), "CI": "true"}
    p = subprocess.run(
        [sys.executable, str(ROOT / "scripts" / "benchmark.py"), "-m", "experiment=task_graphs", "seed=0,1",
         f"results_dir={tmp_path / 'res'}", f"hydra.sweep.dir={tmp_path / 'sweep'}"],
        capture_output=True, text=True, timeout=300, cwd=ROOT, env=env,
    )  # fmt: skip
    assert p.returncode == 0, p.stderr[-2000:]
    lines = [x for x in p.stdout.splitlines() if x.startswith("sweep:")]
    assert lines[0] == f"sweep: 2 jobs -> {tmp_path / 'sweep'}"
    assert "1/2 jobs" in lines[1] and "ETA" in lines[1] and "seed=0" in lines[1]
    assert "2/2 jobs" in lines[2] and lines[2].endswith("ETA 0:00:00")
