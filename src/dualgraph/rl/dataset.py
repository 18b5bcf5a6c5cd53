"""Imitation labels as a dataset on disk: sharded, seeded, reusable across training variants.

A **shard** is one ``.npz`` file of labelled states (:class:`~dualgraph.rl.imitation.Labelled`: env
observations and the oracle's or local search's values ``Q [M, N]``) of one size range, made by
:func:`write_shard` from a :class:`ShardSpec` — in practice by ``scripts/make_labels.py``, a Hydra app, so
that a ``-m`` multirun over sizes and shard indices runs on any launcher (``hydra/launcher=joblib`` on one
machine, ``submitit_slurm`` on a cluster; docs/experiments.md "Training across sizes").

Pinned choices (docs/experiments.md):

- **Seeds.** A shard's episode seeds are a pure function of ``(seed, split, n_uavs, n_tasks range,
  complexity range)`` and the shard index: shard ``k`` takes draws ``k * episodes .. (k + 1) * episodes`` of
  one seeded stream without repeats, so shards of one stream never share a scenario and adding shards never
  changes the earlier ones. ``train`` seeds lie in ``[0, TRAIN_SEED_LIMIT / 2)``, ``val`` seeds in
  ``[TRAIN_SEED_LIMIT / 2, TRAIN_SEED_LIMIT)``: the two splits are disjoint, and both lie below the test
  seeds (:data:`dualgraph.evaluation.TRAIN_SEED_LIMIT`).
- **Who plays.** ``policy = None``: the labeller's own decision is played (the expert round); a checkpoint
  path: that policy plays, sampled (a DAgger round, Ross et al. 2011), and the labeller labels the states it
  visits.
- **Which states.** ``max_states = 0``: every decision epoch of the episode; ``k > 0``: the first ``k``
  epochs, then the episode stops. Early epochs carry the most pending tasks (the hardest decisions, and the
  one-decision-at-t = 0 benchmarks); later, small states are covered by the episodes with few tasks of the
  same range.
- **Labels.** As :func:`dualgraph.rl.imitation.label_state`; at N >= 10 the default configs use
  ``refine = 0`` (the local search's final sweep fills every row; ``refine = 1`` costs ``P (N - 1)`` more
  searches, about 10^6 simulations at 20 x 50).

A shard's file holds ``obs/<key>`` (the observations stacked, padded to the shard's largest sizes), ``q``
``[S, M_max, N_max]`` (NaN off pending rows), ``episode`` and ``epoch`` per state, and ``meta`` (JSON: the
spec, the seeds, the label time, :data:`SHARD_FORMAT`). An existing shard with the same spec is kept (a
re-run of a multirun only fills in what is missing); one with another spec is an error unless
``overwrite``.
"""

from __future__ import annotations

import glob
import hashlib
import json
import os
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass
from typing import Any

import numpy as np

from dualgraph.evaluation.files import atomic_write
from dualgraph.evaluation.seeds import TRAIN_SEED_LIMIT
from dualgraph.physics.errors import ValidationError
from dualgraph.rl.imitation import LABELS, Labelled, by_shape

SHARD_FORMAT = 1
SPLITS = ("train", "val")
SUFFIX = ".npz"


