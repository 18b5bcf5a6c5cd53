"""The batch evaluator (physics.timeline.batch) against the Python engine, the incremental rates against
``allocate``, and the searches routed through both (same decisions as the Python reference path)."""

from __future__ import annotations

import math

import numpy as np
import pytest
from conftest import load_cases
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dualgraph import generate_scenario
from dualgraph.baselines import make_method
from dualgraph.baselines.oracle import (
    STRONG_RULE,
    LocalSearch,
    Oracle,
    assignment_values,
    local_assignment_values,
)
from dualgraph.baselines.rules import DecisionRule, make_topology, neighbours, split_row
from dualgraph.physics.allocation import allocate
from dualgraph.physics.allocation.incremental import TransmitterRates
from dualgraph.physics.decision import Decision, mean_split_decision, pending_loads
from dualgraph.physics.objective import objective
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline import Timeline, parse_rates
from dualgraph.physics.timeline.batch import BatchEvaluator, RuleRates, RuleTable
from dualgraph.physics.timeline.batch_kernel import hypot

W = (1.0, 0.05)
FAST = settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])


# ---------------------------------------------------------------------------------------------- helpers
def _random_decision(sc: Scenario, rng: np.random.Generator) -> Decision:
    """A valid decision with a random topology rule, assignment and per-task split rule (incl. dirichlet)."""
    topo = make_topology(sc, str(rng.choice(["all", "scored", "random"])), rng)
    nb = neighbours(sc.n_uavs, topo)
    assign = rng.integers(0, sc.n_uavs, sc.n_tasks).tolist()
    rules = ["local", "mean", "dirichlet"]
    split = tuple(
        split_row(sc, str(rng.choice(rules)), m, i, nb, rng=rng) for m, i in enumerate(assign)
    )  # fmt: skip
    return Decision(tuple(assign), topo, split)


def _engine(sc: Scenario, base: Timeline, dec: Decision, rates, held=()) -> Timeline:
    tl = base.fork()
    tl.apply(dec.assign, dec.split, rates)
    tl.exclude(set(held) & set(tl.unstarted))
    tl.run()
    return tl


def _mid_state(sc: Scenario, rng: np.random.Generator, flight_model: str, epochs: int) -> Timeline:
    """A timeline after up to ``epochs`` reconfiguration epochs of random decisions."""
    tl = Timeline(sc, flight_model)
    for _ in range(epochs):
        dec = _random_decision(sc, rng)
        tl.apply(dec.assign, dec.split, allocate(sc, pending_loads(dec, tl.unstarted)).rates)
        if tl.run(stop_at_epoch=True):
            break
    return tl


def _assert_matches(res, k: int, tl: Timeline, w=W) -> None:
    """Every field of candidate k equals the engine's to 1e-9 relative."""
    finish = [f for f in tl.finish if f is not None]
    span = max(finish) if finish else math.nan
    on_time = [f is not None and f <= t.deadline for f, t in zip(tl.finish, tl.scenario.tasks, strict=True)]
    n_succ = sum(on_time)
    assert res.makespan[k] == pytest.approx(span, rel=1e-9, nan_ok=True)
    assert res.n_success[k] == n_succ
    ws = sum(t.weight for t, ok in zip(tl.scenario.tasks, on_time, strict=True) if ok)
    assert res.weighted_success[k] == pytest.approx(ws, rel=1e-9)
    if tl.done and all(f is not None for f in tl.finish):
        assert res.objective[k] == pytest.approx(objective(tl.outcome(), *w), rel=1e-9)
    exp = [math.nan if f is None else f for f in tl.finish]
    np.testing.assert_allclose(res.finish[k], exp, rtol=1e-9, atol=0)


# ---------------------------------------------------------------------------------------------- hypot
def test_hypot_is_cpythons_bit_for_bit():
    rng = np.random.default_rng(0)
    xs = rng.normal(size=20000) * rng.choice([1e-300, 1e-5, 1.0, 100.0, 1e8, 1e300], 20000)
    ys = rng.normal(size=20000) * rng.choice([1e-310, 1e-3, 1.0, 50.0, 1e150], 20000)
    special = [(0.0, 0.0), (0.0, -3.0), (3.0, 4.0), (5e-324, 5e-324), (1e308, 1e308), (math.inf, 1.0)]
    for x, y in [*zip(xs.tolist(), ys.tolist(), strict=True), *special]:
        assert hypot(x, y) == math.hypot(x, y), (x, y)
    assert math.isnan(hypot(math.nan, 1.0))


# ---------------------------------------------------------------------------------------------- golden cases
@pytest.mark.parametrize("k", range(len(load_cases("timeline_cases.json"))))
def test_golden_timeline_cases_through_the_batch(k):
    case = load_cases("timeline_cases.json")[k]
    sc = Scenario.from_dict(case["scenario"])
    dec = Decision.from_dict(case["decision"], sc)
    rates = parse_rates(case["rates"], sc.n_uavs)
    res = BatchEvaluator(sc).decisions([dec, dec], W, rates=[rates, rates], finish=True)
    exp = case["expected"]
    for c in range(2):
        np.testing.assert_allclose(res.finish[c], exp["finish"], rtol=1e-9, atol=0)
        assert res.makespan[c] == pytest.approx(exp["makespan"], rel=1e-9)
        assert res.n_success[c] == exp["n_success"]
    _assert_matches(res, 0, _engine(sc, Timeline(sc), dec, rates))


