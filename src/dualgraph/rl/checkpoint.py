"""Checkpoints as plain data: loadable with ``torch.load(path, weights_only=True)``."""

from __future__ import annotations

import os
from typing import Any

import numpy as np
import torch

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
) -> None:
    """Write model, optimiser, RNG states, stage/step and the run config (plain containers only)."""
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
    }
    tmp = f"{path}.tmp"
    torch.save(ck, tmp)
    os.replace(tmp, path)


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
    return ck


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