@dataclass(frozen=True)
class ShardSpec:
    """What one shard holds and how it was made (every field is in its ``meta``).

    Attributes:
        n_uavs: N. n_tasks, complexity: the ``[low, high]`` ranges drawn per episode (the env's).
        episodes: episodes of this shard. shard: its index in the stream. seed: the dataset seed.
        split: ``train`` | ``val`` (disjoint seed ranges). labels, exhaustive_upto, refine: the labeller
            (:class:`~dualgraph.rl.imitation.ImitationConfig`'s fields of the same names).
        max_states: label the first ``max_states`` decision epochs of an episode, then stop (0: all).
        policy: ``None`` (the labeller plays) or a checkpoint path (that policy plays, sampled: DAgger).
        reconfigure, allocator, omega1, omega2: the env's.
    """

    n_uavs: int = 5
    n_tasks: tuple[int, int] = (1, 6)
    complexity: tuple[float, float] = (0.05, 0.95)
    episodes: int = 100
    shard: int = 0
    seed: int = 0
    split: str = "train"
    labels: str = "local"
    exhaustive_upto: int = 4
    refine: int = 1
    max_states: int = 0
    policy: str | None = None
    reconfigure: bool = True
    allocator: str = "kkt"
    omega1: float = 1.0
    omega2: float = 0.05

    def __post_init__(self) -> None:
        object.__setattr__(self, "n_tasks", tuple(int(v) for v in _pair(self.n_tasks, "n_tasks")))
        object.__setattr__(self, "complexity", tuple(float(v) for v in _pair(self.complexity, "complexity")))
        checks = [
            ("n_uavs", self.n_uavs >= 1, "must be >= 1"),
            ("n_tasks", 1 <= self.n_tasks[0] <= self.n_tasks[1], "must be 1 <= low <= high"),
            (
                "complexity",
                0.0 <= self.complexity[0] <= self.complexity[1] <= 1.0,
                "must be 0 <= low <= high <= 1",
            ),
            ("episodes", self.episodes >= 1, "must be >= 1"),
            ("shard", self.shard >= 0, "must be >= 0"),
            ("seed", self.seed >= 0, "must be >= 0"),
            ("split", self.split in SPLITS, f"must be one of {SPLITS}"),
            ("labels", self.labels in LABELS, f"must be one of {LABELS}"),
            ("exhaustive_upto", self.exhaustive_upto >= 0, "must be >= 0"),
            ("refine", self.refine >= 0, "must be >= 0"),
            ("max_states", self.max_states >= 0, "must be >= 0 (0: every epoch)"),
        ]
        for name, ok, why in checks:
            if not ok:
                raise ValidationError(name, f"{why}, got {getattr(self, name)!r}")
        if (self.shard + 1) * self.episodes > TRAIN_SEED_LIMIT // 2:
            raise ValidationError("shard", f"(shard + 1) x episodes must be <= {TRAIN_SEED_LIMIT // 2}")

    @property
    def name(self) -> str:
        """The file name (without :data:`SUFFIX`): split, sizes, seed, shard index, and for a DAgger shard a
        hash of the policy file (so shards of different policies never collide)."""
        lo, hi = self.n_tasks
        base = f"{self.split}-n{self.n_uavs}-m{lo}-{hi}-seed{self.seed}-shard{self.shard:04d}"
        return base if self.policy is None else f"{base}-dagger-{file_hash(self.policy)[:10]}"

    def seeds(self) -> list[int]:
        """The episode seeds of this shard (module docstring, "Seeds")."""
        key = [self.seed, SPLITS.index(self.split), self.n_uavs, *self.n_tasks]
        key += [round(1e6 * c) for c in self.complexity]
        half = TRAIN_SEED_LIMIT // 2
        draws = np.random.default_rng(key).choice(half, size=(self.shard + 1) * self.episodes, replace=False)
        offset = 0 if self.split == "train" else half
        return [offset + int(s) for s in draws[self.shard * self.episodes :]]

    def env_kwargs(self) -> dict[str, Any]:
        return dict(
            n_uavs=self.n_uavs,
            n_tasks=list(self.n_tasks),
            complexity=list(self.complexity),
            reconfigure=self.reconfigure,
            allocator=self.allocator,
            omega1=self.omega1,
            omega2=self.omega2,
        )

    def meta(self) -> dict[str, Any]:
        d = asdict(self)
        d["n_tasks"], d["complexity"] = list(self.n_tasks), list(self.complexity)
        d["policy_sha256"] = None if self.policy is None else file_hash(self.policy)
        return d


def _pair(v: Any, name: str) -> tuple:
    if isinstance(v, (int, float, np.integer, np.floating)):
        return (v, v)
    v = tuple(v)
    if len(v) != 2:
        raise ValidationError(name, f"must be a value or a [low, high] pair, got {list(v)!r}")
    return v