# ---------------------------------------------------------------------------------------- property tests
@FAST
@given(
    seed=st.integers(0, 10_000),
    n=st.integers(1, 5),
    m=st.integers(1, 7),
    c=st.sampled_from([0.0, 0.3, 0.7, 1.0]),
    epochs=st.integers(0, 3),
    flight=st.sampled_from(["constant", "trapezoid"]),
    n_held=st.integers(0, 2),
)
def test_batch_equals_engine_on_random_states_and_decisions(seed, n, m, c, epochs, flight, n_held):
    """Random scenarios, mid-episode states (reconfiguration), both flight models, deadlines, held-back
    tasks: every field of every candidate equals the Python engine's (1e-9 relative)."""
    rng = np.random.default_rng(seed)
    sc = generate_scenario(rng, n, m, c)
    base = _mid_state(sc, rng, flight, epochs)
    held = set(rng.choice(base.unstarted, size=min(n_held, len(base.unstarted)), replace=False).tolist())
    decs = [_random_decision(sc, rng) for _ in range(4)]
    pend = [t for t in base.unstarted if t not in held]
    rates = [allocate(sc, pending_loads(d, pend)).rates for d in decs]
    res = BatchEvaluator(sc, base, exclude=held).decisions(decs, W, rates=rates, finish=True)
    for k, (d, r) in enumerate(zip(decs, rates, strict=True)):
        _assert_matches(res, k, _engine(sc, base, d, r, held))
    if not held:  # default rates: allocate on the pending loads, as the env does
        again = BatchEvaluator(sc, base).decisions(decs, W)
        np.testing.assert_array_equal(again.objective, res.objective)


@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(2, 5), m=st.integers(1, 6), epochs=st.integers(0, 2))
def test_rule_assignments_with_transmitter_rates_equal_the_engine(seed, n, m, epochs):
    """Assignments under a rule table, rates per transmitter (RuleRates from TransmitterRates): the same
    numbers as building each decision, allocating it on its pending loads and running the engine."""
    rng = np.random.default_rng(seed)
    sc = generate_scenario(rng, n, m, 0.5)
    base = _mid_state(sc, rng, "constant", epochs)
    rule = [STRONG_RULE, DecisionRule(), DecisionRule("scored", "local")][seed % 3]
    topo, rows = rule.table(sc)
    table = RuleTable(topo, rows)
    rr = RuleRates.of_table(TransmitterRates(sc, topo), table, base.unstarted)
    assigns = rng.integers(0, n, (5, m))
    res = BatchEvaluator(sc, base).assignments(table, assigns, rr, W, finish=True)
    for k, a in enumerate(assigns.tolist()):
        dec = rule.build(sc, a)
        _assert_matches(
            res, k, _engine(sc, base, dec, allocate(sc, pending_loads(dec, base.unstarted)).rates)
        )


# ---------------------------------------------------------------------------------------------- rates
@pytest.mark.parametrize("n, m", [(4, 5), (10, 12), (20, 30)])
def test_transmitter_rates_equal_allocate(n, m):
    """Both of allocate's paths (plain floats; numpy above 96 directed links at N = 20): the same numbers."""
    rng = np.random.default_rng(n)
    sc = generate_scenario(rng, n, m, 0.5)
    for rule in (STRONG_RULE, DecisionRule()):
        topo, _ = rule.table(sc)
        tr = TransmitterRates(sc, topo)
        assert tr.path == ("arrays" if 2 * len(topo) > 96 else "scalar")
        for _ in range(6):
            dec = rule.build(sc, rng.integers(0, n, m))
            active = sorted(rng.choice(m, size=int(rng.integers(0, m + 1)), replace=False).tolist())
            assert tr.rates(dec, active) == allocate(sc, pending_loads(dec, active)).rates
            assert tr.rates(dec) == allocate(sc, dec).rates


def test_transmitter_rates_without_links_and_row_lookup():
    sc = generate_scenario(np.random.default_rng(1), 1, 3, 0.5)
    tr = TransmitterRates(sc, ())
    assert tr.rates(Decision((0, 0, 0), (), (((0, 1.0),),) * 3)) == {}
    assert not tr.transmitter(0, []).any()


