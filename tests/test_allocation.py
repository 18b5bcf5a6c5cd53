"""Tests of the communication resource allocation (dualgraph.physics.allocation,
docs/design.md#allocation)."""

from __future__ import annotations

import dataclasses
import json
import subprocess
import sys
from pathlib import Path

import cvxpy as cp
import numpy as np
import pytest
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from dualgraph.physics import allocation as al
from dualgraph.physics.allocation import allocate, allocate_arrays, link_loads
from dualgraph.physics.allocation import arrays as ala
from dualgraph.physics.allocation import cvx as alc
from dualgraph.physics.allocation import kkt as alk
from dualgraph.physics.channel import pmin_derivative
from dualgraph.physics.decision import Decision, mean_split_decision
from dualgraph.physics.generator import generate_scenario
from dualgraph.physics.scenario import UAV, Link, Params, Scenario, Task

CASES = json.loads((Path(__file__).parent / "data" / "allocation_cases.json").read_text())["cases"]
SLOW_OK = settings(max_examples=12, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _case(k: int) -> tuple[Scenario, Decision, dict]:
    c = CASES[k]
    sc = Scenario.from_dict(c["scenario"])
    return sc, Decision.from_dict(c["decision"], sc), c["expected"]


def _instance(seed: int, n_uavs: int, n_tasks: int, keep: float) -> tuple[Scenario, Decision]:
    """A generator scenario with a random subset of the candidate links retained and the mean split."""
    rng = np.random.default_rng(seed)
    sc = generate_scenario(rng, n_uavs, n_tasks, float(rng.uniform(0, 1)))
    pairs = tuple(p for p in sc.candidate_pairs if rng.random() < keep)
    return sc, mean_split_decision(sc, rng.integers(0, n_uavs, n_tasks), pairs)


def _with_p_max(sc: Scenario, p_max: float) -> Scenario:
    return dataclasses.replace(sc, uavs=tuple(dataclasses.replace(u, p_max=p_max) for u in sc.uavs))


def _check_budgets_and_rates(sc: Scenario, a: al.Allocation) -> None:
    """Budgets hold (+1e-9), everything finite, rates >= R_min (-1e-9) for feasible transmitters."""
    for i in a.min_power:
        b = sum(v for (t, _), v in a.bandwidth.items() if t == i)
        p = sum(v for (t, _), v in a.power.items() if t == i)
        assert b <= sc.uavs[i].b_max + 1e-9
        assert p <= sc.uavs[i].p_max + 1e-9
        if a.feasible_by_uav[i]:
            assert all(r >= sc.params.R_min - 1e-9 for (t, _), r in a.rates.items() if t == i)
        else:
            assert p == pytest.approx(sc.uavs[i].p_max, rel=1e-12)
    for d in (a.rates, a.bandwidth, a.power):
        assert all(np.isfinite(v) and v >= 0 for v in d.values())
    assert all(np.isfinite(v) and v > 0 for v in a.min_power.values())
    assert set(a.rates) == set(a.bandwidth) == set(a.power) and set(a.feasible_by_uav) == set(a.min_power)
    assert a.feasible == all(a.feasible_by_uav.values())


# ---------------------------------------------------------------------------------------------- golden
@pytest.mark.parametrize("k", range(len(CASES)))
def test_golden_kkt(k):
    sc, dec, exp = _case(k)
    a = allocate(sc, dec)
    assert a.method == "kkt" and a.iterations == 0
    assert {str(i): v for i, v in a.feasible_by_uav.items()} == exp["feasible"]
    assert {str(i): v for i, v in a.min_power.items()} == pytest.approx(exp["min_power"], rel=1e-6)
    assert a.rates_list() == [
        {"i": r["i"], "j": r["j"], "rate": pytest.approx(r["rate"], rel=1e-6)} for r in exp["rates"]
    ]
    _check_budgets_and_rates(sc, a)


@pytest.mark.parametrize("k", range(len(CASES)))
def test_golden_exact_and_sca(k):
    sc, dec, exp = _case(k)
    ex = allocate(sc, dec, "exact")
    assert ex.method == "exact"
    assert {str(i): v for i, v in ex.min_power.items()} == pytest.approx(exp["min_power"], rel=1e-6)
    # the optimum is flat in b, so the solver's b (and the data-link rates) are less precise than its power
    assert [r["rate"] for r in ex.rates_list()] == pytest.approx([r["rate"] for r in exp["rates"]], rel=1e-4)
    sca = allocate(sc, dec, "sca")
    assert sca.method == "sca" and 1 <= sca.iterations <= 50
    for i, v in exp["min_power"].items():
        assert v * (1 - 1e-9) <= sca.min_power[int(i)] <= v * 1.01
    for a in (ex, sca):
        _check_budgets_and_rates(sc, a)


# ---------------------------------------------------------------------------------------------- hand-worked
def _two_uavs() -> tuple[Scenario, Decision]:
    uavs = (UAV(pos=(0.0, 0.0), p_max=1.0, b_max=20.0), UAV(pos=(20.0, 0.0), p_max=0.8, b_max=15.0))
    sc = Scenario(
        uavs=uavs,
        tasks=(Task(center=(5.0, 5.0), data=10.0),),
        deps=(),
        links=(Link(0, 1, gain=25.0, los=0.875),),
        params=Params(N0=0.018, R_min=0.1),
    )
    return sc, Decision(assign=(0,), topology=((0, 1),), split=(((0, 0.5), (1, 0.5)),))


@pytest.mark.parametrize("method", ["kkt", "exact", "sca"])
def test_hand_worked_one_link_each_way(method):
    """Two UAVs, one retained link (both directions), g_bar = 25 * 0.875 = 21.875, N0 = 0.018, R_min = 0.1.

    Task 0 (L = 10 Mbit) is sensed by UAV 0 and split 0.5 / 0.5, so D_01 = 5 Mbit and D_10 = 0.
    - UAV 0 (B = 20 MHz, P = 1 W), one out-link: b = B = 20,
      pmin = (2^(0.1/20) - 1) * 0.018 * 20 / 21.875 = 0.00347174851 * 0.0164571429 = 5.71350612e-5 W.
      The link carries data, so the residual P - pmin goes to it (share w / (w + 1e-12), w = 5 * 21.875):
      p = 1 W, R = 20 log2(1 + 1 * 21.875 / (0.018 * 20)) = 20 log2(61.7638889) = 118.973834 Mbit/s.
    - UAV 1 (B = 15 MHz, P = 0.8 W), no data: b = 15, p = pmin(15) = (2^(0.1/15) - 1) * 0.018 * 15 / 21.875
      = 5.71680955e-5 W and R = R_min = 0.1 Mbit/s exactly; its residual power stays unused.
    """
    sc, dec = _two_uavs()
    a = allocate(sc, dec, method)
    assert a.min_power == pytest.approx({0: 5.71350612e-5, 1: 5.71680955e-5}, rel=1e-8)
    assert a.bandwidth == pytest.approx({(0, 1): 20.0, (1, 0): 15.0}, rel=1e-12)
    assert a.power == pytest.approx({(0, 1): 1.0, (1, 0): 5.71680955e-5}, rel=1e-8)
    assert a.rates == pytest.approx({(0, 1): 118.973834, (1, 0): 0.1}, rel=1e-8)
    assert a.feasible and a.feasible_by_uav == {0: True, 1: True}


def test_link_loads_by_hand():
    """Task 0 (10 Mbit) sensed by 0, split 0.2/0.3/0.5 over 0/1/2; task 1 (4 Mbit) sensed by 1, split 0.5/0.5
    over 1/0: D[0,1] = 3, D[0,2] = 5, D[1,0] = 2, all else 0 (local parts are not sent)."""
    uavs = tuple(UAV(pos=(10.0 * k, 0.0)) for k in range(3))
    sc = Scenario(uavs=uavs, tasks=(Task((0, 0), data=10.0), Task((1, 1), data=4.0)), deps=(), links=())
    dec = Decision(assign=(0, 1), topology=(), split=(((0, 0.2), (1, 0.3), (2, 0.5)), ((0, 0.5), (1, 0.5))))
    np.testing.assert_allclose(link_loads(sc, dec), [[0, 3, 5], [2, 0, 0], [0, 0, 0]], atol=1e-12)


def test_only_transmitters_with_links_have_entries_and_no_links_is_feasible():
    sc, dec = _instance(3, 5, 4, 1.0)
    pair = sc.candidate_pairs[0]
    a = allocate(
        sc, Decision(assign=dec.assign, topology=(pair,), split=tuple(((i, 1.0),) for i in dec.assign))
    )
    assert set(a.rates) == {pair, pair[::-1]} and set(a.min_power) == set(a.feasible_by_uav) == set(pair)
    empty = allocate(
        sc, Decision(assign=dec.assign, topology=(), split=tuple(((i, 1.0),) for i in dec.assign))
    )
    assert empty.rates == {} and empty.min_power == {} and empty.feasible
    assert json.loads(json.dumps(empty.to_dict()))["feasible"] is True


def test_to_dict_is_json_and_sorted():
    sc, dec, _ = _case(0)
    d = json.loads(json.dumps(allocate(sc, dec).to_dict()))
    assert set(d) == {"rates", "min_power", "feasible", "feasible_by_uav", "method", "messages", "iterations"}
    assert [(r["i"], r["j"]) for r in d["rates"]] == sorted((r["i"], r["j"]) for r in d["rates"])
    assert d["method"] == "kkt" and d["feasible"] is True and all(isinstance(k, str) for k in d["min_power"])


# ---------------------------------------------------------------------------------------------- random
@SLOW_OK
@given(
    seed=st.integers(0, 2**31 - 1),
    n_uavs=st.integers(1, 6),
    n_tasks=st.integers(1, 6),
    keep=st.floats(0.3, 1.0),
)
@example(seed=284047, n_uavs=6, n_tasks=3, keep=0.3125)  # Clarabel: inaccurate at every tolerance
def test_random_methods_agree_and_respect_budgets(seed, n_uavs, n_tasks, keep):
    """kkt, exact and sca agree and respect the budgets. exact either solves, or (rarely: the example above,
    none in 300 random draws) reports the solver's failure and falls back to kkt, as documented."""
    sc, dec = _instance(seed, n_uavs, n_tasks, keep)
    kkt, ex, sca = (allocate(sc, dec, m) for m in ("kkt", "exact", "sca"))
    assert kkt.method == "kkt" and sca.method in ("sca", "kkt")
    if ex.method != "exact":
        assert ex.method == "kkt" and any(m.startswith("exact: solver failed") for m in ex.messages)
    for i, v in kkt.min_power.items():
        assert ex.min_power[i] == pytest.approx(v, rel=1e-6)
        if sca.method == "sca":
            assert v * (1 - 1e-9) <= sca.min_power[i] <= v * 1.01
    for a in (kkt, ex, sca):
        _check_budgets_and_rates(sc, a)
        assert set(a.rates) == set(kkt.rates)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n_links=st.integers(1, 20), n_uavs=st.integers(1, 6))
