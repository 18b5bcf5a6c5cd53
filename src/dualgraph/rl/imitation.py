"""Imitation warm start (stage 0 of the default recipe): behaviour cloning of the strong oracle, DAgger-style.

The expert is :func:`dualgraph.baselines.oracle.assignment_values`: every assignment of the pending tasks
under all candidate links and the ``aware`` split, simulated to the end from the current state. It gives
per pending task m and UAV i the best objective ``Q[m, i]`` (``omega1 N_succ - omega2 T_total``) over the
assignments with ``Y_m = i``; the assignment head is fitted to the soft target ``softmax(Q[m] / tau)``
(``tau = 0.05``: one second of makespan), which carries the oracle's ranking of every UAV, not only its
argmax. The topology head is fitted to keep every candidate link (the oracle's). X is not fitted: the
``aware`` split prior of :class:`~dualgraph.nn.heads.SplitHead` is the oracle's split.

Round 0 plays the oracle's own decisions; each DAgger round plays the current policy (sampled decisions)
and labels the states it visits with the oracle (Ross et al., 2011), so the policy learns to recover from
its own mistakes. The weights with the lowest regret on held-out states are kept.

``labels="local"`` replaces the exhaustive values of states with more than ``exhaustive_upto`` pending tasks
by a local search's (:func:`dualgraph.baselines.oracle.local_assignment_values`: single-task moves from
HEFT's assignment and from the previous epoch's label, then one refining sweep per (m, i)); at N = 5 it
costs ~17x fewer simulations at 6 pending tasks (``scripts/bench_labels.py``). The held-out states keep
exhaustive labels, so model selection and the reported regret are measured against the true oracle.
"""

from __future__ import annotations

import multiprocessing
import queue
import time
from collections.abc import Callable, Sequence
from concurrent.futures import ProcessPoolExecutor
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np
import torch

from dualgraph.nn.encoder import GraphBatch
from dualgraph.nn.heads import upper_pairs
from dualgraph.nn.policy import DualGraphPolicy, PolicyConfig, obs_to_batch


@dataclass
class ImitationConfig:
    """Budget of the imitation stage (``episodes = 0`` skips it)."""

    episodes: int = 0  # training episodes per round (expert round + each DAgger round)
    rounds: int = 1  # DAgger rounds after the expert round
    val_episodes: int = 100  # held-out episodes (expert-played) for model selection
    epochs: int = 30  # fitting epochs of the expert round (and of every round unless dagger_epochs)
    dagger_epochs: int | None = None  # fitting epochs of each DAgger round (None: epochs); they continue
    #   from the previous round's weights, so fewer epochs over the grown data suffice
    threads: int | None = None  # torch intra-op threads while fitting (None: leave torch's setting)
    lr: float = 1e-3
    weight_decay: float = 1e-4
    batch: int = 256
    tau: float = 0.05  # temperature of the soft target, in objective units (0.05 = 1 s of makespan)
    topology_coef: float = 0.1
    jobs: int = 2  # worker processes for the oracle labels
    labels: str = "exhaustive"  # "exhaustive" | "local": training labels (validation labels stay exhaustive)
    exhaustive_upto: int = 4  # labels="local": states with at most this many pending tasks stay exhaustive
    refine: int = 1  # labels="local": sweeps per (m, i) row value (local_assignment_values)

    def __post_init__(self) -> None:
        if self.labels not in LABELS:
            raise ValueError(f"labels: must be one of {LABELS}, got {self.labels!r}")
        if self.dagger_epochs is not None and self.dagger_epochs < 1:
            raise ValueError(f"dagger_epochs: must be >= 1 or None, got {self.dagger_epochs}")
        if self.threads is not None and self.threads < 1:
            raise ValueError(f"threads: must be >= 1 or None, got {self.threads}")
        if self.exhaustive_upto < 0 or self.refine < 0:
            raise ValueError(
                f"exhaustive_upto / refine: must be >= 0, got {self.exhaustive_upto} / {self.refine}"
            )


