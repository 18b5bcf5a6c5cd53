"""Variants of an experiment (learned policies or baselines) and their job directories."""

from __future__ import annotations

import dataclasses
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dualgraph.experiments.provenance import METADATA

BASELINE_LABELS = {
    "greedy": "Greedy",
    "nearest": "Nearest",
    "resource": "Resource priority",
    "random": "Random",
    "heft": "HEFT",
    "oracle": "Oracle",
}


# the PolicyMethod arguments a learned variant may set (Variant.policy)
POLICY_KEYS = ("mode", "k", "selector", "plan", "max_evals", "max_ms")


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
        recipe: the learned policy's training recipe (``configs/recipe/<name>.yaml`` with its budget, see
            ``bench.recipe_train`` of ``configs/experiment/base.yaml``); None: the experiment's (``paper``).
        reconfigure: the evaluation's ``reconfigure`` (None: the env config's).
        max_tasks: cells with more tasks are skipped (the oracle enumerates ``N^M`` assignments).
        seeds: the training seeds it runs for (None: every seed; deterministic baselines: ``(0,)``).
        shard: for a deterministic baseline, the job of ``seeds[i]`` evaluates every ``len(seeds)``-th test
            seed from the ``i``-th, so a slow method (the oracle) runs as several parallel jobs.
        tags: figure panels it belongs to (e.g. ``rounds``, ``baselines``).
        checkpoint: a learned variant that loads this policy checkpoint (a path relative to the
            repository root, e.g. the shipped ``checkpoints/default.pt``) instead of training one; it takes
            no ``recipe`` and no ``overrides``.
        policy: keyword arguments of the learned variant's :class:`~dualgraph.nn.method.PolicyMethod`
            over the experiment's ``bench.mode`` / ``k`` / ``selector`` (keys :data:`POLICY_KEYS`, e.g.
            ``{plan: search, max_evals: 2000}`` for the learned search with a budget).
    """

    name: str
    label: str
    learned: bool = False
    methods: tuple[str, ...] = ()
    overrides: Mapping[str, Any] = field(default_factory=dict)
    recipe: str | None = None
    reconfigure: bool | None = None
    max_tasks: int | None = None
    seeds: tuple[int, ...] | None = None
    shard: bool = False
    tags: tuple[str, ...] = ()
    checkpoint: str | None = None
    policy: Mapping[str, Any] = field(default_factory=dict)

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
        if v.recipe is not None and not v.learned:
            raise ValueError(f"variants.{name}: recipe needs a learned variant (learned: true)")
        if v.checkpoint is not None and not v.learned:
            raise ValueError(f"variants.{name}: checkpoint needs a learned variant (learned: true)")
        if v.checkpoint is not None and (v.recipe is not None or v.overrides):
            raise ValueError(f"variants.{name}: a checkpoint is loaded as it is (no recipe, no overrides)")
        if v.policy and not v.learned:
            raise ValueError(f"variants.{name}: policy needs a learned variant (learned: true)")
        bad = set(v.policy) - set(POLICY_KEYS)
        if bad:
            known = list(POLICY_KEYS)
            raise ValueError(f"variants.{name}.policy: unknown keys {sorted(bad)} (known: {known})")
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
        (d / METADATA).unlink(missing_ok=True)
    for p in d.glob("*") if d.is_dir() else []:
        if p.is_file():
            p.unlink(missing_ok=True)
