"""A newcomer's first hour (issue 12): env registration on ``import dualgraph``, one call from an env
observation to an env action, inference threads, the scripts' messages and outputs, generic figures."""

from __future__ import annotations

import csv
import importlib.util
import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from dualgraph import generate_scenario

ROOT = Path(__file__).resolve().parents[1]
CKPT = ROOT / "checkpoints" / "default.pt"


def run(args: list[str], cwd: Path = ROOT, timeout: int = 300) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONHASHSEED": "0", "MPLBACKEND": "Agg"}
    return subprocess.run(args, capture_output=True, text=True, cwd=cwd, timeout=timeout, env=env)


def one_error_line(p: subprocess.CompletedProcess, *needles: str) -> str:
    """Exit code 2 and exactly one stderr line, containing every needle."""
    lines = [ln for ln in p.stderr.splitlines() if ln.strip()]
    assert p.returncode == 2, (p.returncode, p.stderr[-2000:])
    assert len(lines) == 1 and "Traceback" not in p.stderr, p.stderr[-2000:]
    for n in needles:
        assert n in lines[0], lines[0]
    return lines[0]


# ---------------------------------------------------------------------------------------------- env id
@pytest.mark.parametrize(
    "first",
    ["import dualgraph\nimport gymnasium as gym", "import gymnasium as gym\nimport dualgraph"],
    ids=["dualgraph-first", "gymnasium-first"],
)
def test_import_dualgraph_alone_registers_the_env(first):
    code = (
        "import sys\n"
        f"{first}\n"
        "env = gym.make('dualgraph/UAVTaskAllocation-v0', n_uavs=3, n_tasks=2)\n"
        "obs, info = env.reset(seed=0)\n"
        "print(info['n_tasks'], 'dualgraph.env.environment' in sys.modules)\n"
    )
    p = run([sys.executable, "-c", code], timeout=120)
    assert p.returncode == 0, p.stderr[-2000:]
    assert p.stdout.split() == ["2", "True"]


def test_import_dualgraph_does_not_import_gymnasium():
    code = "import sys, dualgraph\nprint([m for m in ('gymnasium', 'torch') if m in sys.modules])"
    p = run([sys.executable, "-c", code], timeout=60)
    assert p.returncode == 0 and p.stdout.strip() == "[]", p.stdout + p.stderr


def test_root_env_id_matches_the_env_module():
    import dualgraph
    from dualgraph.env import ENV_ID

    assert dualgraph.ENV_ID == ENV_ID


# ---------------------------------------------------------------------------------------------- obs -> action
@pytest.fixture(scope="module")
def policy():
    from dualgraph.nn.policy import DualGraphPolicy

    return DualGraphPolicy.from_checkpoint(str(CKPT))


def _episode(policy, seed: int) -> tuple[float, list[dict]]:
    """The README loop, to the end of the episode."""
    import gymnasium as gym

    import dualgraph  # noqa: F401  (registers the env id)

    env = gym.make("dualgraph/UAVTaskAllocation-v0", n_uavs=5, n_tasks=(1, 6), reconfigure=True)
    obs, _ = env.reset(seed=seed)
    total, actions, done = 0.0, [], False
    while not done:
        action = policy.act_env(obs)
        assert env.action_space.contains(action)
        actions.append(action)
        obs, reward, terminated, truncated, _ = env.step(action)
        total += float(reward)
        done = terminated or truncated
        assert len(actions) <= 6
    env.close()
    return total, actions


def test_readme_loop_reset_act_env_step(policy):
    total, actions = _episode(policy, seed=0)
    assert math.isfinite(total) and actions
    again, actions2 = _episode(policy, seed=0)  # greedy K = 1 by default: deterministic
    assert again == total
    assert all(
        all(np.array_equal(a[k], b[k]) for k in ("assign", "topology", "split"))
        for a, b in zip(actions, actions2, strict=True)
    )