LABELS = ("exhaustive", "local")


def label_state(scenario, timeline, w: tuple[float, float], labels: tuple[str, int, int], start=None):
    """``(assignment, Q [M, N])`` of one state: the exhaustive oracle's values, or (``labels[0] == "local"``
    and more than ``labels[1]`` pending tasks) the local search's (:func:`local_assignment_values`, refine
    ``labels[2]``, started from HEFT and ``start`` if given)."""
    from dualgraph.baselines.oracle import STRONG_RULE, assignment_values, local_assignment_values

    kind, upto, refine = labels
    if kind == "exhaustive" or len(timeline.unstarted) <= upto:
        return assignment_values(scenario, timeline, STRONG_RULE, *w)
    starts = () if start is None else (start,)
    best, q, _ = local_assignment_values(scenario, timeline, STRONG_RULE, *w, starts=starts, refine=refine)
    return best, q


@dataclass
class Labelled:
    """Oracle-labelled states: ``obs`` (env observations) and ``q`` ``[S, M, N]`` (NaN off pending rows);
    ``episode`` / ``epoch`` (the episode seed and decision epoch of each state) where the collector kept
    them (:func:`collect` does)."""

    obs: list[dict[str, np.ndarray]]
    q: list[np.ndarray]
    episode: list[int] = field(default_factory=list)
    epoch: list[int] = field(default_factory=list)

    def __add__(self, other: Labelled) -> Labelled:
        return Labelled(
            self.obs + other.obs, self.q + other.q, self.episode + other.episode, self.epoch + other.epoch
        )

    def __len__(self) -> int:
        return len(self.obs)

    def tensors(self, device: str | torch.device = "cpu") -> tuple[GraphBatch, torch.Tensor]:
        obs = {k: np.stack([o[k] for o in self.obs]) for k in self.obs[0]}
        return obs_to_batch(obs, device), torch.as_tensor(np.stack(self.q), device=device)


def _collect(args: tuple, tick: Callable[[int], Any] | None = None) -> Labelled:
    """Worker: play ``seeds`` (one episode each) with the oracle (``state is None``) or the policy, labelling
    the first ``max_states`` decision epochs of each (``args[5]``; 0: all, then the episode stops); after
    each episode ``tick(1)`` (in process) or a ``1`` on the queue ``args[6]`` (a worker's progress)."""
    env_kwargs, seeds, state, torch_seed, labels, max_states = args[:6]
    queue = args[6] if len(args) > 6 else None
    torch.set_num_threads(1)
    from dualgraph.baselines.oracle import STRONG_RULE as rule
    from dualgraph.env import UAVTaskAllocationEnv

    env = UAVTaskAllocationEnv(**env_kwargs)
    pol = None
    if state is not None:
        pol = DualGraphPolicy(PolicyConfig(**state[0]))
        pol.load_state_dict(state[1])
        pol.eval()
    gen = torch.Generator().manual_seed(int(torch_seed))
    w = (env.omega1, env.omega2)
    out = Labelled([], [])
    for s in seeds:
        obs, _ = env.reset(seed=int(s))
        done, best, epoch = False, None, 0
        while not done and (max_states <= 0 or epoch < max_states):
            best, q = label_state(env.scenario, env.timeline, w, labels, start=best)
            qq = np.full(obs["started_uav"].shape, np.nan, dtype=np.float32)  # [M_max, N_max]
            qq[: q.shape[0], : q.shape[1]] = q
            out.obs.append(obs)
            out.q.append(qq)
            out.episode.append(int(s))
            out.epoch.append(epoch)
            epoch += 1
            if pol is None:
                action = env.decision_to_action(rule.build(env.scenario, best))
            else:
                action = pol.act(obs, mode="sample", k=1, generator=gen)[0].to_env()[0]
            obs, _, term, trunc, _ = env.step(action)
            done = term or trunc
        if tick is not None:
            tick(1)
        if queue is not None:
            queue.put(1)
    return out