def test_random_arrays_kkt_vs_exact_stressed(seed, n_links, n_uavs):
    """Arbitrary gains and budgets down to 0.05 MHz (``ln2 R_min / b`` up to ~30): kkt == exact to 1e-6."""
    rng = np.random.default_rng(seed)
    tx = rng.integers(0, n_uavs, n_links)
    g = np.exp(rng.uniform(np.log(0.05), np.log(1e3), n_links))
    b_max = np.exp(rng.uniform(np.log(0.05), np.log(40.0), n_uavs))
    loads = np.where(rng.random(n_links) < 0.5, rng.uniform(0, 10, n_links), 0.0)
    args = (g, tx, b_max, np.full(n_uavs, 1e6), 0.018, 0.1, loads)
    kkt, ex = allocate_arrays(*args), allocate_arrays(*args, method="exact")
    assert ex.method == "exact"
    h = kkt.has_links
    np.testing.assert_allclose(ex.min_power[h], kkt.min_power[h], rtol=1e-6)
    for a in (kkt, ex):
        assert np.all(np.bincount(tx, a.bandwidth, n_uavs) <= b_max + 1e-9)
        assert np.all(np.isfinite(a.rates)) and np.all(a.rates[a.feasible[tx]] >= 0.1 - 1e-9)
    # the kkt optimum: equal marginal power -pmin'(b) on the links of each transmitter
    slope = -pmin_derivative(kkt.base_bandwidth, g, 0.018, 0.1)
    for i in np.flatnonzero(h):
        np.testing.assert_allclose(slope[tx == i], slope[tx == i][0], rtol=1e-9)


