"""The dual-graph policy: encoder + Y/A/X heads + value + completion-time predictor, over env observations."""

from __future__ import annotations

from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import asdict, dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import torch
from torch import Tensor, nn

from dualgraph.env.observation import (
    CYCLES_SCALE,
    DATA_SCALE,
    FREQ_SCALE,
    POS_SCALE,
    RATE_SCALE,
    SENSE_SCALE,
    TASK_FEATURES,
    TIME_SCALE,
    UAV_FEATURES,
    VEL_SCALE,
    TaskFeature,
    UavFeature,
)
from dualgraph.nn.checkpoint import load_model
from dualgraph.nn.encoder import DualGraphEncoder, Encoded, GraphBatch
from dualgraph.nn.heads import (
    AssignHead,
    SplitHead,
    TopologyHead,
    bernoulli_logp_entropy,
    categorical_logp_entropy,
    dirichlet_logp_entropy,
    dirichlet_params,
    sample_categorical,
    sample_dirichlet,
    upper_pairs,
)
from dualgraph.nn.layers import mlp
from dualgraph.nn.predictor import CompletionPredictor
from dualgraph.physics.decision import Decision, restrict

if TYPE_CHECKING:
    from dualgraph.physics.scenario import Scenario
    from dualgraph.physics.timeline import Timeline

TOPOLOGY_MODES = ("learn", "all")
SPLIT_MODES = ("learn", "mean", "none")
FEATURE_SETS = ("paper", "heft")
PAIR_FEATURES = (
    "distance",
    "flight",
    "flight_after_busy",
    "sensing",
    "local_compute",
    "aware_compute",
    "eft",
)
N_PAIR = {"paper": 3, "heft": len(PAIR_FEATURES)}  # pair columns the assignment head reads


DEVICES = ("auto", "cpu", "cuda")

INFERENCE_THREADS = 1
"""Torch intra-op threads for one decision (:meth:`DualGraphPolicy.act_env`, ``PolicyMethod``): the graphs
are tiny, so one thread is fastest, and on a busy machine torch's default (one thread per core) is many
times slower (spinning workers wait for each other). ``threads=None`` keeps ``torch.set_num_threads``'s."""


@contextmanager
def torch_threads(n: int | None) -> Iterator[None]:
    """Run the block with ``n`` torch intra-op threads and restore the previous count after it (``None``:
    leave the setting alone)."""
    if n is None:
        yield
        return
    if isinstance(n, bool) or not isinstance(n, int) or n < 1:
        raise ValueError(f"threads: must be a positive int or None, got {n!r}")
    old = torch.get_num_threads()
    if old == n:
        yield
        return
    torch.set_num_threads(n)
    try:
        yield
    finally:
        torch.set_num_threads(old)


def resolve_device(name: str) -> torch.device:
    """``"auto"``: CUDA when available, else CPU; ``"cuda"`` raises ``ValueError`` without a GPU."""
    if name not in DEVICES:
        raise ValueError(f"device: must be one of {DEVICES}, got {name!r}")
    if name == "cuda" and not torch.cuda.is_available():
        raise ValueError("device: 'cuda' was asked for but torch sees no CUDA device (use auto or cpu)")
    if name == "auto":
        name = "cuda" if torch.cuda.is_available() else "cpu"
    return torch.device(name)


@dataclass
class PolicyConfig:
    """Plain-data configuration of :class:`DualGraphPolicy` (saved in checkpoints)."""

    d_task: int = len(TASK_FEATURES)
    d_uav: int = len(UAV_FEATURES)
    d_edge: int = 2
    hidden: int = 64
    rounds: int = 5
    layers: int = 2
    heads: int = 4
    encoder: str = "attention"
    topology: str = "learn"
    split: str = "learn"
    concentration: float = 20.0
    topology_bias: float = 0.0  # initial logit of the topology head (2.0: keep ~88 % of candidate links)
    features: str = "paper"  # "heft": all PAIR_FEATURES (sensing, compute and finish estimates) enter phi_Y
    split_prior: str = "none"  # "aware": phi_X corrects the logits of the aware split rule (zero at start)
    split_entropy: bool = True  # the Dirichlet's differential entropy enters the entropy (bonus)


