"""The model store ``outputs/models/<key>/``: policies keyed by what defines their training, trained once and
resumed after an interruption; the training log and curves (see :mod:`dualgraph.experiments`)."""

from __future__ import annotations

import csv
import dataclasses
import fcntl
import hashlib
import json
import math
import os
import time
from collections.abc import Mapping
from pathlib import Path
from typing import Any

from dualgraph.evaluation import write_csv
from dualgraph.evaluation.files import atomic_path
from dualgraph.experiments.provenance import write_json
from dualgraph.physics.errors import ValidationError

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

    Tags ``<stage>/charts/episodic_<m>`` give ``m`` (``episodic_return``: ``reward``; the older
    ``episodic_reward`` too), ``<stage>/charts/success_rate`` and
    ``<stage>/losses/<l>`` give ``l``; ``step`` counts environment decisions (stage 1: pretraining epochs).
    """
    rows: dict[tuple[str, int], dict[str, Any]] = {}
    for (tag, step), v in log.items():
        stage, _, rest = tag.partition("/")
        group, _, name = rest.partition("/")
        col = name.removeprefix("episodic_") if group == "charts" else name
        col = "reward" if col == "return" else col  # charts/episodic_return (CleanRL's name) is the reward
        if col not in CURVE_COLUMNS:
            continue
        row = rows.setdefault((stage, step), {c: math.nan for c in CURVE_COLUMNS} | {"stage": stage})
        row.update(step=step, **{col: v})
    order = {"pretrain": 0, "assign_rl": 1, "joint_rl": 2}
    return sorted(rows.values(), key=lambda r: (order.get(r["stage"], 9), r["step"]))


def check_spec(directory: Path, spec: Mapping[str, Any]) -> None:
    """The store directory's ``spec.json`` (if any) must be ``spec``: a key never holds weights trained under
    another spec (a :class:`~dualgraph.physics.errors.ValidationError` naming the directory otherwise)."""
    path = directory / "spec.json"
    if not path.exists():
        return
    try:
        stored = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        stored = None
    if stored != json.loads(json.dumps(dict(spec), sort_keys=True, default=str)):
        raise ValidationError(
            str(directory), "its spec.json differs from the spec of this key; remove the folder to retrain"
        )


def resumable(checkpoint: Path, train: Any, ppo_cfg: Any) -> bool:
    """Whether ``checkpoint`` was written under the same train and PPO settings (the store resumes only
    from such a checkpoint: an exact resume of the same training)."""
    from dualgraph.rl.checkpoint import CheckpointError, load_checkpoint

    try:
        cfg = load_checkpoint(str(checkpoint)).get("config", {})
    except CheckpointError:
        return False
    want = json.loads(json.dumps({"train": dataclasses.asdict(train), "ppo": dataclasses.asdict(ppo_cfg)}))
    got = {"train": dict(cfg.get("train", {})), "ppo": cfg.get("ppo", {})}
    # the run folder is not a setting (checkpoints record only its name): the checkpoint is in it anyway
    want["train"].pop("out_dir", None)
    got["train"].pop("out_dir", None)
    return got == want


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
        if spec is not None:
            check_spec(d, spec)
        trained = not final.exists()
        if trained:
            if spec is not None:
                write_json(d / "spec.json", dict(spec))
            ck = d / "checkpoint.pt"
            tc = dataclasses.replace(train, out_dir=str(d))
            if ck.exists() and not resumable(ck, tc, ppo_cfg):
                ck.unlink()  # written under other settings: its weights are not this key's
                (d / "train_log.csv").unlink(missing_ok=True)
                (d / "timing.json").unlink(missing_ok=True)
            log = ScalarLog(d / "train_log.csv")
            t0 = time.perf_counter()
            trainer = Trainer(
                tc, policy_cfg, ppo_cfg, log=log, resume=str(ck) if ck.exists() else None, progress=progress
            )
            trainer.run()
            log.close()
            secs = time.perf_counter() - t0
            prev = json.loads((d / "timing.json").read_text()) if (d / "timing.json").exists() else {}
            write_json(d / "timing.json", {"train_seconds": secs + prev.get("train_seconds", 0.0)})
            with atomic_path(d / "curve.csv") as tmp:
                write_csv(curve_rows(read_scalar_log(d / "train_log.csv")), tmp)
            trainer.save("final", str(final))  # atomic: a unique temporary file, fsync, rename
        timing = json.loads((d / "timing.json").read_text()) if (d / "timing.json").exists() else {}
    policy = DualGraphPolicy.from_checkpoint(str(final))
    # relative to the working directory when below it: no machine paths in results
    rel = os.path.relpath(d) if not os.path.relpath(d).startswith("..") else str(d)
    return policy, {"trained": trained, "train_seconds": timing.get("train_seconds"), "model_dir": rel}