def collect(
    env_kwargs: dict[str, Any],
    seeds: list[int],
    policy: DualGraphPolicy | None,
    jobs: int,
    torch_seed: int,
    labels: tuple[str, int, int] = ("exhaustive", 0, 0),
    progress: Callable[[int], Any] | None = None,
    max_states: int = 0,
) -> Labelled:
    """Oracle-labelled states of one episode per seed, played by the oracle or by ``policy``; ``labels`` as
    in :func:`label_state`; ``max_states > 0`` labels only the first that many decision epochs of each
    episode. ``progress(n)`` is called as episodes finish (``n`` of them; from the workers through a queue
    when ``jobs > 1``); the labels do not depend on it."""
    kw = {k: v for k, v in env_kwargs.items() if k != "predictor_labels"}
    state = None
    if policy is not None:
        state = (asdict(policy.config), {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()})
    chunks = [seeds[i::jobs] for i in range(jobs) if seeds[i::jobs]]
    args = [(kw, c, state, torch_seed + i, labels, max_states) for i, c in enumerate(chunks)]
    if jobs <= 1:
        parts = [_collect(a, progress) for a in args]
    elif progress is None:
        with ProcessPoolExecutor(max_workers=jobs) as ex:
            parts = list(ex.map(_collect, args))
    else:
        with multiprocessing.Manager() as manager, ProcessPoolExecutor(max_workers=jobs) as ex:
            q = manager.Queue()
            futures = [ex.submit(_collect, (*a, q)) for a in args]
            while True:
                finished = all(f.done() for f in futures)
                n = 0
                try:
                    while True:
                        n += q.get(timeout=0.0 if n or finished else 0.5)
                except queue.Empty:
                    pass
                if n:
                    progress(n)
                if finished:
                    break
            parts = [f.result() for f in futures]
    out = Labelled([], [])
    for p in parts:
        out = out + p
    return out


def regret(policy: DualGraphPolicy, g: GraphBatch, q: torch.Tensor) -> tuple[float, float]:
    """``(share of pending rows where the greedy Y is an oracle-best UAV, mean regret in objective units)``
    of the assignment head on labelled states."""
    with torch.no_grad():
        logits = policy.assign_head(policy.encode(g), g)
    qf = torch.nan_to_num(q, nan=-1e9)
    rows = g.pending & ~torch.isnan(q).all(-1)
    chosen = torch.gather(qf, -1, logits.argmax(-1, keepdim=True)).squeeze(-1)
    r = (qf.max(-1).values - chosen)[rows]
    return float((r <= 1e-9).float().mean()), float(r.mean())


def imitation_loss(policy: DualGraphPolicy, g: GraphBatch, q: torch.Tensor, cfg: ImitationConfig):
    """Soft cross-entropy of the assignment head to ``softmax(Q / tau)`` on pending rows, plus
    ``topology_coef`` times the Bernoulli loss of keeping every candidate link."""
    enc = policy.encode(g)
    logits = policy.assign_head(enc, g)
    rows = g.pending & ~torch.isnan(q).all(-1)  # [B, M]
    qs = torch.nan_to_num(q, nan=-1e9)
    target = torch.softmax((qs - qs.max(-1, keepdim=True).values) / cfg.tau, -1)  # [B, M, N]
    ce = -((target * torch.log_softmax(logits, -1)).sum(-1) * rows).sum() / rows.sum().clamp_min(1)
    cand = g.cand_adj & g.uav_mask[:, :, None] & g.uav_mask[:, None, :]
    pairs = upper_pairs(cand).float()
    tl = policy.topology_head(enc, g)
    keep = torch.nn.functional.binary_cross_entropy_with_logits(tl, torch.ones_like(tl), reduction="none")
    return ce + cfg.topology_coef * (keep * pairs).sum() / pairs.sum().clamp_min(1), ce


