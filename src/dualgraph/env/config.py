"""The env group of the configs (``configs/env/*.yaml``) as a typed record: :class:`EnvConfig`."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, fields
from typing import Any

from dualgraph.physics.objective import DEFAULT_WEIGHTS


@dataclass(frozen=True)
class EnvConfig:
    """The configured constructor arguments of :class:`~dualgraph.env.UAVTaskAllocationEnv` (the other
    arguments keep their defaults). ``configs/env/default.yaml`` instantiates it (``_target_``); the training
    code takes :meth:`to_kwargs`, a plain dict, so ``env.n_tasks=[1,3]``-style overrides reach the env as
    before.

    Attributes:
        n_uavs: N. n_tasks, complexity: a value, or a ``[low, high]`` range drawn per reset.
        reconfigure: re-decide the pending tasks at each epoch. allocator: ``kkt`` | ``exact`` | ``sca``.
        omega1, omega2, omega3: reward weights (success, time, connectivity).
    """

    n_uavs: int = 5
    n_tasks: int | Sequence[int] = (1, 6)
    complexity: float | Sequence[float] = (0.05, 0.95)
    reconfigure: bool = True
    allocator: str = "kkt"
    omega1: float = DEFAULT_WEIGHTS.success
    omega2: float = DEFAULT_WEIGHTS.time
    omega3: float = DEFAULT_WEIGHTS.connectivity

    def to_kwargs(self) -> dict[str, Any]:
        """The env keyword arguments as plain data (sequences as lists), in field order."""
        out: dict[str, Any] = {}
        for f in fields(self):
            v = getattr(self, f.name)
            out[f.name] = list(v) if isinstance(v, (list, tuple)) else v
        return out
