"""The objective of the decision process, in one place (paper eqs. eqTerminalReward, eqConnectivityPenalty).

- :class:`RewardWeights`: ``omega_1`` (per completed task), ``omega_2`` (per second of makespan) and
  ``omega_3`` (penalty of a decision whose retained graph is disconnected); defaults 1, 0.05 /s, 2.
- :func:`objective`: the terminal part ``omega_1 N_succ - omega_2 T_total``.
- :func:`rank_key` / :func:`best_index` (:func:`rank_order` on arrays): how decisions held to the end are
  ranked everywhere (the oracles, the local search, the policy's best-of-K and plans): the higher objective
  first, then the shorter makespan, then the lower index (the first candidate).
- :func:`algebraic_connectivity` / :func:`is_connected`: ``lambda_2`` of the Laplacian of the retained
  topology, connected when ``lambda_2 >`` :data:`LAMBDA2_TOL` (always for a single UAV).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from dataclasses import astuple, dataclass
from typing import Any

import numpy as np

LAMBDA2_TOL = 1e-9


@dataclass(frozen=True)
class RewardWeights:
    """``omega_1``, ``omega_2``, ``omega_3`` of eqs. eqTerminalReward and eqConnectivityPenalty."""

    success: float = 1.0  # omega_1, per completed task
    time: float = 0.05  # omega_2, per second of makespan
    connectivity: float = 2.0  # omega_3, per decision with a disconnected retained graph

    def as_tuple(self) -> tuple[float, float, float]:
        """``(omega_1, omega_2, omega_3)``."""
        return astuple(self)


DEFAULT_WEIGHTS = RewardWeights()


def objective(
    outcome: Any, w_success: float = DEFAULT_WEIGHTS.success, w_time: float = DEFAULT_WEIGHTS.time
) -> float:
    """``w_success * N_succ - w_time * T_total`` (terminal part of eq. eqTerminalReward)."""
    return w_success * outcome.n_success - w_time * outcome.makespan


def rank_key(
    outcome: Any, w_success: float = DEFAULT_WEIGHTS.success, w_time: float = DEFAULT_WEIGHTS.time
) -> tuple[float, float]:
    """The ranking key of a decision by its outcome: ``(-objective, makespan)``, the smaller the better.

    The one rule for choosing between decisions held to the end: the higher objective
    (:func:`objective` with ``w_success``, ``w_time``), then the shorter makespan; among equal keys the
    first candidate (the lower index) wins, so compare ``(*rank_key(o), index)`` or use :func:`best_index`.
    """
    return -objective(outcome, w_success, w_time), outcome.makespan


def best_index(keys: Iterable[tuple[float, ...]]) -> int:
    """The index of the least key in ``keys`` (:func:`rank_key` values), the first one among equal keys;
    ``ValueError`` when ``keys`` is empty."""
    best, best_key = -1, None
    for k, key in enumerate(keys):
        if best_key is None or key < best_key:
            best, best_key = k, key
    if best_key is None:
        raise ValueError("keys: need at least one key to rank")
    return best


def rank_order(objectives: Any, makespans: Any) -> np.ndarray:
    """Candidate indices best first by :func:`rank_key` over arrays (batch evaluations): the higher
    objective, then the shorter makespan, then the lower index; ``rank_order(...)[0]`` is
    :func:`best_index` of the keys ``(-objective, makespan)``."""
    obj = np.asarray(objectives, dtype=float)
    return np.lexsort((np.arange(len(obj)), np.asarray(makespans, dtype=float), -obj))


def algebraic_connectivity(n: int, topology: Iterable[Sequence[int]]) -> float:
    """Implements the lambda_2 of eq. eqConnectivityPenalty: second-smallest eigenvalue of the Laplacian of
    the graph on ``n`` nodes with undirected edges ``topology`` (``numpy.linalg.eigvalsh``); 0.0 for
    ``n < 2``."""
    if n < 2:
        return 0.0
    lap = np.zeros((n, n))  # [N, N]
    for i, j in topology:
        lap[i, j] = lap[j, i] = -1.0
    lap[np.diag_indices(n)] = -lap.sum(axis=1)
    return float(np.linalg.eigvalsh(lap)[1])


def is_connected(n: int, topology: Iterable[Sequence[int]]) -> bool:
    """Whether the retained graph spans all ``n`` UAVs (``lambda_2 > LAMBDA2_TOL``; true for ``n < 2``)."""
    return n < 2 or algebraic_connectivity(n, topology) > LAMBDA2_TOL
