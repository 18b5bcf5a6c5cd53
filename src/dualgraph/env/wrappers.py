"""Wrappers that put :class:`~dualgraph.env.UAVTaskAllocationEnv` into libraries that want flat spaces
(Stable-Baselines3, most PPO / SAC implementations): :class:`FlatAction` (a ``Box`` or ``MultiDiscrete``
action for the ``Dict`` one) and :func:`flat_env` (``FlatAction`` plus gymnasium's ``FlattenObservation``).

The env's ``Dict`` action (``assign [M]``, ``topology [P]``, ``split [M, N]``; ``M = max_tasks``,
``N = max_uavs``, ``P = N (N - 1) / 2`` pairs in ``np.triu_indices(N, 1)`` order) is what the env checks and
masks; the flat action is only an encoding of it, so the env's masking rules (padded UAVs, non-candidate
links, split outside ``C_{i,m}``, renormalisation) apply unchanged after the mapping. Example::

    import gymnasium as gym
    from stable_baselines3 import PPO
    from dualgraph.env.wrappers import flat_env

    env = flat_env(gym.make("dualgraph/UAVTaskAllocation-v0"))  # Box action in [-1, 1], Box observation
    PPO("MlpPolicy", env, n_steps=64).learn(256)
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import gymnasium
import gymnasium.utils
import numpy as np
from gymnasium import spaces
from gymnasium.wrappers import FlattenObservation

FLAT_MODES = ("box", "multidiscrete")


class FlatAction(gymnasium.ActionWrapper, gymnasium.utils.RecordConstructorArgs):
    """The env's ``Dict`` action as one flat action (``mode="box"`` or ``"multidiscrete"``).

    **Box** (``mode="box"``, default): ``Box(-1, 1, (M N + P + M N,), float32)``, the concatenation
    ``[assign scores (M x N, row-major), topology (P), split (M x N, row-major)]``:

    - ``assign[m] = argmax_i score[m, i]`` (ties: the lower index; a padded UAV ``i >= n`` is masked by the
      env to ``i % n``, as for any action);
    - ``topology[k] = 1`` iff ``value[k] > 0``;
    - ``split[m, j] = (value[m, j] + 1) / 2`` (linear ``[-1, 1] -> [0, 1]``; the env keeps the entries in
      ``C_{i,m}`` and renormalises, all zero -> local).

    Values outside ``[-1, 1]`` are clipped (as Stable-Baselines3 clips Gaussian actions).

    **MultiDiscrete** (``mode="multidiscrete"``): ``MultiDiscrete([N] * M + [2] * P + [L + 1] * (M N))``
    with ``L = split_levels``: ``[assign (M), topology bits (P), split levels (M x N, row-major)]``, the
    assignment and the bits as they are and ``split[m, j] = level[m, j] / L``.

    :meth:`reverse_action` maps a ``Dict`` action back (Box: assign one-hot as ``+1`` / ``-1``, bits as
    ``+1`` / ``-1``, ``2 x - 1``; MultiDiscrete: split rounded to the nearest level), so
    ``action(reverse_action(a))`` gives ``a``'s assignment and topology, and its split exactly (Box) or to
    ``1 / (2 L)`` (MultiDiscrete).

    Raises:
        ValueError: an unknown ``mode``, ``split_levels < 1``, or (per step) a flat action of the wrong shape,
            with non-finite entries, or (MultiDiscrete) entries outside their ranges; each names the field.
    """

    def __init__(self, env: gymnasium.Env, mode: str = "box", split_levels: int = 4):
        gymnasium.utils.RecordConstructorArgs.__init__(self, mode=mode, split_levels=split_levels)
        gymnasium.ActionWrapper.__init__(self, env)
        if mode not in FLAT_MODES:
            raise ValueError(f"mode: must be one of {FLAT_MODES}, got {mode!r}")
        bad = isinstance(split_levels, bool) or not isinstance(split_levels, (int, np.integer))
        if bad or split_levels < 1:
            raise ValueError(f"split_levels: must be an int >= 1, got {split_levels!r}")
        space = env.action_space
        if not isinstance(space, spaces.Dict) or set(space.spaces) != {"assign", "topology", "split"}:
            raise ValueError(
                "env: FlatAction wraps an env with the Dict action (assign, topology, split) of "
                f"dualgraph/UAVTaskAllocation-v0, got {space}"
            )
        self.mode, self.split_levels = mode, int(split_levels)
        split_space, topo_space = space["split"], space["topology"]
        assert isinstance(split_space, spaces.Box) and isinstance(topo_space, spaces.MultiBinary)
        self.max_tasks, self.max_uavs = split_space.shape
        self.n_pairs = int(np.prod(topo_space.n))
        mt, nu, p = self.max_tasks, self.max_uavs, self.n_pairs
        self._cuts = (mt * nu, mt * nu + p)  # Box: assign scores | topology | split
        if mode == "box":
            self.action_space = spaces.Box(-1.0, 1.0, (2 * mt * nu + p,), dtype=np.float32)
        else:
            nvec = [nu] * mt + [2] * p + [self.split_levels + 1] * (mt * nu)
            self._nvec = np.array(nvec, dtype=np.int64)
            self.action_space = spaces.MultiDiscrete(self._nvec)
            self._cuts = (mt, mt + p)

    def action(self, action: Any) -> dict[str, np.ndarray]:
        """The ``Dict`` action of a flat action (the mapping of the class docstring)."""
        a = np.asarray(action)
        size = int(np.prod(self.action_space.shape or (0,)))
        if a.shape != (size,):
            raise ValueError(f"action: expected a flat {self.mode} action of shape ({size},), got {a.shape}")
        if a.dtype.kind not in "biuf":
            raise ValueError(f"action: expected numbers, got dtype {a.dtype}")
        if not np.isfinite(a).all():
            raise ValueError("action: entries must be finite (got NaN or inf)")
        mt, nu = self.max_tasks, self.max_uavs
        c1, c2 = self._cuts
        if self.mode == "box":
            a = np.clip(a.astype(np.float64), -1.0, 1.0)
            assign = a[:c1].reshape(mt, nu).argmax(-1).astype(np.int64)
            topology = (a[c1:c2] > 0.0).astype(np.int8)
            split = ((a[c2:].reshape(mt, nu) + 1.0) / 2.0).astype(np.float32)
        else:
            if not (a == np.round(a)).all() or (a < 0).any() or (a >= self._nvec).any():
                raise ValueError(f"action: entries must be integers in 0..nvec-1 of {self.action_space}")
            a = a.astype(np.int64)
            assign, topology = a[:c1], a[c1:c2].astype(np.int8)
            split = (a[c2:].reshape(mt, nu) / self.split_levels).astype(np.float32)
        return {"assign": assign, "topology": topology, "split": split}

    def reverse_action(self, action: Mapping[str, Any]) -> np.ndarray:
        """The flat action of a ``Dict`` action (e.g. ``env.unwrapped.decision_to_action(decision)``)."""
        assign = np.asarray(action["assign"], dtype=np.int64)
        bits = np.asarray(action["topology"]).astype(bool)
        split = np.clip(np.asarray(action["split"], dtype=np.float64), 0.0, 1.0)
        if self.mode == "box":
            scores = -np.ones((self.max_tasks, self.max_uavs))
            scores[np.arange(self.max_tasks), assign] = 1.0
            flat = np.concatenate([scores.ravel(), np.where(bits, 1.0, -1.0), (2.0 * split - 1.0).ravel()])
            return flat.astype(np.float32)
        levels = np.rint(split * self.split_levels).astype(np.int64)
        return np.concatenate([assign, bits.astype(np.int64), levels.ravel()])


def flat_env(env: gymnasium.Env, mode: str = "box", split_levels: int = 4) -> gymnasium.Env:
    """``FlattenObservation(FlatAction(env, mode, split_levels))``: one flat ``Box`` observation (the
    ``Dict`` keys in sorted order, each flattened row-major; gymnasium's ``flatten_space``) and a flat action,
    the spaces Stable-Baselines3's ``MlpPolicy`` and ``check_env`` want."""
    return FlattenObservation(FlatAction(env, mode=mode, split_levels=split_levels))