def obs_to_batch(obs: dict[str, Any], device: str | torch.device = "cpu") -> GraphBatch:
    """Env observation(s) (single or batched numpy dict) → :class:`GraphBatch`.

    Pair features (task m, UAV i, :data:`PAIR_FEATURES`; time units of the env, :data:`TIME_SCALE` s): the
    paper recipe's three, distance from the UAV's (post-job) position to the task centre, the flight-time
    estimate ``d / v_max`` and that plus the UAV's time until free for sensing; then (``features="heft"``) the
    sensing time ``L_m / rho_i``, the local compute time ``kappa_i c_m L_m / f_i``, the compute time under
    the aware split over every candidate link ``L_m / sum_j 1 / tau_ij`` (queues ignored), and the earliest
    finish estimate ``max(flight after busy, until ready + flight) + sensing + aware compute`` (HEFT's EFT
    without queues).
    """
    t = {k: torch.as_tensor(np.asarray(v), dtype=torch.float32, device=device) for k, v in obs.items()}
    if t["task_features"].dim() == 2:
        t = {k: v[None] for k, v in t.items()}
    tf, uf = t["task_features"], t["uav_features"]
    diff = tf[:, :, None, :2] - uf[:, None, :, :2]  # [B, M, N, 2]
    dist = diff.norm(dim=-1)  # in POS_SCALE units
    v = (uf[..., UavFeature.V_MAX] * VEL_SCALE).clamp_min(1e-3)  # [B, N] m/s
    fly = dist * POS_SCALE / v[:, None, :] / TIME_SCALE
    busy = fly + uf[:, None, :, UavFeature.SENSING_BUSY]  # [B, M, N]
    start = torch.maximum(busy, tf[..., TaskFeature.UNTIL_READY][:, :, None] + fly)
    data = tf[..., TaskFeature.DATA] * DATA_SCALE  # [B, M] Mbit
    sense = (uf[..., UavFeature.SENSE_RATE] * SENSE_SCALE).clamp_min(1e-6)  # [B, N] Mbit/s
    t_sen = data[:, :, None] / sense[:, None, :] / TIME_SCALE
    freq = (uf[..., UavFeature.CPU_FREQ] * FREQ_SCALE).clamp_min(1e-6)  # [B, N] GHz
    cyc = tf[..., TaskFeature.CYCLES_PER_BIT] * CYCLES_SCALE  # [B, M] Gcycles/Mbit
    tau_cmp = uf[..., UavFeature.KAPPA][:, None, :] * cyc[:, :, None] / freq[:, None, :]  # [B, M, N] s/Mbit
    link_rate = t["link_rate"] * RATE_SCALE if "link_rate" in t else torch.zeros_like(t["candidate_adj"])
    cand = (t["candidate_adj"] > 0.5) & (link_rate > 0)  # [B, N, N]
    deg = cand.sum(-1, keepdim=True).clamp_min(1)  # [B, N, 1]
    inf = torch.full_like(link_rate, float("inf"))
    tau_tx = torch.where(cand, deg / link_rate.clamp_min(1e-9), inf)  # all candidate links, equal shares
    tau_tx = tau_tx.masked_fill(torch.eye(tau_tx.shape[-1], dtype=torch.bool, device=tau_tx.device), 0.0)
    speed = 1.0 / (tau_tx[:, None] + tau_cmp[:, :, None, :])  # [B, M, N(i), N(j)] Mbit/s at j
    speed = speed.masked_fill(~(t["uav_mask"] > 0.5)[:, None, None, :], 0.0).sum(-1)  # [B, M, N]
    t_aware = data[:, :, None] / speed.clamp_min(1e-9) / TIME_SCALE
    t_local = data[:, :, None] * tau_cmp / TIME_SCALE
    eft = start + t_sen + t_aware
    pair = torch.stack([dist, fly, busy, t_sen, t_local, t_aware, eft], -1).clamp(
        -100.0, 100.0
    )  # [B, M, N, 7]
    return GraphBatch(
        task_x=tf,
        task_mask=t["task_mask"] > 0.5,
        pending=(t["pending"] > 0.5) & (t["task_mask"] > 0.5),
        task_adj=t["task_adj"] > 0.5,
        uav_x=uf,
        uav_mask=t["uav_mask"] > 0.5,
        cand_adj=t["candidate_adj"] > 0.5,
        edge_x=t["edge_features"],
        pair_x=pair,
        queue=uf[..., UavFeature.SENSING_BUSY : UavFeature.COMPUTE_BUSY + 1],
        started_uav=t["started_uav"],
        link_rate=link_rate,
        tau_cmp=tau_cmp,
    )


