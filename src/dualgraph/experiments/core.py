"""Benchmark experiments of the paper's Sec. IV-A (DESIGN.md §8): jobs, the model store, metadata, predictor
accuracy and task-graph statistics. Plain Python (no Hydra); ``scripts/benchmark.py`` is the Hydra glue.

- **Job**: one (experiment, variant, training seed). It writes ``results/<experiment>/<variant>-s<seed>/``:
  ``episodes.csv`` (:class:`~dualgraph.evaluation.EpisodeRecord` s), ``curve.csv`` (learned variants: the
  training curve), ``prediction.csv`` (predictor errors, when asked) and, last, ``metadata.json`` (git commit,
  config, seeds, library versions, wall times). A job directory with ``metadata.json`` is finished: a re-run
  skips it unless forced.
- **Variant**: a method of an experiment (:class:`Variant`): a learned policy (config overrides such as
  ``{"model": {"rounds": 3}}`` or ``{"split": "none"}``) or baselines by name, with the evaluation's
  ``reconfigure`` and the largest ``n_tasks`` it accepts.
- **Model store** ``outputs/models/<key>/``: a learned variant's policy is keyed by a hash of everything that
  defines its training (:func:`model_key`), so experiments share it and each policy trains once; training
  resumes from ``checkpoint.pt`` after an interruption, and ``train_log.csv`` keeps every logged scalar.
- **Merging**: :mod:`dualgraph.experiments.merging`.
- **Predictor accuracy**: at each decision epoch, ``1 - |T_hat - T| / T`` with ``T_hat`` the policy's
  predicted ``T_total`` for the decision it executes and ``T`` the makespan of holding that decision to the
  end (the env's ``label_makespan``, the predictor's training label); reported as ``1 -`` mean relative
  error.
"""

from __future__ import annotations

import csv
import dataclasses
import fcntl
import hashlib
import json
import math
import os
import platform
import subprocess
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from dualgraph.evaluation import mean_ci, write_csv
from dualgraph.physics.generator import random_dag

BASELINE_LABELS = {
    "greedy": "Greedy",
    "nearest": "Nearest",
    "resource": "Resource priority",
    "random": "Random",
    "heft": "HEFT",
    "oracle": "Oracle",
}
LIBRARIES = ("dualgraph", "numpy", "scipy", "networkx", "cvxpy", "clarabel", "gymnasium", "torch")
LIBRARIES += ("hydra-core", "omegaconf", "matplotlib", "hydra-joblib-launcher", "hydra-submitit-launcher")
CURVE_COLUMNS = ("stage", "step", "reward", "makespan", "n_success", "success_rate", "reconfigurations")
CURVE_COLUMNS += (
    "policy_loss",
    "value_loss",
    "entropy",
    "approx_kl",
    "clipfrac",
    "explained_variance",
    "pred",
)
CURVE_METRICS = ("reward", "makespan", "n_success", "success_rate")
METADATA = "metadata.json"


# ------------------------------------------------------------------------------------------ variants, jobs
@dataclass(frozen=True)
class Variant:
    """One method of an experiment.

    Args:
        name: the variant's key (job names are ``<name>-s<seed>``).
        label: the method label in records and figures.
        learned: train (or load from the model store) a policy with ``overrides``.
        methods: baseline names (:data:`dualgraph.baselines.METHOD_NAMES`) evaluated by this variant.
        overrides: nested config changes of the learned policy (they enter the model key).
        reconfigure: the evaluation's ``reconfigure`` (None: the env config's).
        max_tasks: cells with more tasks are skipped (the oracle enumerates ``N^M`` assignments).
        seeds: the training seeds it runs for (None: every seed; deterministic baselines: ``(0,)``).
        shard: for a deterministic baseline, the job of ``seeds[i]`` evaluates every ``len(seeds)``-th test
            seed from the ``i``-th, so a slow method (the oracle) runs as several parallel jobs.
        tags: figure panels it belongs to (e.g. ``rounds``, ``baselines``).
    """

    name: str
    label: str
    learned: bool = False
    methods: tuple[str, ...] = ()
    overrides: Mapping[str, Any] = field(default_factory=dict)
    reconfigure: bool | None = None
    max_tasks: int | None = None
    seeds: tuple[int, ...] | None = None
    shard: bool = False
    tags: tuple[str, ...] = ()

    @classmethod
    def from_dict(cls, name: str, d: Mapping[str, Any]) -> Variant:
        """Build from a plain mapping (a config's ``variants.<name>``); unknown keys raise ``ValueError``."""
        known = {f.name for f in dataclasses.fields(cls)} - {"name"}
        bad = set(d) - known
        if bad:
            raise ValueError(f"variants.{name}: unknown keys {sorted(bad)} (known: {sorted(known)})")
        kw = dict(d)
        for k in ("methods", "seeds", "tags"):
            if kw.get(k) is not None:
                kw[k] = tuple(kw[k])
        kw.setdefault("label", name)
        v = cls(name=name, **kw)
        if v.shard and (v.learned or not v.seeds):
            raise ValueError(f"variants.{name}: shard needs a baseline variant with a list of seeds")
        return v

    def runs_for(self, seed: int) -> bool:
        return self.seeds is None or int(seed) in self.seeds

    def test_seeds(self, seeds: Sequence[int], seed: int) -> list[int]:
        """The test seeds of this variant's job ``seed`` (its shard of ``seeds`` when ``shard``)."""
        if not self.shard:
            return list(seeds)
        return list(seeds)[self.seeds.index(int(seed)) :: len(self.seeds)]

    def label_of(self, method: str) -> str:
        """The record label of a baseline of this variant (the variant's label when it has one method)."""
        return self.label if len(self.methods) == 1 else BASELINE_LABELS.get(method, method)


