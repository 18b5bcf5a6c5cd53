"""Learning models (torch): the dual-graph encoder, decision heads, completion-time predictor and policy."""

from __future__ import annotations

from dualgraph.nn.encoder import DualGraphEncoder, Encoded, GraphBatch
from dualgraph.nn.policy import Actions, DualGraphPolicy, PolicyConfig, obs_to_batch

__all__ = [
    "Actions",
    "DualGraphEncoder",
    "DualGraphPolicy",
    "Encoded",
    "GraphBatch",
    "PolicyConfig",
    "obs_to_batch",
]