# ---------------------------------------------------------------------------------------------- searches
@pytest.mark.parametrize("seed", range(4))
def test_searches_batch_equal_python_reference(seed):
    """Oracle, assignment_values, local_assignment_values and LocalSearch: identical outputs with the batch
    evaluator and the Python engine, at t = 0 and mid-episode (both flight models)."""
    rng = np.random.default_rng(seed)
    sc = generate_scenario(rng, 3 + seed % 2, 4, 0.4)
    for tl in (None, _mid_state(sc, rng, "trapezoid" if seed % 2 else "constant", 1)):
        for rule, rates in ((STRONG_RULE, "allocate"), (DecisionRule(), "estimate")):
            a = Oracle(rule, rates=rates, evaluator="batch").decide(sc, tl)
            b = Oracle(rule, rates=rates, evaluator="python").decide(sc, tl)
            assert a == b
        best_b, q_b = assignment_values(sc, tl, evaluator="batch")
        best_p, q_p = assignment_values(sc, tl, evaluator="python")
        assert best_b == best_p and np.array_equal(q_b, q_p, equal_nan=True)
        out_b = local_assignment_values(sc, tl, evaluator="batch")
        out_p = local_assignment_values(sc, tl, evaluator="python")
        assert out_b[0] == out_p[0] and out_b[2] == out_p[2]
        assert np.array_equal(out_b[1], out_p[1], equal_nan=True)
        assert LocalSearch(evaluator="batch").decide(sc, tl) == LocalSearch(evaluator="python").decide(sc, tl)


def test_oracle_parallel_batch_equals_serial():
    sc = generate_scenario(np.random.default_rng(3), 3, 5, 0.3)
    assert Oracle(STRONG_RULE, n_jobs=2).decide(sc) == Oracle(STRONG_RULE).decide(sc)


@pytest.mark.parametrize(
    "name, kw", [("greedy", {}), ("heft", {}), ("heft_all", {}), ("greedy", {"rates": "estimate"})]
)
def test_list_scheduling_batch_partial_equals_reference(name, kw):
    """Greedy / HEFT with the batch partial evaluator: the reference evaluator's decisions, at t = 0 and
    at every epoch of an episode."""
    for seed in range(3):
        sc = generate_scenario(np.random.default_rng([seed, 9]), 4, 7, 0.5)
        tl = Timeline(sc)
        while True:
            a = make_method(name, evaluator="batch", **kw).decide(sc, tl)
            b = make_method(name, evaluator="reference", **kw).decide(sc, tl)
            assert a == b
            tl.apply(a.assign, a.split, allocate(sc, pending_loads(a, tl.unstarted)).rates)
            if tl.run(stop_at_epoch=True):
                break


# ---------------------------------------------------------------------------------------------- bad input
def test_bad_inputs_are_named():
    sc = generate_scenario(np.random.default_rng(0), 2, 2, 0.0)
    with pytest.raises(ValueError, match="flight_model"):
        BatchEvaluator(sc, flight_model="warp")
    with pytest.raises(ValueError, match="evaluator"):
        Oracle(evaluator="fast")
    with pytest.raises(ValueError, match="evaluator"):
        LocalSearch(evaluator="fast")
    with pytest.raises(ValueError, match="evaluator"):
        assignment_values(sc, evaluator="fast")


@FAST
@given(seed=st.integers(0, 10_000), n=st.integers(1, 5), m=st.integers(1, 6), epochs=st.integers(0, 2))
def test_hold_many_equals_hold(seed, n, m, epochs):
    """hold_many (the batch form the simulator selector and the plans use) gives hold's ranking keys."""
    from dualgraph.physics.objective import rank_key
    from dualgraph.physics.timeline import hold
    from dualgraph.physics.timeline.batch import hold_many

    rng = np.random.default_rng(seed)
    sc = generate_scenario(rng, n, m, 0.5)
    flight = "trapezoid" if seed % 2 else "constant"
    tl = _mid_state(sc, rng, flight, epochs) if epochs else None
    decs = [_random_decision(sc, rng) for _ in range(3)]
    res = hold_many(sc, tl, decs, w=W, flight_model=flight)
    for k, d in enumerate(decs):
        key = rank_key(hold(sc, tl, d, flight_model=flight), *W)
        assert (-res.objective[k], res.makespan[k]) == pytest.approx(key, rel=1e-9)


def test_local_search_beyond_bit_masks_equals_python():
    """More than 62 pending tasks: rate rows looked up per assignment (no bit masks); same search."""
    sc = generate_scenario(np.random.default_rng(4), 2, 64, 0.02)
    kw = {"starts": [[0, 1] * 32], "heft_start": False, "max_sweeps": 1, "refine": 0}
    a = local_assignment_values(sc, evaluator="batch", **kw)
    b = local_assignment_values(sc, evaluator="python", **kw)
    assert a[0] == b[0] and a[2] == b[2] and np.array_equal(a[1], b[1], equal_nan=True)


@pytest.mark.parametrize("seed", range(3))
def test_scoring_ahead_changes_no_evaluation_and_saves_batches(seed, monkeypatch):
    """Scoring the descents ahead in lockstep (several starts; refinements of 2 sweeps) only moves work into
    fewer batches: the assignment, Q and simulation count are those of the search without it."""
    import dualgraph.baselines.oracle as oracle

    rng = np.random.default_rng(seed)
    sc = generate_scenario(rng, 4, 6, 0.4)
    starts = [rng.integers(0, 4, 6).tolist() for _ in range(2)]
    calls = {"n": 0}
    scores = oracle._Scorer.scores

    def counted(self, assigns, rate_idx=None):
        calls["n"] += 1
        return scores(self, assigns, rate_idx)

    monkeypatch.setattr(oracle._Scorer, "scores", counted)
    ahead = local_assignment_values(sc, starts=starts, refine=2, compiled=False)  # the Python search
    with_ahead = calls["n"]
    calls["n"] = 0
    monkeypatch.setattr(oracle._LocalSearch, "ahead", lambda self, fronts, sweeps: None)
    plain = local_assignment_values(sc, starts=starts, refine=2, compiled=False)
    assert ahead[0] == plain[0] and ahead[2] == plain[2]
    assert np.array_equal(ahead[1], plain[1], equal_nan=True)
    assert with_ahead < calls["n"]