@dataclass
class Actions:
    """A batch of decisions. Shapes: assign ``[B, M]`` long, adj ``[B, N, N]`` bool, split ``[B, M, N]``."""

    assign: Tensor
    adj: Tensor
    split: Tensor

    def to_env(self) -> list[dict[str, np.ndarray]]:
        """One env action dict per batch element (topology as bits over ``np.triu_indices(N, 1)``)."""
        n = self.adj.shape[-1]
        iu, ju = np.triu_indices(n, 1)
        a, adj, x = self.assign.cpu().numpy(), self.adj.cpu().numpy(), self.split.detach().cpu().numpy()
        return [
            {
                "assign": a[b].astype(np.int64),
                "topology": adj[b][iu, ju].astype(np.int8),
                "split": x[b].astype(np.float32),
            }
            for b in range(len(a))
        ]

    def to_env_batched(self) -> dict[str, np.ndarray]:
        """The batch as one batched env action (``assign [B, M]`` int64, ``topology [B, P]`` int8,
        ``split [B, M, N]`` float32): what a gymnasium vector env's ``step`` takes."""
        n = self.adj.shape[-1]
        iu, ju = np.triu_indices(n, 1)
        adj = self.adj.cpu().numpy()
        return {
            "assign": self.assign.cpu().numpy().astype(np.int64),
            "topology": adj[:, iu, ju].astype(np.int8),
            "split": self.split.detach().cpu().numpy().astype(np.float32),
        }

    @staticmethod
    def from_env(actions: dict[str, np.ndarray] | list[dict[str, np.ndarray]], device="cpu") -> Actions:
        """Inverse of :meth:`to_env` for a batched dict (``assign [B, M]``, ``topology [B, P]``) or a list."""
        if isinstance(actions, list):
            actions = {k: np.stack([a[k] for a in actions]) for k in actions[0]}
        assign = torch.as_tensor(np.asarray(actions["assign"]), dtype=torch.long, device=device)
        bits = torch.as_tensor(np.asarray(actions["topology"]), dtype=torch.bool, device=device)
        split = torch.as_tensor(np.asarray(actions["split"]), dtype=torch.float32, device=device)
        n = split.shape[-1]
        iu, ju = np.triu_indices(n, 1)
        adj = torch.zeros(bits.shape[0], n, n, dtype=torch.bool, device=device)
        adj[:, iu, ju] = bits
        adj = adj | adj.transpose(1, 2)
        return Actions(assign, adj, split)

    def index(self, idx) -> Actions:
        return Actions(self.assign[idx], self.adj[idx], self.split[idx])


def actions_to_decision(act: Actions, scenario: Scenario, timeline: Timeline | None) -> Decision:
    """One policy decision (batch of 1) → a validated-shape :class:`Decision` for ``scenario``: the masking
    rule of :func:`~dualgraph.physics.decision.restrict` (links restricted to candidates, split rows to
    ``C_{i,m}`` and renormalised, all zero → local, started tasks frozen) on the real UAVs and tasks."""
    n, m = scenario.n_uavs, scenario.n_tasks
    adj = act.adj[0, :n, :n].cpu().numpy()
    iu, ju = np.nonzero(np.triu(adj, 1))
    assign = act.assign[0, :m].cpu().numpy().astype(int).tolist()
    x = act.split[0, :m, :n].detach().cpu().numpy().astype(float).tolist()
    links = zip(iu.tolist(), ju.tolist(), strict=True)
    return restrict(scenario, timeline, assign, links, x)[0]