def test_allocate_arrays_is_order_invariant():
    sc, dec, _ = _case(1)
    links = al.directed_links(dec)
    i, j = links.T
    args = (
        sc.eq_gain_matrix[i, j],
        i,
        sc.uav_array[:, 6],
        sc.uav_array[:, 5],
        0.018,
        0.1,
        link_loads(sc, dec)[i, j],
    )
    base = allocate_arrays(*args)
    perm = np.random.default_rng(0).permutation(len(i))
    shuf = allocate_arrays(*(a[perm] if k in (0, 1, 6) else a for k, a in enumerate(args)))
    np.testing.assert_allclose(shuf.rates, base.rates[perm], rtol=1e-12)
    np.testing.assert_allclose(shuf.min_power, base.min_power, rtol=1e-12)


# ---------------------------------------------------------------------------------------------- failures
@pytest.mark.parametrize("method", ["kkt", "exact", "sca"])
def test_infeasible_never_raises_and_respects_budgets(method):
    sc, dec, _ = _case(0)
    tiny = _with_p_max(sc, 1e-5)  # below every transmitter's minimum power
    a = allocate(tiny, dec, method)
    assert not a.feasible and not any(a.feasible_by_uav.values())
    assert sum(m.startswith("UAV ") and "infeasible" in m for m in a.messages) == len(a.min_power)
    assert all(v > 1e-5 for v in a.min_power.values())  # the optimal sum pmin, above the budget
    _check_budgets_and_rates(tiny, a)
    assert min(a.rates.values()) < sc.params.R_min
    if method == "sca":  # the LP with the power budget is infeasible: reported, solved by kkt
        assert a.method == "kkt" and any("fell back to kkt" in m for m in a.messages)
    zero = allocate_arrays([2.0, 3.0], [0, 0], [10.0], [0.0], 0.018, 0.1, [1.0, 0.0], method)
    assert not zero.feasible[0] and np.all(zero.power == 0) and np.all(zero.rates == 0)


