"""Decision heads: assignment Y, topology A, split X (given Y and A), and value V.

Each head returns logits; the log-probabilities, entropies and samples are computed here with masks, so a
decision's joint log-prob is the sum of its parts (eq. eqJointPolicyFactor). Sampling takes an explicit
``torch.Generator``.
"""

from __future__ import annotations

import math

import torch
from torch import Tensor, nn

from dualgraph.nn.encoder import Encoded, GraphBatch
from dualgraph.nn.layers import NEG, masked_softmax, mlp


class AssignHead(nn.Module):
    """Implements eq. eqAssignmentProb: per task a softmax over UAVs of a cross-attention score.

    ``phi_Y = (W_q [z_m, z_G]) . (W_k z_i) / sqrt(D) + psi(e_mi)``, where ``e_mi`` are task-UAV pair
    features (distance, flight-time estimate): an addition to the paper's ``phi_Y(z_i, z_m, z_G)``.

    Shapes: → logits ``[B, M, N]``.
    """

    def __init__(self, d: int, d_pair: int):
        super().__init__()
        self.w_q = nn.Linear(2 * d, d)
        self.w_k = nn.Linear(d, d)
        self.pair = mlp(d_pair, d, 1)
        self.scale = 1.0 / math.sqrt(d)

    def forward(self, enc: Encoded, g: GraphBatch) -> Tensor:
        m = enc.z_task.shape[1]
        q = self.w_q(torch.cat([enc.z_task, enc.z_graph[:, None].expand(-1, m, -1)], -1))  # [B, M, D]
        k = self.w_k(enc.z_uav)  # [B, N, D]
        s = torch.einsum("bmd,bnd->bmn", q, k) * self.scale  # [B, M, N]
        s = s + self.pair(g.pair_x[..., : self.pair[0].in_features]).squeeze(-1)  # paper: 3 columns
        return s.masked_fill(~g.uav_mask[:, None, :], NEG)


class TopologyHead(nn.Module):
    """Implements eq. eqTopologyProb: a symmetric Bernoulli logit per candidate pair from
    ``phi_A(z_i + z_j, z_i * z_j, e_ij, z_G)`` (symmetric by construction).

    Shapes: → logits ``[B, N, N]`` (symmetric; only candidate pairs are used).
    """

    def __init__(self, d: int, d_edge: int):
        super().__init__()
        self.phi = mlp(3 * d + d_edge, d, 1)

    def forward(self, enc: Encoded, g: GraphBatch) -> Tensor:
        zu = enc.z_uav
        n = zu.shape[1]
        zi, zj = zu[:, :, None].expand(-1, -1, n, -1), zu[:, None].expand(-1, n, -1, -1)
        e = 0.5 * (g.edge_x + g.edge_x.transpose(1, 2))
        zg = enc.z_graph[:, None, None].expand(-1, n, n, -1)
        return self.phi(torch.cat([zi + zj, zi * zj, e, zg], -1)).squeeze(-1)  # [B, N, N]


SPLIT_PRIORS = ("none", "aware")


