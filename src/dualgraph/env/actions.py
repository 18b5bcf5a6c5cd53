"""The action codec of the env (DESIGN.md §5): an action dict (assign, topology, split) to a :class:`Decision`
with the masked entries reported, and back."""

from __future__ import annotations

from collections.abc import Mapping
from typing import TYPE_CHECKING, Any

import numpy as np

from dualgraph.physics.decision import Decision

if TYPE_CHECKING:
    from dualgraph.physics.timeline import Timeline


def action_to_decision(
    action: Mapping[str, Any], timeline: Timeline, static: Any, max_tasks: int, max_uavs: int, n_pairs: int
) -> tuple[Decision, dict[str, tuple]]:
    """Interpret an action (see :class:`~dualgraph.env.UAVTaskAllocationEnv`) at the timeline's current epoch;
        ``static`` is the env's per-scenario view (:func:`~dualgraph.env.observation.obs_static`).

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
    tl, st = timeline, static
    n, pairs, candidate = st.n_uavs, st.pairs, st.pair_candidate_list
    topology, bad_links = [], []
    members = [{i} for i in range(nu)]  # C_{i,m} = {i} ∪ N_i(A) per sensing UAV i
    for k, bit in enumerate(topo_a.tolist()):
        if bit:
            i, j = pairs[k]
            if candidate[k]:
                topology.append((i, j))
                members[i].add(j)
                members[j].add(i)
            else:
                bad_links.append((i, j))
    a_list, x = assign_a.tolist(), split_a.tolist()
    assign_out = list(tl.assign)
    split_out: list[Any] = list(tl.split)  # started rows: the timeline's own (sequences of pairs)
    bad_assign, bad_split = [], []
    for m in tl.unstarted:
        i = a_list[m]
        if i >= n:
            bad_assign.append((m, i, i % n))
            i %= n
        assign_out[m] = i
        c = members[i]
        kept, total = [], 0.0
        for j, v in enumerate(x[m]):
            if v > 0.0:
                if j in c:
                    kept.append((j, v))
                    total += v
                else:
                    bad_split.append((m, j))
        split_out[m] = tuple((j, v / total) for j, v in kept) if total > 0.0 else ((i, 1.0),)
    masked = {"assign": tuple(bad_assign), "topology": tuple(bad_links), "split": tuple(bad_split)}
    dec = Decision(assign=tuple(assign_out), topology=tuple(topology), split=tuple(split_out))
    return dec, masked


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