@pytest.mark.parametrize("method", ["exact", "sca"])
def test_solver_error_falls_back_to_kkt(monkeypatch, method):
    sc, dec, _ = _case(2)
    want = allocate(sc, dec)

    def boom(self, *args, **kwargs):
        raise cp.SolverError("forced failure")

    monkeypatch.setattr(cp.Problem, "solve", boom)
    a = allocate(sc, dec, method)
    assert a.method == "kkt" and a.iterations == 0
    assert any(m.startswith(f"{method}: solver failed") and "fell back to kkt" in m for m in a.messages)
    assert a.rates == want.rates and a.min_power == want.min_power


def test_inaccurate_status_falls_back_to_kkt(monkeypatch):
    sc, dec, _ = _case(2)
    solve = cp.Problem.solve

    def inaccurate(self, *args, **kwargs):
        solve(self, *args, **kwargs)
        self._status = cp.OPTIMAL_INACCURATE

    monkeypatch.setattr(cp.Problem, "solve", inaccurate)
    for method in ("exact", "sca"):
        a = allocate(sc, dec, method)
        assert a.method == "kkt" and any("optimal_inaccurate" in m for m in a.messages)
        assert all(np.isfinite(v) for v in a.rates.values())


def test_unknown_method_and_option_raise():
    sc, dec, _ = _case(0)
    with pytest.raises(ValueError, match="method"):
        allocate(sc, dec, "newton")
    with pytest.raises(ValueError, match="method"):
        allocate_arrays([1.0], [0], [1.0], [1.0], 0.018, 0.1, [0.0], method="lp")
    with pytest.raises(ValueError, match="rho"):
        allocate(sc, dec, "kkt", rho=0.5)
    two, _ = _two_uavs()
    three = dataclasses.replace(two, uavs=(*two.uavs, UAV(pos=(90.0, 0.0))))
    with pytest.raises(ValueError, match="not a candidate link"):
        allocate(three, Decision(assign=(0,), topology=((0, 2),), split=(((0, 1.0),),)))


