"""Checkpoint I/O of the learning models: the guarded reader every user-facing load goes through
(:func:`read_checkpoint`), the weight check (:func:`check_weights`) and :func:`load_model`, which builds the
model of a ``{"policy_config", "model"}`` checkpoint (used by
:meth:`dualgraph.nn.policy.DualGraphPolicy.from_checkpoint`). Every failure is one :class:`CheckpointError`
naming the file. Imports nothing of :mod:`dualgraph.nn`, so the policy module can import it."""

from __future__ import annotations

import os
import pickle
import warnings
from collections.abc import Callable
from typing import Any, TypeVar

import torch

from dualgraph.physics.errors import ValidationError

_M = TypeVar("_M", bound=torch.nn.Module)


class CheckpointError(ValidationError):
    """A checkpoint that cannot be used: ``"<file>: <reason>"`` (the command line prints it, exit code 2)."""


def _first_line(e: BaseException) -> str:
    """The first informative line of an exception (torch's state-dict errors put the detail on line 2)."""
    lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip()]
    if not lines:
        return type(e).__name__
    text = lines[0] if not lines[0].endswith(":") or len(lines) == 1 else f"{lines[0]} {lines[1]}"
    return text if len(text) <= 160 else text[:157] + "..."


# how torch checkpoints begin: a zip archive (torch.save since 1.6) or a pickle (protocol 2+, legacy format)
_TORCH_MAGIC = (b"PK\x03\x04", b"\x80")


def read_checkpoint(path: str | os.PathLike, map_location: str = "cpu") -> dict[str, Any]:
    """``torch.load(path, weights_only=True)`` of a checkpoint dict; every failure is one
    :class:`CheckpointError` naming the file and the reason (missing, a directory, empty, truncated, not a
    torch file, objects other than plain data, not a dict)."""
    name = os.fspath(path)
    if os.path.isdir(name):
        raise CheckpointError(name, "is a directory, not a checkpoint file")
    if not os.path.isfile(name):
        raise CheckpointError(name, "no such file" if not os.path.exists(name) else "not a regular file")
    try:
        with open(name, "rb") as fh:
            head = fh.read(4)
    except OSError as e:
        raise CheckpointError(name, f"cannot be read ({e.strerror or e})") from None
    if not head:
        raise CheckpointError(name, "empty file, not a checkpoint")
    if not head.startswith(_TORCH_MAGIC):
        raise CheckpointError(name, "not a torch checkpoint (neither a zip archive nor a pickle)")
    try:
        with warnings.catch_warnings():  # torch warns (several lines) before refusing an unsafe pickle
            warnings.simplefilter("ignore")
            ck = torch.load(name, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        if "weights only" in str(e).lower():
            raise CheckpointError(
                name, "refused: it holds objects other than tensors and plain data (weights_only load)"
            ) from None
        raise CheckpointError(name, f"not a torch checkpoint ({_first_line(e)})") from None
    except PermissionError:
        raise CheckpointError(name, "permission denied") from None
    except (
        Exception
    ) as e:  # torch raises RuntimeError, EOFError, KeyError, ... on a truncated or foreign file
        raise CheckpointError(
            name, f"not a readable torch checkpoint ({type(e).__name__}: {_first_line(e)})"
        ) from None
    if not isinstance(ck, dict):
        raise CheckpointError(name, f"not a checkpoint: holds a {type(ck).__name__}, expected a dict")
    return ck


def check_weights(name: str, state: dict[str, Any]) -> None:
    """Raise :class:`CheckpointError` naming the file and the entry unless every entry of the state dict
    ``state`` is a tensor and every floating tensor is finite."""
    for key, value in state.items():
        if not isinstance(value, torch.Tensor):
            raise CheckpointError(name, f"model.{key}: not a tensor ({type(value).__name__})")
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise CheckpointError(name, f"model.{key}: non-finite weights (NaN or inf)")


def load_model(
    path: str | os.PathLike, build: Callable[[dict[str, Any]], _M], map_location: str = "cpu"
) -> _M:
    """The model of a policy checkpoint (:func:`read_checkpoint`) in eval mode: ``build(policy_config)``
    with the checkpoint's ``model`` state dict loaded. A missing key, a config that does not build, a wrong
    architecture or non-finite weights raise one :class:`CheckpointError` naming the file (the weights are
    checked here, at load, so NaN weights are not mistaken later for a bad input)."""
    name = os.fspath(path)
    ck = read_checkpoint(name, map_location)
    for key in ("policy_config", "model"):
        if key not in ck:
            raise CheckpointError(name, f"not a policy checkpoint: missing key {key!r}")
    cfg, state = ck["policy_config"], ck["model"]
    if not isinstance(cfg, dict) or not isinstance(state, dict):
        raise CheckpointError(name, "not a policy checkpoint: policy_config and model must be dicts")
    try:
        model = build(cfg)
    except Exception as e:  # unknown fields (TypeError), failed asserts or checks of the config
        raise CheckpointError(name, f"policy_config does not build a policy ({_first_line(e)})") from None
    check_weights(name, state)
    try:
        model.load_state_dict(state)
    except Exception as e:  # missing / unexpected keys or shape mismatches: another architecture
        raise CheckpointError(
            name, f"weights do not fit the architecture of its policy_config ({_first_line(e)})"
        ) from None
    return model.eval()
