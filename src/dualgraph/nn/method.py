"""The trained policy as a method of the evaluation harness / CLI (same interface as the baselines)."""

from __future__ import annotations

import numpy as np
import torch

from dualgraph.baselines import Method
from dualgraph.env.observation import build_observation, obs_static
from dualgraph.nn.policy import (
    INFERENCE_THREADS,
    Actions,
    DualGraphPolicy,
    obs_to_batch,
    resolve_device,
    torch_threads,
)
from dualgraph.physics.decision import Decision, pending_loads
from dualgraph.physics.objective import DEFAULT_WEIGHTS
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline


def actions_to_decision(act: Actions, scenario: Scenario, timeline: Timeline | None) -> Decision:
    """One policy decision (batch of 1) → a validated-shape :class:`Decision` for ``scenario``.

    Links are restricted to candidates, split rows to ``C_{i,m}`` (renormalised; all zero → local), and
    started tasks keep their frozen assignment and split.
    """
    n, m = scenario.n_uavs, scenario.n_tasks
    adj = act.adj[0, :n, :n].cpu().numpy() & scenario.candidate_adj
    assign = act.assign[0, :m].cpu().numpy().astype(int)
    x = act.split[0, :m, :n].detach().cpu().numpy().astype(float)
    started = set(range(m)) - set(timeline.unstarted) if timeline is not None else set()
    for k in range(m):
        if k in started:
            assign[k] = timeline.assign[k]
            x[k] = 0.0
            for j, v in timeline.split[k]:
                x[k, j] = v
            continue
        i = assign[k]
        ok = adj[i].copy()
        ok[i] = True
        x[k] = np.where(ok, x[k], 0.0)
        s = x[k].sum()
        if s <= 0:
            x[k] = 0.0
            x[k, i] = 1.0
        else:
            x[k] /= s
    return Decision.from_arrays(assign, adj, x)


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
    ):
        if threads is not None and (isinstance(threads, bool) or not isinstance(threads, int) or threads < 1):
            raise ValueError(f"threads: must be a positive int or None, got {threads!r}")
        if selector not in ("predictor", "simulator"):
            raise ValueError(f"selector: must be 'predictor' or 'simulator', got {selector!r}")
        if device is not None:
            policy = policy.to(resolve_device(device))
        self.policy, self.mode, self.k, self.selector, self.name = policy.eval(), mode, k, selector, name
        self.omega, self.threads = omega, threads
        self.gen = torch.Generator().manual_seed(seed)

    @classmethod
    def from_checkpoint(cls, path: str, **kw) -> PolicyMethod:
        return cls(DualGraphPolicy.from_checkpoint(path), **kw)

    def reset(self, seed: int | None = None) -> None:
        if seed is not None:
            self.gen.manual_seed(int(seed))

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        with torch_threads(self.threads):
            return self._decide(scenario, timeline)

    def _decide(self, scenario: Scenario, timeline: Timeline | None) -> Decision:
        tl = timeline if timeline is not None else Timeline(scenario)
        st = obs_static(scenario, scenario.n_tasks, max(scenario.n_uavs, 2))
        obs = build_observation(st, tl)
        if self.selector == "predictor" or self.k <= 1:
            act, _ = self.policy.act(obs, mode=self.mode, k=self.k, generator=self.gen)
            return actions_to_decision(act, scenario, timeline)
        from dualgraph.physics.allocation import allocate
        from dualgraph.physics.objective import objective

        g = obs_to_batch(obs, self.policy.device)
        with torch.no_grad():
            cands, _, _ = self.policy.candidates(g, self.policy.encode(g), self.mode, self.k, self.gen)
        best, best_key = None, None
        for q in range(self.k):
            dec = actions_to_decision(cands.index(slice(q, q + 1)), scenario, timeline)
            twin = tl.fork()
            twin.apply(dec.assign, dec.split, allocate(scenario, pending_loads(dec, tl.unstarted)).rates)
            twin.run()
            out = twin.outcome()
            key = (objective(out, *self.omega), -out.makespan)
            if best_key is None or key > best_key:
                best, best_key = dec, key
        return best