@pytest.mark.parametrize("m, prefill", [(6, True), (6, False), (9, True)])
def test_dense_and_sparse_rate_row_lookups_agree(m, prefill, monkeypatch):
    """Few pending tasks: RuleRates looks rows up in a dense (i, mask) table, filled all at once when asked
    and small (N 2^P = 256 here), else key by key (2,048 is above the prefill limit); the same rows as the
    sparse lookup of larger cases."""
    import dualgraph.physics.timeline.batch as batch

    sc = generate_scenario(np.random.default_rng(5), 4, m, 0.5)
    topo, rows = STRONG_RULE.table(sc)
    table = RuleTable(topo, rows)
    assigns = np.random.default_rng(6).integers(0, 4, (40, m))
    dense = RuleRates.of_table(TransmitterRates(sc, topo), table, range(m), prefill=prefill)
    assert dense._dense is not None and (dense._dense.size <= batch._PREFILL) == (m == 6)
    dense.many(assigns[:1])
    assert (dense._n == dense._dense.size) == (prefill and m == 6)  # a prefill computes every row at once
    monkeypatch.setattr(batch, "_DENSE_MAX", 0)
    sparse = RuleRates.of_table(TransmitterRates(sc, topo), table, range(m))
    assert sparse._dense is None
    for part in (assigns[:25], assigns):  # a second call: some rows known, some new
        a, b = dense.many(part), sparse.many(part)
        assert np.array_equal(dense.matrix[a], sparse.matrix[b])


def test_hold_many_passes_its_arguments_through():
    """hold_many's arguments each reach the evaluation: the timeline's own flight model (not the default)
    when a timeline is given, the given rates (not allocate's), finish times on request only, the
    allocator's name, the default constant flight model at t = 0."""
    from dualgraph.physics.timeline import hold
    from dualgraph.physics.timeline.batch import hold_many

    rng = np.random.default_rng(11)
    sc = generate_scenario(rng, 4, 5, 0.5)
    decs = [_random_decision(sc, rng) for _ in range(3)]
    tl = _mid_state(sc, rng, "trapezoid", 1)
    res = hold_many(sc, tl, decs, w=W)
    assert res.finish is None
    for k, d in enumerate(decs):
        assert res.makespan[k] == pytest.approx(hold(sc, tl, d).makespan, rel=1e-9)
    slow = [{lk: 0.5 * r for lk, r in allocate(sc, pending_loads(d, range(5))).rates.items()} for d in decs]
    res = hold_many(sc, None, decs, w=W, rates=slow, finish=True)
    assert res.finish is not None and res.finish.shape == (3, 5)
    for k, d in enumerate(decs):
        out = hold(sc, None, d, rates=slow[k])
        assert res.makespan[k] == pytest.approx(out.makespan, rel=1e-9)
        assert res.finish[k].tolist() == pytest.approx(list(out.finish), rel=1e-9)
    at0 = hold_many(sc, None, decs, w=W)
    assert at0.makespan.tolist() == pytest.approx([hold(sc, None, d).makespan for d in decs], rel=1e-9)
    with pytest.raises(ValueError, match="nope"):
        hold_many(sc, None, decs, w=W, allocator="nope")


def test_rule_rates_without_a_batch_function_and_the_ranking_order():
    """RuleRates on a per-key row function only (the allocators without compiled rates) looks rows up by
    mask one at a time: the same rows as the batched lookup; BatchResult.order ranks by objective, then
    makespan, then index."""
    from dualgraph.physics.timeline.batch import BatchResult

    sc = generate_scenario(np.random.default_rng(12), 4, 5, 0.5)
    topo, rows = STRONG_RULE.table(sc)
    table = RuleTable(topo, rows)
    tr = TransmitterRates(sc, topo)
    batched = RuleRates.of_table(tr, table, range(5))
    single = RuleRates(lambda i, tasks: tr.transmitter(i, [(m, rows[m][i]) for m in tasks]), 4, range(5))
    assigns = np.random.default_rng(13).integers(0, 4, (30, 5))
    for part in (assigns[:10], assigns):
        a, b = batched.many(part), single.many(part)  # ids first: matrix grows with the lookups
        assert np.array_equal(batched.matrix[a], single.matrix[b])
    assert single._masks and all(v < single._n for v in single._masks.values())
    big = generate_scenario(np.random.default_rng(16), 4, 62, 0.02)  # 62 pending tasks: keys mask N + i
    topo, rows = STRONG_RULE.table(big)  # would pass 2^63, so the masks are looked up one by one
    tr = TransmitterRates(big, topo)
    batched = RuleRates.of_table(tr, RuleTable(topo, rows), range(62))
    single = RuleRates(lambda i, tasks: tr.transmitter(i, [(m, rows[m][i]) for m in tasks]), 4, range(62))
    part = np.random.default_rng(17).integers(0, 4, (3, 62))
    a, b = batched.many(part), single.many(part)
    assert np.array_equal(batched.matrix[a], single.matrix[b])
    obj, span = np.array([1.0, 2.0, 2.0, 2.0]), np.array([5.0, 7.0, 6.0, 6.0])
    res = BatchResult(obj, span, np.zeros(4), np.zeros(4))
    assert res.order().tolist() == [2, 3, 1, 0]


