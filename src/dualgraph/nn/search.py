"""The learned search (beyond the paper): the policy decides which assignments are worth a simulation.

One forward pass of the policy gives, per pending task m and UAV i, the assignment head's log-probability
``log pi(Y_m = i)`` (eq. eqAssignmentProb). The search then spends simulations (the batch evaluator,
:mod:`dualgraph.physics.timeline.batch`, under the reference oracle's rule: every candidate link, the
``aware`` split) where the policy points:

1. **Its own decision** (the ``plan="epoch"`` decision, with its own topology and split) is simulated: the
   fallback.
2. **Starts**: the ``starts`` (64) most probable joint assignments of the pending tasks under the policy's
   factorised Y distribution (exact K-best enumeration, :func:`k_best_assignments`; the first is the argmax),
   simulated in one batch.
3. **Guided descent** from the best start: the single-task moves ``(m, i)`` are ranked by
   ``log pi(Y_m = i) - log pi(Y_m = cur_m)`` (the moves the policy finds least implausible first); the next
   ``width`` unscored ones (8 to 64, growing with the number of moves) are simulated in one batch; the best
   of them is taken if it improves (objective, then makespan), and the ranking starts again from the new
   point; otherwise the next ``width`` are scored, until every move around the point has been scored (a
   local optimum). When a batch holds several improving moves, they are also applied together (best first,
   one per task: each prefix is one more simulation) and the best of all is taken (``combine``).
4. **Restarts**: the next best start not yet descended, up to ``descents`` (2) descents.

When the starts would be every assignment of the pending tasks and the budget scores them all (``N^P <=
starts`` and ``<= max_evals``, no time limit, ``own=False``, no samples), the forward pass is skipped: the
same simulations, in the oracle's order (the exhaustive search under ``rule``; among assignments of equal
objective and makespan the first in that order is returned, where the policy's order would return its most
probable).

It is anytime (:class:`~dualgraph.baselines.oracle.SearchBudget`): ``max_evals`` caps the simulations
(every one counts, the policy decision's included), ``max_ms`` the wall time from the call (the forward
pass included); it stops at the budget and returns the best found so far. It is never worse than its start:
the result is the best scored assignment (under the reference rule) unless the policy's own decision scored
better (objective, then makespan; ties to the policy's decision), and both are among the scored ones. The
order of everything is deterministic (ties broken by task then UAV index); ``samples`` > 0 adds that many
sampled assignments (seeded generator) to the starts.

Speed (the same search, tested): the starts are enumerated by a compiled best-first search
(:func:`k_best_choices`, about 7x the generator at 64 starts of 6 x 5) and never more than the budget can
score; for a small pending set (every transmitter rate row in a table of
:data:`~dualgraph.baselines.oracle.KERNEL_ROWS` rows) every rate row is computed first and the candidates are
simulated by the compiled :func:`~dualgraph.baselines.local_kernel.score_kernel`. Which policy guides it is
the caller's choice: at N > 5 the one trained across sizes (``checkpoints/sizes.pt``) ranks the moves better
than the shipped one (docs/results.md, "Quality and decision time").
"""

from __future__ import annotations

import heapq
import warnings
import weakref
from collections.abc import Iterator, Sequence
from dataclasses import dataclass, field

import numpy as np
import torch
from numba import njit

from dualgraph.baselines.base import _decision
from dualgraph.baselines.local_kernel import score_kernel
from dualgraph.baselines.oracle import STRONG_RULE, SearchBudget, _job, _Scorer, kernel_job
from dualgraph.baselines.rules import DecisionRule
from dualgraph.env.observation import build_observation, obs_static
from dualgraph.nn.dense import dense_assign
from dualgraph.nn.encoder import GraphBatch
from dualgraph.nn.policy import DualGraphPolicy, actions_to_decision, obs_to_batch
from dualgraph.physics.decision import Decision
from dualgraph.physics.objective import DEFAULT_WEIGHTS
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline
from dualgraph.physics.timeline.batch import MASK_TASKS, BatchEvaluator

Key = tuple[float, float]  # (-objective, makespan): lower is better


