"""Gymnasium environment (DESIGN.md §5), id ``dualgraph/UAVTaskAllocation-v0``: registered by ``import
dualgraph`` already (lazily, when gymnasium is imported) and again, idempotently, by ``import dualgraph.env``.

The only layer above the physical model that imports gymnasium.
"""

from __future__ import annotations

from dualgraph import ENV_ID
from dualgraph.env.config import EnvConfig
from dualgraph.env.environment import UAVTaskAllocationEnv, register

__all__ = ["ENV_ID", "EnvConfig", "UAVTaskAllocationEnv", "register"]

register()