def test_act_env_is_the_greedy_act_and_forward(policy):
    import gymnasium as gym

    import dualgraph  # noqa: F401

    env = gym.make("dualgraph/UAVTaskAllocation-v0", n_uavs=5, n_tasks=6)
    obs, _ = env.reset(seed=3)
    action = policy.act_env(obs)
    old, _ = policy.act(obs, mode="greedy", k=1)  # the old call stays reachable
    ref = old.to_env()[0]
    called = policy(obs)
    for k in ("assign", "topology", "split"):
        assert np.array_equal(action[k], ref[k]) and np.array_equal(called[k], ref[k])
    assert action["assign"].dtype == np.int64 and action["split"].shape == (6, 5)
    batched = {k: np.stack([v, v]) for k, v in obs.items()}
    both = policy.act_env(batched)
    assert isinstance(both, list) and len(both) == 2
    assert all(np.array_equal(both[1][k], ref[k]) for k in ref)


def readme_snippet() -> str:
    """The first Python block of the README's "Using it" section."""
    text = (ROOT / "README.md").read_text()
    part = text[text.index("## Using it") :]
    return part[part.index("```python\n") + 10 : part.index("```\n", part.index("```python\n") + 10)]


def test_readme_snippet_runs_and_prints(tmp_path):
    code = readme_snippet()
    loop = ("obs, info = env.reset(seed=0)", "env.step(policy.act_env(obs))", "import gymnasium as gym  ")
    assert all(line in code for line in loop)
    assert "import dualgraph.env" not in code  # `import dualgraph` is enough for gym.make
    script = tmp_path / "snippet.py"
    script.write_text(code.replace("eval_seeds(20)", "eval_seeds(1)"))  # 3 episodes per method, not 60
    p = run([sys.executable, str(script)], timeout=300)
    assert p.returncode == 0, p.stderr[-3000:]
    out = p.stdout.splitlines()
    assert out[0].startswith("mean split: makespan ") and out[1].startswith("episode (policy, env seed 0): ")
    assert [ln.split(":")[0].strip() for ln in out[2:]] == ["policy", "greedy"]


# ---------------------------------------------------------------------------------------------- threads
def test_inference_pins_threads_and_restores_them(policy, monkeypatch):
    from dualgraph.nn.method import PolicyMethod

    seen: list[int] = []
    real_act = type(policy).act

    def spy(self, *a, **kw):
        seen.append(torch.get_num_threads())
        return real_act(self, *a, **kw)

    old = torch.get_num_threads()
    monkeypatch.setattr(type(policy), "act", spy)
    try:
        torch.set_num_threads(2)
        sc = generate_scenario(np.random.default_rng(0), 5, 4, 0.5)
        PolicyMethod(policy).decide(sc)
        PolicyMethod(policy, threads=None).decide(sc)
        from dualgraph.env.observation import build_observation, obs_static
        from dualgraph.physics.timeline import Timeline

        obs = build_observation(obs_static(sc, 4, 5), Timeline(sc))
        policy.act_env(obs)
        policy.act_env(obs, threads=None)
        assert seen == [1, 2, 1, 2]
        assert torch.get_num_threads() == 2  # restored after each call
    finally:
        torch.set_num_threads(old)


def test_threads_do_not_change_decisions(policy):
    from dualgraph.nn.method import PolicyMethod

    for seed in range(3):
        sc = generate_scenario(np.random.default_rng(seed), 5, 6, 0.5)
        assert PolicyMethod(policy).decide(sc) == PolicyMethod(policy, threads=None).decide(sc)


@pytest.mark.parametrize("bad", [0, -1, 1.5, True])
def test_bad_threads_are_rejected(policy, bad):
    from dualgraph.nn.method import PolicyMethod

    with pytest.raises(ValueError, match="threads"):
        PolicyMethod(policy, threads=bad)
    obs = {"task_features": np.zeros((1, 1))}
    with pytest.raises(ValueError, match="threads"):
        policy.act_env(obs, threads=bad)