def k_best_assignments(logp: np.ndarray) -> Iterator[tuple[tuple[int, ...], float]]:
    """The joint assignments of independent rows in decreasing total log-probability.

    ``logp`` ``[P, N]``: row ``a`` the log-probabilities of the choices of item ``a``. Yields
    ``(choices, log-prob)`` best first, each assignment once (best-first over the rank vectors: the
    children of a rank vector increment one position at or after its last non-zero one, so each vector has
    one parent; ties in the order of the heap's keys, which are deterministic).
    """
    p = len(logp)
    if p == 0:
        yield (), 0.0
        return
    order = np.argsort(-logp, axis=1, kind="stable")  # [P, N] choices per row, best first
    srt = np.take_along_axis(logp, order, axis=1)
    n = logp.shape[1]
    ranks = (0,) * p
    heap = [(-float(srt[:, 0].sum()), ranks, 0)]
    order_l, srt_l = order.tolist(), srt.tolist()  # plain ints and floats: the same numbers, no numpy scalars
    while heap:
        neg, ranks, last = heapq.heappop(heap)
        yield tuple(order_l[a][r] for a, r in enumerate(ranks)), -neg
        for a in range(last, p):
            r = ranks[a]
            if r + 1 < n:
                child = ranks[:a] + (r + 1,) + ranks[a + 1 :]
                row = srt_l[a]
                heapq.heappush(heap, (neg + (row[r] - row[r + 1]), child, a))