def test_decisions_without_candidates_and_finish_times_only_on_request():
    """BatchEvaluator.decisions: no decisions give empty results; finish times only with finish=True."""
    sc = generate_scenario(np.random.default_rng(14), 3, 4, 0.5)
    ev = BatchEvaluator(sc)
    empty = ev.decisions([], W)
    assert empty.objective.shape == (0,) and empty.makespan.shape == (0,) and empty.finish is None
    dec = _random_decision(sc, np.random.default_rng(15))
    assert ev.decisions([dec], W).finish is None
    assert ev.decisions([dec], W, finish=True).finish.shape == (1, 4)


@pytest.mark.parametrize("n, m", [(4, 5), (20, 12)])
def test_transmitter_rate_batches_equal_one_at_a_time(n, m):
    """TransmitterRates.many (keys as split rows) and many_masks (keys as bit masks over the pending tasks
    of a rule table) give each key's row exactly as transmitter() does, on both of allocate's paths."""
    rng = np.random.default_rng(n + m)
    sc = generate_scenario(rng, n, m, 0.5)
    topo, rows = STRONG_RULE.table(sc)
    tr = TransmitterRates(sc, topo)
    assert tr.path == ("arrays" if 2 * len(topo) > 96 else "scalar")
    table = RuleTable(topo, rows)
    pending = sorted(rng.choice(m, size=m - 2, replace=False).tolist())
    tx = rng.integers(0, n, 40)
    masks = rng.integers(0, 1 << len(pending), 40)
    masks[:3] = 0  # transmitters sensing nothing
    keys = [(int(i), [(t, rows[t][int(i)]) for a, t in enumerate(pending) if mk >> a & 1])
            for i, mk in zip(tx, masks, strict=True)]  # fmt: skip
    want = np.stack([tr.transmitter(i, r) for i, r in keys])
    assert np.array_equal(tr.many(keys), want)
    assert np.array_equal(tr.many_masks(tx, masks, pending, table.arrays), want)
    assert want[3:].any() and tr.many([]).shape == (0, n)
    i = int(tx[5])  # a task with an empty split row sends nothing: the rates of sensing no task
    assert np.array_equal(tr.transmitter(i, [(pending[0], ())]), tr.transmitter(i, []))


def test_assignments_give_finish_times_only_on_request():
    sc = generate_scenario(np.random.default_rng(18), 3, 4, 0.5)
    topo, rows = STRONG_RULE.table(sc)
    table = RuleTable(topo, rows)
    rr = RuleRates.of_table(TransmitterRates(sc, topo), table, range(4))
    ev, assigns = BatchEvaluator(sc), np.array([[0, 1, 2, 0], [2, 2, 1, 0]])
    assert ev.assignments(table, assigns, rr, W).finish is None
    assert ev.assignments(table, assigns, rr, W, finish=True).finish.shape == (2, 4)


def test_transmitter_rates_follow_allocates_path_at_its_boundary():
    """TransmitterRates picks allocate's own path, so its rates are allocate's to the bit: 48 links (96
    directed, the plain-float path's limit) on the plain-float path, 49 on the numpy path."""
    sc = generate_scenario(np.random.default_rng(19), 20, 10, 0.5)
    pairs = list(sc.candidate_pairs)
    assert len(pairs) > 49
    rng = np.random.default_rng(20)
    for k, path in ((48, "scalar"), (49, "arrays")):
        topo = tuple(pairs[:k])
        tr = TransmitterRates(sc, topo)
        assert tr.path == path
        dec = mean_split_decision(sc, rng.integers(0, 20, 10), topo)
        assert tr.rates(dec, range(10)) == allocate(sc, pending_loads(dec, range(10))).rates


def test_transmitter_rate_batches_without_links():
    sc = generate_scenario(np.random.default_rng(21), 3, 2, 0.5)
    tr = TransmitterRates(sc, ())
    assert tr.many([(0, []), (1, [(0, ((1, 1.0),))])]).tolist() == [[0.0] * 3] * 2