def job_name(variant: str, seed: int) -> str:
    """``<variant>-s<seed>``, the job's directory name."""
    if not variant or any(c in variant for c in "/\\ ") or variant.startswith("."):
        raise ValueError(f"variant: not usable in a path: {variant!r}")
    return f"{variant}-s{int(seed)}"


def is_finished(job_dir: str | os.PathLike) -> bool:
    """A job is finished once its ``metadata.json`` exists (written last, atomically)."""
    return (Path(job_dir) / METADATA).is_file()


def clear_job(job_dir: str | os.PathLike) -> None:
    """Remove a job's results (metadata first, so an interruption leaves it unfinished)."""
    d = Path(job_dir)
    if (d / METADATA).exists():
        (d / METADATA).unlink()
    for p in d.glob("*") if d.is_dir() else []:
        if p.is_file():
            p.unlink()


# ---------------------------------------------------------------------------------------------- metadata
def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write JSON atomically (temporary file, then rename)."""
    tmp = f"{path}.tmp"
    with open(tmp, "w", encoding="utf-8") as fh:
        json.dump(obj, fh, indent=2, sort_keys=True, default=str)
    os.replace(tmp, path)


def git_info(root: str | os.PathLike = ".") -> dict[str, Any]:
    """``{"commit", "dirty"}`` of the repository at ``root`` (None values outside a git checkout)."""

    def git(*args: str) -> str | None:
        try:
            p = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return p.stdout.strip() if p.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def library_versions(names: Sequence[str] = LIBRARIES) -> dict[str, str | None]:
    """Installed versions of ``names`` (None when missing), plus the Python version."""
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {"python": platform.python_version()}
    for n in names:
        try:
            out[n] = version(n)
        except PackageNotFoundError:
            out[n] = None
    return out


def write_metadata(job_dir: str | os.PathLike, **fields: Any) -> Path:
    """Write ``metadata.json`` (the job's finish mark) with ``fields`` plus git, versions, host and time."""
    root = Path(__file__).resolve().parents[2]
    meta = {
        **fields,
        "git": git_info(root),
        "versions": library_versions(),
        "host": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    path = Path(job_dir) / METADATA
    write_json(path, meta)
    return path


# ---------------------------------------------------------------------------------------------- model store
def model_key(spec: Mapping[str, Any]) -> str:
    """A readable, stable key of a training spec: ``<encoder>-r<rounds>-<split>-s<seed>-<sha256[:10]>``."""
    blob = json.dumps(spec, sort_keys=True, default=str)
    h = hashlib.sha256(blob.encode()).hexdigest()[:10]
    model, seed = spec.get("model", {}), spec.get("seed", 0)
    return f"{model.get('encoder', 'x')}-r{model.get('rounds', 'x')}-{spec.get('split', 'x')}-s{seed}-{h}"


class ScalarLog:
    """A ``log(tag, value, step)`` callback that appends ``tag,step,value`` rows to a CSV (survives restarts:
    :func:`read_scalar_log` keeps the last value of each ``(tag, step)``)."""

    def __init__(self, path: str | os.PathLike):
        self.path = Path(path)
        new = not self.path.exists()
        self.fh = open(self.path, "a", newline="", encoding="utf-8")  # noqa: SIM115
        self.w = csv.writer(self.fh)
        if new:
            self.w.writerow(("tag", "step", "value"))

    def __call__(self, tag: str, value: float, step: int) -> None:
        self.w.writerow((tag, int(step), float(value)))
        self.fh.flush()

    def close(self) -> None:
        self.fh.close()


def read_scalar_log(path: str | os.PathLike) -> dict[tuple[str, int], float]:
    """``{(tag, step): value}`` from a :class:`ScalarLog` file (last row wins)."""
    out: dict[tuple[str, int], float] = {}
    with open(path, newline="", encoding="utf-8") as fh:
        for row in csv.DictReader(fh):
            out[(row["tag"], int(row["step"]))] = float(row["value"])
    return out


def curve_rows(log: Mapping[tuple[str, int], float]) -> list[dict[str, Any]]:
    """Training curve, one row per (stage, step) with :data:`CURVE_COLUMNS` (NaN where not logged).

    Tags ``<stage>/charts/episodic_<m>`` give ``m``, ``<stage>/charts/success_rate`` and
    ``<stage>/losses/<l>`` give ``l``; ``step`` counts environment decisions (stage 1: pretraining epochs).
    """
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    for (tag, step), v in log.items():
        stage, _, rest = tag.partition("/")
        group, _, name = rest.partition("/")
        col = name.removeprefix("episodic_") if group == "charts" else name
        if col not in CURVE_COLUMNS:
            continue
        row = rows.setdefault((stage, step), {c: math.nan for c in CURVE_COLUMNS} | {"stage": stage})
        row.update(step=step, **{col: v})
    order = {"pretrain": 0, "assign_rl": 1, "joint_rl": 2}
    return sorted(rows.values(), key=lambda r: (order.get(r["stage"], 9), r["step"]))


def train_or_load(
    directory: str | os.PathLike,
    train: Any,
    policy_cfg: Any,
    ppo_cfg: Any,
    spec: Mapping[str, Any] | None = None,
    progress: bool = False,
) -> tuple[Any, dict[str, Any]]:
    """The policy of ``directory`` (``final.pt``), training it first if needed (under a file lock, so two jobs
    needing the same policy train it once; an interrupted training resumes from ``checkpoint.pt``).

    Args:
        directory: the model's store directory (``<models>/<model_key(spec)>``).
        train: a :class:`dualgraph.rl.stages.TrainConfig` (its ``out_dir`` is replaced by ``directory``).
        policy_cfg: a :class:`dualgraph.nn.policy.PolicyConfig`.
        ppo_cfg: a :class:`dualgraph.rl.ppo.PPOConfig`.
        spec: the plain training spec, written to ``spec.json``.
        progress: show the trainer's progress bars.

    Returns:
        ``(policy, info)`` with ``info["trained"]`` (trained now), ``info["train_seconds"]`` (of the training,
        whenever it ran) and ``info["model_dir"]``; ``curve.csv`` is in ``directory``.
    """
    from dualgraph.nn.policy import DualGraphPolicy
    from dualgraph.rl.stages import Trainer

    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    final = d / "final.pt"
    with open(d / ".lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        trained = not final.exists()
        if trained:
            if spec is not None:
                write_json(d / "spec.json", dict(spec))
            ck = d / "checkpoint.pt"
            log = ScalarLog(d / "train_log.csv")
            t0 = time.perf_counter()
            tc = dataclasses.replace(train, out_dir=str(d))
            trainer = Trainer(
                tc, policy_cfg, ppo_cfg, log=log, resume=str(ck) if ck.exists() else None, progress=progress
            )
            trainer.run()
            log.close()
            secs = time.perf_counter() - t0
            prev = json.loads((d / "timing.json").read_text()) if (d / "timing.json").exists() else {}
            write_json(d / "timing.json", {"train_seconds": secs + prev.get("train_seconds", 0.0)})
            write_csv(curve_rows(read_scalar_log(d / "train_log.csv")), str(d / "curve.csv"))
            trainer.save("final", str(d / "final.pt.part"))
            os.replace(d / "final.pt.part", final)
        timing = json.loads((d / "timing.json").read_text()) if (d / "timing.json").exists() else {}
    policy = DualGraphPolicy.from_checkpoint(str(final))
    # relative to the working directory when below it: no machine paths in results
    rel = os.path.relpath(d) if not os.path.relpath(d).startswith("..") else str(d)
    return policy, {"trained": trained, "train_seconds": timing.get("train_seconds"), "model_dir": rel}


# ---------------------------------------------------------------------------------------------- prediction
def prediction_rows(
    policy: Any,
    label: str,
    seeds: Iterable[int],
    n_uavs: Sequence[int],
    n_tasks: Sequence[int],
    complexity: Sequence[float],
    reconfigure: bool = True,
    mode: str = "greedy",
    k: int = 4,
    torch_seed: int = 0,
    allocator: str = "kkt",
) -> list[dict[str, Any]]:
    """Predicted vs realised ``T_total`` at every decision epoch of the test scenarios.

    The policy acts through :class:`~dualgraph.env.UAVTaskAllocationEnv` with ``predictor_labels=True`` (as
    in training); ``t_true`` is the env's ``label_makespan`` for the decision executed at that epoch.

    Returns:
        Rows ``method, seed, n_uavs, n_tasks, complexity, epoch, time, t_pred, t_true, rel_error``.
    """
    import torch

    from dualgraph.env import UAVTaskAllocationEnv
    from dualgraph.evaluation import scenario_for_seed

    gen = torch.Generator().manual_seed(int(torch_seed))
    seeds = list(seeds)
    rows = []
    for n in n_uavs:
        for m in n_tasks:
            env = UAVTaskAllocationEnv(
                n_uavs=n, n_tasks=m, reconfigure=reconfigure, allocator=allocator, predictor_labels=True
            )
            for c in complexity:
                for s in seeds:
                    obs, _ = env.reset(seed=s, options={"scenario": scenario_for_seed(s, n, m, c)})
                    done, epoch = False, 0
                    while not done:
                        now = float(env.unwrapped.timeline.now)
                        act, info = policy.act(obs, mode=mode, k=k, generator=gen)
                        obs, _, done, _, step_info = env.step(act.to_env()[0])
                        t_pred, t_true = float(info["t_pred"][0]), float(step_info["label_makespan"])
                        err = abs(t_pred - t_true) / t_true if t_true > 0 else math.nan
                        rows.append(
                            {"method": label, "seed": int(s), "n_uavs": n, "n_tasks": m, "complexity": c,
                             "epoch": epoch, "time": now, "t_pred": t_pred, "t_true": t_true,
                             "rel_error": err}
                        )  # fmt: skip
                        epoch += 1
    return rows


def accuracy_summary(rows: Iterable[Mapping[str, Any]], confidence: float = 0.95) -> list[dict[str, Any]]:
    """Accuracy ``1 - mean relative error`` per (variant, method, n_uavs, n_tasks, complexity), over all
    epochs (``epochs = "all"``) and over the t = 0 decision only (``"first"``), with its 95 % CI."""
    by = ("variant", "method", "n_uavs", "n_tasks", "complexity")
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in rows:
        key = tuple(r.get(k, "") for k in by)
        groups.setdefault(key + ("all",), []).append(r)
        if int(r["epoch"]) == 0:
            groups.setdefault(key + ("first",), []).append(r)
    out = []
    for key, rs in groups.items():
        acc = [1.0 - float(r["rel_error"]) for r in rs if math.isfinite(float(r["rel_error"]))]
        mean, half = mean_ci(acc, confidence)
        out.append(
            dict(zip(by + ("epochs",), key, strict=True))
            | {"n": len(acc), "accuracy_mean": mean, "accuracy_ci": half,
               "accuracy_lo": mean - half, "accuracy_hi": mean + half}
        )  # fmt: skip
    return out


# ---------------------------------------------------------------------------------------------- task graphs
def dag_layers(n_tasks: int, edges: Iterable[Sequence[int]]) -> list[int]:
    """Layer of each task: the length of the longest predecessor chain ending at it (sources: 0)."""
    preds: dict[int, list[int]] = {m: [] for m in range(n_tasks)}
    for u, v in edges:
        preds[int(v)].append(int(u))
    layer: dict[int, int] = {}

    def depth(m: int) -> int:
        if m not in layer:
            layer[m] = 1 + max((depth(p) for p in preds[m]), default=-1)
        return layer[m]

    return [depth(m) for m in range(n_tasks)]


def task_graph_examples(complexities: Sequence[float], n_tasks: int, seed: int) -> list[dict[str, Any]]:
    """One DAG per complexity from :func:`dualgraph.physics.generator.random_dag` (Fig.
    figTaskGraphExamples)."""
    rng = np.random.default_rng(seed)
    out = []
    for c in complexities:
        edges = random_dag(n_tasks, float(c), rng)
        layers = dag_layers(n_tasks, edges)
        sources = sorted(set(range(n_tasks)) - {v for _, v in edges})
        out.append({"complexity": float(c), "n_tasks": n_tasks, "edges": [list(e) for e in edges],
                    "sources": sources, "layers": layers, "depth": max(layers) + 1})  # fmt: skip
    return out


def task_graph_stats(
    complexities: Sequence[float], n_tasks: Sequence[int], n_draws: int, seed: int
) -> list[dict[str, Any]]:
    """Mean edges, depth (tasks on the longest chain) and source fraction over ``n_draws`` DAGs per cell."""
    rng = np.random.default_rng(seed)
    out = []
    for m in n_tasks:
        for c in complexities:
            e, dep, src = [], [], []
            for _ in range(n_draws):
                edges = random_dag(m, float(c), rng)
                e.append(len(edges))
                dep.append(max(dag_layers(m, edges)) + 1)
                src.append(1.0 - len({v for _, v in edges}) / m)
            out.append({"n_tasks": m, "complexity": float(c), "n_draws": n_draws, "edges_mean": np.mean(e),
                        "depth_mean": np.mean(dep), "source_fraction_mean": np.mean(src)})  # fmt: skip
    return out
