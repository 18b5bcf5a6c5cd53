"""The trained policy as a method of the evaluation harness / CLI (same interface as the baselines); its
checkpoints are read by :mod:`dualgraph.nn.checkpoint`. ``actions_to_decision`` (re-exported here) lives in
:mod:`dualgraph.nn.policy`."""

from __future__ import annotations

import torch

from dualgraph.baselines import Method
from dualgraph.env.observation import build_observation, obs_static
from dualgraph.nn.policy import (
    INFERENCE_THREADS,
    DualGraphPolicy,
    actions_to_decision,
    obs_to_batch,
    resolve_device,
    torch_threads,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.objective import DEFAULT_WEIGHTS, best_index
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline, allocate_and_apply
from dualgraph.physics.timeline.batch import hold_many

__all__ = ["PLANS", "PolicyMethod", "actions_to_decision"]


PLANS = ("epoch", "rollout", "search", "search_local", "search_heft")


class PolicyMethod(Method):
    """Decide with a :class:`DualGraphPolicy`.

    Args:
        policy: the trained policy.
        mode: ``"greedy"`` or ``"sample"`` (see :meth:`DualGraphPolicy.act`).
        k: number of candidate decisions (best-of-K).
        selector: ``"predictor"`` (the paper, eq. eqPredictionSelection: smallest predicted ``T_total``) or
            ``"simulator"`` (beyond the paper: each candidate is allocated and simulated to the end from the
            current state, held fixed; the best ``omega1 N_succ - omega2 T_total`` wins, ties to the first).
        seed: seed of the sampling generator (re-seeded per episode by :meth:`reset`).
        device: ``"auto"`` | ``"cpu"`` | ``"cuda"`` for the network (None: where the policy already is).
        threads: torch intra-op threads while deciding (default :data:`~dualgraph.nn.policy.INFERENCE_THREADS`
            = 1, fastest for these small graphs and robust on a busy machine; restored after each decision);
            None leaves torch's setting (``torch.set_num_threads``) alone.
        plan: ``"epoch"`` (default, the paper: the decision of this epoch) or ``"rollout"`` (beyond the
            paper, for a decision that is held to the end, e.g. one-shot ``solve``): the policy also plays its
            own episode forward from the current state on a copy of the timeline (re-deciding the pending
            tasks at each decision epoch, as the env does) and compiles it into one decision: each task keeps
            the UAV and split it had when its sensing started, over the union of the epochs' links. The
            epoch decision and the compiled plan are both simulated to the end, held fixed; the better
            (objective, then makespan; ties to the epoch decision) is returned. Costs one policy episode
            (about M forwards) and two simulations per decision. ``"search"`` (beyond the paper): the
            learned search :func:`~dualgraph.nn.search.learned_search` with its defaults: one forward pass;
            the epoch decision (its own A and X) and the 64 most probable joint assignments of the
            policy's Y distribution are simulated; from the best, single-task moves ranked by the policy's
            log-probabilities are simulated 8 to 64 at a time under the reference oracle's rule (every
            candidate link, the aware split) and the best improving one is taken (or several improving
            moves of a batch applied together, when that scores better), until a local optimum, for the
            best 2 starts; the best scored decision is returned (the epoch decision unless
            something scored better, so never worse than it). ``"search_local"`` (the ``"search"`` plan
            before the learned search, kept for the earlier results): the epoch decision's assignment
            improved by :func:`~dualgraph.baselines.oracle.local_assignment_values` (best-improvement
            single-task moves, every move of a sweep simulated, under the same rule); the better of it
            and the epoch decision (with the policy's own X) is returned. ``"search_heft"``: that search
            also started from HEFT's assignment.
        max_evals, max_ms: the anytime budget of the search plans (simulations, wall milliseconds per
            decision; :class:`~dualgraph.baselines.oracle.SearchBudget`); ``None`` (default): unbudgeted.
    """

    def __init__(
        self,
        policy: DualGraphPolicy,
        mode: str = "greedy",
        k: int = 1,
        selector: str = "predictor",
        seed: int = 0,
        name: str = "policy",
        omega: tuple[float, float] = (DEFAULT_WEIGHTS.success, DEFAULT_WEIGHTS.time),
        device: str | None = None,
        threads: int | None = INFERENCE_THREADS,
        plan: str = "epoch",
        max_evals: int | None = None,
        max_ms: float | None = None,
    ):
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
            raise ValueError(f"threads: must be a positive int or None, got {threads!r}")
        if mode not in ("greedy", "sample"):
            raise ValueError(f"mode: must be 'greedy' or 'sample', got {mode!r}")
        if isinstance(k, bool) or not isinstance(k, int) or k < 1:
            raise ValueError(f"k: must be a positive int, got {k!r}")
        if selector not in ("predictor", "simulator"):
            raise ValueError(f"selector: must be 'predictor' or 'simulator', got {selector!r}")
        if plan not in PLANS:
            raise ValueError(f"plan: must be one of {PLANS}, got {plan!r}")
        if device is not None:
            policy = policy.to(resolve_device(device))
        self.policy, self.mode, self.k, self.selector, self.name = policy.eval(), mode, k, selector, name
        self.omega, self.threads, self.plan = omega, threads, plan
        from dualgraph.baselines.oracle import SearchBudget

        SearchBudget(max_evals, max_ms)  # checks the values
        self.max_evals, self.max_ms = max_evals, max_ms
        self.gen = torch.Generator().manual_seed(seed)

    @classmethod
    def from_checkpoint(cls, path: str, **kw) -> PolicyMethod:
        """The policy of a checkpoint file (:meth:`DualGraphPolicy.from_checkpoint`: bad files raise
        :class:`~dualgraph.nn.checkpoint.CheckpointError`)."""
        return cls(DualGraphPolicy.from_checkpoint(path), **kw)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.gen.manual_seed(int(seed))

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        with torch_threads(self.threads):
            if self.plan == "rollout":
                return self._rollout(scenario, timeline)
            if self.plan == "search":
                return self._learned(scenario, timeline)
            if self.plan in ("search_local", "search_heft"):
                return self._search(scenario, timeline)
            return self._decide(scenario, timeline)

    def _learned(self, scenario: Scenario, timeline: Timeline | None) -> Decision:
        """``plan="search"``: the learned search (class docstring)."""
        from dualgraph.nn.search import learned_search

        return learned_search(
            self.policy, scenario, timeline, self.max_evals, self.max_ms, generator=self.gen,
            w_success=self.omega[0], w_time=self.omega[1],
        ).decision  # fmt: skip

    def _search(self, scenario: Scenario, timeline: Timeline | None) -> Decision:
        """``plan="search_local"`` / ``"search_heft"``: local search from the epoch decision (class
        docstring)."""
        from dualgraph.baselines.oracle import STRONG_RULE, local_assignment_values

        own = self._decide(scenario, timeline)
        best, _, _ = local_assignment_values(
            scenario, timeline, STRONG_RULE, *self.omega, starts=[own.assign], refine=0,
            heft_start=self.plan == "search_heft", max_evals=self.max_evals, max_ms=self.max_ms,
        )  # fmt: skip
        found = STRONG_RULE.build(scenario, best)
        tl0 = timeline if timeline is not None else Timeline(scenario)
        k_found, k_own = self._held_keys(scenario, tl0, [found, own])
        return found if k_found < k_own else own

    def _held(self, scenario: Scenario, tl: Timeline, dec: Decision) -> tuple[float, float]:
        """The ranking key (:func:`~dualgraph.physics.objective.rank_key`, smaller is better) of ``dec``
        simulated to the end from ``tl``, held fixed."""
        return self._held_keys(scenario, tl, [dec])[0]

    def _held_keys(self, scenario: Scenario, tl: Timeline, decs: list[Decision]) -> list[tuple[float, float]]:
        """:meth:`_held` of every decision in one batch (:func:`~dualgraph.physics.timeline.batch.hold_many`:
        the numbers of :func:`~dualgraph.physics.timeline.hold`, compiled)."""
        res = hold_many(scenario, tl, decs, w=self.omega)
        return list(zip((-res.objective).tolist(), res.makespan.tolist(), strict=True))

    def _rollout(self, scenario: Scenario, timeline: Timeline | None) -> Decision:
        """``plan="rollout"``: the better of this epoch's decision and the policy's own episode compiled
        into one decision (see the class docstring)."""
        tl0 = timeline if timeline is not None else Timeline(scenario)
        first = dec = self._decide(scenario, timeline)
        tl, links = tl0.fork(), set(first.topology)
        while True:
            allocate_and_apply(scenario, tl, dec)
            if tl.run(stop_at_epoch=True):
                break
            dec = self._decide(scenario, tl)
            links |= set(dec.topology)
        plan = Decision(assign=tuple(tl.assign), topology=tuple(sorted(links)), split=tuple(tl.split))
        k_plan, k_first = self._held_keys(scenario, tl0, [plan, first])
        return plan if k_plan < k_first else first

    def _decide(self, scenario: Scenario, timeline: Timeline | None) -> Decision:
        tl = timeline if timeline is not None else Timeline(scenario)
        st = obs_static(scenario, scenario.n_tasks, max(scenario.n_uavs, 2))
        obs = build_observation(st, tl)
        if self.selector == "predictor" or self.k <= 1:
            act, _ = self.policy.act(obs, mode=self.mode, k=self.k, generator=self.gen)
            return actions_to_decision(act, scenario, timeline)
        g = obs_to_batch(obs, self.policy.device)
        with torch.no_grad():
            cands, _, _ = self.policy.candidates(g, self.policy.encode(g), self.mode, self.k, self.gen)
        decs = [actions_to_decision(cands.index(slice(q, q + 1)), scenario, timeline) for q in range(self.k)]
        return decs[best_index(self._held_keys(scenario, tl, decs))]  # all K candidates in one batch
