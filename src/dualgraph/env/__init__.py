"""Gymnasium environment (DESIGN.md §5); ``import dualgraph.env`` registers
``dualgraph/UAVTaskAllocation-v0``.

The only layer above the physical model that imports gymnasium.
"""

from __future__ import annotations

from dualgraph.env.config import EnvConfig
from dualgraph.env.environment import ENV_ID, UAVTaskAllocationEnv, register

__all__ = ["ENV_ID", "EnvConfig", "UAVTaskAllocationEnv", "register"]

register()