def file_hash(path: str) -> str:
    """SHA-256 of a file's bytes (names a DAgger shard's policy)."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def _comparable(meta: dict[str, Any]) -> dict[str, Any]:
    return {k: meta.get(k) for k in (*ShardSpec.__dataclass_fields__, "policy_sha256") if k != "policy"}


def write_shard(
    spec: ShardSpec,
    out_dir: str,
    jobs: int = 1,
    overwrite: bool = False,
    progress: Callable[[int], Any] | None = None,
) -> tuple[str, bool]:
    """Label ``spec``'s episodes and write the shard to ``out_dir/<spec.name>.npz`` atomically. Returns
    ``(path, written)``: an existing shard of the same spec is kept (``written = False``); one of another
    spec raises :class:`ValidationError` unless ``overwrite``. ``jobs`` worker processes label in parallel;
    ``progress(n)`` as episodes finish."""
    from dualgraph.nn.policy import DualGraphPolicy
    from dualgraph.rl.imitation import collect

    path = os.path.join(out_dir, spec.name + SUFFIX)
    if os.path.exists(path) and not overwrite:
        old = read_meta(path)
        if _comparable(old) == _comparable(spec.meta()):
            return path, False
        raise ValidationError("out", f"{path} holds a shard of another spec (overwrite=true replaces it)")
    policy = DualGraphPolicy.from_checkpoint(spec.policy) if spec.policy is not None else None
    seeds = spec.seeds()
    t0 = time.perf_counter()
    data = collect(
        spec.env_kwargs(),
        seeds,
        policy,
        jobs,
        torch_seed=spec.seed * 1_000_003 + spec.shard,
        labels=(spec.labels, spec.exhaustive_upto, spec.refine),
        progress=progress,
        max_states=spec.max_states,
    )
    meta = spec.meta() | {
        "format": SHARD_FORMAT,
        "seeds": seeds,
        "states": len(data),
        "label_seconds": time.perf_counter() - t0,
        "jobs": jobs,
    }
    arrays: dict[str, np.ndarray] = {f"obs/{k}": np.stack([o[k] for o in data.obs]) for k in data.obs[0]}
    arrays["q"] = np.stack(data.q).astype(np.float32)
    arrays["episode"] = np.asarray(data.episode, dtype=np.int64)
    arrays["epoch"] = np.asarray(data.epoch, dtype=np.int64)
    arrays["meta"] = np.asarray(json.dumps(meta))
    os.makedirs(out_dir, exist_ok=True)
    atomic_write(path, lambda fh: np.savez_compressed(fh, **arrays))
    return path, True


def read_meta(path: str) -> dict[str, Any]:
    """The ``meta`` of a shard file; a file that is not a shard raises :class:`ValidationError` naming it."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
    except (OSError, KeyError, ValueError) as e:
        raise ValidationError(os.fspath(path), f"not a label shard ({e})") from None
    if meta.get("format") != SHARD_FORMAT:
        raise ValidationError(
            os.fspath(path), f"shard format {meta.get('format')!r}, expected {SHARD_FORMAT}"
        )
    return meta


def read_shard(path: str) -> tuple[Labelled, dict[str, Any]]:
    """A shard's labelled states and ``meta``; a malformed file raises :class:`ValidationError` naming it
    and the field."""
    meta = read_meta(path)
    with np.load(path, allow_pickle=False) as z:
        obs_keys = [k for k in z.files if k.startswith("obs/")]
        if "q" not in z.files or not obs_keys:
            raise ValidationError(os.fspath(path), "not a label shard (no q or obs arrays)")
        obs = {k[4:]: z[k] for k in obs_keys}
        q = z["q"]
    n = q.shape[0]
    for k, v in obs.items():
        if v.shape[0] != n:
            raise ValidationError(f"{path}: obs/{k}", f"{v.shape[0]} states, q has {n}")
    if n != meta.get("states"):
        raise ValidationError(f"{path}: q", f"{n} states, meta says {meta.get('states')}")
    return Labelled([{k: v[s] for k, v in obs.items()} for s in range(n)], [q[s] for s in range(n)]), meta


def shard_paths(sources: Iterable[str], split: str = "train") -> list[str]:
    """The shard files of ``split`` under ``sources`` (directories, files or glob patterns), sorted, each
    once; a source that matches nothing raises :class:`ValidationError` naming it."""
    out: set[str] = set()
    for src in sources:
        if os.path.isdir(src):
            found = glob.glob(os.path.join(src, "**", f"{split}-*{SUFFIX}"), recursive=True)
        else:
            found = [p for p in glob.glob(src) if os.path.basename(p).startswith(f"{split}-")]
        if not found and split == "train":
            raise ValidationError("imitation_data", f"{src!r} holds no {split} shards (*{SUFFIX})")
        out.update(os.path.abspath(p) for p in found)
    return sorted(out)


def load_dataset(sources: Sequence[str], split: str = "train") -> tuple[list[Labelled], list[dict]]:
    """Every ``split`` shard under ``sources``, grouped by observation shape (one :class:`Labelled` per
    padded size, the unit of a training batch: see :func:`dualgraph.rl.imitation.fit`), and their metas."""
    parts, metas = [], []
    for p in shard_paths(sources, split):
        data, meta = read_shard(p)
        parts.append(data)
        metas.append(meta | {"path": p})
    return by_shape(parts), metas
