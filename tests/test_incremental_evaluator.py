"""Large scenarios (issue 12, class 10): the incremental candidate evaluator of Greedy / HEFT decides exactly
as the plain one, the timeline's pause / resume is exact, progress is logged, and the size limit holds."""

from __future__ import annotations

import io
import logging
import time

import numpy as np
import pytest
from conftest import load_script
from hypothesis import given, settings
from hypothesis import strategies as st

from dualgraph import generate_scenario
from dualgraph.baselines import make_method, show_progress
from dualgraph.baselines.base import Progress, _Partial, make_partial
from dualgraph.baselines.rules import DecisionRule
from dualgraph.physics.allocation import allocate
from dualgraph.physics.allocation.incremental import TransmitterRates
from dualgraph.physics.decision import Decision, mean_split_decision, pending_loads
from dualgraph.physics.timeline import Timeline

# SHA-256 of the decisions of `scripts/bench_scale.py fingerprint --count 50`, computed with the plain
# evaluator before the incremental one existed: the incremental one must reproduce it bit for bit.
FINGERPRINT_BEFORE = "48ef6ee0938e7633663f35971eebabfecbf3d9378befd65a9b2be7ca6c785bff"
METHODS = [
    ("greedy", {}),
    ("heft", {}),
    ("heft_all", {}),
    ("greedy", {"rates": "estimate"}),
    ("heft", {"rates": "estimate"}),
]


def _bench_module():
    return load_script("bench_scale")


def _episode(method, sc):
    """Decisions at t = 0 and at every reconfiguration epoch (the env's decision process)."""
    tl, out = Timeline(sc), []
    while True:
        dec = method.decide(sc, None if not out else tl)
        out.append(dec)
        pend = set(tl.unstarted)
        assign = tuple(a if m in pend else tl.assign[m] for m, a in enumerate(dec.assign))
        tl.apply(
            dec.assign,
            dec.split,
            allocate(sc, pending_loads(Decision(assign, dec.topology, dec.split), pend)).rates,
        )
        if tl.run(stop_at_epoch=True):
            return out


@pytest.mark.parametrize(("name", "kwargs"), METHODS, ids=[f"{n}{k or ''}" for n, k in METHODS])
@settings(max_examples=12, deadline=None)
@given(
    n=st.sampled_from([2, 3, 5, 8]),
    m=st.integers(1, 12),
    c=st.sampled_from([0.05, 0.35, 0.65, 0.95]),
    seed=st.integers(0, 10_000),
)
def test_incremental_evaluator_decides_as_the_reference(name, kwargs, n, m, c, seed):
    sc = generate_scenario(np.random.default_rng(seed), n, m, c)
    fast = make_method(name, evaluator="incremental", **kwargs)
    ref = _episode(make_method(name, evaluator="reference", **kwargs), sc)
    assert _episode(fast, sc) == ref
    assert _episode(make_method(name, **kwargs), sc) == ref  # the default: the batch evaluator


@pytest.mark.parametrize("name", ["greedy", "heft"])
def test_incremental_evaluator_with_many_links(name):
    """N = 30: more than 96 directed links, so the rates come from TransmitterRates (numpy path)."""
    sc = generate_scenario(np.random.default_rng(5), 30, 10, 0.4)
    topo, _ = DecisionRule().table(sc)
    part = make_partial("incremental", sc, None, topo, "allocate", "kkt")
    assert isinstance(part, _Partial) and isinstance(part.kkt, TransmitterRates)
    assert part.kkt.path == "arrays"
    ref = make_method(name, evaluator="reference").decide(sc)
    assert make_method(name, evaluator="incremental").decide(sc) == ref
    assert make_method(name).decide(sc) == ref


