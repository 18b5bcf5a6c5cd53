"""The compiled local search (baselines.local_kernel) against the Python search it replaces and the Python
engine: the same assignment, row values Q and simulation count, at t = 0 and mid-episode, both flight
models, several starts, sweep limits and refinements; and where it does not apply, the Python search."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from test_batch_evaluation import _mid_state

import dualgraph.baselines.oracle as oracle
from dualgraph import generate_scenario
from dualgraph.baselines.local_kernel import evaluation_bound
from dualgraph.baselines.oracle import STRONG_RULE, LocalSearch, local_assignment_values
from dualgraph.baselines.rules import DecisionRule

W = (1.0, 0.05)
FAST = settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _same(a, b) -> None:
    assert a[0] == b[0]
    assert a[2] == b[2]
    assert np.array_equal(a[1], b[1], equal_nan=True)


def _counting(monkeypatch) -> dict[str, int]:
    """Count the calls of the compiled loop and of the Python search's sweeps."""
    calls = {"kernel": 0, "python": 0}
    kernel, descend = oracle._kernel_search, oracle._LocalSearch.descend

    def k(*a, **kw):
        out = kernel(*a, **kw)
        calls["kernel"] += out is not None
        return out

    def d(self, *a, **kw):
        calls["python"] += 1
        return descend(self, *a, **kw)

    monkeypatch.setattr(oracle, "_kernel_search", k)
    monkeypatch.setattr(oracle._LocalSearch, "descend", d)
    return calls


@FAST
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 5),
    m=st.integers(1, 6),
    epochs=st.integers(0, 2),
    sweeps=st.sampled_from([1, 2, 8]),
    refine=st.integers(0, 2),
    n_starts=st.integers(0, 2),
)
def test_compiled_local_search_equals_the_python_search(seed, n, m, epochs, sweeps, refine, n_starts):
    """local_assignment_values without a budget: the compiled loop and the Python search (both on the batch
    evaluator) give the same assignment, Q (NaN where not evaluated) and count, bit for bit."""
    rng = np.random.default_rng(seed)
    sc = generate_scenario(rng, n, m, 0.5)
    flight = "trapezoid" if seed % 2 else "constant"
    tl = _mid_state(sc, rng, flight, epochs) if epochs else None
    starts = [rng.integers(0, n, m).tolist() for _ in range(n_starts)]
    kw = {"starts": starts, "max_sweeps": sweeps, "refine": refine}
    got = local_assignment_values(sc, tl, STRONG_RULE, *W, **kw)
    _same(got, local_assignment_values(sc, tl, STRONG_RULE, *W, compiled=False, **kw))


@pytest.mark.parametrize("seed", range(4))
def test_compiled_local_search_equals_the_python_engine(seed, monkeypatch):
    """The labels' search (local search from HEFT and a given start, one refinement sweep per (m, i)) by the
    compiled loop equals the same search scored one simulation at a time by the Python engine; and the
    compiled loop is what ran."""
    rng = np.random.default_rng(100 + seed)
    sc = generate_scenario(rng, 4, 5, 0.5)
    tl = _mid_state(sc, rng, "trapezoid", 1) if seed % 2 else None
    kw = {"starts": [rng.integers(0, 4, 5).tolist()], "refine": 1}
    calls = _counting(monkeypatch)
    got = local_assignment_values(sc, tl, STRONG_RULE, *W, **kw)
    assert calls == {"kernel": 1, "python": 0}
    _same(got, local_assignment_values(sc, tl, STRONG_RULE, *W, evaluator="python", **kw))


def test_local_search_method_takes_the_compiled_loop_where_it_applies(monkeypatch):
    """LocalSearch.decide: the compiled loop at N = 5, M = 6 (N 2^P = 320 rate rows <= KERNEL_ROWS = 512);
    beyond (M = 7: 640 rows), with the Python evaluator, a budget or compiled=False: the
    Python search; the decisions are those of the Python search."""
    sc = generate_scenario(np.random.default_rng(3), 5, 6, 0.5)
    calls = _counting(monkeypatch)
    d = LocalSearch().decide(sc)
    assert calls == {"kernel": 1, "python": 0}
    assert d == LocalSearch(evaluator="python").decide(sc)
    assert calls["kernel"] == 1 and calls["python"] == 1
    big = generate_scenario(np.random.default_rng(3), 5, 7, 0.5)
    LocalSearch().decide(big)
    assert calls["kernel"] == 1 and calls["python"] == 2
    local_assignment_values(sc, max_evals=10_000, refine=0)
    local_assignment_values(sc, compiled=False, refine=0)
    assert calls["kernel"] == 1 and calls["python"] == 4
    local_assignment_values(sc, rule=DecisionRule("scored", "mean"))  # another rule: compiled as well
    assert calls["kernel"] == 2


def test_evaluation_bound_covers_every_descent():
    """evaluation_bound: a descent of s sweeps evaluates at most 1 + (s + 1) P N assignments; the
    refinements P N descents of `refine` sweeps; never more than N^P. Worked: 2 starts, P = 3, N = 4,
    8 sweeps, refine 1: 2 (1 + 9 * 12) + 12 (1 + 2 * 12) = 218 + 300 = 518 > 4^3 = 64, so 64; P = 6,
    N = 5: 2 * 271 + 30 * 61 = 2372."""
    assert evaluation_bound(2, 3, 4, 8, 1) == 64
    assert evaluation_bound(2, 6, 5, 8, 1) == 2372
    assert evaluation_bound(1, 6, 5, 8, 0) == 271
    assert evaluation_bound(1, 1, 5, 8, 3) == 5  # one pending task: no refinements, N^1