@njit(cache=True)
def _k_best_kernel(order, srt, neg0, k):  # pragma: no cover - compiled
    """:func:`k_best_assignments`'s first ``k`` choices ``[k', P]`` (k' <= k), compiled: the same best-first
    search with each rank vector as one integer (position 0 the most significant digit, base N: integer
    order = tuple order), so the same heap keys, the same float sums and the same pop order."""
    p, n = srt.shape
    weight = np.ones(p, np.int64)  # weight[a] = N^(P - 1 - a)
    for a in range(p - 2, -1, -1):
        weight[a] = weight[a + 1] * n
    out = np.empty((k, p), np.int64)
    heap = [(neg0, np.int64(0), np.int64(0))]
    got = 0
    while len(heap) > 0 and got < k:
        neg, code, last = heapq.heappop(heap)
        for a in range(p):
            out[got, a] = order[a, (code // weight[a]) % n]
        got += 1
        for a in range(last, p):
            r = (code // weight[a]) % n
            if r + 1 < n:
                heapq.heappush(heap, (neg + (srt[a, r] - srt[a, r + 1]), code + weight[a], np.int64(a)))
    return out[:got]


def k_best_choices(logp: np.ndarray, k: int) -> np.ndarray:
    """The first ``k`` choices ``[k', P]`` of :func:`k_best_assignments` (the same ones in the same order): by
    :func:`_k_best_kernel` where every rank vector fits one integer (``N^P < 2^62``), else by the
    generator."""
    p = len(logp)
    n = logp.shape[1] if p else 1
    if p == 0 or n**p >= 2**62:
        first = [c for c, _ in _take(k_best_assignments(logp), k)]
        return np.asarray(first, dtype=np.int64).reshape(len(first), p)
    order = np.argsort(-logp, axis=1, kind="stable")
    srt = np.ascontiguousarray(np.take_along_axis(logp, order, axis=1), dtype=np.float64)
    neg0 = -float(srt[:, 0].sum())  # the generator's first key, the same numpy sum
    return _k_best_kernel(np.ascontiguousarray(order, dtype=np.int64), srt, neg0, k)


@dataclass
class SearchResult:
    """One learned-search decision: the decision, the simulations it spent, the moves taken, and the anytime
    trace ``(simulations, elapsed ms, best objective)`` after each improvement."""

    decision: Decision
    evals: int
    moves: int
    descents: int
    from_policy: bool  # True: the policy's own decision (nothing scored better)
    trace: list[tuple[int, float, float]] = field(default_factory=list)


_GRAPH_FIELDS = (
    "task_x", "task_mask", "pending", "task_adj", "uav_x", "uav_mask", "cand_adj", "edge_x", "pair_x",
    "queue", "started_uav", "link_rate", "tau_cmp",
)  # fmt: skip  # GraphBatch's fields in order


class _AssignLogits(torch.nn.Module):
    """``encode`` then the assignment head, on the fields of a :class:`GraphBatch` (for tracing)."""

    def __init__(self, policy: DualGraphPolicy):
        super().__init__()
        self.policy = policy

    def forward(self, *fields: torch.Tensor) -> torch.Tensor:
        g = GraphBatch(*fields)
        return self.policy.assign_head(self.policy.encode(g), g)


_TRACED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def traced_assign_logits(policy: DualGraphPolicy, g: GraphBatch) -> torch.Tensor:
    """The assignment logits ``[B, M, N]`` by a ``torch.jit.trace`` of ``encode`` + the assignment head,
    frozen and optimised for inference (built once per policy object, about 1-2 s, and the first calls warm
    the JIT up; then about 3x faster than eager for these small graphs, any N and M). The same numbers as
    eager to float32 rounding (tested, 1e-4); the trace holds the weights the policy had when it was built
    (for a frozen, shipped policy)."""
    tr = _TRACED.get(policy)
    if tr is None:
        with warnings.catch_warnings():  # the tracer warns about shape-dependent Python values
            warnings.simplefilter("ignore")
            tr = torch.jit.trace(
                _AssignLogits(policy).eval(), tuple(getattr(g, f) for f in _GRAPH_FIELDS), check_trace=False
            )
            tr = torch.jit.optimize_for_inference(torch.jit.freeze(tr))
        _TRACED[policy] = tr
    return tr(*(getattr(g, f) for f in _GRAPH_FIELDS))


def policy_prior(
    policy: DualGraphPolicy,
    scenario: Scenario,
    timeline: Timeline | None,
    own: bool = True,
    traced: bool = False,
    dense: bool = False,
) -> tuple[np.ndarray, Decision | None, GraphBatch | None]:
    """One forward pass: the assignment head's log-probabilities ``[M, N]`` (float64; rows of started tasks
    included, unused), with ``own`` the greedy decision (the ``plan="epoch"`` decision at K = 1: topology
    and split heads too; else ``None``), and the graph batch. Without ``own``: ``traced``, the logits by
    :func:`traced_assign_logits` (faster) instead of eager ``encode`` + head; ``dense``, by the compiled
    :class:`~dualgraph.nn.dense.DenseAssign` on the observation's numpy arrays (fastest; no graph batch is
    built, the third value is ``None``)."""
    tl = timeline if timeline is not None else Timeline(scenario)
    st = obs_static(scenario, scenario.n_tasks, max(scenario.n_uavs, 2))
    obs = build_observation(st, tl)
    n, m = scenario.n_uavs, scenario.n_tasks
    if dense and not own:
        z = dense_assign(policy)(obs)[:m, :n]
        z = z - z.max(-1, keepdims=True)
        return z - np.log(np.exp(z).sum(-1, keepdims=True)), None, None  # log-softmax
    g = obs_to_batch(obs, policy.device)
    dec = None
    with torch.no_grad():
        if traced and not own:
            logits = traced_assign_logits(policy, g)
        else:
            enc = policy.encode(g)
            logits = policy.assign_head(enc, g)
            if own:
                dec = actions_to_decision(policy.sample(g, enc, greedy=True), scenario, timeline)
    logp = torch.log_softmax(logits[0, :m, :n].double(), -1).cpu().numpy()
    return logp, dec, g


# complexity over the C90 limit: the search's budgeted scoring, combining and descent share one state (a
# split into a class is open work)
def learned_search(  # noqa: C901
    policy: DualGraphPolicy,
    scenario: Scenario,
    timeline: Timeline | None = None,
    max_evals: int | None = None,
    max_ms: float | None = None,
    starts: int = 64,
    width: int | None = None,
    descents: int = 2,
    samples: int = 0,
    generator: torch.Generator | None = None,
    rule: DecisionRule = STRONG_RULE,
    w_success: float = DEFAULT_WEIGHTS.success,
    w_time: float = DEFAULT_WEIGHTS.time,
    order: str = "policy",
    rng: np.random.Generator | None = None,
    own: bool = True,
    traced: bool = False,
    combine: bool = True,
    dense: bool = False,
    compiled: bool = True,
) -> SearchResult:
    """The learned search of the module docstring: one decision from ``timeline`` (``None``: t = 0).

    Args:
        policy: the policy (e.g. the shipped checkpoint); any N and M.
        scenario, timeline: the state.
        max_evals, max_ms: the anytime budget (:class:`~dualgraph.baselines.oracle.SearchBudget`; both
            ``None``: until ``descents`` local optima).
        starts: K-best joint assignments of the policy's Y distribution simulated as starts (>= 1).
        width: moves simulated per batch of the guided descent (>= 1; ``None``: ``P (N - 1) / 16``
            clipped to 8..64, with P the pending tasks).
        descents: starts descended to a local optimum, best start first (>= 1).
        samples: assignments sampled from the policy added to the starts (``generator`` seeds them).
        rule: the (A, X) rule of every scored assignment (default the reference oracle's).
        w_success, w_time: the objective.
        order: ``"policy"`` ranks the moves by the policy (above); ``"random"`` (an ablation) in a
            random order from ``rng`` (the same starts).
        own: also simulate the policy's own decision (its topology and split heads) and return it when
            nothing scores better; ``False`` skips those heads and that simulation (the start is then the
            policy's argmax assignment under ``rule``).
        combine: after each batch, also score its improving moves applied together (best first, one
            per task: every prefix) and move to the best of all (default; ``False``: the best single move).
        traced: the assignment logits by :func:`traced_assign_logits` (about 2x faster after a one-off
            trace; only with ``own=False``).
        dense: the assignment logits by the compiled :class:`~dualgraph.nn.dense.DenseAssign` (faster
            still, no torch call; only with ``own=False``; the same logits to float32 rounding).
        compiled: score the assignments of a small pending set (every transmitter rate row in a table of
            :data:`~dualgraph.baselines.oracle.KERNEL_ROWS` rows, computed first) by the compiled
            :func:`~dualgraph.baselines.local_kernel.score_kernel` (default; the same numbers, so the same
            search, tested); ``False``: always the batch evaluator's Python path (the reference).

    Returns:
        a :class:`SearchResult`.
    """
    for name, v in (("starts", starts), ("width", 8 if width is None else width), ("descents", descents)):
        if isinstance(v, bool) or not isinstance(v, int) or v < 1:
            raise ValueError(f"{name}: must be a positive int, got {v!r}")
    if isinstance(samples, bool) or not isinstance(samples, int) or samples < 0:
        raise ValueError(f"samples: must be a non-negative int, got {samples!r}")
    if order not in ("policy", "random"):
        raise ValueError(f"order: must be 'policy' or 'random', got {order!r}")
    budget = SearchBudget(max_evals, max_ms)
    tl = timeline if timeline is not None else Timeline(scenario)  # one t = 0 state for both (read only)
    job = _job(scenario, tl, rule, w_success, w_time)
    pend = list(job.pending)
    n = scenario.n_uavs
    cover = starts if max_evals is None else min(starts, max_evals)
    if not own and not samples and max_ms is None and n ** len(pend) <= cover:
        # the starts are every assignment, all within the budget: no forward pass (module docstring)
        logp, own_dec = np.zeros((scenario.n_tasks, n)), None
    else:
        logp, own_dec, _ = policy_prior(policy, scenario, tl, own=own, traced=traced, dense=dense)
    if width is None:
        width = min(64, max(8, len(pend) * (n - 1) // 16))
    scorer = _Scorer(job)
    kjob = kernel_job(job, scorer) if compiled else None
    seen: dict[tuple[int, ...], Key] = {}
    trace: list[tuple[int, float, float]] = []
    best: list = [None, None]  # [assignment, key]

    def score(cands: Sequence[tuple[int, ...]], base: tuple[int, ...] | None = None) -> list[Key | None]:
        """Keys of ``cands`` (scored now, in batches the budget allows, or known; None: not scored)."""
        new = list(dict.fromkeys(a for a in cands if a not in seen))
        while new and not budget.spent:
            k = budget.take(len(new))
            used0 = budget.used - k
            arr = np.asarray(new[:k], dtype=np.int64)
            idx = None
            if base is not None and scorer.est is None and len(pend) > MASK_TASKS:
                idx = scorer.move_indices(base, arr)
            if kjob is not None:
                vals = score_kernel(kjob, arr)
                negobj, span = vals[:, 0], vals[:, 1]
            else:
                negobj, span = scorer.scores(arr, idx)
            for j, (a, v) in enumerate(zip(new[:k], zip(negobj.tolist(), span.tolist()), strict=True)):
                seen[a] = v
                if best[1] is None or v < best[1]:
                    best[0], best[1] = a, v
                    trace.append((used0 + j + 1, budget.elapsed_ms(), -v[0]))
            new = new[k:]
        return [seen.get(a) for a in cands]

    # 1. the policy's own decision (its own A and X), simulated with the env's rates: the fallback
    own_key: Key | None = None
    if own_dec is not None and budget.take(1):
        res = BatchEvaluator(scenario, job.base).decisions([own_dec], (w_success, w_time))
        own_key = (-float(res.objective[0]), float(res.makespan[0]))
        trace.append((1, budget.elapsed_ms(), -own_key[0]))

    # 2. starts: the K most probable joint assignments (the first is the argmax), plus samples
    def full(choice: np.ndarray) -> list[tuple[int, ...]]:
        """Full assignments of the pending tasks' choices ``[K, P]`` (the started tasks keep theirs)."""
        out = np.tile(np.asarray(job.fixed, dtype=np.int64), (len(choice), 1))
        out[:, pend] = choice
        return [tuple(a) for a in out.tolist()]

    left = budget.left()  # no more starts than the budget can score (the same ones are scored)
    firsts = full(k_best_choices(logp[pend], starts if left is None else max(1, min(starts, left))))
    if samples and pend:
        from dualgraph.nn.heads import sample_categorical

        lg = torch.as_tensor(logp[pend])
        firsts += full(np.asarray([sample_categorical(lg, generator).tolist() for _ in range(samples)]))
    firsts = list(dict.fromkeys(firsts))
    keys = score(firsts)
    ranked_starts = sorted(
        (k, s, a) for s, (a, k) in enumerate(zip(firsts, keys, strict=True)) if k is not None
    )

    def step(cands: list[tuple[int, ...]], cur: tuple[int, ...], cur_key: Key):
        """Score ``cands`` (moves from ``cur``) and move to the best improving one; with ``combine``, also
        score the improving moves applied together (best first, one per task: the prefixes) and move to
        the best of all. Returns ``(moved, point, key)``."""
        keys = score(cands, cur)
        if combine:
            better = sorted((k, a) for a, k in zip(cands, keys, strict=True) if k is not None and k < cur_key)
            if len(better) >= 2:
                combo, done, prefixes = list(better[0][1]), set(), []
                done.add(next(m for m in pend if combo[m] != cur[m]))
                for _, a in better[1:]:
                    m = next(m for m in pend if a[m] != cur[m])
                    if m not in done:
                        done.add(m)
                        combo[m] = a[m]
                        prefixes.append(tuple(combo))
                cands, keys = cands + prefixes, keys + score(prefixes, cur)
        return _step(keys, cands, cur, cur_key)

    # 3. + 4. guided descents from the best starts
    shuffle = (rng if rng is not None else np.random.default_rng(0)) if order == "random" else None
    rows = np.arange(len(pend))
    n_moves = n_desc = 0
    for _, _, cur in ranked_starts[:descents]:
        if budget.spent:
            break
        n_desc += 1
        cur_key = seen[cur]
        while not budget.spent:
            at = [cur[m] for m in pend]
            gain = logp[pend] - logp[pend, at][:, None] if shuffle is None else shuffle.random((len(pend), n))
            gain[rows, at] = -np.inf
            flat = np.lexsort((np.arange(gain.size), -gain.ravel()))[: len(pend) * (n - 1)]
            moved, free, batch = False, [], []
            for f in flat.tolist():  # the ranked moves, built one at a time
                m = pend[f // n]
                cand = cur[:m] + (f % n,) + cur[m + 1 :]
                if cand in seen:
                    free.append(cand)  # scored before (e.g. from an earlier point): no simulation
                    continue
                batch.append(cand)
                if len(batch) == width:
                    cands, free, batch = free + batch, [], []
                    moved, cur, cur_key = step(cands, cur, cur_key)
                    if moved or budget.spent:
                        break
            if not moved and not budget.spent and (free or batch):
                cands = free + batch
                moved, cur, cur_key = step(cands, cur, cur_key)
            if not moved:
                break  # a local optimum (every move scored) or the budget is spent
            n_moves += 1

    found, found_key = best
    if own_dec is not None and (found_key is None or (own_key is not None and not found_key < own_key)):
        return SearchResult(own_dec, budget.used, n_moves, n_desc, True, trace)
    if found is None:  # the time was up before any simulation: the policy's argmax assignment, unscored
        found = firsts[0]
    dec = _decision(job.topo, list(job.rows), found)  # rule.build on the memoised table
    return SearchResult(dec, budget.used, n_moves, n_desc, False, trace)


def _step(keys, cands, cur, cur_key):
    """The best scored candidate if it improves on ``cur_key``: ``(moved, point, key)``."""
    top, top_key = None, cur_key
    for a, k in zip(cands, keys, strict=True):
        if k is not None and k < top_key:
            top, top_key = a, k
    return (True, top, top_key) if top is not None else (False, cur, cur_key)


def _take(it: Iterator, k: int) -> list:
    out = []
    for x in it:
        out.append(x)
        if len(out) >= k:
            break
    return out