def test_kkt_rates_reproduce_allocate():
    sc = generate_scenario(np.random.default_rng(2), 30, 15, 0.5)
    topo, rows = DecisionRule().table(sc)
    fast = TransmitterRates(sc, topo)
    rng = np.random.default_rng(0)
    for _ in range(5):
        assign = rng.integers(0, sc.n_uavs, sc.n_tasks).tolist()
        split = [rows[m][i] for m, i in enumerate(assign)]
        active = sorted(rng.choice(sc.n_tasks, size=8, replace=False).tolist())
        dec = Decision(tuple(assign), topo, tuple(split))
        assert fast.rates(dec, active) == allocate(sc, pending_loads(dec, active)).rates


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 10_000), m=st.integers(2, 14), cut=st.floats(0.0, 1.0))
def test_timeline_pause_and_resume_is_exact(seed, m, cut):
    sc = generate_scenario(np.random.default_rng(seed), 4, m, 0.4)
    dec = mean_split_decision(sc, np.random.default_rng(seed).integers(0, 4, m))
    rates = allocate(sc, dec).rates
    whole = Timeline(sc)
    whole.apply(dec.assign, dec.split, rates)
    whole.run()
    paused = Timeline(sc)
    paused.apply(dec.assign, dec.split, rates)
    t = cut * whole.outcome().makespan
    paused.run(before=t)  # True only when no event at or after t is left
    assert all(s is None or s < t for s in paused.start)  # nothing at or after t was processed
    assert all(b.arrival < t for blocks in paused.blocks for b in blocks)
    fork = paused.fork()
    target = int(np.argmax(whole.finish))
    fork.run(until_finished=target)
    assert fork.finish[target] == whole.finish[target]
    fork.run()
    paused.run()
    assert paused.outcome() == whole.outcome() == fork.outcome()


def test_include_undoes_exclude():
    sc = generate_scenario(np.random.default_rng(3), 3, 8, 0.5)
    dec = mean_split_decision(sc, [0, 1, 2, 0, 1, 2, 0, 1])
    rates = allocate(sc, dec).rates
    whole = Timeline(sc)
    whole.apply(dec.assign, dec.split, rates)
    whole.run()
    tl = Timeline(sc)
    tl.apply(dec.assign, dec.split, rates)
    tl.exclude({7})
    tl.run(before=whole.start[7])
    tl.include({7})
    tl.run()
    assert tl.outcome() == whole.outcome()


def test_progress_is_logged_for_long_decisions(caplog):
    sc = generate_scenario(np.random.default_rng(0), 4, 6, 0.5)
    method = make_method("greedy")
    with caplog.at_level(logging.INFO, logger="dualgraph.baselines"):
        method.decide(sc)  # quick: silent
        assert not caplog.records
        p = Progress("greedy", 6, after=0.0, every=0.0)
        p.step(3)
    assert caplog.records[-1].getMessage().startswith("greedy: 3 of 6 tasks placed (")


def test_show_progress_prints_on_a_stream():
    buf = io.StringIO()
    handler = show_progress(buf)
    try:
        Progress("heft", 100, after=0.0, every=0.0).step(40)
    finally:
        logging.getLogger("dualgraph.baselines").removeHandler(handler)
        logging.getLogger("dualgraph.baselines").setLevel(logging.NOTSET)
    assert buf.getvalue().startswith("heft: 40 of 100 tasks placed (")


def test_evaluator_name_is_checked():
    with pytest.raises(ValueError, match="evaluator: must be one of"):
        make_method("greedy", evaluator="fast").decide(generate_scenario(np.random.default_rng(0), 2, 2, 0.5))


@pytest.mark.slow
def test_fingerprint_matches_the_plain_evaluator():
    """50 scenarios (N in 3, 5, 7, 10; M in 1..20), t = 0 and every epoch, six methods: bit-identical."""
    assert _bench_module().fingerprint(50)["all"] == FINGERPRINT_BEFORE


@pytest.mark.slow
@pytest.mark.parametrize("name", ["greedy", "heft"])
def test_fifty_by_hundred_decides_in_seconds(name):
    """The issue's target is <= 5 s per decision at N = 50, M = 100 on an idle core (README, benchmarks);
    this bound is 4x that, so that a loaded machine does not fail it (the plain evaluator took 18-49 s)."""
    sc = generate_scenario(np.random.default_rng(0), 50, 100, 0.5)
    t0 = time.perf_counter()
    make_method(name).decide(sc)
    assert time.perf_counter() - t0 < 20.0
