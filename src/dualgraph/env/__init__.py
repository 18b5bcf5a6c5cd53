"""Gymnasium environment (docs/design.md#environment), id ``dualgraph/UAVTaskAllocation-v0``: registered by
``import
dualgraph`` already (lazily, when gymnasium is imported) and again, idempotently, by ``import dualgraph.env``.

The only layer above the physical model that imports gymnasium. In other people's code: gymnasium's
checkers, vector envs (``gymnasium.make_vec``, sync / async) and wrappers take the env as it is; TorchRL's
``GymEnv`` / ``GymWrapper`` too (no observation key is a reserved name, the numbers in ``info`` are numpy
scalars: :data:`STEP_INFO_KEYS`); libraries that want flat spaces (Stable-Baselines3) take
:func:`~dualgraph.env.wrappers.flat_env` (:class:`~dualgraph.env.wrappers.FlatAction` + gymnasium's
``FlattenObservation``).
"""

from __future__ import annotations

from dualgraph import ENV_ID
from dualgraph.env.config import EnvConfig
from dualgraph.env.environment import (
    FINAL_INFO_KEYS,
    RESET_INFO_KEYS,
    STEP_INFO_KEYS,
    STEP_INFO_OBJECTS,
    UAVTaskAllocationEnv,
    register,
)
from dualgraph.env.wrappers import FlatAction, flat_env

__all__ = [
    "ENV_ID",
    "FINAL_INFO_KEYS",
    "RESET_INFO_KEYS",
    "STEP_INFO_KEYS",
    "STEP_INFO_OBJECTS",
    "EnvConfig",
    "FlatAction",
    "UAVTaskAllocationEnv",
    "flat_env",
    "register",
]

register()