def by_shape(data: Labelled | Sequence[Labelled]) -> list[Labelled]:
    """``data`` split into groups of one observation shape (the states of a group stack into one batch);
    the groups in order of first appearance, each state's order kept."""
    parts = [data] if isinstance(data, Labelled) else list(data)
    groups: dict[tuple, Labelled] = {}
    for part in parts:
        for o, q in zip(part.obs, part.q, strict=True):
            key = tuple(sorted((k, np.shape(v)) for k, v in o.items()))
            groups.setdefault(key, Labelled([], [])).obs.append(o)
            groups[key].q.append(q)
    return list(groups.values())


def regret_groups(
    policy: DualGraphPolicy, groups: list[tuple[GraphBatch, torch.Tensor]]
) -> tuple[float, float]:
    """:func:`regret` over several shape groups (sizes): the mean over the groups of each group's share and
    mean regret, so every size counts alike however many rows it has (one group: :func:`regret` itself)."""
    if len(groups) == 1:
        return regret(policy, *groups[0])
    per = [regret(policy, g, q) for g, q in groups]
    return float(np.mean([a for a, _ in per])), float(np.mean([r for _, r in per]))


def fit(
    policy: DualGraphPolicy,
    data: Labelled | Sequence[Labelled],
    val: Labelled | Sequence[Labelled],
    cfg: ImitationConfig,
    gen: torch.Generator,
    epochs: int | None = None,
    log=None,
    step0: int = 0,
    progress: Callable[[int], Any] | None = None,
) -> dict[str, float]:
    """Fit encoder + Y / A heads on ``data``; keep the epoch with the lowest regret on ``val``. Logs
    ``imitation/*`` at step ``step0 + epoch``; ``progress(1)`` after each epoch.

    States of different sizes (a dataset across sizes, :mod:`dualgraph.rl.dataset`) are fitted in batches
    of one shape each (:func:`by_shape`: no padding across sizes); each epoch shuffles the states within
    each shape and then the order of all the batches. With one shape the batches are those of a plain
    shuffle, as before multi-size data existed. The validation regret is the mean over the sizes of each
    size's mean regret (:func:`regret_groups`)."""
    device = next(policy.parameters()).device
    train = [d.tensors(device) for d in by_shape(data)]
    valid = [d.tensors(device) for d in by_shape(val)]
    params = [p for n, p in policy.named_parameters() if not n.startswith(("predictor", "value_head"))]
    opt = torch.optim.AdamW(params, lr=cfg.lr, eps=1e-5, weight_decay=cfg.weight_decay)
    n = sum(q.shape[0] for _, q in train)
    best: tuple[float, dict | None, dict] = (np.inf, None, {})
    for epoch in range(epochs or cfg.epochs):
        policy.train()
        batches = []
        for k, (_, q) in enumerate(train):
            perm = torch.randperm(q.shape[0], generator=gen)
            batches += [(k, perm[s : s + cfg.batch]) for s in range(0, q.shape[0], cfg.batch)]
        if len(train) > 1:
            batches = [batches[i] for i in torch.randperm(len(batches), generator=gen).tolist()]
        tot = 0.0
        for k, idx in batches:
            g, q = train[k]
            idx = idx.to(device)
            loss, ce = imitation_loss(policy, g.index(idx), q[idx], cfg)
            opt.zero_grad()
            loss.backward()
            torch.nn.utils.clip_grad_norm_(params, 1.0)
            opt.step()
            tot += ce.item() * len(idx)
        policy.eval()
        acc, reg = regret_groups(policy, valid)
        if log is not None:
            log("imitation/losses/cross_entropy", tot / n, step0 + epoch)
            log("imitation/charts/val_best_share", acc, step0 + epoch)
            log("imitation/charts/val_regret", reg, step0 + epoch)
        if progress is not None:
            progress(1)
        if reg < best[0]:
            stats = {"val_best_share": acc, "val_regret": reg, "epoch": epoch, "train_ce": tot / n}
            best = (reg, {k: v.clone() for k, v in policy.state_dict().items()}, stats)
    policy.load_state_dict(best[1])
    return best[2]