def test_flight_model_of_the_fresh_state_and_its_refusal():
    """At t = 0 the evaluator's state is a fresh Timeline of the asked flight model (not the default);
    an unknown model is refused by that Timeline, and with a given timeline by the evaluator itself."""
    from dualgraph.physics.timeline.engine import FLIGHT_MODELS

    sc = generate_scenario(np.random.default_rng(22), 2, 3, 0.0)
    ev = BatchEvaluator(sc, flight_model="trapezoid")
    assert ev.timeline.flight_model == ev.flight_model == "trapezoid"
    with pytest.raises(ValueError) as e:
        BatchEvaluator(sc, flight_model="warp")
    assert str(e.value) == f"flight_model: must be one of {FLIGHT_MODELS}, got 'warp'"
    with pytest.raises(ValueError) as e:
        BatchEvaluator(sc, Timeline(sc), flight_model="warp")
    assert str(e.value) == "flight_model: must be 'constant' or 'trapezoid', got 'warp'"


def test_evaluate_core_call_defaults_and_an_equal_scenario_object():
    """BatchEvaluator.evaluate called directly (as the list-scheduling partial evaluator does): finish times
    only on request (default off), on-time counts as integers; the constants come from the scenario given
    (its own cache), so an equal scenario object (a JSON round trip) with a timeline built on the original
    gives the same numbers."""
    from dualgraph.physics.timeline.batch import RowStore, _rate_matrix

    rng = np.random.default_rng(23)
    sc = generate_scenario(rng, 3, 5, 0.5)
    decs = [_random_decision(sc, rng) for _ in range(3)]
    ev = BatchEvaluator(sc)
    store = RowStore()
    row_of = np.asarray([[store.add(row) for row in d.split] for d in decs], dtype=np.int64)
    mats = [_rate_matrix(allocate(sc, pending_loads(d, range(5))).rates, 3) for d in decs]
    assign = np.asarray([d.assign for d in decs], dtype=np.int64)
    rate_idx = np.arange(9, dtype=np.int64).reshape(3, 3)
    res = ev.evaluate(assign, row_of, store.arrays(), np.concatenate(mats), rate_idx, W)
    assert res.finish is None
    assert res.n_success.dtype == np.int64
    ref = ev.decisions(decs, W)
    np.testing.assert_array_equal(res.objective, ref.objective)
    np.testing.assert_array_equal(res.n_success, ref.n_success)
    tl = _mid_state(sc, rng, "constant", 1)
    again = Scenario.from_dict(sc.to_dict())
    assert again == sc and again is not sc
    a = BatchEvaluator(again, tl).decisions(decs, W, finish=True)
    b = BatchEvaluator(sc, tl).decisions(decs, W, finish=True)
    np.testing.assert_array_equal(a.finish, b.finish)
    np.testing.assert_array_equal(a.objective, b.objective)


def test_rule_rate_keys_past_int64_are_looked_up_mask_by_mask():
    """RuleRates.many keys a transmitter's row as one int64 ``mask N + i`` only while P + bit_length(N) <= 62:
    at N = 3 and P = 62 pending tasks UAV 0 sensing all of them has the key 3 (2^62 - 1) > 2^63, so the masks
    are looked up one by one; every row is then the key's own (here a row naming its key: i, |tasks|,
    sum of tasks)."""
    n, p = 3, 62

    def row(i, tasks):
        return np.array([i, len(tasks), sum(tasks)], dtype=float)

    def rows_of(tx, masks):  # the batch form: the same rows, keys as bit masks over the pending tasks
        return np.stack(
            [row(int(i), tuple(a for a in range(p) if int(mk) >> a & 1)) for i, mk in zip(tx, masks)]
        )

    rr = RuleRates(row, n, range(p), rows_of)
    assigns = np.asarray([[0] * p, [1] * 31 + [2] * 31])
    ids = rr.many(assigns)  # ids first: the matrix grows with the lookups
    got = rr.matrix[ids]
    assert got[0].tolist() == [[0, 62, 1891], [1, 0, 0], [2, 0, 0]]  # 0 + 1 + ... + 61 = 1891
    assert got[1].tolist() == [[0, 0, 0], [1, 31, 465], [2, 31, 1426]]  # 0..30: 465; 31..61: 1426


def test_finishes_of_a_run_without_epochs_are_no_later_epochs():
    """Timeline.run: only a run with ``stop_at_epoch`` records finishes as epochs. After a pause
    (``before=t``) in which a task finished while others had not started, an epoch run stops at a later
    completion, never at the one the pause passed."""
    sc = generate_scenario(np.random.default_rng(25), 2, 6, 0.0)
    dec = mean_split_decision(sc, [0, 1, 0, 1, 0, 1], sc.candidate_pairs)
    rates = allocate(sc, dec).rates
    ref = Timeline(sc)
    ref.apply(dec.assign, dec.split, rates)
    ref.run()
    first = min(ref.finish)
    assert any(s > first for s in ref.start)  # some task starts after the first completion
    tl = Timeline(sc)
    tl.apply(dec.assign, dec.split, rates)
    tl.run(before=math.nextafter(first, math.inf))
    assert tl.finish.count(first) == 1 and tl.unstarted  # the pause saw the first completion
    assert tl.run(stop_at_epoch=True) is False
    assert tl.now > first and tl.now in ref.finish


