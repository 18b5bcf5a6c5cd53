"""Checkpoints as plain data: loadable with ``torch.load(path, weights_only=True)``."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch

from dualgraph.evaluation.files import atomic_path
from dualgraph.nn.checkpoint import CheckpointError, check_weights, read_checkpoint
from dualgraph.nn.policy import DualGraphPolicy, PolicyConfig

__all__ = ["CheckpointError", "load_checkpoint", "restore", "save_checkpoint"]


def save_checkpoint(
    path: str,
    policy: DualGraphPolicy,
    optimizer: torch.optim.Optimizer | None,
    *,
    stage: str,
    step: int,
    torch_gen: torch.Generator,
    np_rng: np.random.Generator,
    config: dict[str, Any],
    extra: dict[str, Any] | None = None,
    tensors: dict[str, dict[str, torch.Tensor]] | None = None,
) -> None:
    """Write model, optimiser, RNG states, stage/step and the run config (plain containers only; ``tensors``:
    further state dicts by name, e.g. stage 3's best weights so far). The write is atomic and durable
    (:func:`~dualgraph.evaluation.files.atomic_path`)."""
    os.makedirs(os.path.dirname(os.path.abspath(path)), exist_ok=True)
    ck = {
        **policy.checkpoint_dict(),
        "optimizer": optimizer.state_dict() if optimizer is not None else None,
        "stage": stage,
        "step": int(step),
        "torch_rng": torch_gen.get_state(),
        "numpy_rng": _plain(np_rng.bit_generator.state),
        "config": _plain(config),
        "extra": _plain(extra or {}),
        **{k: {n: t.detach().cpu() for n, t in v.items()} for k, v in (tensors or {}).items()},
    }
    with atomic_path(path) as tmp:  # a unique temporary name, fsync, rename: concurrent writers never clash
        torch.save(ck, tmp)


def load_checkpoint(path: str) -> dict[str, Any]:
    """Read a checkpoint with ``weights_only=True``; an unreadable, truncated, foreign or unsafe file, a
    missing key or non-finite weights raise :class:`~dualgraph.nn.checkpoint.CheckpointError` naming it and
    the reason."""
    ck = read_checkpoint(path)
    for key in ("policy_config", "model", "stage", "step", "torch_rng", "numpy_rng", "extra"):
        if key not in ck:
            raise CheckpointError(str(path), f"not a training checkpoint: missing key {key!r}")
    if not isinstance(ck["model"], dict):
        raise CheckpointError(str(path), "not a training checkpoint: model must be a state dict")
    check_weights(str(path), ck["model"])
    _check_state(str(path), ck)
    return ck


def _check_state(path: str, ck: dict[str, Any]) -> None:
    """The policy config builds a policy and both RNG states restore (on scratch generators), so resuming
    cannot fail half-way; else :class:`CheckpointError` naming the entry."""
    try:
        DualGraphPolicy(PolicyConfig(**ck["policy_config"]))
    except Exception as e:  # noqa: BLE001  (any constructor failure is a bad config)
        raise CheckpointError(
            path, f"policy_config does not build a policy ({type(e).__name__}: {e})"
        ) from None
    try:
        torch.Generator().set_state(ck["torch_rng"])
    except Exception as e:  # noqa: BLE001
        raise CheckpointError(
            path, f"torch_rng is not a torch generator state ({type(e).__name__})"
        ) from None
    for key in ("numpy_rng", *(("ppo_seed_rng",) if ck.get("ppo_seed_rng") is not None else ())):
        try:
            np.random.default_rng().bit_generator.state = ck[key]
        except Exception as e:  # noqa: BLE001
            raise CheckpointError(path, f"{key} is not a numpy PCG64 state ({type(e).__name__})") from None


def restore(
    ck: dict[str, Any], torch_gen: torch.Generator, np_rng: np.random.Generator
) -> tuple[DualGraphPolicy, dict | None]:
    """Policy from a checkpoint, and restore both RNGs in place; returns ``(policy, optimizer_state)``."""
    policy = DualGraphPolicy(PolicyConfig(**ck["policy_config"]))
    policy.load_state_dict(ck["model"])
    torch_gen.set_state(ck["torch_rng"])
    np_rng.bit_generator.state = ck["numpy_rng"]
    return policy, ck.get("optimizer")


def _plain(x: Any) -> Any:
    """Recursively convert to containers ``weights_only`` accepts (dict/list/str/int/float/bool/None)."""
    if isinstance(x, dict):
        return {str(k): _plain(v) for k, v in x.items()}
    if isinstance(x, (list, tuple)):
        return [_plain(v) for v in x]
    if isinstance(x, np.generic):
        return x.item()
    if isinstance(x, np.ndarray):
        return x.tolist()
    if x is None or isinstance(x, (str, int, float, bool)):
        return x
    return str(x)
