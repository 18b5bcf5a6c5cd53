"""Completion-time predictor: T̂_total and F̂_m from embeddings, a candidate decision and queue state."""

from __future__ import annotations

import torch
from torch import Tensor, nn

from dualgraph.env.observation import TaskFeature
from dualgraph.nn.encoder import Encoded, GraphBatch
from dualgraph.nn.layers import mlp

N_STRUCT = 12


def structure_features(g: GraphBatch, assign: Tensor, adj: Tensor, split: Tensor) -> Tensor:
    """Implements eq. eqStructureFeature: ``xi = f_xi(A, Y, X, z_G, O_que)`` — topology density, task-load
    distribution, split pattern, link quality and queue statistics (the ``z_G`` part enters the heads).

    Shapes: assign ``[B, M]``, adj ``[B, N, N]`` bool, split ``[B, M, N]`` → ``[B, 12]``.
    """
    um, pend = g.uav_mask.float(), (g.pending & g.task_mask).float()
    n_u = um.sum(1).clamp_min(1)
    cand = (g.cand_adj & g.uav_mask[:, :, None] & g.uav_mask[:, None, :]).float()
    a = adj.float() * cand
    density = a.sum((1, 2)) / cand.sum((1, 2)).clamp_min(1)
    data = g.task_x[..., TaskFeature.DATA] * pend  # the scaled data size
    y = nn.functional.one_hot(assign, um.shape[1]).float() * pend[..., None]  # [B, M, N]
    sense_load = (y * data[..., None]).sum(1)  # [B, N]
    comp_load = (split * data[..., None] * pend[..., None]).sum(1)  # [B, N]
    tot = data.sum(1).clamp_min(1e-6)
    local = (split * y).sum(-1)  # fraction kept local per task
    n_pend = pend.sum(1).clamp_min(1)
    gain = g.edge_x[..., 0]
    link_q = (gain * a).sum((1, 2)) / a.sum((1, 2)).clamp_min(1)
    link_min = torch.where(a > 0, gain, torch.full_like(gain, 10.0)).amin((1, 2)).clamp_max(10.0)
    q = g.queue * um[..., None]  # [B, N, Q]
    feats = [
        density,
        sense_load.amax(1) / tot,
        comp_load.amax(1) / tot,
        (comp_load / tot[:, None]).pow(2).sum(1),  # load concentration (Herfindahl)
        (local * pend).sum(1) / n_pend,
        (-(split.clamp_min(1e-9).log() * split).sum(-1) * pend).sum(1) / n_pend,
        link_q,
        link_min,
        q[..., 0].amax(1),
        q[..., 0].sum(1) / n_u,
        q[..., 1].amax(1),
        n_pend / 6.0,
    ]
    return torch.stack(feats, -1)


class CompletionPredictor(nn.Module):
    """Implements eq. eqPredictTaskToUav, eqPredictUavUpdate, eqPredictUavToTask, eqPredictTaskUpdate,
    eqPredictGlobalTime and eqPredictTaskTime.

    Predicts times in units of ``time_scale`` seconds (labels are divided by it); ``[x]^+`` via softplus
    (smooth and non-negative).

    Shapes: → t_total ``[B]``, f_task ``[B, M]`` (in seconds).
    """

    def __init__(self, d: int, time_scale: float = 50.0, eps: float = 1e-6):
        super().__init__()
        self.phi_pu = mlp(2 * d, d, d)
        self.phi_pt = mlp(2 * d, d, d)
        self.phi_g = mlp(d + N_STRUCT + d, d, 1, layers=3)
        self.phi_m = mlp(3 * d + N_STRUCT, d, 1, layers=3)
        self.time_scale, self.eps = time_scale, eps

    def forward(
        self, enc: Encoded, g: GraphBatch, assign: Tensor, adj: Tensor, split: Tensor
    ) -> tuple[Tensor, Tensor]:
        n = enc.z_uav.shape[1]
        pend = (g.pending & g.task_mask).float()
        y = nn.functional.one_hot(assign, n).float() * pend[..., None]  # [B, M, N]
        zt_bar = torch.einsum("bmn,bmd->bnd", y, enc.z_task) / (y.sum(1)[..., None] + self.eps)  # [B, N, D]
        zu_hat = enc.z_uav + self.phi_pu(torch.cat([enc.z_uav, zt_bar], -1))  # [B, N, D]
        y_all = nn.functional.one_hot(assign, n).float()
        zu_bar = torch.einsum("bmn,bnd->bmd", y_all, zu_hat)  # [B, M, D]
        zt_hat = enc.z_task + self.phi_pt(torch.cat([enc.z_task, zu_bar], -1))
        xi = structure_features(g, assign, adj, split)
        m = zt_hat.shape[1]
        pooled = (zt_hat * pend[..., None]).sum(1) / pend.sum(1, keepdim=True).clamp_min(1)
        t_total = nn.functional.softplus(self.phi_g(torch.cat([enc.z_graph, xi, pooled], -1))).squeeze(-1)
        zg = enc.z_graph[:, None].expand(-1, m, -1)
        f = nn.functional.softplus(
            self.phi_m(torch.cat([zt_hat, zu_bar, zg, xi[:, None].expand(-1, m, -1)], -1))
        )
        return t_total * self.time_scale, f.squeeze(-1) * self.time_scale


def prediction_loss(
    t_hat: Tensor, f_hat: Tensor, t_true: Tensor, f_true: Tensor, rows: Tensor, eps: float = 1e-6
) -> Tensor:
    """Implements eq. eqPredictionLoss: normalised squared error of T_total plus the mean over the
    remaining tasks ``rows`` ``[B, M]`` of that of F_m; averaged over the batch."""
    lt = ((t_hat - t_true) / (t_true.abs() + eps)).pow(2)
    lf = (((f_hat - f_true) / (f_true.abs() + eps)).pow(2) * rows).sum(-1) / rows.sum(-1).clamp_min(1)
    return (lt + lf).mean()