def _counted_rule_rates(n, pending, **kw):
    """RuleRates on stub row functions whose rows ``[N]`` name their key (i + 100 |tasks|, sum of the tasks
    + 10^5 sum of their squares, then zeros) and that record every key they are asked for: ``calls["one"]``
    the per-key calls, ``calls["batch"]`` one list of (i, mask) per batch call."""
    pending = tuple(pending)
    calls = {"one": [], "batch": []}

    def row(i, tasks):
        head = [i + 100 * len(tasks), sum(tasks) + 1e5 * sum(t * t for t in tasks)]
        return np.array(head + [0.0] * (n - 2), dtype=float)

    def one(i, tasks):
        calls["one"].append((i, tasks))
        return row(i, tasks)

    def batch(tx, masks):
        keys = [(int(i), int(mk)) for i, mk in zip(tx, masks, strict=True)]
        calls["batch"].append(keys)
        return np.stack([row(i, tuple(t for a, t in enumerate(pending) if mk >> a & 1)) for i, mk in keys])

    rr = RuleRates(one, n, pending, batch, **kw)  # prefill only where given: the default otherwise
    return rr, row, calls


@pytest.mark.parametrize("case", ["dense", "sparse", "62 bits"])
def test_rule_rate_rows_are_each_keys_own_and_computed_once(case, monkeypatch):
    """RuleRates.many: the row of transmitter i in assignment c is the row of the key (i, the pending tasks
    assigned to i, in increasing order), as the row function gives it directly and as index/indices give it
    one assignment at a time; each key is computed once, in one batch call per lookup of new keys (in
    increasing mask N + i), never by the per-key function. Dense table (N 2^P = 3 * 8 = 24), sparse dict
    (dense table off), and the widest batched key: N = 2 (bit_length 2) and P = 60, 60 + 2 = 62 bits."""
    import dualgraph.physics.timeline.batch as batch

    if case == "62 bits":
        n, m, pending = 2, 60, range(60)
    else:
        n, m, pending = 3, 6, (1, 3, 4)  # pending tasks 1, 3, 4 of 6: mask bits 0, 1, 2
    if case == "sparse":
        monkeypatch.setattr(batch, "_DENSE_MAX", 0)
    rr, row, calls = _counted_rule_rates(n, pending)
    assert (rr._dense is not None) == (case == "dense")
    assigns = np.random.default_rng(31).integers(0, n, (12, m))
    assigns[1] = assigns[0]  # a repeated assignment
    assigns[2, list(pending)] = 0  # UAV 0 senses every pending task, the others none
    want_keys = set()
    for part in (assigns[:5], assigns, assigns[3:]):  # some keys known, some new, then none new
        ids = rr.many(part)
        assert ids.shape == (len(part), n) and ids.dtype == np.int64
        mat = rr.matrix
        for c, a in enumerate(part.tolist()):
            tasks = [tuple(t for t in pending if a[t] == i) for i in range(n)]
            want_keys |= {(i, sum(1 << b for b, t in enumerate(pending) if a[t] == i)) for i in range(n)}
            assert [mat[r].tolist() for r in ids[c]] == [row(i, t).tolist() for i, t in enumerate(tasks)]
    assert calls["one"] == []  # the batch function only
    seen = [k for call in calls["batch"] for k in call]
    assert len(seen) == len(set(seen)) and set(seen) == want_keys  # each key once, only keys asked for
    assert len(calls["batch"]) == 2  # the third lookup needs no new key
    for call in calls["batch"]:
        assert [mk * n + i for i, mk in call] == sorted(mk * n + i for i, mk in call)
    assert rr.many(assigns[:0]).shape == (0, n) and len(calls["batch"]) == 2
    for a in assigns[:4].tolist():  # by (i, tasks), one assignment at a time: the same rows
        by_tasks = rr.indices(a)
        assert [rr.matrix[r].tolist() for r in by_tasks] == [
            rr.matrix[r].tolist() for r in rr.many(np.asarray([a]))[0]
        ]
        assert by_tasks[0] == rr.index(0, tuple(t for t in pending if a[t] == 0))


@pytest.mark.parametrize(
    "size_limit, prefill, dense", [(24, True, True), (23, True, False), (24, False, True)]
)
def test_rule_rate_prefill_only_when_asked_and_the_dense_table_limit(size_limit, prefill, dense, monkeypatch):
    """RuleRates: the dense (i, mask) table only while N 2^P <= _DENSE_MAX (here N = 3, P = 3: 24, with the
    limit set to 24 and to 23); prefill (off by default) makes the first lookup of a dense table of at most
    _PREFILL keys compute all 24 keys in one call; otherwise only the 3 keys of the assignment looked up."""
    import dualgraph.physics.timeline.batch as batch

    monkeypatch.setattr(batch, "_DENSE_MAX", size_limit)
    if prefill:
        rr, _, calls = _counted_rule_rates(3, (0, 1, 2), prefill=True)
    else:
        rr, _, calls = _counted_rule_rates(3, (0, 1, 2))  # the default: no prefill
    assert (rr._dense is not None) == dense
    rr.many(np.asarray([[0, 0, 2]]))  # UAV 0: tasks 0, 1 (mask 3); UAV 1: none; UAV 2: task 2 (mask 4)
    want = [(i, mk) for mk in range(8) for i in range(3)] if prefill and dense else [(1, 0), (0, 3), (2, 4)]
    assert calls["batch"] == [want]
    rr.many(np.asarray([[1, 2, 0], [0, 0, 2]]))
    assert len(calls["batch"]) == (1 if prefill and dense else 2)
    monkeypatch.setattr(batch, "_DENSE_MAX", 1 << 20)
    monkeypatch.setattr(batch, "_PREFILL", 23)  # a dense table above the prefill limit: key by key
    rr, _, calls = _counted_rule_rates(3, (0, 1, 2), prefill=True)
    rr.many(np.asarray([[0, 0, 2]]))
    assert calls["batch"] == [[(1, 0), (0, 3), (2, 4)]]