class SplitHead(nn.Module):
    """Implements eq. eqSplitProb: logits ``phi_X(z_i, z_j, z_m, z_G, e_ij)`` over computing UAVs j for the
    task's sensing UAV i, masked to ``C_{i,m} = {i} ∪ N_i(A)`` (``e_ii = 0``).

    The split distribution is a Dirichlet with concentration ``c * softmax + alpha_min`` over ``C``; its
    mean is (up to ``alpha_min``) the masked softmax of the paper. With ``prior="aware"`` (beyond the paper)
    ``phi_X`` is a correction added to the logits of the aware rule (:meth:`aware_logits`) and starts at zero,
    so the initial split is the queue-free water-filling optimum instead of a random one.

    Shapes: assign ``[B, M]``, adj ``[B, N, N]`` bool → logits ``[B, M, N]``, support ``[B, M, N]`` bool.
    """

    def __init__(self, d: int, d_edge: int, concentration: float = 20.0, prior: str = "none"):
        super().__init__()
        if prior not in SPLIT_PRIORS:
            raise ValueError(f"split_prior: must be one of {SPLIT_PRIORS}, got {prior!r}")
        self.phi = mlp(4 * d + d_edge, d, 1)
        self.log_conc = nn.Parameter(torch.tensor(math.log(concentration)))
        self.prior = prior
        if prior == "aware":  # start exactly at the aware rule: the correction is zero at initialisation
            nn.init.zeros_(self.phi[-1].weight)
            nn.init.zeros_(self.phi[-1].bias)

    @staticmethod
    def aware_logits(g: GraphBatch, assign: Tensor, adj: Tensor) -> Tensor:
        """``log(1 / tau_j)``: the ``aware`` split rule of the baselines (:func:`dualgraph.baselines.rules.
        split_row`) as logits, under the retained links ``adj``. ``tau_j = [j != i] k_i / R1_ij + kappa_j c_m
        / f_j`` is the time one Mbit of task m spends in transmission and computation at j, with ``k_i`` the
        retained degree of the sensing UAV i (equal share of ``B_i`` and ``P_i``, :func:`dualgraph.physics.
        channel.full_band_rates`). Shapes: assign ``[B, M]``, adj ``[B, N, N]`` bool → ``[B, M, N]``."""
        b, m = assign.shape
        n = adj.shape[1]
        deg = adj.sum(-1).clamp_min(1).float()  # [B, N]
        r1 = torch.gather(g.link_rate, 1, assign[..., None].expand(b, m, n))  # [B, M, N] R1 of (i_m, j)
        k = torch.gather(deg, 1, assign)[..., None]  # [B, M, 1]
        own = nn.functional.one_hot(assign, n).bool()
        tx = torch.where(own, torch.zeros_like(r1), k / r1.clamp_min(1e-9))  # [B, M, N] s / Mbit
        return -torch.log((tx + g.tau_cmp).clamp_min(1e-9))

    def support(self, assign: Tensor, adj: Tensor, g: GraphBatch) -> Tensor:
        b, m = assign.shape
        n = adj.shape[1]
        rows = torch.gather(adj, 1, assign[..., None].expand(b, m, n))  # [B, M, N] neighbours of sensing UAV
        own = nn.functional.one_hot(assign, n).bool()
        return (rows | own) & g.uav_mask[:, None, :]

    def forward(self, enc: Encoded, g: GraphBatch, assign: Tensor, adj: Tensor) -> tuple[Tensor, Tensor]:
        b, m = assign.shape
        n, d = enc.z_uav.shape[1], enc.z_uav.shape[2]
        zi = torch.gather(enc.z_uav, 1, assign[..., None].expand(b, m, d))  # [B, M, D] sensing UAV
        e = torch.gather(g.edge_x, 1, assign[:, :, None, None].expand(b, m, n, g.edge_x.shape[-1]))
        e = e * (~nn.functional.one_hot(assign, n).bool())[..., None]  # e_ii = 0   # [B, M, N, E]
        x = torch.cat(
            [
                zi[:, :, None].expand(-1, -1, n, -1),
                enc.z_uav[:, None].expand(-1, m, -1, -1),
                enc.z_task[:, :, None].expand(-1, -1, n, -1),
                enc.z_graph[:, None, None].expand(-1, m, n, -1),
                e,
            ],
            -1,
        )
        logits = self.phi(x).squeeze(-1)  # [B, M, N]
        if self.prior == "aware":
            logits = logits + self.aware_logits(g, assign, adj)
        return logits, self.support(assign, adj, g)


# ---------------------------------------------------------------- distributions


def categorical_logp_entropy(logits: Tensor, action: Tensor, rows: Tensor) -> tuple[Tensor, Tensor]:
    """Sum over valid ``rows`` ``[B, M]`` of log pi(action) and entropy. logits ``[B, M, N]``."""
    logp_all = torch.log_softmax(logits, -1)
    lp = torch.gather(logp_all, -1, action[..., None]).squeeze(-1)
    ent = -(logp_all.exp() * logp_all).sum(-1)
    return (lp * rows).sum(-1), (ent * rows).sum(-1)


