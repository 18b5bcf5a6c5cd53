"""The trained policy as a method of the evaluation harness / CLI (same interface as the baselines), and
the guarded checkpoint reader every user-facing load goes through (:func:`read_checkpoint`,
:func:`load_policy`)."""

from __future__ import annotations

import os
import pickle
import warnings
from typing import Any

import numpy as np
import torch

from dualgraph.baselines import Method
from dualgraph.env.observation import build_observation, obs_static
from dualgraph.nn.policy import (
    INFERENCE_THREADS,
    Actions,
    DualGraphPolicy,
    PolicyConfig,
    obs_to_batch,
    resolve_device,
    torch_threads,
)
from dualgraph.physics.decision import Decision
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.objective import DEFAULT_WEIGHTS, best_index
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline, allocate_and_apply
from dualgraph.physics.timeline.batch import hold_many


class CheckpointError(ValidationError):
    """A checkpoint that cannot be used: ``"<file>: <reason>"`` (the command line prints it, exit code 2)."""


def _first_line(e: BaseException) -> str:
    """The first informative line of an exception (torch's state-dict errors put the detail on line 2)."""
    lines = [ln.strip() for ln in str(e).strip().splitlines() if ln.strip()]
    if not lines:
        return type(e).__name__
    text = lines[0] if not lines[0].endswith(":") or len(lines) == 1 else f"{lines[0]} {lines[1]}"
    return text if len(text) <= 160 else text[:157] + "..."


# how torch checkpoints begin: a zip archive (torch.save since 1.6) or a pickle (protocol 2+, legacy format)
_TORCH_MAGIC = (b"PK\x03\x04", b"\x80")


def read_checkpoint(path: str | os.PathLike, map_location: str = "cpu") -> dict[str, Any]:
    """``torch.load(path, weights_only=True)`` of a checkpoint dict; every failure is one
    :class:`CheckpointError` naming the file and the reason (missing, a directory, empty, truncated, not a
    torch file, objects other than plain data, not a dict)."""
    name = os.fspath(path)
    if os.path.isdir(name):
        raise CheckpointError(name, "is a directory, not a checkpoint file")
    if not os.path.isfile(name):
        raise CheckpointError(name, "no such file" if not os.path.exists(name) else "not a regular file")
    try:
        with open(name, "rb") as fh:
            head = fh.read(4)
    except OSError as e:
        raise CheckpointError(name, f"cannot be read ({e.strerror or e})") from None
    if not head:
        raise CheckpointError(name, "empty file, not a checkpoint")
    if not head.startswith(_TORCH_MAGIC):
        raise CheckpointError(name, "not a torch checkpoint (neither a zip archive nor a pickle)")
    try:
        with warnings.catch_warnings():  # torch warns (several lines) before refusing an unsafe pickle
            warnings.simplefilter("ignore")
            ck = torch.load(name, map_location=map_location, weights_only=True)
    except pickle.UnpicklingError as e:
        if "weights only" in str(e).lower():
            raise CheckpointError(
                name, "refused: it holds objects other than tensors and plain data (weights_only load)"
            ) from None
        raise CheckpointError(name, f"not a torch checkpoint ({_first_line(e)})") from None
    except PermissionError:
        raise CheckpointError(name, "permission denied") from None
    except (
        Exception
    ) as e:  # torch raises RuntimeError, EOFError, KeyError, ... on a truncated or foreign file
        raise CheckpointError(
            name, f"not a readable torch checkpoint ({type(e).__name__}: {_first_line(e)})"
        ) from None
    if not isinstance(ck, dict):
        raise CheckpointError(name, f"not a checkpoint: holds a {type(ck).__name__}, expected a dict")
    return ck


def check_weights(name: str, state: dict[str, Any]) -> None:
    """Raise :class:`CheckpointError` naming the file and the entry unless every entry of the state dict
    ``state`` is a tensor and every floating tensor is finite."""
    for key, value in state.items():
        if not isinstance(value, torch.Tensor):
            raise CheckpointError(name, f"model.{key}: not a tensor ({type(value).__name__})")
        if value.is_floating_point() and not bool(torch.isfinite(value).all()):
            raise CheckpointError(name, f"model.{key}: non-finite weights (NaN or inf)")


def load_policy(path: str | os.PathLike, map_location: str = "cpu") -> DualGraphPolicy:
    """The policy of a checkpoint (:func:`read_checkpoint`), in eval mode; a wrong architecture, missing keys
    or non-finite weights raise one :class:`CheckpointError` naming the file (the weights are checked here, at
    load, so NaN weights are not mistaken later for a bad input)."""
    name = os.fspath(path)
    ck = read_checkpoint(name, map_location)
    for key in ("policy_config", "model"):
        if key not in ck:
            raise CheckpointError(name, f"not a policy checkpoint: missing key {key!r}")
    cfg, state = ck["policy_config"], ck["model"]
    if not isinstance(cfg, dict) or not isinstance(state, dict):
        raise CheckpointError(name, "not a policy checkpoint: policy_config and model must be dicts")
    try:
        pol = DualGraphPolicy(PolicyConfig(**cfg))
    except Exception as e:  # unknown fields (TypeError), failed asserts or checks of the config
        raise CheckpointError(name, f"policy_config does not build a policy ({_first_line(e)})") from None
    check_weights(name, state)
    try:
        pol.load_state_dict(state)
    except Exception as e:  # missing / unexpected keys or shape mismatches: another architecture
        raise CheckpointError(
            name, f"weights do not fit the architecture of its policy_config ({_first_line(e)})"
        ) from None
    return pol.eval()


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
        """The policy of a checkpoint file (:func:`load_policy`: bad files raise :class:`CheckpointError`)."""
        return cls(load_policy(path), **kw)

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
