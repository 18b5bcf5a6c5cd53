"""The action codec of the env (docs/design.md#environment): an action dict (assign, topology, split) to a
:class:`Decision`
with the masked entries reported, and back."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from dualgraph.physics.decision import Decision, restrict

if TYPE_CHECKING:
    from dualgraph.physics.timeline import Timeline


def action_to_decision(
    action: Mapping[str, Any], timeline: Timeline, static: Any, max_tasks: int, max_uavs: int, n_pairs: int
) -> tuple[Decision, dict[str, tuple]]:
    """Interpret an action (see :class:`~dualgraph.env.UAVTaskAllocationEnv`) at the timeline's current epoch;
    ``static`` is the env's per-scenario view (:func:`~dualgraph.env.observation.obs_static`). The fields are
    checked here; the masking rule is :func:`dualgraph.physics.decision.restrict`.

    Returns:
        The :class:`Decision` (rows of started tasks hold their frozen values) and the masked parts:
        ``{"assign": ((m, given, used), ...), "topology": ((i, j), ...), "split": ((m, j), ...)}``.

    Raises:
        ValueError: a missing / unknown key, a wrong shape or an invalid entry, naming the field.
    """
    if not isinstance(action, Mapping):
        raise ValueError(
            f"action: expected a dict with keys assign, topology, split, got {type(action).__name__}"
        )
    extra = set(action) - {"assign", "topology", "split"}
    if extra:
        raise ValueError(f"action: unknown keys {sorted(map(str, extra))}")
    mt, nu = max_tasks, max_uavs
    assign_a = _field(action, "assign", (mt,), integral=True)
    if assign_a.size and (assign_a.min() < 0 or assign_a.max() >= nu):
        raise ValueError(f"action['assign']: entries must be in 0..{nu - 1}")
    topo_a = _field(action, "topology", (n_pairs,), integral=True)
    if topo_a.size and (topo_a.min() < 0 or topo_a.max() > 1):
        raise ValueError("action['topology']: entries must be 0 or 1")
    split_a = _field(action, "split", (mt, nu))
    if split_a.size and (split_a.min() < 0 or split_a.max() > 1):
        raise ValueError("action['split']: entries must be in [0, 1]")
    pairs = static.pairs
    links = [pairs[k] for k, bit in enumerate(topo_a.tolist()) if bit]
    return restrict(timeline.scenario, timeline, assign_a.tolist(), links, split_a.tolist())


def decision_to_action(
    decision: Decision, static: Any, max_tasks: int, max_uavs: int, n_pairs: int
) -> dict[str, np.ndarray]:
    """Encode a :class:`Decision` as an element of the action space (split in float32)."""
    st = static
    assign = np.zeros(max_tasks, dtype=np.int64)
    assign[: len(decision.assign)] = decision.assign
    topology = np.zeros(n_pairs, dtype=np.int8)
    for i, j in decision.topology:
        topology[st.pair_index[i, j]] = 1
    split = np.zeros((max_tasks, max_uavs), dtype=np.float32)
    for m, row in enumerate(decision.split):
        for j, v in row:
            split[m, j] += v
    return {"assign": assign, "topology": topology, "split": split}


def _field(action: Mapping[str, Any], key: str, shape: tuple[int, ...], integral: bool = False) -> np.ndarray:
    """``action[key]`` as a finite numeric array of ``shape`` (integer-valued if ``integral``)."""
    f = f"action['{key}']"
    if key not in action:
        raise ValueError(f"{f}: missing")
    try:
        a = np.asarray(action[key])
    except (TypeError, ValueError) as e:
        raise ValueError(f"{f}: not an array ({e})") from None
    if a.shape != shape:
        raise ValueError(f"{f}: expected shape {shape}, got {a.shape}")
    if a.dtype.kind not in "biuf":
        raise ValueError(f"{f}: expected a numeric array, got dtype {a.dtype}")
    if a.dtype.kind == "f":
        if not np.isfinite(a).all():
            raise ValueError(f"{f}: entries must be finite (got NaN or inf)")
        if integral:
            if not (a == np.round(a)).all():
                raise ValueError(f"{f}: entries must be integers")
            a = a.astype(np.int64)
    return a