# ---------------------------------------------------------------------------------------------- sca / cvxpy
def test_sca_problem_is_dpp_and_cached():
    sc, dec, _ = _case(3)
    a = allocate(sc, dec, "sca")
    n_tx, n_links = len(a.min_power), len(a.rates)
    problem = alc.PROBLEMS[("sca", n_tx, n_links)][0]
    assert problem.is_dpp()
    allocate(sc, dec, "sca", max_iter=3)
    assert alc.PROBLEMS[("sca", n_tx, n_links)][0] is problem


def test_sca_options():
    sc, dec, exp = _case(4)
    few = allocate(sc, dec, "sca", max_iter=2)
    assert few.iterations == 2 and any("not converged" in m for m in few.messages)
    assert any("p <- max(p, pmin(b))" in m for m in few.messages)
    decayed = allocate(sc, dec, "sca", decay=1.0, max_iter=100)  # diminishing steps: converges (slowly)
    for i, v in exp["min_power"].items():
        assert decayed.min_power[int(i)] == pytest.approx(v, rel=1e-4)
    with pytest.raises(ValueError, match="rho"):
        allocate(sc, dec, "sca", rho=0.0)


def test_kkt_imports_neither_cvxpy_nor_torch_nor_gymnasium():
    path = str(Path(__file__).parent / "data" / "allocation_cases.json")
    code = (
        "import sys, json\n"
        "from dualgraph.physics.scenario import Scenario\n"
        "from dualgraph.physics.decision import Decision\n"
        "from dualgraph.physics.allocation import allocate\n"
        f"c = json.load(open({path!r}))['cases'][0]\n"
        "sc = Scenario.from_dict(c['scenario'])\n"
        "allocate(sc, Decision.from_dict(c['decision'], sc))\n"
        "print(sorted(m for m in ('cvxpy', 'torch', 'gymnasium') if m in sys.modules))\n"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]"


# ---------------------------------------------------------------------------------------------- fast paths
def _paths(monkeypatch, fn):
    """``fn()`` on the plain-float path (any size) and on the numpy vectorised path."""
    monkeypatch.setattr(ala, "_SMALL_LINKS", 10**6)
    scalar = fn()
    monkeypatch.setattr(ala, "_SMALL_LINKS", 0)
    vector = fn()
    monkeypatch.undo()
    return scalar, vector


def _assert_same_arrays(x: al.AllocationArrays, y: al.AllocationArrays, rtol: float = 1e-12) -> None:
    """Equal to ``rtol``; rates up to one rounding of ``1 + SNR`` (~2e-16 b; ill-conditioned if SNR << 1)."""
    assert x.method == y.method and x.messages == y.messages and x.iterations == y.iterations
    np.testing.assert_array_equal(x.feasible, y.feasible)
    np.testing.assert_array_equal(x.has_links, y.has_links)
    for f in ("bandwidth", "power", "base_bandwidth", "base_power", "min_power"):
        np.testing.assert_allclose(getattr(x, f), getattr(y, f), rtol=rtol, atol=0, err_msg=f)
    np.testing.assert_allclose(x.rates, y.rates, rtol=rtol, atol=1e-15 * np.max(x.bandwidth, initial=0.0))


