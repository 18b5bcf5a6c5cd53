"""Bad inputs of the scripts and the command line, run as subprocesses with timeouts (issue 22).

Each :class:`Case` is one invocation that must be refused with exit code 2 and one ``error:`` line on
stderr naming ``key`` -- in seconds, before any training, simulation or file output. :func:`classify` sorts
an outcome into ``clean`` (that), ``traceback``, ``hang`` (past the timeout), ``accepted`` (exit 0: a bad
value ran as if it were good) and ``other`` (another exit code or several lines without a traceback).

``python tests/fault_cases.py [--root DIR] [--jobs N]`` runs every case against the checkout ``DIR``
(default: this one) and prints the counts per script and category (the before / after numbers of the
issue); the tests (``tests/test_script_faults.py``) run the same cases.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
from collections import Counter
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
BIG = str(2**70)


@dataclass(frozen=True)
class Case:
    """One bad invocation: ``script`` (``train`` | ``benchmark`` | ``evaluate`` | ``sim3d`` | ``nl2exec`` |
    ``cli``), its arguments (``{tmp}`` is the case's scratch folder, ``{ck}`` the shipped checkpoint) and the
    text the error line must contain."""

    script: str
    args: tuple[str, ...]
    key: str
    timeout: float = 180.0  # generous: a loaded machine; a hang (the old sim.hz=1e9) is unbounded
    fast: bool = False  # also in the default (fast) test run

    @property
    def id(self) -> str:
        return f"{self.script}:{' '.join(self.args)}"[:90]


def _c(script: str, key: str, *args: str, timeout: float = 180.0, fast: bool = False) -> Case:
    return Case(script, args, key, timeout, fast)


# the base arguments that keep an accepted (wrongly) case short
TRAIN_BASE = (
    "train=quick", "eval.n_seeds=1", "eval.n_tasks=[2]", "eval.complexity=[0.5]", "progress=false",
    "hydra.run.dir={tmp}/run",
)  # fmt: skip
SIM_BASE = ("quick=true", "save_frames=false", "hydra.run.dir={tmp}/run")
NL_BASE = ("hydra.run.dir={tmp}/run",)
EVAL_BASE = (
    "--checkpoint", "{ck}", "--seeds-per-cell", "1", "--no-oracle", "--baselines", "greedy",
    "--modes", "greedy:1:predictor",
)  # fmt: skip
BENCH_BASE = (
    "experiment=completion", "variant=greedy", "seed=0", "results_dir={tmp}/res", "bench.n_eval_seeds=1",
    "hydra.run.dir={tmp}/run",
)  # fmt: skip

TRAIN = [
    _c("train", "train.checkpoint_every", "train.checkpoint_every=0", fast=True),
    _c("train", "train.checkpoint_every", "train.checkpoint_every=-1"),
    _c("train", "train.pretrain_rollouts", "train.pretrain_rollouts=-1"),
    _c("train", "train.pretrain_epochs", "train.pretrain_epochs=-1"),
    _c("train", "train.pretrain_lr", "train.pretrain_lr=nan"),
    _c("train", "train.pretrain_lr", "train.pretrain_lr=-1"),
    _c("train", "train.imitation_jobs", "train.imitation_jobs=0"),
    _c("train", "train.imitation_jobs", "train.imitation_jobs=100000"),
    _c("train", "train.imitation_episodes", "train.imitation_episodes=-1"),
    _c("train", "train.imitation_labels", "train.imitation_labels=foo"),
    _c("train", "train.joint_updates", "train.joint_updates=-5"),
    _c("train", "train.assign_updates", "train.assign_updates=-1"),
    _c("train", "train.validate_seeds", "+train.validate_seeds=-1"),
    _c("train", "train.assign_split", "train.assign_split=foo"),
    _c("train", "train.foo", "+train.foo=1"),
    _c("train", "env.n_uavs", "env.n_uavs=0"),
    _c("train", "env.n_uavs", "env.n_uavs=2.5"),
    _c("train", "env.n_uavs", "env.n_uavs=100000"),
    _c("train", "env.n_tasks", "env.n_tasks=[1]"),
    _c("train", "env.n_tasks", "env.n_tasks=[3,1]"),
    _c("train", "env.n_tasks", "env.n_tasks=0"),
    _c("train", "env.complexity", "env.complexity=2"),
    _c("train", "env.complexity", "env.complexity=nan"),
    _c("train", "env.omega2", "env.omega2=nan"),
    _c("train", "env.omega1", "env.omega1=inf"),
    _c("train", "env.allocator", "env.allocator=foo"),
    _c("train", "env.foo", "+env.foo=1"),
    _c("train", "seed", "seed=-1"),
    _c("train", "seed", f"seed={BIG}"),
    _c("train", "split", "split=foo"),
    _c("train", "topology", "topology=foo"),
    _c("train", "device", "device=tpu"),
    _c("train", "torch_threads", "torch_threads=0"),
    _c("train", "eval.baselines", "eval.baselines=[foo]", fast=True),
    _c("train", "eval.n_seeds", "eval.n_seeds=0"),
    _c("train", "eval.n_tasks", "eval.n_tasks=[0]"),
    _c("train", "eval.n_tasks", "eval.n_tasks=[]"),
    _c("train", "eval.complexity", "eval.complexity=[1.5]"),
    _c("train", "eval.mode", "eval.mode=foo"),
    _c("train", "eval.k", "eval.k=0"),
    _c("train", "eval.k", "eval.k=99999999999"),
    _c("train", "model.hidden", "model.hidden=0"),
    _c("train", "model.hidden", "model.hidden=10000000"),
    _c("train", "model.heads", "model.heads=3"),
    _c("train", "model.encoder", "model.encoder=foo"),
    _c("train", "model.concentration", "model.concentration=nan"),
    _c("train", "model.rounds", "model.rounds=-1"),
    _c("train", "algo.n_envs", "algo.n_envs=0"),
    _c("train", "algo.lr", "algo.lr=nan"),
    _c("train", "algo.minibatches", "algo.minibatches=0"),
    _c("train", "algo.epochs", "algo.epochs=-1"),
    _c("train", "algo.gamma", "algo.gamma=2"),
    _c("train", "algo.n_envs", "algo.n_envs=1000000"),
    _c("train", "resume", "resume={tmp}/missing.pt"),
    _c("train", "resume", "resume={tmp}/garbage.bin"),
    _c("train", "resume", "resume={tmp}/bad_config.pt", fast=True),
    _c("train", "resume", "resume={tmp}/bad_torch_rng.pt"),
    _c("train", "resume", "resume={tmp}/bad_numpy_rng.pt"),
    _c("train", "save_to", "save_to={tmp}/afile/sub"),
    _c("train", "save_to", "save_to={tmp}/shipped"),
    _c("train", "save_name", "save_name=a/b", "save_to={tmp}/out"),
]
SIM3D = [
    _c("sim3d", "graph", "graph={tmp}/missing.json"),
    _c("sim3d", "graph", "graph={tmp}/garbage.bin"),
    _c("sim3d", "graph", "graph={tmp}/bad_graph.json"),
    _c("sim3d", "checkpoint", "checkpoint={tmp}/garbage.bin"),
    _c("sim3d", "checkpoint", "checkpoint={tmp}/missing.pt"),
    _c("sim3d", "text", "quick=false", "text=''"),
    _c("sim3d", "text", "quick=false", "text=nonsense"),
    _c("sim3d", "control.dt", "control.dt=nan", fast=True),
    _c("sim3d", "control.dt", "control.dt=0"),
    _c("sim3d", "control.dt", "control.dt=-1"),
    _c("sim3d", "control.kp", "control.kp=nan"),
    _c("sim3d", "control.d_min", "control.d_min=-1"),
    _c("sim3d", "control.sensing_range", "control.sensing_range=0"),
    _c("sim3d", "control.foo", "+control.foo=1"),
    _c("sim3d", "sim.hz", "sim.hz=1e9", fast=True),
    _c("sim3d", "sim.hz", "sim.hz=0"),
    _c("sim3d", "sim.hz", "sim.hz=nan"),
    _c("sim3d", "sim.t_max", "sim.t_max=-1"),
    _c("sim3d", "sim.t_max", "sim.t_max=nan"),
    _c("sim3d", "sim.t_max", "sim.t_max=1e12"),
    _c("sim3d", "sim.cruise_altitude", "sim.cruise_altitude=-1"),
    _c("sim3d", "sim.climb_speed", "sim.climb_speed=0"),
    _c("sim3d", "sim.tilt_limit", "sim.tilt_limit=100"),
    _c("sim3d", "sim.camera.width", "sim.camera.width=0"),
    _c("sim3d", "sim.camera.width", "sim.camera.width=100000"),
    _c("sim3d", "sim.foo", "+sim.foo=1"),
    _c("sim3d", "frame_size", "frame_size=1e-9", fast=True),
    _c("sim3d", "frame_size", "frame_size=0"),
    _c("sim3d", "frame_size", "frame_size=nan"),
    _c("sim3d", "scenario.n_uavs", "scenario.n_uavs=0"),
    _c("sim3d", "scenario.n_uavs", "scenario.n_uavs=2.5"),
    _c("sim3d", "scenario.formation", "scenario.formation=foo"),
    _c("sim3d", "scenario.spacing", "scenario.spacing=nan"),
    _c("sim3d", "method", "method=foo"),
    _c("sim3d", "allocator", "allocator=foo"),
    _c("sim3d", "seed", "seed=-1"),
    _c("sim3d", "mode", "mode=foo"),
    _c("sim3d", "detector.min_red", "detector.min_red=-1"),
    _c("sim3d", "detector.ratio", "detector.ratio=nan"),
    _c("sim3d", "foo", "+foo=1"),
]
NL2EXEC = [
    _c("nl2exec", "text", "text=''", fast=True),
    _c("nl2exec", "control.dt", "control.dt=nan"),
    _c("nl2exec", "control.d_min", "control.d_min=-1"),
    _c("nl2exec", "frame_size", "frame_size=0"),
    _c("nl2exec", "frame_size", "frame_size=1e-9"),
    _c("nl2exec", "scenario.n_uavs", "scenario.n_uavs=0"),
    _c("nl2exec", "method", "method=foo"),
    _c("nl2exec", "allocator", "allocator=foo"),
    _c("nl2exec", "checkpoint", "checkpoint={tmp}/missing.pt"),
    _c("nl2exec", "seed", "seed=-1"),
    _c("nl2exec", "scenario.formation", "scenario.formation=foo"),
    _c("nl2exec", "foo", "+foo=1"),
]
EVALUATE = [
    _c("evaluate", "--modes", "--out", "{tmp}/q.csv", "--modes", "greedy:²:predictor", fast=True),
    _c("evaluate", "--modes", "--out", "{tmp}/q.csv", "--modes", "greedy:99999999999:simulator"),
    _c("evaluate", "--modes", "--out", "{tmp}/q.csv", "--modes", "greedy:0:predictor"),
    _c("evaluate", "--modes", "--out", "{tmp}/q.csv", "--modes", "foo:1:predictor"),
    _c("evaluate", "--seeds-per-cell", "--out", "{tmp}/q.csv", "--seeds-per-cell", "0"),
    _c("evaluate", "--seeds-per-cell", "--out", "{tmp}/q.csv", "--seeds-per-cell", "1000000"),
    _c("evaluate", "--out", "--out", "{tmp}/afile/q.csv"),
    _c("evaluate", "--out", "--out", "{tmp}/existing.csv"),
    _c("evaluate", "--out", "--out", "{tmp}/x.txt"),
    _c("evaluate", "--checkpoint", "--out", "{tmp}/q.csv", "--checkpoint", "{tmp}/missing.pt"),
    _c("evaluate", "--checkpoint", "--out", "{tmp}/q.csv", "--checkpoint", "{tmp}/garbage.bin"),
    _c("evaluate", "--baselines", "--out", "{tmp}/q.csv", "--baselines", "foo"),
]
BENCHMARK = [
    _c("benchmark", "seed", "seed=-1", fast=True),
    _c("benchmark", "bench.n_eval_seeds", "bench.n_eval_seeds=0"),
    _c("benchmark", "bench.k", "bench.k=0"),
    _c("benchmark", "bench.mode", "bench.mode=foo"),
    _c("benchmark", "bench.selector", "bench.selector=foo"),
    _c("benchmark", "env.allocator", "env.allocator=foo"),
    _c("benchmark", "env.n_uavs", "env.n_uavs=0"),
    _c("benchmark", "bench.grids", "bench.grids=[{n_uavs:[5],n_tasks:[0],complexity:[0.5]}]"),
    _c("benchmark", "bench.grids", "bench.grids=[{n_uavs:[5],n_tasks:[2],complexity:[7]}]"),
    _c("benchmark", "bench.kind", "bench.kind=foo"),
    _c("benchmark", "variant", "variant=foo"),
    _c("benchmark", "train.checkpoint_every", "variant=proposed", "train=quick", "train.checkpoint_every=0"),
]
CLI = [
    _c("cli", "--seed", "solve", "{tmp}/sc.json", "--method", "random", "--seed", "-1"),
    _c("cli", "--seed", "solve", "{tmp}/sc.json", "--method", "random", "--seed", BIG),
    _c(
        "cli",
        "--k",
        "solve",
        "{tmp}/sc.json",
        "--method",
        "policy",
        "--checkpoint",
        "{ck}",
        "--k",
        "2000000",
        fast=True,
    ),  # fmt: skip
    _c(
        "cli",
        "--k",
        "solve",
        "{tmp}/sc.json",
        "--method",
        "policy",
        "--checkpoint",
        "{ck}",
        "--k",
        "99999999999",
    ),  # fmt: skip
    _c("cli", "--jobs", "solve", "{tmp}/sc.json", "--method", "oracle", "--jobs", "100000"),
    _c("cli", "--plan", "solve", "{tmp}/sc.json", "--method", "heft", "--plan", "rollout", fast=True),
    _c("cli", "--k", "solve", "{tmp}/sc.json", "--method", "heft", "--k", "4"),
    _c("cli", "--selector", "solve", "{tmp}/sc.json", "--method", "heft", "--selector", "simulator"),
    _c("cli", "--checkpoint", "solve", "{tmp}/sc.json", "--method", "heft", "--checkpoint", "{ck}"),
    _c("cli", "--jobs", "solve", "{tmp}/sc.json", "--method", "heft", "--jobs", "2"),
    _c("cli", "--method", "simulate", "{tmp}/sc.json", "--decide", "heft", fast=True),
    _c("cli", "--allocator", "allocate", "{tmp}/case.json", "--method", "kkt"),
]
CASES = TRAIN + SIM3D + NL2EXEC + EVALUATE + BENCHMARK + CLI


# ---------------------------------------------------------------------------------------------- fixtures
def make_fixtures(tmp: Path, root: Path = ROOT) -> None:
    """The scratch files the cases name: garbage, a bad graph, training checkpoints with a bad config or
    RNG state, a scenario and a case file, a folder holding a checkpoint, a file used as a folder."""
    tmp.mkdir(parents=True, exist_ok=True)
    (tmp / "garbage.bin").write_bytes(bytes(range(256)) * 8)
    (tmp / "bad_graph.json").write_text(json.dumps({"tasks": 3}))
    (tmp / "afile").write_text("a file, not a folder\n")
    (tmp / "existing.csv").write_text("method\n")
    (tmp / "shipped").mkdir(exist_ok=True)
    (tmp / "shipped" / "default.pt").write_bytes(b"committed weights")
    code = r"""
import json, sys, numpy as np, torch
from dualgraph.nn.policy import DualGraphPolicy, PolicyConfig
from dualgraph.physics.generator import generate_scenario
from dualgraph.rl.checkpoint import save_checkpoint
tmp = sys.argv[1]
pol = DualGraphPolicy(PolicyConfig(hidden=16, rounds=1, heads=2))
kw = dict(stage="pretrain", step=0, torch_gen=torch.Generator().manual_seed(0),
          np_rng=np.random.default_rng(0), config={}, extra={"done_stages": ["pretrain"]})
save_checkpoint(f"{tmp}/good.pt", pol, None, **kw)
ck = torch.load(f"{tmp}/good.pt", weights_only=True)
torch.save({**ck, "policy_config": {**ck["policy_config"], "hidden": -3}}, f"{tmp}/bad_config.pt")
torch.save({**ck, "torch_rng": torch.zeros(7, dtype=torch.uint8)}, f"{tmp}/bad_torch_rng.pt")
torch.save({**ck, "numpy_rng": {"bit_generator": "PCG64", "state": "x"}}, f"{tmp}/bad_numpy_rng.pt")
sc = generate_scenario(np.random.default_rng(3), 5, 4, 0.5)
open(f"{tmp}/sc.json", "w").write(json.dumps(sc.to_dict()))
"""
    env = {**os.environ, "PYTHONPATH": str(root / "src")}
    subprocess.run([sys.executable, "-c", code, str(tmp)], check=True, env=env, cwd=root, timeout=120)
    case = subprocess.run(
        [sys.executable, "-m", "dualgraph", "solve", str(tmp / "sc.json"), "--emit-case"],
        check=True, env=env, cwd=root, capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    (tmp / "case.json").write_text(case.stdout)


# ---------------------------------------------------------------------------------------------- running
def command(case: Case, tmp: Path, root: Path = ROOT) -> list[str]:
    """The command line of ``case`` with its scratch folder ``tmp``."""
    base = {
        "train": TRAIN_BASE, "sim3d": SIM_BASE, "nl2exec": NL_BASE, "evaluate": EVAL_BASE,
        "benchmark": BENCH_BASE, "cli": (),
    }[case.script]  # fmt: skip
    ck = str(root / "checkpoints" / "default.pt")
    args = [a.replace("{tmp}", str(tmp)).replace("{ck}", ck) for a in (*base, *case.args)]
    if case.script == "cli":
        return [sys.executable, "-m", "dualgraph", *args]
    return [sys.executable, str(root / "scripts" / f"{case.script}.py"), *args]


def run_case(case: Case, tmp: Path, root: Path = ROOT) -> tuple[str, str]:
    """Run ``case``; returns ``(category, stderr tail)`` (see :func:`classify`)."""
    env = {**os.environ, "PYTHONPATH": str(root / "src"), "OMP_NUM_THREADS": "1", "HYDRA_FULL_ERROR": "0"}
    work = Path(tempfile.mkdtemp(dir=tmp, prefix="case-"))
    try:
        p = subprocess.run(
            command(case, tmp, root), capture_output=True, text=True, timeout=case.timeout, cwd=work, env=env
        )
    except subprocess.TimeoutExpired:
        return "hang", ""
    return classify(p.returncode, p.stderr, case.key), p.stderr[-1500:]


def classify(rc: int, stderr: str, key: str) -> str:
    """``clean``: exit 2, one non-empty stderr line, an ``error:`` naming ``key``; ``traceback``; ``accepted``
    (exit 0); ``other`` (a clean-looking refusal that is not one line naming the key, or another code)."""
    if "Traceback (most recent call last)" in stderr:
        return "traceback"
    if rc == 0:
        return "accepted"
    # pybullet prints its build banner on import (C code, stderr): not a message of the script
    lines = [ln for ln in stderr.splitlines() if ln.strip() and not ln.startswith("pybullet build time:")]
    if rc == 2 and len(lines) == 1 and lines[0].startswith("error:") and key in lines[0]:
        return "clean"
    return "other"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--root", default=str(ROOT), help="the checkout to run (its scripts/ and src/)")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--json", help="also write every outcome here")
    ap.add_argument("--only", help="run only the cases of this script")
    args = ap.parse_args(argv)
    root = Path(args.root).resolve()
    tmp = Path(tempfile.mkdtemp(prefix="faults-"))
    make_fixtures(tmp, root)
    cases = [c for c in CASES if args.only in (None, c.script)]
    with ThreadPoolExecutor(args.jobs) as pool:
        results = list(pool.map(lambda c: run_case(c, tmp, root), cases))
    counts: dict[str, Counter] = {}
    for c, (cat, _) in zip(cases, results, strict=True):
        counts.setdefault(c.script, Counter())[cat] += 1
        counts.setdefault("all", Counter())[cat] += 1
    for script, cnt in counts.items():
        print(
            f"{script:>10}: {sum(cnt.values())} inputs, "
            + ", ".join(f"{k} {v}" for k, v in sorted(cnt.items()))
        )
    if args.json:
        rows = [
            {"case": c.id, "category": cat, "stderr": err[-400:]}
            for c, (cat, err) in zip(cases, results, strict=True)
        ]
        Path(args.json).write_text(json.dumps(rows, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