def test_rule_rates_of_a_table_prefill_only_when_asked():
    """RuleRates.of_table: no prefill by default (the first lookup computes the assignment's 3 keys, not all
    N 2^P = 3 * 16 = 48), every key with prefill=True; each row is TransmitterRates.transmitter's on the
    key's split rows."""
    sc = generate_scenario(np.random.default_rng(32), 3, 4, 0.5)
    topo, rows = STRONG_RULE.table(sc)
    table = RuleTable(topo, rows)
    for prefill, n_keys in ((None, 3), (True, 48)):
        tr = TransmitterRates(sc, topo)
        asked = []
        many_masks = tr.many_masks
        tr.many_masks = lambda tx, masks, *a, got=asked, f=many_masks: got.append(len(tx)) or f(tx, masks, *a)
        args = {} if prefill is None else {"prefill": prefill}
        rr = RuleRates.of_table(tr, table, range(4), **args)
        assign = [0, 2, 0, 2]
        ids = rr.many(np.asarray([assign]))[0]
        assert asked == [n_keys]
        for i in range(3):
            direct = tr.transmitter(i, [(m, rows[m][i]) for m in range(4) if assign[m] == i])
            assert np.array_equal(rr.matrix[ids[i]], direct)


@pytest.mark.parametrize("dense", [True, False])
def test_rule_rates_refuse_a_batch_of_the_wrong_length(dense, monkeypatch):
    """RuleRates: a batch function that returns fewer rows than keys asked for is an error (ValueError),
    never rows silently shared or missing, on the dense and the sparse lookup."""
    import dualgraph.physics.timeline.batch as batch

    if not dense:
        monkeypatch.setattr(batch, "_DENSE_MAX", 0)
    rr = RuleRates(lambda i, tasks: np.zeros(3), 3, range(3), lambda tx, masks: np.ones((1, 3)))
    with pytest.raises(ValueError):
        rr.many(np.asarray([[0, 0, 2]]))


def test_dense_table_computes_each_key_once_and_only_where_there_is_one(monkeypatch):
    """RuleRates.dense_table: every (i, mask) key of the dense table computed, each once, the missing ones in
    one batch call in increasing mask N + i (N = 3, P = 2: 3 x 4 = 12 keys, the 2 looked up before not again),
    ``ids[i, mask]`` naming the key's own row; a second call computes nothing. None without a dense table
    (dense table off, or no batch function)."""
    import dualgraph.physics.timeline.batch as batch

    n, pending = 3, (0, 2)
    rr, row, calls = _counted_rule_rates(n, pending)
    rr.many(np.asarray([[1, 0, 1]]))  # keys (0, 0b00), (1, 0b11), (2, 0b00): computed first
    first = len(calls["batch"][0])
    ids, matrix = rr.dense_table()
    assert first == 3 and len(calls["batch"]) == 2
    rest = calls["batch"][1]
    assert len(rest) == n * 4 - first and [mk * n + i for i, mk in rest] == sorted(
        mk * n + i for i, mk in rest
    )
    assert ids.shape == (n, 4) and len(matrix) == n * 4 == len(set(ids.reshape(-1).tolist()))
    for i in range(n):
        for mk in range(4):
            tasks = tuple(t for a, t in enumerate(pending) if mk >> a & 1)
            assert matrix[ids[i, mk]].tolist() == row(i, tasks).tolist()
    again = rr.dense_table()
    assert len(calls["batch"]) == 2 and np.array_equal(again[0], ids)
    assert RuleRates(lambda i, t: row(i, t), n, pending).dense_table() is None  # no batch function
    monkeypatch.setattr(batch, "_DENSE_MAX", 0)
    assert _counted_rule_rates(n, pending)[0].dense_table() is None  # the sparse store


def test_rule_rates_refuses_a_batch_with_the_wrong_number_of_rows():
    """A batch function must give one rate row per key asked for: otherwise a ValueError naming it (two
    assignments of one task to two UAVs ask for all 4 keys (i, mask) of N = 2, P = 1)."""
    rr = RuleRates(lambda i, t: np.zeros(2), 2, (0,), lambda tx, masks: np.zeros((1, 2)))
    with pytest.raises(ValueError, match=r"^batch: one rate row per key expected, got 1 for 4 keys$"):
        rr.many(np.asarray([[0], [1]]))
