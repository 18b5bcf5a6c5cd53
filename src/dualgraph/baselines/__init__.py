"""Non-learning baselines (docs/design.md#baselines): Greedy (paper), nearest distance, resource priority,
random,
HEFT-style list scheduling, HEFT + local search and an exhaustive-assignment oracle. numpy only (no torch /
gymnasium).

One interface (:class:`~dualgraph.baselines.method.Method`): a method has a ``name`` and
``decide(scenario, timeline=None) -> Decision``. ``timeline=None``
is the t = 0 state; otherwise the method decides the pending tasks ``timeline.unstarted`` from the state at
``timeline.now`` (UAV positions ``timeline.pos``, availability ``omega_sen`` / ``omega_cmp``, known finishes)
and copies the assignment of started tasks from ``timeline.assign`` (their split rows are rebuilt by the
method's rule so that the decision validates under the new topology; the timeline ignores them anyway).
``act(env)`` / ``__call__(obs, env)`` turn the decision into an env action via ``decision_to_action``.

Pinned rules (topology, split, resource score: see :mod:`dualgraph.baselines.rules`):

- **Task order**: a topological order of the pending tasks, lowest index first among the ready ones (Kahn).
- **Candidate evaluation** (Greedy, HEFT): the *partial* decision (started tasks, the pending tasks placed so
  far and the candidate) is simulated from the current timeline state with the other pending tasks held
  back; the candidate's score is its finish time ``F_m`` (ties: the partial makespan, then lower UAV index).
  Rates: ``rates="allocate"`` (default: :func:`dualgraph.physics.allocation.allocate` on the loads of the
      partial
  decision's pending tasks, as the env allocates; N M calls per decision, ~17 ms for Greedy at N = 5, M = 6)
  or ``rates="estimate"`` (:func:`~dualgraph.baselines.rules.estimate_rates`, equal share of B and P per
  retained out-link; ~10x faster, slightly worse decisions).
- **Greedy**: order above; the (A, X) of its :class:`DecisionRule` (default ``scored`` topology, ``mean``
  split, as in the paper).
- **Nearest**: each task to the UAV nearest to the task circle, measured from where the UAV will be after its
  earlier tasks (its current job's waypoint ``timeline.pos``, then the waypoint of each task given to it in
  this decision); ties: lower index.
- **Resource priority**: each task to ``argmax_i r_i / (1 + load_penalty * n_i)`` with ``r_i`` the resource
  score and ``n_i`` the tasks already on UAV i (given in this decision, or started and not finished at
  ``now``); ``load_penalty = 1`` (so a UAV with twice the score takes about twice the tasks).
- **Random**: uniform assignment, random connected topology, Dirichlet(1) split; ``reset(seed)`` re-seeds it
  per episode from ``(base_seed, seed)``.
- **HEFT**: upward rank ``rank(m) = w_m + max_{s in succ(m)} rank(s)`` with ``w_m`` the mean over UAVs of
  sensing plus computing time ``L_m / rho_i + kappa_i c_m L_m / f_i`` (no inter-task data, so no edge cost);
  tasks by decreasing rank among the ready ones; each to the (UAV, split rule in local/mean/aware) with the
  earliest candidate finish time; ``scored`` topology.
- **Oracle**: every assignment of the pending tasks (``N^P``), each under a fixed :class:`DecisionRule`,
  simulated to the end from the current state with rates from ``allocate`` (loads of the pending tasks);
  best ``w_success * N_succ - w_time * T_total`` (eq. eqTerminalReward's terminal part; ties: lower makespan,
  then the first assignment in lexicographic order). Deterministic for any ``n_jobs``. It is optimal over Y
  for its rule only, and assumes the decision is kept to the end (no later reconfiguration): HEFT, which
  also picks the split, can beat it. The class's rule defaults to Greedy's, so Greedy's decision is one of
  those it scores and its objective is never lower.
- **Candidate evaluation, exactly**: Greedy and HEFT take ``evaluator="batch"`` (default),
  ``"incremental"`` or ``"reference"``. All give bit-identical decisions; ``batch``
  (:class:`~dualgraph.baselines.base._BatchPartial`) runs each task's candidates to the end in one compiled
  batch (:mod:`dualgraph.physics.timeline.batch`); the reference simulates every candidate in full, the
  incremental one (:class:`~dualgraph.baselines.base._Partial`) shares the committed tasks' run up to the
  first event a candidate can change, stops each candidate once ``F_m`` is known (the makespan only for
  ties), skips candidates whose float lower bound of ``F_m`` exceeds the best found, and reuses the
  load-independent bandwidth optimum of ``allocate``. Long decisions log their progress on the
  ``dualgraph.baselines`` logger (INFO, from 2 s on; :func:`show_progress` prints it on stderr).
- **Names** (:func:`make_method`): ``oracle`` is the reference oracle, every Y under **all candidate links
  and the aware split** (:data:`~dualgraph.baselines.oracle.STRONG_RULE`; the best fixed rule measured, 9.7 %
  below the Greedy-rule oracle on M = 1..6); ``oracle_greedy`` is the earlier one (Greedy's scored topology
  and mean split, the ``Oracle`` of the committed sweep results). ``heft_all`` is HEFT on every candidate
  link (stronger than HEFT's scored topology on the test grid). ``local_search`` (:class:`LocalSearch`,
  beyond the paper) starts from HEFT's assignment under the reference oracle's rule and applies
  best-improvement single-task moves, each scored by a simulation to the end.
"""

from __future__ import annotations

from typing import Any

from dualgraph.baselines.base import EVALUATORS, METHOD_NAMES, RATE_MODES, show_progress
from dualgraph.baselines.greedy import Greedy
from dualgraph.baselines.heft import HEFT
from dualgraph.baselines.method import Method
from dualgraph.baselines.oracle import STRONG_RULE, LocalSearch, Oracle
from dualgraph.baselines.rules import DecisionRule
from dualgraph.baselines.simple import Nearest, RandomBaseline, ResourcePriority
from dualgraph.physics.objective import objective

__all__ = [
    "EVALUATORS",
    "HEFT",
    "METHOD_NAMES",
    "RATE_MODES",
    "DecisionRule",
    "Greedy",
    "LocalSearch",
    "Method",
    "Nearest",
    "Oracle",
    "RandomBaseline",
    "ResourcePriority",
    "make_method",
    "objective",
    "show_progress",
]


def make_method(name: str, **kwargs: Any) -> Method:
    """Build a baseline by name (:data:`METHOD_NAMES`); ``kwargs`` go to its constructor. The Hydra
    ``_target_`` of ``configs/baseline/<name>.yaml``."""
    classes = {
        "greedy": Greedy,
        "nearest": Nearest,
        "resource": ResourcePriority,
        "random": RandomBaseline,
        "heft": HEFT,
        "heft_all": HEFT,
        "local_search": LocalSearch,
        "oracle": Oracle,
        "oracle_greedy": Oracle,
    }
    if name not in classes:
        raise ValueError(f"method: must be one of {METHOD_NAMES}, got {name!r}")
    if name == "heft_all":
        kwargs = {"topology": "all", **kwargs}
    if name == "oracle":
        kwargs = {"rule": STRONG_RULE, **kwargs}
    method = classes[name](**kwargs)
    method.name = name
    return method