class DualGraphPolicy(nn.Module):
    """Encoder (:class:`DualGraphEncoder`), heads Y / A / X (:mod:`dualgraph.nn.heads`), value ``V(G)`` and
    the completion-time predictor. Works for any N and M (no size in the weights) and is permutation
    equivariant in UAVs and tasks.

    ``topology="all"`` keeps every candidate link (stage 2, assignment RL); ``split="mean"`` / ``"none"``
    fix X to the uniform / local split (the Mean Split / No Split benchmarks). Fixed parts add nothing to
    the log-prob or entropy.
    """

    def __init__(self, config: PolicyConfig | None = None, **overrides: Any):
        super().__init__()
        cfg = config or PolicyConfig()
        if overrides:
            cfg = PolicyConfig(**{**asdict(cfg), **overrides})
        if cfg.topology not in TOPOLOGY_MODES:
            raise ValueError(f"topology: must be one of {TOPOLOGY_MODES}, got {cfg.topology!r}")
        if cfg.split not in SPLIT_MODES:
            raise ValueError(f"split: must be one of {SPLIT_MODES}, got {cfg.split!r}")
        if cfg.features not in FEATURE_SETS:
            raise ValueError(f"features: must be one of {FEATURE_SETS}, got {cfg.features!r}")
        self.config = cfg
        d = cfg.hidden
        self.encoder = DualGraphEncoder(
            cfg.d_task, cfg.d_uav, cfg.d_edge, d, cfg.rounds, cfg.layers, cfg.heads, cfg.encoder
        )
        self.assign_head = AssignHead(d, N_PAIR[cfg.features])
        self.topology_head = TopologyHead(d, cfg.d_edge)
        self.split_head = SplitHead(d, cfg.d_edge, cfg.concentration, prior=cfg.split_prior)
        self.value_head = mlp(d, d, 1)
        self.predictor = CompletionPredictor(d)
        nn.init.orthogonal_(self.value_head[-1].weight, 1.0)
        nn.init.constant_(self.topology_head.phi[-1].bias, cfg.topology_bias)

    @property
    def device(self) -> torch.device:
        return next(self.parameters()).device

    # ------------------------------------------------------------------ pieces
    def encode(self, g: GraphBatch) -> Encoded:
        return self.encoder(g)

    def value(self, enc: Encoded) -> Tensor:
        return self.value_head(enc.z_graph).squeeze(-1)

    @staticmethod
    def fixed_assign(g: GraphBatch) -> Tensor:
        """Assignment of started tasks from the observation (``started_uav`` one-hot → argmax; 0 if none)."""
        return g.started_uav.argmax(-1)

    def _split_fixed(self, support: Tensor, assign: Tensor) -> Tensor:
        if self.config.split == "none":
            return nn.functional.one_hot(assign, support.shape[-1]).float()
        return support.float() / support.float().sum(-1, keepdim=True).clamp_min(1)

    def sample(
        self, g: GraphBatch, enc: Encoded, greedy: bool = False, gen: torch.Generator | None = None
    ) -> Actions:
        """Draw (Y, A, X) in the order of eq. eqJointPolicyFactor (greedy: argmax, p > 1/2, the mean)."""
        logits_y = self.assign_head(enc, g)
        assign = logits_y.argmax(-1) if greedy else sample_categorical(logits_y, gen)
        assign = torch.where(g.pending, assign, self.fixed_assign(g))
        cand = g.cand_adj & g.uav_mask[:, :, None] & g.uav_mask[:, None, :]
        if self.config.topology == "all":
            adj = cand
        else:
            p = torch.sigmoid(self.topology_head(enc, g))
            u = torch.rand(p.shape, generator=gen).to(p.device)  # CPU generator, any device
            bits = (p > 0.5) if greedy else (u < p)
            bits = bits & upper_pairs(cand)
            adj = bits | bits.transpose(1, 2)
        logits_x, support = self.split_head(enc, g, assign, adj)
        if self.config.split == "learn":
            alpha = dirichlet_params(logits_x, support, self.split_head.log_conc)
            if greedy:
                a = alpha * support
                split = a / a.sum(-1, keepdim=True)
            else:
                split = sample_dirichlet(alpha, support, gen)
        else:
            split = self._split_fixed(support, assign)
        return Actions(assign, adj, split * g.task_mask[..., None])

    def log_prob_entropy(
        self, g: GraphBatch, enc: Encoded, act: Actions, rows: Tensor | None = None
    ) -> tuple[Tensor, Tensor]:
        """Joint log-prob and entropy of ``act`` (sums of the learned parts, eq. eqJointPolicyFactor).

        ``rows`` ``[B, M]`` bool: the task rows whose Y and X terms count (default: every pending task); the
        default recipe passes the rows that act, i.e. start sensing before the next decision epoch (the
        others are decided again then)."""
        rows = g.pending if rows is None else rows & g.pending
        logits_y = self.assign_head(enc, g)
        lp, ent = categorical_logp_entropy(logits_y, act.assign, rows.float())
        cand = g.cand_adj & g.uav_mask[:, :, None] & g.uav_mask[:, None, :]
        if self.config.topology == "learn":
            lpa, enta = bernoulli_logp_entropy(self.topology_head(enc, g), act.adj, upper_pairs(cand).float())
            lp, ent = lp + lpa, ent + enta
        if self.config.split == "learn":
            adj = act.adj & cand
            logits_x, support = self.split_head(enc, g, act.assign, adj)
            alpha = dirichlet_params(logits_x, support, self.split_head.log_conc)
            lpx, entx = dirichlet_logp_entropy(alpha, act.split, support, rows)
            lp = lp + lpx
            if self.config.split_entropy:
                ent = ent + entx
        return lp, ent

    def predict(self, g: GraphBatch, enc: Encoded, act: Actions) -> tuple[Tensor, Tensor]:
        """Predicted ``(T_total [B], F_m [B, M])`` in seconds for a candidate decision."""
        return self.predictor(enc, g, act.assign, act.adj, act.split)

    # ------------------------------------------------------------------ public API
    def forward(self, obs: dict[str, Any], **kw: Any) -> dict[str, np.ndarray]:
        """``policy(obs)`` is :meth:`act_env`: the env action for an env observation (greedy, K = 1, one
        torch thread by default). For log-probs, values and candidates use :meth:`act`; for training,
        :meth:`evaluate_actions`."""
        return self.act_env(obs, **kw)

    def act_env(
        self,
        obs: dict[str, Any],
        mode: str = "greedy",
        k: int = 1,
        generator: torch.Generator | None = None,
        threads: int | None = INFERENCE_THREADS,
    ) -> dict[str, np.ndarray]:
        """The action ``env.step`` takes, from the observation the env returned, for one env or a vector
        env (``gymnasium.make_vec``, sync or async: its batched observation gives a batched action)::

            obs, _ = env.reset(seed=0)
            obs, reward, terminated, truncated, info = env.step(policy.act_env(obs))

            envs = gymnasium.make_vec("dualgraph/UAVTaskAllocation-v0", num_envs=4)
            obs, _ = envs.reset(seed=0)
            obs, rewards, terminated, truncated, infos = envs.step(policy.act_env(obs))

        Defaults as the evaluation harness: the greedy decision (argmax Y, links with p > 1/2, the Dirichlet
        mean X), K = 1, so it is deterministic. ``mode`` / ``k`` / ``generator`` are those of :meth:`act`
        (e.g. ``mode="sample", k=4`` is the paper's best-of-K); ``threads`` the torch threads for the call
        (:data:`INFERENCE_THREADS`; restored after).

        Returns:
            one action dict (``assign [M]`` int64, ``topology [P]`` int8 bits over ``np.triu_indices(N, 1)``,
            ``split [M, N]`` float32) for a single observation; for a batched one (``task_features``
            ``[B, M, F]``, a vector env's) the same keys with a leading batch axis (``assign [B, M]``, ...),
            as :meth:`Actions.to_env_batched` (``Actions.to_env()`` gives one dict per element).
        """
        single = not isinstance(obs, GraphBatch) and np.asarray(obs["task_features"]).ndim == 2
        with torch_threads(threads):
            actions, _ = self.act(obs, mode=mode, k=k, generator=generator)
        return actions.to_env()[0] if single else actions.to_env_batched()

    @torch.no_grad()
    def act(
        self,
        obs: dict[str, Any],
        mode: str = "sample",
        k: int = 4,
        generator: torch.Generator | None = None,
    ) -> tuple[Actions, dict[str, Tensor]]:
        """Decide for a (batched) observation, as a batch of :class:`Actions` (for an env action call
        :meth:`act_env`, or ``actions.to_env()[0]``). Training code calls this: it samples, K = 4 by default,
        and leaves torch's thread count alone.

        Args:
            obs: env observation dict (single or batched).
            mode: ``"sample"`` or ``"greedy"``.
            k: best-of-K (eq. eqPredictionSelection): K candidates per observation, the one with the smallest
                predicted ``T_total`` is kept; ``k = 1`` disables it. In ``"sample"`` mode the candidates are
                K samples; in ``"greedy"`` mode the greedy decision (argmax Y, p > 1/2, mean X) and K - 1
                samples.
            generator: the source of randomness.

        Returns:
            ``(actions, info)`` with ``info["log_prob"]``, ``info["value"]``, ``info["t_pred"]``.
        """
        g = obs if isinstance(obs, GraphBatch) else obs_to_batch(obs, self.device)
        enc = self.encode(g)
        b = g.task_x.shape[0]
        k = max(1, int(k))
        cands, gk, enck = self.candidates(g, enc, mode, k, generator)
        t_all, _ = self.predict(gk, enck, cands)
        best = t_all.view(b, k).argmin(-1) + torch.arange(b, device=t_all.device) * k
        act, t_pred = cands.index(best), t_all[best]
        lp, _ = self.log_prob_entropy(g, enc, act)
        return act, {"log_prob": lp, "value": self.value(enc), "t_pred": t_pred}

    @torch.no_grad()
    def candidates(
        self, g: GraphBatch, enc: Encoded, mode: str, k: int, generator: torch.Generator | None = None
    ) -> tuple[Actions, GraphBatch, Encoded]:
        """``k`` candidate decisions per observation, grouped by observation (``[B * k]``): samples, and in
        ``"greedy"`` mode the greedy decision first. Returns the candidates and the repeated inputs."""
        if mode not in ("sample", "greedy"):
            raise ValueError(f"mode: must be 'sample' or 'greedy', got {mode!r}")
        b = g.task_x.shape[0]
        if k == 1:
            return self.sample(g, enc, greedy=mode == "greedy", gen=generator), g, enc
        rep = torch.arange(b, device=g.task_x.device).repeat_interleave(k)
        gk, enck = g.index(rep), Encoded(enc.z_uav[rep], enc.z_task[rep], enc.z_graph[rep])
        cands = self.sample(gk, enck, gen=generator)
        if mode == "greedy":  # candidate 0 of each observation is the greedy decision
            first = torch.arange(b, device=rep.device) * k
            top = self.sample(g, enc, greedy=True, gen=generator)
            cands.assign[first], cands.adj[first], cands.split[first] = top.assign, top.adj, top.split
        return cands, gk, enck

    def evaluate_actions(
        self, obs: dict[str, Any] | GraphBatch, actions: Actions
    ) -> tuple[Tensor, Tensor, Tensor]:
        """``(log_prob [B], entropy [B], value [B])`` of given actions (for the PPO update)."""
        g = obs if isinstance(obs, GraphBatch) else obs_to_batch(obs, self.device)
        enc = self.encode(g)
        lp, ent = self.log_prob_entropy(g, enc, actions)
        return lp, ent, self.value(enc)

    # ------------------------------------------------------------------ checkpoints
    def checkpoint_dict(self) -> dict[str, Any]:
        return {"policy_config": asdict(self.config), "model": self.state_dict()}

    @classmethod
    def from_checkpoint(cls, path: str, map_location: str = "cpu") -> DualGraphPolicy:
        """Load a policy saved by the trainer, in eval mode, through
        :func:`dualgraph.nn.checkpoint.load_model` (the one checkpoint reader: plain-data ``weights_only``
        load; a missing, truncated or unsafe file, another architecture or non-finite weights raise one
        :class:`~dualgraph.nn.checkpoint.CheckpointError` naming the file)."""
        return load_model(path, lambda cfg: cls(PolicyConfig(**cfg)), map_location)
