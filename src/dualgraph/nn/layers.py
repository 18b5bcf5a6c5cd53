"""Dense masked graph layers for tiny graphs (N ≈ 5 UAVs, M ≤ 6 tasks).

Shapes use fixed letters: ``B`` batch, ``M`` tasks, ``N`` UAVs, ``H`` heads, ``D`` hidden, ``E`` edge feats.
Masked rows never produce NaN: a node with no valid neighbour aggregates zeros.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

NEG = -1e9


def masked_softmax(scores: Tensor, mask: Tensor, dim: int = -1) -> Tensor:
    """Softmax over ``dim`` restricted to ``mask``; rows without a valid entry give all zeros (not NaN)."""
    scores = scores.masked_fill(~mask, NEG)
    w = torch.softmax(scores, dim=dim) * mask
    return w / w.sum(dim=dim, keepdim=True).clamp_min(1e-12)


def mlp(d_in: int, d_hidden: int, d_out: int, layers: int = 2) -> nn.Sequential:
    """``layers`` linear layers with ReLU in between (orthogonal init, zero bias)."""
    mods: list[nn.Module] = []
    d = d_in
    for _ in range(layers - 1):
        mods += [nn.Linear(d, d_hidden), nn.ReLU()]
        d = d_hidden
    mods.append(nn.Linear(d, d_out))
    seq = nn.Sequential(*mods)
    for m in seq:
        if isinstance(m, nn.Linear):
            nn.init.orthogonal_(m.weight, math.sqrt(2))
            nn.init.zeros_(m.bias)
    return seq


class UavEdgeAttention(nn.Module):
    r"""Edge-aware attention on the UAV graph, one round.

    Implements eq. eqUavAttentionScore, eqUavAttentionCoefficient and eqUavEmbeddingUpdate:

    .. math::
        s_{ij} = a^\top \mathrm{LeakyReLU}(W_q h_i + W_k h_j + W_e e_{ij}),\quad
        \alpha_{ij} = \mathrm{softmax}_{j \in N_i} s_{ij},\quad
        h_i' = \sigma(W_0 h_i + \textstyle\sum_j \alpha_{ij} W_U h_j)

    (GATv2-style scoring, ``H`` heads concatenated). With ``attention=False`` (the GNN ablation) the weights
    are equal, ``alpha_ij = 1/|N_i|``.

    Shapes:
        h ``[B, N, D]``, adj ``[B, N, N]`` bool, e ``[B, N, N, E]`` → ``[B, N, D]``.
    """

    def __init__(self, d: int, d_edge: int, heads: int = 4, attention: bool = True):
        super().__init__()
        assert d % heads == 0, "hidden size must be divisible by heads"
        self.h, self.dh, self.attention = heads, d // heads, attention
        self.w_q = nn.Linear(d, d, bias=False)
        self.w_k = nn.Linear(d, d, bias=False)
        self.w_e = nn.Linear(d_edge, d, bias=False)
        self.a = nn.Parameter(torch.empty(heads, self.dh))
        self.w_u = nn.Linear(d, d, bias=False)
        self.w_0 = nn.Linear(d, d)
        self.norm = nn.LayerNorm(d)
        nn.init.xavier_uniform_(self.a)

    def forward(self, h: Tensor, adj: Tensor, e: Tensor) -> Tensor:
        b, n, d = h.shape
        if self.attention:
            z = self.w_q(h)[:, :, None] + self.w_k(h)[:, None] + self.w_e(e)  # [B, N, N, D]
            z = nn.functional.leaky_relu(z, 0.2).view(b, n, n, self.h, self.dh)
            s = (z * self.a).sum(-1)  # [B, N, N, H]
            alpha = masked_softmax(s, adj[..., None], dim=2)  # [B, N, N, H]
        else:
            alpha = adj[..., None].float().expand(b, n, n, self.h)
            alpha = alpha / alpha.sum(2, keepdim=True).clamp_min(1.0)
        v = self.w_u(h).view(b, n, self.h, self.dh)  # [B, N, H, Dh]
        mu = torch.einsum("bijh,bjhd->bihd", alpha, v).reshape(b, n, d)  # [B, N, D]
        return self.norm(h + torch.relu(self.w_0(h) + mu))


class TaskDagMessage(nn.Module):
    r"""Predecessor / successor message passing on the task DAG, one round.

    Implements eq. eqTaskDirectedMessage and eqTaskEmbeddingUpdate:
    ``nu_pred = 1/(|P(m)|+eps) sum_p W_p h_p``, ``nu_succ`` likewise over successors,
    ``h_m' = h_m + phi_T([h_m, nu_pred, nu_succ])``.

    Shapes:
        h ``[B, M, D]``, adj ``[B, M, M]`` (``adj[b, p, m] = 1`` iff p precedes m) → ``[B, M, D]``.
    """

    def __init__(self, d: int, eps: float = 1e-6):
        super().__init__()
        self.w_p = nn.Linear(d, d, bias=False)
        self.w_s = nn.Linear(d, d, bias=False)
        self.phi = mlp(3 * d, d, d)
        self.norm = nn.LayerNorm(d)
        self.eps = eps

    def forward(self, h: Tensor, adj: Tensor) -> Tensor:
        a = adj.float()
        n_pred = a.sum(1)[..., None]  # [B, M, 1]
        n_succ = a.sum(2)[..., None]
        nu_p = torch.einsum("bpm,bpd->bmd", a, self.w_p(h)) / (n_pred + self.eps)  # [B, M, D]
        nu_s = torch.einsum("bms,bsd->bmd", a, self.w_s(h)) / (n_succ + self.eps)
        return self.norm(h + self.phi(torch.cat([h, nu_p, nu_s], -1)))


class AllNodeLayer(nn.Module):
    """All-node interaction over the joined UAV and task nodes.

    Implements eq. eqAllNodeAttention and eqAllNodeFfn: ``Z~ = Z + A(Z)``, ``Z' = Z~ + F(Z~)`` (pre-norm).
    With ``attention=False`` (the GNN ablation) ``A`` is an equal-weight mean over the valid nodes.

    Shapes:
        z ``[B, N + M, D]``, mask ``[B, N + M]`` bool → ``[B, N + M, D]``; padded nodes come out as zeros.
    """

    def __init__(self, d: int, heads: int = 4, attention: bool = True):
        super().__init__()
        self.attention = attention
        self.n1, self.n2 = nn.LayerNorm(d), nn.LayerNorm(d)
        self.mha = nn.MultiheadAttention(d, heads, batch_first=True) if attention else None
        self.mix = nn.Linear(d, d)
        self.ffn = mlp(d, 2 * d, d)

    def forward(self, z: Tensor, mask: Tensor) -> Tensor:
        y = self.n1(z)
        if self.mha is not None:
            # key padding: True = ignore. Every graph has >= 1 UAV, so no row is fully masked.
            a, _ = self.mha(y, y, y, key_padding_mask=~mask, need_weights=False)
        else:
            w = mask.float()[:, None, :].expand(-1, z.shape[1], -1)
            a = self.mix(torch.bmm(w / w.sum(-1, keepdim=True).clamp_min(1.0), y))
        z = z + a
        z = z + self.ffn(self.n2(z))
        return z * mask[..., None]
