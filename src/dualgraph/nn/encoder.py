"""The dual-graph encoder: node encoders, R rounds of intra-graph message passing, L all-node layers."""

from __future__ import annotations

from dataclasses import dataclass

import torch
from torch import Tensor, nn

from dualgraph.nn.layers import AllNodeLayer, TaskDagMessage, UavEdgeAttention, mlp

ENCODER_KINDS = ("attention", "gnn", "mlp")


@dataclass
class GraphBatch:
    """Dense padded inputs of the networks (torch tensors, float32 unless noted).

    Shapes:
        task_x ``[B, M, Ft]``; task_mask, pending ``[B, M]`` bool; task_adj ``[B, M, M]`` bool;
        uav_x ``[B, N, Fu]``; uav_mask ``[B, N]`` bool; cand_adj ``[B, N, N]`` bool;
        edge_x ``[B, N, N, E]``; pair_x ``[B, M, N, P]`` (task-UAV pair features); queue ``[B, N, Q]``;
        started_uav ``[B, M, N]`` (one-hot sensing UAV of started tasks); link_rate ``[B, N, N]`` (full-band
        rate ``R1_ij``, Mbit/s); tau_cmp ``[B, M, N]`` (compute time of one Mbit of task m at UAV j, s).
    """

    task_x: Tensor
    task_mask: Tensor
    pending: Tensor
    task_adj: Tensor
    uav_x: Tensor
    uav_mask: Tensor
    cand_adj: Tensor
    edge_x: Tensor
    pair_x: Tensor
    queue: Tensor
    started_uav: Tensor
    link_rate: Tensor  # [B, N, N] full-band rate R1_ij in Mbit/s (0 off candidate links)
    tau_cmp: Tensor  # [B, M, N] compute time per Mbit kappa_j c_m / f_j in s

    def index(self, idx: Tensor | slice) -> GraphBatch:
        return GraphBatch(**{k: v[idx] for k, v in self.__dict__.items()})

    def to(self, device: torch.device | str) -> GraphBatch:
        return GraphBatch(**{k: v.to(device) for k, v in self.__dict__.items()})

    @staticmethod
    def cat(batches: list[GraphBatch]) -> GraphBatch:
        return GraphBatch(**{k: torch.cat([getattr(b, k) for b in batches]) for k in batches[0].__dict__})


@dataclass
class Encoded:
    """Encoder outputs. Shapes: z_uav ``[B, N, D]``, z_task ``[B, M, D]``, z_graph ``[B, D]``."""

    z_uav: Tensor
    z_task: Tensor
    z_graph: Tensor


class DualGraphEncoder(nn.Module):
    """Node encoders ``phi_U^0``, ``phi_T^0``; R rounds of UAV edge attention and task DAG messages; L
    all-node layers with type embeddings (eq. eqAllNodeInput); graph embedding by masked mean pooling.

    Args:
        d_task, d_uav, d_edge: input feature sizes.
        hidden: D. rounds: R (default 5). layers: L (default 2). heads: H.
        kind: ``"attention"`` (the proposed encoder), ``"gnn"`` (equal-weight aggregation instead of
            attention), ``"mlp"`` (no message passing: node MLPs only).
    """

    def __init__(
        self,
        d_task: int,
        d_uav: int,
        d_edge: int,
        hidden: int = 64,
        rounds: int = 5,
        layers: int = 2,
        heads: int = 4,
        kind: str = "attention",
    ):
        super().__init__()
        if kind not in ENCODER_KINDS:
            raise ValueError(f"kind: must be one of {ENCODER_KINDS}, got {kind!r}")
        self.kind = kind
        self.phi_t0 = mlp(d_task, hidden, hidden)
        self.phi_u0 = mlp(d_uav, hidden, hidden)
        att = kind == "attention"
        if kind == "mlp":
            self.uav_rounds = nn.ModuleList()
            self.task_rounds = nn.ModuleList()
            self.all_node = nn.ModuleList()
            self.node_mlp = nn.ModuleList([mlp(hidden, hidden, hidden) for _ in range(2)])
        else:
            self.uav_rounds = nn.ModuleList(
                [UavEdgeAttention(hidden, d_edge, heads, attention=att) for _ in range(rounds)]
            )
            self.task_rounds = nn.ModuleList([TaskDagMessage(hidden) for _ in range(rounds)])
            self.all_node = nn.ModuleList([AllNodeLayer(hidden, heads, attention=att) for _ in range(layers)])
            self.node_mlp = nn.ModuleList()
        self.type_uav = nn.Parameter(torch.zeros(hidden))
        self.type_task = nn.Parameter(torch.zeros(hidden))
        self.graph = mlp(2 * hidden, hidden, hidden)

    def forward(self, g: GraphBatch) -> Encoded:
        hu = self.phi_u0(g.uav_x) * g.uav_mask[..., None]  # [B, N, D]
        ht = self.phi_t0(g.task_x) * g.task_mask[..., None]  # [B, M, D]
        cand = g.cand_adj & g.uav_mask[:, :, None] & g.uav_mask[:, None, :]
        dag = g.task_adj & g.task_mask[:, :, None] & g.task_mask[:, None, :]
        for u_layer, t_layer in zip(self.uav_rounds, self.task_rounds):
            hu = u_layer(hu, cand, g.edge_x) * g.uav_mask[..., None]
            ht = t_layer(ht, dag) * g.task_mask[..., None]
        n = hu.shape[1]
        if self.kind == "mlp":
            hu = hu + self.node_mlp[0](hu)
            ht = ht + self.node_mlp[1](ht)
        else:
            z = torch.cat([hu + self.type_uav, ht + self.type_task], 1)  # [B, N + M, D]
            mask = torch.cat([g.uav_mask, g.task_mask], 1)
            for layer in self.all_node:
                z = layer(z, mask)
            hu, ht = z[:, :n], z[:, n:]
        hu = hu * g.uav_mask[..., None]
        ht = ht * g.task_mask[..., None]
        pool_u = hu.sum(1) / g.uav_mask.sum(1, keepdim=True).clamp_min(1)
        pool_t = ht.sum(1) / g.task_mask.sum(1, keepdim=True).clamp_min(1)
        return Encoded(hu, ht, self.graph(torch.cat([pool_u, pool_t], -1)))