# ---------------------------------------------------------------------------------------------- evaluate.py
EVALUATE = [sys.executable, str(ROOT / "scripts" / "evaluate.py")]
TINY = ["--seeds-per-cell", "1", "--modes", "greedy:1:predictor", "--baselines", "greedy", "--no-oracle"]


def _evaluate_in_process(capsys, *args: str) -> str:
    """``scripts/evaluate.py ARGS`` in this process: exit code 2 and one stderr line (returned)."""
    spec = importlib.util.spec_from_file_location("evaluate_script", ROOT / "scripts" / "evaluate.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.main(list(args)) == 2
    err = capsys.readouterr().err
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1, err
    return lines[0]


@pytest.mark.parametrize("kind", ["missing", "garbage", "directory", "empty", "text"])
def test_evaluate_bad_checkpoint_is_one_line(tmp_path, capsys, kind):
    path = tmp_path / "x.pt"
    if kind == "garbage":
        path.write_bytes(b"\x00\xffnot a checkpoint")
    elif kind == "directory":
        path.mkdir()
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "text":
        path.write_text("model: attention\n")
    line = _evaluate_in_process(capsys, "--checkpoint", str(path), *TINY, "--out", str(tmp_path / "q.csv"))
    assert line.startswith(f"error: --checkpoint: {path}: ")
    assert not (tmp_path / "q.csv").exists()


def test_evaluate_refuses_to_overwrite_and_bad_arguments(tmp_path, capsys):
    out = tmp_path / "quality.csv"
    out.write_text("committed\n")
    line = _evaluate_in_process(capsys, "--checkpoint", str(CKPT), *TINY, "--out", str(out))
    assert "--out" in line and "exists" in line and "--overwrite" in line
    assert out.read_text() == "committed\n"
    line = _evaluate_in_process(capsys, "--checkpoint", str(CKPT), "--modes", "greedy:x:predictor")
    assert "--modes" in line and "K must be" in line
    line = _evaluate_in_process(capsys, "--checkpoint", str(CKPT), "--modes", "greedy:1:predictor:ahead")
    assert "--modes" in line and "PLAN must be" in line and "rollout" in line
    line = _evaluate_in_process(
        capsys, "--checkpoint", str(CKPT), "--baselines", "nope", "--out", str(out) + "2"
    )
    assert "--baselines" in line and "nope" in line
    line = _evaluate_in_process(capsys, "--checkpoint", str(CKPT), "--out", str(tmp_path))
    assert "--out" in line and "directory" in line
    assert not (tmp_path / "other.csv").exists()


def test_evaluate_writes_its_own_run_folder(tmp_path):
    p = run([*EVALUATE, "--checkpoint", str(CKPT), *TINY], cwd=tmp_path)
    assert p.returncode == 0, p.stderr[-3000:]
    found = sorted((tmp_path / "outputs" / "evaluate").glob("*/*/quality.csv"))
    assert len(found) == 1
    run_dir = found[0].parent
    assert (run_dir / "table.txt").read_text().strip().splitlines()[-1].startswith("greedy")
    rel = str(run_dir.relative_to(tmp_path))
    assert p.stdout.splitlines()[0].startswith("writing the episodes to " + rel)
    with open(found[0], newline="") as fh:
        methods = {r["method"] for r in csv.DictReader(fh)}
    assert methods == {"policy[greedy,K=1,pred]", "greedy"}


# ---------------------------------------------------------------------------------------------- train.py
def _train_module():
    spec = importlib.util.spec_from_file_location("train_script", ROOT / "scripts" / "train.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_train_grid_notes_say_when_the_grid_does_not_follow_env():
    from omegaconf import OmegaConf

    mod = _train_module()
    cfg = OmegaConf.create(
        {
            "env": {"n_uavs": 5, "n_tasks": [1, 6], "complexity": [0.05, 0.95]},
            "eval": {"n_seeds": 2, "n_tasks": [2, 4, 6], "complexity": [0.25, 0.75], "mode": "greedy", "k": 1,
                     "baselines": ["greedy"]},
        }
    )  # fmt: skip
    assert mod.grid_notes(cfg) == []
    assert "(12 episodes per method)" in mod.grid_text(cfg)
    cfg.env.n_tasks = [1, 10]
    (note,) = mod.grid_notes(cfg)
    assert "does not follow env.n_tasks = [1, 10]" in note
    cfg.env.n_tasks, cfg.env.complexity = 4, 0.5
    notes = mod.grid_notes(cfg)
    assert len(notes) == 2 and "env.complexity" in notes[1]


def test_train_logs_grid_selection_and_resume(tmp_path):
    run_dir = tmp_path / "run"
    base = [sys.executable, str(ROOT / "scripts" / "train.py"), "train=quick", "eval.n_seeds=1",
            "eval.n_tasks=[2]", "eval.complexity=[0.5]", "progress=false"]  # fmt: skip
    p = run([*base, "env.n_tasks=[1,3]", "+train.validate_seeds=1", f"hydra.run.dir={run_dir}"])
    assert p.returncode == 0, p.stderr[-3000:]
    log = (run_dir / "train.log").read_text()
    assert f"run directory {run_dir}" in log
    assert "evaluation grid: N = 5, M = [2], C = [0.5], 1 test seeds per cell" in log
    assert "does not follow env.n_tasks = [1, 3]" in log
    assert "stage 3 kept update 2 of 2" in log and "final checkpoint" in log
    assert "policy" in log and "greedy" in log  # the evaluation table

    again = tmp_path / "again"
    p = run([*base, f"resume={run_dir / 'checkpoint.pt'}", f"hydra.run.dir={again}"])
    assert p.returncode == 0, p.stderr[-3000:]
    log = (again / "train.log").read_text()
    assert "this run trains nothing" in log and "training wall time" in log

    p = run([*base, f"resume={tmp_path / 'missing.pt'}", f"hydra.run.dir={tmp_path / 'bad'}"])
    one_error_line(p, "resume", "missing.pt")
    (tmp_path / "text.pt").write_text("not a checkpoint\n")
    p = run([*base, f"resume={tmp_path / 'text.pt'}", f"hydra.run.dir={tmp_path / 'bad2'}"])
    one_error_line(p, "resume", "text.pt", "cannot load")


# ---------------------------------------------------------------------------------------------- bench_core
def test_bench_core_documents_quick_and_its_time():
    p = run([sys.executable, str(ROOT / "scripts" / "bench_core.py"), "--help"], timeout=60)
    assert p.returncode == 0 and "--quick" in p.stdout and "about 4 min" in p.stdout


# ---------------------------------------------------------------------------------------------- figures
def _write(path: Path, rows: list[dict]) -> None:
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=list(rows[0]))
        w.writeheader()
        w.writerows(rows)


@pytest.fixture
def fake_completion(tmp_path) -> Path:
    """Episodes and summary of four methods, one of them a label no list knows, one far behind HEFT."""
    offsets = {"HEFT": 0.0, "Proposed": 0.5, "Proposed (recipe B)": -0.3, "Random": 20.0}
    rng = np.random.default_rng(0)
    eps, summ = [], []
    for m, c in [(2, 0.5), (4, 0.5), (6, 0.5), (6, 0.25)]:
        base = 10 + 2 * m + rng.normal(0, 1, 5)
        for name, off in offsets.items():
            vals = base + off
            for seed, v in enumerate(vals):
                eps.append({"method": name, "seed": seed, "n_uavs": 5, "n_tasks": m, "complexity": c,
                            "makespan": v, "n_success": m})  # fmt: skip
            row = {"method": name, "n_uavs": 5, "n_tasks": m, "complexity": c}
            for k, v in (("makespan", vals), ("n_success", np.full(5, m))):
                row |= {f"{k}_mean": v.mean(), f"{k}_lo": v.mean() - 1, f"{k}_hi": v.mean() + 1}
            summ.append(row)
    _write(tmp_path / "episodes.csv", eps)
    _write(tmp_path / "summary.csv", summ)
    return tmp_path


def test_completion_figure_draws_new_labels_and_paired_panels(fake_completion):
    from dualgraph.experiments import plotting

    fig = plotting.fig_completion(fake_completion)
    axes = fig.get_axes()
    assert len(axes) == 8
    top = {t.get_text() for t in fig.legends[0].get_texts()}
    assert {"HEFT", "Proposed", "Proposed (recipe B)", "Random"} <= top
    diff = set(axes[4].get_legend_handles_labels()[1])
    assert diff == {"Proposed", "Proposed (recipe B)"}  # Random is far behind: left out and named
    assert "Random" in fig.subfigs[1]._suptitle.get_text()
    kept, out = plotting.split_by_gap(plotting._rows(fake_completion / "episodes.csv"), "HEFT")
    assert kept == ["Proposed", "Proposed (recipe B)"] and out == ["Random"]
    rows = plotting.paired_rows(plotting._rows(fake_completion / "episodes.csv"), "HEFT", kept, ("makespan",))
    b = [r for r in rows if r["method"] == "Proposed (recipe B)"]
    assert len(b) == 4 and all(abs(r["d_makespan_mean"] + 0.3) < 1e-9 for r in b)


def test_oracle_gap_figure_is_not_scaled_by_weak_methods(tmp_path):
    from dualgraph.experiments import plotting

    rows = []
    for name, gap in (("Proposed", 0.03), ("New label", 0.05), ("Random", 0.95)):
        for m in (2, 4, 6):
            rows.append({"method": name, "n_uavs": 5, "n_tasks": m, "complexity": 0.5, "n": 10,
                         "makespan_gap_mean": gap, "makespan_gap_ci": 0.01, "success_diff_mean": 0.0,
                         "success_diff_ci": 0.0})  # fmt: skip
    _write(tmp_path / "oracle_gap.csv", rows)
    fig = plotting.fig_oracle_gap(tmp_path)
    labels = {
        line.get_label() for line in fig.get_axes()[0].get_lines() if not line.get_label().startswith("_")
    }
    assert labels == {"Proposed", "New label"}
    assert "Random (95 %)" in fig._suptitle.get_text()
    assert fig.get_axes()[0].get_ylim()[1] < 20  # percent: the scale is the kept methods'


def test_reward_curves_are_medians_with_seed_lines(tmp_path):
    from dualgraph.experiments import plotting

    rows = []
    for seed, level in enumerate((1.0, 2.0, -4.0)):  # one collapsed seed
        for step in range(1, 6):
            rows.append({"stage": "joint_rl", "step": step * 128, "reward": level, "label": "Proposed",
                         "train_seed": seed, "tags": "baselines", "rounds": 5})  # fmt: skip
    steps, med, seeds = plotting.median_curves(rows)["Proposed"]
    assert len(seeds) == 3 and np.allclose(med, 1.0)  # the median ignores the collapsed seed
    _write(tmp_path / "curves.csv", rows)
    fig = plotting.fig_reward_convergence(tmp_path)
    ax = fig.get_axes()[1]
    assert len(ax.get_lines()) >= 4  # three seed lines and the median
    key = {t.get_text() for t in fig.legends[0].get_texts()}
    assert any("median" in k for k in key) and any("one training seed" in k for k in key)


def test_trajectories_figure_has_a_legend_for_arrows_and_circles(tmp_path, monkeypatch):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from dualgraph.experiments.application import decide, plot_trajectories
    from dualgraph.language import build_scenario, text_to_graph
    from dualgraph.physics.control.execution import execute
    from dualgraph.physics.timeline.simulate import simulate

    graph = text_to_graph("A at (20, 30); then B at (50, 60); C at (10, 80) after A and B", None)
    sc = build_scenario(graph, n_uavs=3, rng=np.random.default_rng(0))
    dec, _ = decide(sc, "greedy", None)
    ex = execute(sc, dec, simulate(sc, dec))
    closed = []
    monkeypatch.setattr(plt, "close", lambda fig: closed.append(fig))
    plot_trajectories(str(tmp_path / "t.png"), graph, sc, dec, ex)
    texts = {t.get_text() for t in closed[0].axes[0].get_legend().get_texts()}
    assert {"UAV 0", "start position"} <= texts
    assert any("dependency" in t for t in texts) and any("sensing UAV" in t for t in texts)
    assert (tmp_path / "t.png").stat().st_size > 0


# ------------------------------------------------------------------------------------------ plan="rollout"
def test_rollout_plan_is_never_worse_held_to_the_end(policy):
    """``plan="rollout"``: the returned decision, held to the end, is at least as good as the epoch
    decision (both simulated), it is a valid decision, and with one task it is the epoch's."""
    from dualgraph import generate_scenario
    from dualgraph.nn.method import PolicyMethod
    from dualgraph.physics.timeline import Timeline

    epoch, roll = PolicyMethod(policy), PolicyMethod(policy, plan="rollout")
    changed = 0
    for seed in range(6):
        sc = generate_scenario(np.random.default_rng(seed), n_uavs=5, n_tasks=6, complexity=0.6)
        a, b = epoch.decide(sc), roll.decide(sc)
        tl = Timeline(sc)
        assert roll._held(sc, tl, b) <= roll._held(sc, tl, a)  # rank keys: smaller is better
        changed += a != b
        b.validate(sc)
    assert changed >= 1  # the compiled plan wins somewhere (on 2 of these 6 with the shipped checkpoint)
    one = generate_scenario(np.random.default_rng(0), n_uavs=5, n_tasks=1, complexity=0.5)
    assert roll.decide(one) == epoch.decide(one)


def test_rollout_plan_mid_episode_keeps_started_tasks(policy):
    from dualgraph.env import UAVTaskAllocationEnv
    from dualgraph.nn.method import PolicyMethod

    env = UAVTaskAllocationEnv(n_uavs=5, n_tasks=6, reconfigure=True)
    env.reset(seed=4)
    roll = PolicyMethod(policy, plan="rollout")
    env.step(roll.act(env))
    tl = env.timeline
    started = [m for m in range(6) if m not in tl.unstarted]
    dec = roll.decide(env.scenario, tl)
    assert started and all(dec.assign[m] == tl.assign[m] for m in started)
    with pytest.raises(ValueError, match="plan"):
        PolicyMethod(policy, plan="lookahead")


def test_search_plans_improve_on_the_epoch_decision(policy):
    """``plan="search"``: held to the end, never worse than the epoch decision; ``search_heft`` (the same
    search also from HEFT's start) never worse than either the epoch decision or the ``local_search``
    baseline (which searches from HEFT's start alone)."""
    from dualgraph import generate_scenario
    from dualgraph.baselines import make_method
    from dualgraph.nn.method import PolicyMethod
    from dualgraph.physics.timeline import Timeline

    epoch, srch = PolicyMethod(policy), PolicyMethod(policy, plan="search")
    both, ls = PolicyMethod(policy, plan="search_heft"), make_method("local_search")
    better = 0
    for seed in range(4):
        sc = generate_scenario(np.random.default_rng(seed), n_uavs=5, n_tasks=5, complexity=0.5)
        tl = Timeline(sc)
        a, b, c, d = epoch.decide(sc), srch.decide(sc), both.decide(sc), ls.decide(sc)
        b.validate(sc)
        assert srch._held(sc, tl, b) <= srch._held(sc, tl, a)  # rank keys: smaller is better
        assert both._held(sc, tl, c) <= min(both._held(sc, tl, a), both._held(sc, tl, d))
        better += srch._held(sc, tl, b) < srch._held(sc, tl, a)
    assert better >= 1