def _assert_same(x: al.Allocation, y: al.Allocation, rtol: float = 1e-12) -> None:
    assert list(x.rates) == list(y.rates) and list(x.min_power) == list(y.min_power)
    assert x.feasible_by_uav == y.feasible_by_uav and x.messages == y.messages and x.method == y.method
    for f in ("bandwidth", "power", "min_power"):
        np.testing.assert_allclose(list(getattr(x, f).values()), list(getattr(y, f).values()), rtol=rtol)
    b_max = max(x.bandwidth.values(), default=0.0)
    np.testing.assert_allclose(list(x.rates.values()), list(y.rates.values()), rtol=rtol, atol=1e-15 * b_max)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n_uavs=st.integers(1, 10),
    n_tasks=st.integers(1, 6),
    keep=st.floats(0.3, 1.0),
    p_max=st.sampled_from([None, 1e-4, 1e-3]),
)
def test_random_scalar_and_vectorised_paths_agree(seed, n_uavs, n_tasks, keep, p_max):
    """The plain-float path of ``allocate`` (links, loads, solve; no numpy) == the numpy path, to 1e-12."""
    sc, dec = _instance(seed, n_uavs, n_tasks, keep)
    if p_max is not None:  # some or all transmitters infeasible
        sc = _with_p_max(sc, p_max)
    with pytest.MonkeyPatch.context() as mp:
        fast, vec = _paths(mp, lambda: allocate(sc, dec))
    _assert_same(fast, vec)
    assert fast.method == "kkt" and fast.iterations == 0
    _check_budgets_and_rates(sc, fast)


@settings(max_examples=60, deadline=None)
@given(
    seed=st.integers(0, 2**31 - 1),
    n_links=st.integers(1, 60),
    n_uavs=st.integers(1, 6),
    nested=st.booleans(),
)
def test_random_arrays_scalar_and_vectorised_paths_agree_stressed(seed, n_links, n_uavs, nested):
    """Gains 1e-3..1e4, budgets 0.01..40 MHz (``u`` up to ~100), power budgets that make some transmitters
    infeasible: plain floats == joint Newton in numpy == the safeguarded nested search (``nested``), 1e-12,
    and the optimum has equal marginal power on each transmitter's links."""
    rng = np.random.default_rng(seed)
    tx = rng.integers(0, n_uavs, n_links)
    g = np.exp(rng.uniform(np.log(1e-3), np.log(1e4), n_links))
    b_max = np.exp(rng.uniform(np.log(0.01), np.log(40.0), n_uavs))
    p_max = np.exp(rng.uniform(np.log(1e-4), np.log(1e3), n_uavs))
    loads = np.where(rng.random(n_links) < 0.5, rng.uniform(0, 10, n_links), 0.0)
    args = (g, tx, b_max, p_max, 0.018, 0.1, loads)
    with pytest.MonkeyPatch.context() as mp:
        if nested:
            mp.setattr(alk, "kkt_joint", lambda *a: None)
        fast, vec = _paths(mp, lambda: allocate_arrays(*args))
    _assert_same_arrays(fast, vec)
    slope = -pmin_derivative(fast.base_bandwidth, g, 0.018, 0.1)
    for i in np.flatnonzero(fast.has_links):
        np.testing.assert_allclose(slope[tx == i], slope[tx == i][0], rtol=1e-9)
        assert np.sum(fast.base_bandwidth[tx == i]) == pytest.approx(b_max[i], rel=1e-13)


