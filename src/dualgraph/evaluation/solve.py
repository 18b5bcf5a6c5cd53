"""Scenario files decided at t = 0 by a method, allocated and simulated (the library side of ``solve``)."""

from __future__ import annotations

from collections.abc import Sequence
from typing import Any

from dualgraph.baselines import Method, make_method
from dualgraph.physics.scenario import load_scenario


# ---------------------------------------------------------------------------------------------- solve command
def solve_files(
    paths: Sequence[str], method: str | Method, allocator: str = "kkt", **method_kwargs: Any
) -> list[dict[str, Any]]:
    """Decide each scenario file with ``method`` at t = 0, allocate and simulate.

    Returns:
        Per file ``{"file", "method", "decision" (§9), "rates" (§9 list), "feasible", "outcome"}``.
    """
    from dualgraph.physics.allocation import allocate
    from dualgraph.physics.timeline.simulate import simulate

    meth = make_method(method, **method_kwargs) if isinstance(method, str) else method
    out = []
    for path in paths:
        sc = load_scenario(path)
        meth.reset(0)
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
