"""dualgraph: dual-graph multi-UAV task allocation (scenarios, allocator, timeline, environment, policy).

The physical model imports only numpy / scipy / networkx / cvxpy; the environment adds gymnasium and the
learning code torch, each imported only when used.

``import dualgraph`` alone makes ``gymnasium.make("dualgraph/UAVTaskAllocation-v0")`` work without importing
gymnasium itself: the id is registered (by entry-point string, so the env module loads on the first ``make``)
at once if gymnasium is already imported, else right after gymnasium's own import finishes.
"""

from __future__ import annotations

import importlib.abc
import importlib.util
import sys

from dualgraph.physics.decision import Decision, mean_split_decision
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.generator import ScenarioConfig, generate_scenario
from dualgraph.physics.scenario import UAV, Link, Params, Scenario, Task, load_scenario
from dualgraph.physics.timeline import Block, Outcome, Timeline, simulate

__all__ = [
    "UAV",
    "Block",
    "Decision",
    "Link",
    "Outcome",
    "Params",
    "Scenario",
    "ScenarioConfig",
    "Task",
    "Timeline",
    "ValidationError",
    "allocate",
    "generate_scenario",
    "load_scenario",
    "mean_split_decision",
    "simulate",
]
__version__ = "0.1.0"

ENV_ID = "dualgraph/UAVTaskAllocation-v0"  # the env's id (dualgraph.env.ENV_ID is this one)
_ENV_ENTRY_POINT = "dualgraph.env.environment:UAVTaskAllocationEnv"


def _register_env(gymnasium) -> None:
    """Register :data:`ENV_ID` with ``gymnasium`` by entry point (no-op when registered)."""
    if ENV_ID not in gymnasium.registry:
        gymnasium.register(id=ENV_ID, entry_point=_ENV_ENTRY_POINT)


class _RegisterAfterGymnasium(importlib.abc.MetaPathFinder):
    """A one-shot import hook: when ``gymnasium`` is first imported, register :data:`ENV_ID` right after its
    module has run (the physical model never imports gymnasium, so ``import dualgraph`` must not either)."""

    def find_spec(self, name, path=None, target=None):
        if name != "gymnasium":
            return None
        if self in sys.meta_path:
            sys.meta_path.remove(self)
        spec = importlib.util.find_spec(name)
        if spec is None or spec.loader is None or not hasattr(spec.loader, "exec_module"):
            return spec
        run = spec.loader.exec_module

        def exec_module(module) -> None:
            run(module)
            _register_env(module)

        spec.loader.exec_module = exec_module  # this spec's own loader instance
        return spec


if "gymnasium" in sys.modules:
    _register_env(sys.modules["gymnasium"])
elif not any(isinstance(f, _RegisterAfterGymnasium) for f in sys.meta_path):
    sys.meta_path.insert(0, _RegisterAfterGymnasium())


def __getattr__(name: str):
    if name == "allocate":  # cvxpy is imported lazily: the timeline alone stays light
        from dualgraph.physics.allocation import allocate

        return allocate
    raise AttributeError(f"module 'dualgraph' has no attribute {name!r}")
