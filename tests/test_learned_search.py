"""The learned search (``nn.search``, ``PolicyMethod(plan="search")``) and the anytime budget of
``local_search``: budgets respected, never worse than the start, deterministic, any N and M."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
import torch
from test_batch_evaluation import _mid_state

from dualgraph import generate_scenario
from dualgraph.baselines.oracle import (
    STRONG_RULE,
    LocalSearch,
    Oracle,
    SearchBudget,
    local_assignment_values,
)
from dualgraph.nn import search as search_mod
from dualgraph.nn.method import PolicyMethod
from dualgraph.nn.search import (
    k_best_assignments,
    k_best_choices,
    learned_search,
    policy_prior,
    traced_assign_logits,
)
from dualgraph.physics.timeline import Timeline
from dualgraph.physics.timeline.batch import BatchEvaluator

W = (1.0, 0.05)


def sc_of(seed: int, n: int, m: int, c: float = 0.3):
    return generate_scenario(np.random.default_rng([19, seed]), n_uavs=n, n_tasks=m, complexity=c)


def key(sc, dec, timeline=None) -> tuple[float, float]:
    """(objective, -makespan) of a decision held to the end (the env's rates): higher is better."""
    r = BatchEvaluator(sc, timeline).decisions([dec], W)
    return float(r.objective[0]), -float(r.makespan[0])


# ---------------------------------------------------------------------------------------------- K-best
def test_k_best_assignments_are_the_exact_top_k_in_order():
    rng = np.random.default_rng(0)
    lp = np.log(rng.dirichlet(np.ones(4), size=3))  # 3 items, 4 choices: 64 joint assignments
    got = list(k_best_assignments(lp))
    assert len(got) == 64 and len({a for a, _ in got}) == 64
    brute = sorted(
        (sum(lp[a, c] for a, c in enumerate(ch)) for ch in itertools.product(range(4), repeat=3)),
        reverse=True,
    )
    assert np.allclose([v for _, v in got], brute)
    for ch, v in got:
        assert math.isclose(v, sum(lp[a, c] for a, c in enumerate(ch)))
    assert got[0][0] == tuple(lp.argmax(1))
    assert list(k_best_assignments(np.zeros((0, 3)))) == [((), 0.0)]


def test_k_best_choices_are_the_generator_s_first_k_in_order():
    """The compiled enumeration: the same assignments in the same order as the generator, ties included
    (rounded and equal log-probabilities), every size it takes (N^P < 2^62) and the generator beyond."""
    rng = np.random.default_rng(1)
    for t in range(600):
        p, n = int(rng.integers(0, 9)), int(rng.integers(1, 7))
        lp = rng.normal(size=(p, n))
        if t % 3 == 0:
            lp = np.round(lp, 1)
        if t % 5 == 0 and p:
            lp[:] = lp[:, :1]
        k = int(rng.integers(1, 90))
        want = [c for c, _ in itertools.islice(k_best_assignments(lp), k)]
        got = k_best_choices(lp, k)
        assert got.shape == (len(want), p) and [tuple(r) for r in got.tolist()] == want
    big = rng.normal(size=(30, 6))  # 6^30 > 2^62: the generator's path
    assert [tuple(r) for r in k_best_choices(big, 5).tolist()] == [
        c for c, _ in itertools.islice(k_best_assignments(big), 5)
    ]


# ---------------------------------------------------------------------------------------------- budgets
def test_search_budget_checks_its_values(shipped):
    for bad in (0, -1, 1.5, True):
        with pytest.raises(ValueError, match="max_evals"):
            SearchBudget(max_evals=bad)
    for bad in (0, -3.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="max_ms"):
            SearchBudget(max_ms=bad)
    with pytest.raises(ValueError, match="max_evals"):
        LocalSearch(max_evals=0)
    with pytest.raises(ValueError, match="max_ms"):
        PolicyMethod(shipped, plan="search", max_ms=-1)


@pytest.mark.parametrize("budget", [1, 7, 30])
def test_local_search_respects_its_evaluation_budget(budget):
    sc = sc_of(1, 5, 6)
    _, _, sims_free = local_assignment_values(sc, None, STRONG_RULE, refine=0)
    assert sims_free > 30  # the budgets below cut it
    best, _, sims = local_assignment_values(sc, None, STRONG_RULE, refine=0, max_evals=budget)
    assert sims == budget
    dec = LocalSearch(max_evals=budget).decide(sc)
    assert list(dec.assign) == best
    dec.validate(sc)


def test_local_search_budget_is_anytime_and_default_unchanged():
    sc = sc_of(2, 6, 6)
    free = local_assignment_values(sc, None, STRONG_RULE, refine=0)
    big = local_assignment_values(sc, None, STRONG_RULE, refine=0, max_evals=10**6)
    assert free[0] == big[0] and free[2] == big[2]  # a budget that never binds changes nothing
    np.testing.assert_array_equal(free[1], big[1])
    vals = []
    for b in (1, 5, 20, 60, 10**6):
        a = local_assignment_values(sc, None, STRONG_RULE, refine=0, max_evals=b)[0]
        vals.append(key(sc, STRONG_RULE.build(sc, a)))
    assert vals == sorted(vals)  # more budget, never worse (the same search, cut later)


def test_local_search_time_budget_stops_early():
    sc = sc_of(3, 10, 20)
    _, _, sims = local_assignment_values(sc, None, STRONG_RULE, refine=0, heft_start=False,
                                         starts=[[0] * 20], max_ms=1e-3)  # fmt: skip
    assert 0 <= sims <= SearchBudget.CHUNK  # at most one batch after the clock ran out


@pytest.mark.parametrize("budget", [1, 2, 10, 40])
def test_learned_search_respects_its_evaluation_budget(shipped, budget):
    sc = sc_of(4, 5, 6)
    free = learned_search(shipped, sc)
    assert free.evals > 40
    for own in (True, False):
        r = learned_search(shipped, sc, max_evals=budget, own=own)
        assert r.evals == budget
        r.decision.validate(sc)


# ---------------------------------------------------------------------------------------------- guarantees
@pytest.mark.parametrize("seed", range(3))
def test_learned_search_is_never_worse_than_its_start(shipped, seed):
    """Against the policy's own decision (``own=True``, PolicyMethod(plan="search")) and against its argmax
    assignment under the search's rule, at every budget, at t = 0 and mid-episode."""
    sc = sc_of(10 + seed, 4 + seed % 3, 3 + seed)
    epoch = PolicyMethod(shipped)
    tl = Timeline(sc)
    states = [None]
    dec = epoch.decide(sc)
    from dualgraph.physics.allocation import allocate
    from dualgraph.physics.decision import pending_loads

    tl.apply(dec.assign, dec.split, allocate(sc, pending_loads(dec, tl.unstarted)).rates)
    if not tl.run(stop_at_epoch=True):
        states.append(tl)
    for state in states:
        own = epoch.decide(sc, state)
        logp, _, _ = policy_prior(shipped, sc, state, own=False)
        arg = list(state.assign) if state is not None else [0] * sc.n_tasks
        pend = state.unstarted if state is not None else range(sc.n_tasks)
        for m in pend:
            arg[m] = int(np.argmax(logp[m]))
        start = STRONG_RULE.build(sc, arg)
        for budget in (1, 3, None):
            r = learned_search(shipped, sc, state, max_evals=budget)
            assert key(sc, r.decision, state) >= key(sc, own, state)
            if state is not None:
                started = set(range(sc.n_tasks)) - set(state.unstarted)
                assert all(r.decision.assign[m] == state.assign[m] for m in started)
            r2 = learned_search(shipped, sc, state, max_evals=budget, own=False)  # 1: the argmax only
            assert key(sc, r2.decision, state) >= key(sc, start, state)


def test_learned_search_returns_the_policy_decision_when_nothing_beats_it(shipped):
    sc = sc_of(20, 5, 4)
    r = learned_search(shipped, sc, max_evals=1)
    assert r.from_policy and r.evals == 1
    assert r.decision == PolicyMethod(shipped).decide(sc)


def test_plan_search_is_the_learned_search_and_search_local_the_earlier_plan(shipped):
    sc = sc_of(21, 5, 5)
    assert PolicyMethod(shipped, plan="search").decide(sc) == learned_search(shipped, sc).decision
    old = PolicyMethod(shipped, plan="search_local").decide(sc)
    own = PolicyMethod(shipped).decide(sc)
    best, _, _ = local_assignment_values(
        sc, None, STRONG_RULE, starts=[own.assign], refine=0, heft_start=False
    )
    found = STRONG_RULE.build(sc, best)
    assert old == (found if key(sc, found) > key(sc, own) else own)
    r = PolicyMethod(shipped, plan="search", max_evals=5).decide(sc)
    assert r == learned_search(shipped, sc, max_evals=5).decision


@pytest.mark.parametrize("seed", range(6))
def test_compiled_scoring_gives_the_python_search(shipped, seed, monkeypatch):
    """``compiled`` (small pending sets: the dense rate table and the compiled scorer) against the batch
    evaluator's Python path: the same decision, simulations, moves, descents and trace, at t = 0 and mid
    episode, with and without a budget and the policy's own decision; the compiled scorer did run."""
    rng = np.random.default_rng([23, seed])
    n, m = int(rng.integers(1, 6)), int(rng.integers(1, 7))
    sc = sc_of(300 + seed, n, m)
    tl = _mid_state(sc, rng, "trapezoid" if seed % 4 == 1 else "constant", 1) if seed % 2 else None
    calls = []
    real = search_mod.score_kernel

    def counted(st, a):
        calls.append(len(a))
        return real(st, a)

    monkeypatch.setattr(search_mod, "score_kernel", counted)
    for budget, own in ((None, False), (7, True), (40, False)):
        a, b = (
            learned_search(shipped, sc, tl, max_evals=budget, own=own, dense=not own, compiled=c)
            for c in (True, False)
        )
        assert a.decision == b.decision and (a.evals, a.moves, a.descents) == (b.evals, b.moves, b.descents)
        assert a.from_policy == b.from_policy and [t[::2] for t in a.trace] == [t[::2] for t in b.trace]
    pending = len(Timeline(sc).unstarted) if tl is None else len(tl.unstarted)
    assert bool(calls) == (pending > 0 and (n << pending) <= 512)


@pytest.mark.parametrize("seed", range(4))
def test_search_covering_every_assignment_is_the_oracle_without_a_forward_pass(shipped, seed, monkeypatch):
    """When the starts are every assignment and the budget scores them all (``own=False``), no forward pass
    runs and the decision is the exhaustive oracle's under the same rule (its order, its ties); with the
    policy's own decision asked for, or a budget below N^P, the prior is used."""
    rng = np.random.default_rng([31, seed])
    n, m = int(rng.integers(1, 6)), int(rng.integers(1, 3))
    sc = sc_of(400 + seed, n, m)
    tl = _mid_state(sc, rng, "constant", 1) if seed % 2 else None
    calls = []
    real = search_mod.policy_prior

    def counted(*a, **kw):
        calls.append(1)
        return real(*a, **kw)

    monkeypatch.setattr(search_mod, "policy_prior", counted)
    p = len(Timeline(sc).unstarted) if tl is None else len(tl.unstarted)
    for budget in (None, max(n**p, 1)):
        r = learned_search(shipped, sc, tl, max_evals=budget, own=False)
        assert not calls and r.evals == n**p
        assert r.decision == Oracle(STRONG_RULE).decide(sc, tl)
    learned_search(shipped, sc, tl, own=True)
    assert len(calls) == 1
    if n**p > 1:
        learned_search(shipped, sc, tl, max_evals=n**p - 1, own=False)
        assert len(calls) == 2


def test_compiled_scoring_is_not_used_for_large_pending_sets(shipped, monkeypatch):
    def boom(*_):
        raise AssertionError("score_kernel called for a large pending set")

    monkeypatch.setattr(search_mod, "score_kernel", boom)
    r = learned_search(shipped, sc_of(70, 8, 12), max_evals=30, own=False)
    assert r.evals <= 30


# ---------------------------------------------------------------------------------------- determinism, sizes
def test_learned_search_is_deterministic_for_a_seed(shipped):
    sc = sc_of(30, 6, 8)
    runs = [
        learned_search(shipped, sc, samples=4, generator=torch.Generator().manual_seed(s), max_evals=60)
        for s in (5, 5, 6)
    ]
    assert runs[0].decision == runs[1].decision and runs[0].evals == runs[1].evals
    assert [t[0] for t in runs[0].trace] == [t[0] for t in runs[1].trace]
    again = [learned_search(shipped, sc, order="random", rng=np.random.default_rng(3)) for _ in range(2)]
    assert again[0].decision == again[1].decision


@pytest.mark.parametrize(("n", "m"), [(2, 3), (8, 12), (12, 25)])
def test_learned_search_works_beyond_the_training_sizes(shipped, n, m):
    sc = sc_of(40 + n, n, m)
    epoch = PolicyMethod(shipped).decide(sc)
    r = learned_search(shipped, sc, max_evals=200)
    r.decision.validate(sc)
    assert len(r.decision.assign) == m and r.evals <= 200
    assert key(sc, r.decision) >= key(sc, epoch)


def test_traced_logits_agree_with_eager(shipped):
    from dualgraph.env.observation import build_observation, obs_static
    from dualgraph.nn.policy import obs_to_batch

    for n, m in ((5, 6), (10, 20)):
        sc = sc_of(50 + n, n, m)
        g = obs_to_batch(build_observation(obs_static(sc, m, max(n, 2)), Timeline(sc)))
        with torch.no_grad():
            eager = shipped.assign_head(shipped.encode(g), g)
        np.testing.assert_allclose(traced_assign_logits(shipped, g).numpy(), eager.numpy(), atol=1e-4)
        lp_t, _, _ = policy_prior(shipped, sc, None, own=False, traced=True)
        lp_e, _, _ = policy_prior(shipped, sc, None, own=False)
        np.testing.assert_allclose(lp_t, lp_e, atol=1e-4)


def test_learned_search_checks_its_arguments(shipped):
    sc = sc_of(60, 3, 3)
    for kw, field in (({"starts": 0}, "starts"), ({"width": 0}, "width"), ({"descents": 0}, "descents"),
                      ({"samples": -1}, "samples"), ({"order": "best"}, "order")):  # fmt: skip
        with pytest.raises(ValueError, match=field):
            learned_search(shipped, sc, **kw)
