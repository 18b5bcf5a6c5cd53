"""Scenario files decided by a method, allocated and simulated (the library side of ``solve``): once at
t = 0, or with decision epochs (``replan=True``) exactly as the evaluation harness runs an episode."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from dualgraph.baselines import Method, make_method
from dualgraph.evaluation.episodes import play_episode
from dualgraph.physics.scenario import load_scenario


# ---------------------------------------------------------------------------------------------- solve command
def solve_files(
    paths: Sequence[str],
    method: str | Method,
    allocator: str = "kkt",
    replan: bool = False,
    **method_kwargs: Any,
) -> list[dict[str, Any]]:
    """Decide each scenario file with ``method``, allocate and simulate.

    Args:
        paths: scenario (or case) files.
        method: a method or its name (:func:`dualgraph.baselines.make_method` with ``method_kwargs``).
        allocator: the allocation method.
        replan: decide once at t = 0 (False) or at every decision epoch, re-deciding the pending tasks
            after each task completion (True: the env with ``reconfigure=True``, as
            :func:`dualgraph.evaluation.run_episode` runs an episode).

    Returns:
        Per file ``{"file", "method", "decision" (§9), "rates" (§9 list), "feasible", "outcome"}``; with
        ``replan`` the decision and rates are the first epoch's, the outcome is the whole episode's and
        holds ``reconfigurations`` (decisions after the first) and ``feasible`` is over all epochs.
    """
    from dualgraph.physics.allocation import allocate
    from dualgraph.physics.timeline.simulate import simulate

    meth = make_method(method, **method_kwargs) if isinstance(method, str) else method
    out = []
    for path in paths:
        sc = load_scenario(path)
        meth.reset(0)
        if replan:
            out.append(_replan(str(path), sc, meth, allocator))
            continue
        dec = meth.decide(sc)
        alloc = allocate(sc, dec, method=allocator)
        res = simulate(sc, dec, rates=alloc.rates)
        out.append(
            {
                "file": str(path),
                "method": meth.name,
                "decision": dec.to_dict(),
                "rates": alloc.rates_list(),
                "feasible": alloc.feasible,
                "outcome": res.to_dict(),
            }
        )
    return out


def _replan(path: str, sc: Any, meth: Method, allocator: str) -> dict[str, Any]:
    """One episode of ``meth`` on ``sc`` with decision epochs: :func:`~dualgraph.evaluation.play_episode`
    through the env with reconfiguration (seed 0), reported as the first epoch's decision and rates."""
    ep = play_episode(meth, sc, seed=0, through_env=True, reconfigure=True, allocator=allocator)
    outcome = {**ep.outcome.to_dict(), "reconfigurations": ep.record.reconfigurations}
    return {
        "file": path,
        "method": meth.name,
        "decision": ep.decisions[0].to_dict(),
        "rates": ep.allocations[0].rates_list(),
        "feasible": ep.record.infeasible_allocations == 0,
        "outcome": outcome,
    }