def imitate(
    policy: DualGraphPolicy,
    env_kwargs: dict[str, Any],
    cfg: ImitationConfig,
    rng: np.random.Generator,
    gen: torch.Generator,
    seed_limit: int,
    log=None,
    progress=None,
    bar=None,
    extra: Sequence[Labelled] = (),
    extra_val: Sequence[Labelled] = (),
) -> list[dict]:
    """The whole stage: expert round, ``cfg.rounds`` DAgger rounds; returns one stats dict per round.

    ``extra`` / ``extra_val``: labelled states from disk (:func:`dualgraph.rl.dataset.load_dataset`, e.g.
    other sizes) fitted in every round beside the collected ones / added to the held-out states. With
    ``cfg.episodes = 0`` nothing is collected for training and one round fits ``extra`` alone.

    ``progress(stats)`` is called after each round; ``bar(total, desc, unit)`` (e.g.
    :func:`dualgraph.rl.progress.progress_bar`) makes a bar for each labelling (episodes) and fitting
    (epochs) phase. Scalars go to ``log`` at the fitting epoch counted over the rounds (``round * epochs +
    epoch`` when every round fits ``epochs``)."""
    n_seeds = cfg.val_episodes + cfg.episodes * (1 + cfg.rounds)
    seeds = rng.choice(seed_limit, size=n_seeds, replace=False).tolist()
    t0 = time.perf_counter()

    def phase(total: int, desc: str, unit: str):
        return bar(total, desc, unit) if bar is not None else None

    b = phase(cfg.val_episodes, "labelling held-out states", "episode")
    val = collect(
        env_kwargs, seeds[: cfg.val_episodes], None, cfg.jobs, int(rng.integers(2**31)), progress=_tick(b)
    )
    _close(b)
    data = Labelled([], [])
    history = []
    extra, held_out = list(extra), [val, *extra_val]
    n_extra = sum(len(e) for e in extra)
    for r in range(1 + (cfg.rounds if cfg.episodes > 0 else 0)):
        lo = cfg.val_episodes + r * cfg.episodes
        played_by = None if r == 0 else policy
        labels = (cfg.labels, cfg.exhaustive_upto, cfg.refine)
        who = "oracle" if r == 0 else "policy"
        if cfg.episodes > 0:
            desc = f"round {r + 1}/{1 + cfg.rounds}: labelling {who}-played states"
            b = phase(cfg.episodes, desc, "episode")
            data = data + collect(
                env_kwargs, seeds[lo : lo + cfg.episodes], played_by, cfg.jobs, lo, labels, progress=_tick(b)
            )
            _close(b)
        n_states = len(data) + n_extra
        epochs = cfg.epochs if r == 0 or cfg.dagger_epochs is None else cfg.dagger_epochs
        b = phase(epochs, f"round {r + 1}/{1 + cfg.rounds}: fitting {n_states} states", "epoch")
        train = [data, *extra] if extra else data
        step0 = 0 if r == 0 else cfg.epochs + (r - 1) * epochs
        threads = torch.get_num_threads()
        if cfg.threads is not None:
            torch.set_num_threads(cfg.threads)
        try:
            stats = fit(policy, train, held_out, cfg, gen, epochs, log=log, step0=step0, progress=_tick(b))
        finally:
            torch.set_num_threads(threads)
        _close(b)
        n_val = sum(len(v) for v in held_out)
        stats.update(round=r, states=n_states, val_states=n_val, wall_s=time.perf_counter() - t0)
        history.append(stats)
        if progress is not None:
            progress(stats)
    return history


def _tick(bar) -> Callable[[int], Any] | None:
    return None if bar is None else bar.update


def _close(bar) -> None:
    if bar is not None:
        bar.close()