@pytest.mark.parametrize("k", range(len(CASES)))
def test_golden_on_the_vectorised_path(monkeypatch, k):
    sc, dec, exp = _case(k)
    monkeypatch.setattr(ala, "_SMALL_LINKS", 0)
    a = allocate(sc, dec)
    assert {str(i): v for i, v in a.min_power.items()} == pytest.approx(exp["min_power"], rel=1e-6)
    assert [r["rate"] for r in a.rates_list()] == pytest.approx([r["rate"] for r in exp["rates"]], rel=1e-6)


def test_scalar_path_gives_up_to_the_vectorised_path(monkeypatch):
    """A transmitter whose plain-float Newton does not converge sends the instance to numpy (same result)."""
    sc, dec, _ = _case(1)
    want = allocate(sc, dec)
    monkeypatch.setattr(alk, "kkt_scalar", lambda *a: None)
    _assert_same(allocate(sc, dec), want)
    i, j = al.directed_links(dec).T
    args = (sc.eq_gain_matrix[i, j], i, sc.uav_array[:, 6], sc.uav_array[:, 5], 0.018, 0.1, np.ones(len(i)))
    gave_up = allocate_arrays(*args)
    monkeypatch.undo()
    _assert_same_arrays(gave_up, allocate_arrays(*args))


def test_plain_python_glue_matches_numpy_glue_on_odd_decisions(monkeypatch):
    """Reversed, duplicate and self pairs, numpy integers and data split over a non-retained pair: the
    plain-Python path allocates as the numpy path does, with plain-int link keys, and every retained link that
    carries data gets a rate."""
    sc, dec = _instance(7, 5, 4, 1.0)
    (a, b), (c, d) = sc.candidate_pairs[:2]
    odd = Decision(
        assign=tuple(np.int64(i) for i in dec.assign),
        topology=((b, a), (a, b), (c, c), (np.int64(c), np.int64(d))),
        split=dec.split,
    )
    scalar, vector = _paths(monkeypatch, lambda: allocate(sc, odd))
    _assert_same(scalar, vector)
    assert all(type(i) is int and type(j) is int for i, j in scalar.rates)
    links = {tuple(r) for r in al.directed_links(odd).tolist()}
    assert set(scalar.rates) <= links
    lm = link_loads(sc, odd)
    assert all(lm[k] == 0.0 or k in scalar.rates for k in zip(*np.nonzero(lm), strict=True) if k in links)


def test_scenario_arrays_are_cached_once():
    sc, dec, _ = _case(0)
    allocate(sc, dec)
    st = sc.__dict__["_memo"]["allocation"]
    allocate(sc, dec, "kkt", eps=0.0)
    assert sc.__dict__["_memo"]["allocation"] is st and st.n == sc.n_uavs


def test_exact_retries_without_equilibration():
    """Clarabel's equilibration stalls short of the optimum here ("optimal_inaccurate" at every tolerance);
    without it the solve is optimal and agrees with kkt (regression: this fell back to kkt)."""
    sc, dec = _instance(1, 3, 1, 0.75)
    ex, kkt = allocate(sc, dec, "exact"), allocate(sc, dec)
    assert ex.method == "exact"
    assert ex.min_power == pytest.approx(kkt.min_power, rel=1e-6)
    _check_budgets_and_rates(sc, ex)


def test_stray_data_message_threshold():
    """Data split over pairs that are not retained links is reported when it exceeds 1e-9 Mbit, relative to
    the total above 1 Mbit: ``stray > 1e-9 max(1, total)``. Worked: 1e-9 of 1e-9 Mbit (threshold 1e-9 x 1)
    is not reported (not strictly above); 5 of 10 Mbit is, with its amount; about 1e-9 of 1000 Mbit is under
    that total's threshold 1e-6."""
    assert al._stray(1e-9, 0.0) == ()
    assert al._stray(10.0, 5.0) == ("decision: 5 Mbit split over links that are not retained (ignored)",)
    assert al._stray(1000.0, 1000.0 - 1e-9) == ()
    assert al._stray(1000.0, 1000.0 - 1e-5) != ()