def bernoulli_logp_entropy(logits: Tensor, bits: Tensor, pairs: Tensor) -> tuple[Tensor, Tensor]:
    """Sum over the candidate pairs ``pairs`` ``[B, N, N]`` (upper triangle) of Bernoulli terms."""
    lp = -nn.functional.binary_cross_entropy_with_logits(logits, bits.float(), reduction="none")
    p = torch.sigmoid(logits)
    ent = nn.functional.binary_cross_entropy_with_logits(logits, p, reduction="none")
    return (lp * pairs).sum((1, 2)), (ent * pairs).sum((1, 2))


def dirichlet_params(logits: Tensor, support: Tensor, log_conc: Tensor, alpha_min: float = 0.05) -> Tensor:
    """Concentrations ``c * masked_softmax(logits) + alpha_min`` on the support (1 elsewhere, unused)."""
    p = masked_softmax(logits, support)
    alpha = log_conc.exp() * p + alpha_min
    return torch.where(support, alpha, torch.ones_like(alpha))


def dirichlet_logp_entropy(alpha: Tensor, x: Tensor, support: Tensor, rows: Tensor) -> tuple[Tensor, Tensor]:
    """Masked Dirichlet log-density of ``x`` and entropy, summed over ``rows`` whose support has >= 2 UAVs
    (a one-UAV support is deterministic: log-prob 0, entropy 0). Shapes ``[B, M, N]``, rows ``[B, M]``."""
    k = support.sum(-1)  # [B, M]
    active = rows & (k >= 2)
    a = torch.where(support, alpha, torch.zeros_like(alpha))
    a0 = a.sum(-1)
    xs = torch.where(support, x.clamp_min(1e-6), torch.ones_like(x))
    xs = torch.where(support, xs / xs.masked_fill(~support, 0).sum(-1, keepdim=True), xs)
    log_b = torch.where(support, torch.lgamma(alpha), torch.zeros_like(alpha)).sum(-1) - torch.lgamma(a0)
    lp = ((a - 1) * torch.log(xs) * support).sum(-1) - log_b
    dig = torch.where(support, torch.digamma(alpha), torch.zeros_like(alpha))
    ent = log_b + (a0 - k) * torch.digamma(a0) - ((a - 1) * dig * support).sum(-1)
    zero = torch.zeros_like(lp)
    return torch.where(active, lp, zero).sum(-1), torch.where(active, ent, zero).sum(-1)


def sample_dirichlet(alpha: Tensor, support: Tensor, gen: torch.Generator | None) -> Tensor:
    """Gamma-normalisation sampling restricted to the support; rows sum to 1 over it."""
    # the generator is a CPU one: draw on the CPU, then move (same numbers on every device)
    a = alpha.cpu()
    gam = torch._standard_gamma(a, generator=gen) if gen is not None else torch._standard_gamma(a)
    gam = gam.to(alpha.device)
    gam = gam.clamp_min(1e-12) * support
    return gam / gam.sum(-1, keepdim=True).clamp_min(1e-12)


def sample_categorical(logits: Tensor, gen: torch.Generator | None) -> Tensor:
    """Gumbel-max sampling with an explicit generator. logits ``[..., N]`` → indices ``[...]``."""
    u = torch.rand(logits.shape, generator=gen).to(logits.device).clamp(1e-10, 1 - 1e-10)  # CPU generator
    return (logits - torch.log(-torch.log(u))).argmax(-1)


def upper_pairs(cand: Tensor) -> Tensor:
    """Candidate pairs ``i < j`` as a bool mask ``[B, N, N]``."""
    n = cand.shape[-1]
    return cand & torch.ones(n, n, dtype=torch.bool, device=cand.device).triu(1)
