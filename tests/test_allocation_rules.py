"""Pinned rules of the ``kkt`` allocator (docs/design.md#allocation): its fast paths converge, and the budget
binds.

Each test states one rule with numbers and fails if that rule is changed in
``dualgraph.physics.allocation`` (the mutants of the mutation run, ``make mutation``).
"""

from __future__ import annotations

import dataclasses
import json
import math
import warnings
from collections import OrderedDict
from fractions import Fraction
from pathlib import Path

import numpy as np
import pytest

from dualgraph.physics import allocation as al
from dualgraph.physics.allocation import allocate, allocate_arrays
from dualgraph.physics.allocation import arrays as ala
from dualgraph.physics.allocation import cvx as alc
from dualgraph.physics.allocation import kkt as alk
from dualgraph.physics.channel import LN2, pmin, pmin_derivative
from dualgraph.physics.decision import Decision, mean_split_decision
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.generator import generate_scenario
from dualgraph.physics.scenario import UAV, Link, Params, Scenario, Task, TaskCol

EPS = np.finfo(float).eps
N0, R_MIN = 0.018, 0.1


def _links(seed: int) -> tuple[np.ndarray, float]:
    """2-6 out-links of one transmitter: gains 1e-3..1e4, a budget 0.01..40 MHz (``u`` up to ~100)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    g = np.exp(rng.uniform(np.log(1e-3), np.log(1e4), n))
    return g, float(np.exp(rng.uniform(np.log(0.01), np.log(40.0))))


def _scalar(g: np.ndarray, budget: float, r_min: float = R_MIN) -> list[float] | None:
    c = N0 / g
    return alk.kkt_scalar(np.log(c).tolist(), np.sqrt(c).tolist(), budget, LN2 * r_min)


def _joint(g: np.ndarray, budget: float) -> np.ndarray | None:
    sg = alk.Segments(np.zeros(len(g), dtype=int), np.array([budget]), np.array([1.0]))
    return alk.kkt_joint(g, sg, N0, R_MIN)


def _nested(g: np.ndarray, budget: float, monkeypatch) -> np.ndarray:
    monkeypatch.setattr(alk, "kkt_joint", lambda *a: None)  # the safeguarded nested search
    sg = alk.Segments(np.zeros(len(g), dtype=int), np.array([budget]), np.array([1.0]))
    b, messages = alk.kkt_bandwidth(g, sg, N0, R_MIN)
    assert messages == []
    return b


# ---------------------------------------------------------------- the fast paths converge


def test_kkt_scalar_hand_worked_closed_form():
    """For ``R_min << b`` the optimum is ``b_j = B sqrt(c_j) / sum_k sqrt(c_k)`` (``c = N0 / g_bar``).
    c = (1, 4), B = 30 MHz: roots (1, 2) -> b = (10, 20) MHz (R_min = 1e-6 Mbit/s: to ~1e-7 relative).
    Two equal links split any budget in half: B = 7 -> (3.5, 3.5)."""
    b = alk.kkt_scalar([0.0, math.log(4.0)], [1.0, 2.0], 30.0, LN2 * 1e-6)
    assert b is not None and b == pytest.approx([10.0, 20.0], rel=1e-6)
    b = alk.kkt_scalar([math.log(0.5)] * 2, [math.sqrt(0.5)] * 2, 7.0, LN2 * R_MIN)
    assert b == pytest.approx([3.5, 3.5], rel=1e-15)


@pytest.mark.parametrize("seed", range(40))
def test_kkt_scalar_converges_to_the_stationary_point(seed):
    """The plain-float Newton iteration (eq. eqPowerLowerBound under the budget) converges on every
    transmitter of this range (it returns ``None`` only when 40 steps do not get there) to the point of equal
    marginal power ``pmin'(b_j) = -mu`` on all links, with ``sum_j b_j = B``."""
    g, budget = _links(seed)
    b = _scalar(g, budget)
    assert b is not None
    slope = pmin_derivative(np.asarray(b), g, N0, R_MIN)
    np.testing.assert_allclose(slope, slope[0], rtol=1e-9)
    assert sum(b) == pytest.approx(budget, rel=1e-14)


def test_allocate_stays_on_the_plain_float_path_for_ordinary_instances(monkeypatch):
    """Up to ``_SMALL_LINKS`` directed links ``allocate(method="kkt")`` is solved in plain floats; the numpy
    path is only a fallback for non-convergence or unusual input. On 30 generator scenarios (N = 3..8 UAVs,
    every candidate link retained, the mean split) it must never be taken: a silent fallback gives the same
    rates, only slower, so only this test sees it."""

    def no_fallback(*args, **kwargs):
        raise AssertionError("allocate fell back to the numpy path")

    monkeypatch.setattr(al, "allocate_arrays", no_fallback)
    for seed in range(30):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(3, 9))
        sc = generate_scenario(rng, n, 6, 0.5)
        dec = mean_split_decision(sc, rng.integers(0, n, 6), sc.candidate_pairs)
        assert 2 * len(dec.topology) <= ala._SMALL_LINKS
        a = allocate(sc, dec)
        assert a.method == "kkt" and a.feasible_by_uav and all(r > 0 for r in a.rates.values())


# ---------------------------------------------------------------- the bandwidth budget binds, to rounding


@pytest.mark.parametrize("path", ["scalar", "joint", "nested"])
def test_bandwidth_budget_is_met_to_rounding(path, monkeypatch):
    """``pmin`` is decreasing, so the optimum spends the whole budget: ``sum_j b_j = B``. Every path ends by
    rescaling its Newton iterate to the budget, so the exact sum of the returned floats (``math.fsum``) is B
    up to the rounding of that rescale, ``(n + 2) eps / 2`` relative for n links (n = 2..6: at most 4 eps).
    The Newton iterate alone meets the budget only to its stopping tolerance (up to ~15 eps here)."""
    for seed in range(60):
        g, budget = _links(seed)
        if path == "scalar":
            b = _scalar(g, budget)
        elif path == "joint":
            b = _joint(g, budget)
        else:
            b = _nested(g, budget, monkeypatch)
        assert b is not None
        bound = (len(g) + 2) * EPS / 2 * budget
        assert abs(math.fsum(b) - budget) <= bound, (seed, (math.fsum(b) - budget) / (EPS * budget))


# ---------------------------------------------------------------- records


def test_allocation_json_form():
    """``Allocation.to_dict``: rates as the §9 list sorted by ``(i, j)``, per-UAV maps with string keys in
    UAV order, ``feasible`` = every transmitter feasible."""
    a = al.Allocation(
        rates={(1, 0): 2.0, (0, 1): 3.0},
        bandwidth={(1, 0): 10.0, (0, 1): 20.0},
        power={(1, 0): 0.5, (0, 1): 0.25},
        min_power={1: 0.5, 0: 0.25},
        feasible_by_uav={1: False, 0: True},
        method="kkt",
        messages=("UAV 1: infeasible",),
        iterations=3,
    )
    assert a.to_dict() == {
        "rates": [{"i": 0, "j": 1, "rate": 3.0}, {"i": 1, "j": 0, "rate": 2.0}],
        "min_power": {"0": 0.25, "1": 0.5},
        "feasible": False,
        "feasible_by_uav": {"0": True, "1": False},
        "method": "kkt",
        "messages": ["UAV 1: infeasible"],
        "iterations": 3,
    }
    assert list(a.to_dict()["min_power"]) == ["0", "1"] and list(a.to_dict()["feasible_by_uav"]) == ["0", "1"]


def test_split_matrix_adds_repeated_entries():
    """``Decision.split_matrix``: ``X[m, j]`` is the sum of task m's entries for UAV j (as the allocator's
    ``np.add.at`` path sums them): ((0, 0.25), (1, 0.5), (0, 0.25)) -> X[0] = (0.5, 0.5, 0)."""
    from dualgraph.physics.decision import Decision

    dec = Decision(assign=(0, 2), topology=((0, 1),), split=(((0, 0.25), (1, 0.5), (0, 0.25)), ((2, 1.0),)))
    assert dec.split_matrix(3).tolist() == [[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]]
    assert al._split_matrix(dec, 3).tolist() == [[0.5, 0.5, 0.0], [0.0, 0.0, 1.0]]


_OK = ((0, 1.0),)


@pytest.mark.parametrize(
    "assign, topology, split, field, reason",
    [((0, 1), (), (_OK, _OK), "decision", "needs 3 assign entries and split rows, got 2 / 2"),
     ((0, 1, 2), (), (_OK, _OK), "decision", "needs 3 assign entries and split rows, got 3 / 2"),
     ((0, 1, -1), (), (_OK,) * 3, "decision.assign[2]", "must be >= 0, got -1"),
     ((0, 1, 4), (), (_OK,) * 3, "decision.assign[2]", "must be < 4, got 4"),
     ((0, 1, 2), ((0, 1, 2),), (_OK,) * 3, "decision.topology[0]", "must be a pair (i, j), got (0, 1, 2)"),
     ((0, 1, 2), ((0, 1), 1), (_OK,) * 3, "decision.topology[1]", "must be a pair (i, j), got 1"),
     ((0, 1, 2), ((-1, 1),), (_OK,) * 3, "decision.topology[0][0]", "must be >= 0, got -1"),
     ((0, 1, 2), ((4, 1),), (_OK,) * 3, "decision.topology[0][0]", "must be < 4, got 4"),
     ((0, 1, 2), ((0, -1),), (_OK,) * 3, "decision.topology[0][1]", "must be >= 0, got -1"),
     ((0, 1, 2), ((0, 4),), (_OK,) * 3, "decision.topology[0][1]", "must be < 4, got 4"),
     ((0, 1, 2), (), (_OK, _OK, 5), "decision.split[2]", "must be a sequence of (j, x) pairs, got 5"),
     ((0, 1, 2), (), (_OK, _OK, ((1,),)), "decision.split[2]", "must hold (j, x) pairs, got (1,)"),
     ((0, 1, 2), (), (_OK, _OK, (7,)), "decision.split[2]", "must hold (j, x) pairs, got 7"),
     ((0, 1, 2), (), (_OK, _OK, ((4, 1.0),)), "decision.split[2].4", "must be < 4, got 4"),
     ((0, 1, 2), (), (_OK, _OK, ((-1, 1.0),)), "decision.split[2].-1", "must be >= 0, got -1"),
     ((0, 1, 2), (), (_OK, _OK, ((2, "a"),)), "decision.split[2].2", "must be a number, got 'a'"),
     ((0, 1, 2), (), (_OK, _OK, ((2, math.nan),)), "decision.split[2].2", "must be finite, got nan")],
)  # fmt: skip
def test_allocate_names_a_bad_decision_entry(assign, topology, split, field, reason):
    """allocate's own input check (the numpy path's; a decision need not be validated first): the entry
    and the reason, exactly."""
    sc = generate_scenario(np.random.default_rng(0), 4, 3, 0.5)
    with pytest.raises(ValidationError) as e:
        allocate(sc, Decision(assign, topology, split))
    assert (e.value.field, e.value.reason) == (field, reason)


def test_link_loads_of_a_decision_without_split_entries_are_zero():
    """eq. eqLinkDataAmount with empty split rows (nothing computed anywhere): no data on any pair."""
    from dualgraph.physics.allocation import link_loads

    sc = generate_scenario(np.random.default_rng(0), 4, 3, 0.5)
    assert not link_loads(sc, Decision((0, 1, 2), sc.candidate_pairs, ((), (), ()))).any()
    split = (((1, 0.25), (0, 0.75)), ((2, 1.0),), ((0, 0.5),))
    d = link_loads(sc, Decision((0, 1, 1), sc.candidate_pairs, split))
    data = sc.task_array[:, TaskCol.DATA]
    want = np.zeros((4, 4))
    want[0, 1], want[1, 2], want[1, 0] = 0.25 * data[0], data[1], 0.5 * data[2]
    assert np.allclose(d, want, rtol=1e-12)


def _stress(seed: int) -> tuple[np.ndarray, alk.Segments]:
    """1-4 transmitters with 1-6 out-links each: gains 1e-3..1e4, budgets 0.01..40 MHz (``u`` up to ~100)."""
    rng = np.random.default_rng(seed)
    n_tx = int(rng.integers(1, 5))
    seg = np.repeat(np.arange(n_tx), rng.integers(1, 7, n_tx))
    g = np.exp(rng.uniform(np.log(1e-3), np.log(1e4), len(seg)))
    return g, alk.Segments(seg, np.exp(rng.uniform(np.log(0.01), np.log(40.0), n_tx)), np.ones(n_tx))


def test_kkt_iterations_converge_in_few_steps(monkeypatch):
    """Newton converges quadratically from the documented starts: on 300 stress instances the joint
    iteration needs at most 12 evaluations of ``stationarity`` (measured: 11) and the safeguarded nested
    search at most 45 (measured: 40), 7000 in all (measured: 6885; its start ``b ~ sqrt(c)`` with the
    first-order step to the mean multiplier, or its stop, changed: 7180 and more); in the usual regime
    ``R_min << b`` (``u`` < 0.01 on every link) the joint one needs at most 3 (its docstring: 2-3). A start or
    step that is off still converges, but slowly: this is what tells it apart. Both give the same optimum
    (1e-12)."""
    calls = _counted_stationarity(monkeypatch)
    joint = alk.kkt_joint
    worst = {"joint": 0, "nested": 0}
    total = 0
    for seed in range(300):
        g, sg = _stress(seed)
        calls[0] = 0
        b = joint(g, sg, N0, R_MIN)
        assert b is not None
        worst["joint"] = max(worst["joint"], calls[0])
        calls[0] = 0
        full, messages = alk.kkt_bandwidth(g, sg, N0, R_MIN)  # the joint iteration, not the nested search
        assert messages == [] and calls[0] <= 12 and np.array_equal(full, b)
        with monkeypatch.context() as mp:
            mp.setattr(alk, "kkt_joint", lambda *a: None)
            calls[0] = 0
            nested, messages = alk.kkt_bandwidth(g, sg, N0, R_MIN)
        worst["nested"] = max(worst["nested"], calls[0])
        total += calls[0]
        assert messages == [] and np.allclose(nested, b, rtol=1e-12, atol=0)
    assert worst["joint"] <= 12 and worst["nested"] <= 45 and total <= 7000, (worst, total)
    for seed in range(50):  # R_min << b: wide budgets, strong links
        rng = np.random.default_rng(seed)
        g = np.exp(rng.uniform(np.log(10.0), np.log(1e4), 4))
        sg = alk.Segments(np.zeros(4, dtype=int), np.array([20.0]), np.ones(1))
        calls[0] = 0
        assert joint(g, sg, N0, 1e-4) is not None and calls[0] <= 3, calls[0]


# ---------------------------------------------------------------- stationarity, Newton starts, extreme inputs


def _q_over_u2(u: float) -> float:
    """``q(u) / u^2 = sum_k (-u)^k / (k + 2)!`` in exact rationals (12 terms: error < 1e-30 below 0.01)."""
    x = Fraction(u)
    return float(sum(Fraction((-1) ** k, math.factorial(k + 2)) * x**k for k in range(12)))


def test_stationarity_series_is_exact_to_rounding():
    """``dF / d ln u = u^2 / q(u)`` below ``u = 0.01`` by the Taylor series of ``q / u^2`` (7 terms: the next,
    ``u^7 / 9!``, is < 3e-20): within 1.5 eps of the exact value on 200 points of [1e-3, 0.01), and
    ``F = u + 2 ln u + ln(q / u^2)`` within 4 eps of ``|F|``. Even a wrong ``u^6`` coefficient (-1/5040 for
    1/40320) moves ``q / u^2`` by 2.2e-4 u^6, ~2 eps at u = 0.0099."""
    ell = np.log(np.linspace(1e-3, 0.00999, 200))
    u = np.exp(ell)
    f, dfdl = alk.stationarity(ell)
    s = np.array([_q_over_u2(x) for x in u.tolist()])
    np.testing.assert_allclose(dfdl, 1.0 / s, rtol=1.5 * EPS, atol=0)
    np.testing.assert_allclose(f, u + 2.0 * ell + np.log(s), rtol=4 * EPS, atol=0)


def test_stationarity_mixes_both_forms_silently():
    """With some ``u >= 0.01`` the closed form ``q / u = 1 + expm1(-u) / u`` is evaluated on every entry and
    the series then overwrites those below 0.01, where the closed form cancels: ``u = 1e-20`` gives
    ``q / u = 0`` (log of 0, division by 0) and ``u = e^-800 = 0`` gives 0 / 0. Neither may warn, and
    each small entry equals its series-only value: ``F = 2 ln u - ln 2`` (to 1e-20), ``dF / d ln u = 2``."""
    ell = np.array([-800.0, math.log(1e-20), 0.0, 5.0])
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        f, dfdl = alk.stationarity(ell)
    assert f[:2].tolist() == pytest.approx([-1600.0 - math.log(2.0), 2 * math.log(1e-20) - math.log(2.0)])
    assert dfdl[:2].tolist() == [2.0, 2.0]
    # u = 1: F = 1 + ln(e^-1) = 0 (q(1) = e^-1), dF / d ln u = 1 / q(1) = e
    assert f[2] == pytest.approx(0.0, abs=1e-15) and dfdl[2] == pytest.approx(math.e, rel=1e-15)


def _extreme(seed: int, e: float) -> tuple[np.ndarray, alk.Segments, float, float]:
    """1-2 transmitters with 1-4 out-links: gains, budgets, ``N0`` and ``R_min`` over ``10^-e .. 10^e``."""
    rng = np.random.default_rng(seed)
    n_tx = int(rng.integers(1, 3))
    seg = np.repeat(np.arange(n_tx), rng.integers(1, 5, n_tx))
    lo, hi = sorted(rng.uniform(-e, e, 2))
    g = 10 ** rng.uniform(lo, hi, len(seg))
    budgets = 10 ** rng.uniform(-e, e, n_tx)
    return g, alk.Segments(seg, budgets, np.ones(n_tx)), 10 ** rng.uniform(-e, e), 10 ** rng.uniform(-e, e)


def _log_mu(b: np.ndarray, g: np.ndarray, n0: float, r_min: float) -> np.ndarray:
    """``ln(-pmin'(b)) = ln(N0 / g) + u + ln q(u)``, ``q(u) = u - 1 + e^-u``, in plain floats (series for
    ``u < 0.5``): the multiplier each link sees, independent of ``stationarity``."""
    out = []
    for bj, gj in zip(b.tolist(), g.tolist(), strict=True):
        u = LN2 * r_min / bj
        log_q = 2 * math.log(u) + math.log(_q_over_u2(u)) if u < 0.5 else math.log(u + math.expm1(-u))
        out.append(math.log(n0) - math.log(gj) + u + log_q)
    return np.array(out)


@pytest.mark.parametrize("e", [15, 30, 45])
def test_kkt_optimum_on_extreme_instances(e, monkeypatch):
    """The KKT point of eq. eqPowerLowerBound under the budget, on 100 instances with every input over
    ``10^-e .. 10^e`` (``u = ln2 R_min / b`` from 1e-84 to 3e88 at e = 45): the joint iteration (where it
    converges) and the safeguarded nested search both return ``sum_j b_j = B_i`` (1e-14) with one multiplier
    per transmitter, ``ln(-pmin'(b_ij))`` equal over j to 1e-12 relative (measured: 2e-14), without a message
    or a RuntimeWarning. For ``e <= 15`` the joint iteration always converges (measured: it gives up on 1 of
    100 at e = 30, 11 at e = 45)."""
    nested = alk.kkt_bandwidth
    for seed in range(100):
        g, sg, n0, r_min = _extreme(seed, e)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            joint = alk.kkt_joint(g, sg, n0, r_min)
            with monkeypatch.context() as mp:
                mp.setattr(alk, "kkt_joint", lambda *a: None)
                b, messages = nested(g, sg, n0, r_min)
        assert messages == [], (seed, messages)
        assert joint is not None or e > 15, seed
        for x in (b,) if joint is None else (b, joint):
            np.testing.assert_allclose(sg.sum(x), sg.B, rtol=1e-14, atol=0)
            log_mu = _log_mu(x, g, n0, r_min)
            for s in range(sg.n):
                t = log_mu[sg.seg == s]
                assert np.ptp(t) <= 1e-12 * (1.0 + np.max(np.abs(t))), (seed, s, t)


def _counted_stationarity(monkeypatch) -> list[int]:
    """Count the top-level calls of ``stationarity`` (it recurses on its small entries)."""
    calls, depth, orig = [0], [0], alk.stationarity

    def counted(ell):
        calls[0] += depth[0] == 0
        depth[0] += 1
        try:
            return orig(ell)
        finally:
            depth[0] -= 1

    monkeypatch.setattr(alk, "stationarity", counted)
    return calls


def _u_family(seed: int, u_max: float) -> tuple[np.ndarray, alk.Segments, float]:
    """One transmitter, 2-6 links (gains 1e-3..1e4), B = 10 MHz, ``R_min`` set so that the largest ``u`` of
    the closed-form start ``b_j = B sqrt(c_j) / sum sqrt(c)`` is ``u_max`` times U(0.1, 1)."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    root = np.sqrt(N0 / np.exp(rng.uniform(np.log(1e-3), np.log(1e4), n)))
    r_min = u_max * rng.uniform(0.1, 1.0) / (LN2 * root.sum() / 10.0 / root.min())
    return N0 / root**2, alk.Segments(np.zeros(n, dtype=int), np.array([10.0]), np.ones(1)), r_min


def test_kkt_joint_start_takes_two_steps_for_small_u(monkeypatch):
    """The joint iteration's start (its docstring, as :func:`kkt_scalar`'s): ``ln u_j`` of the closed form
    plus, when every ``u < 1``, the first-order correction ``(n a / B - u_j) / 3`` from
    ``F(u) = 2 ln u - ln 2 + 2u / 3 + O(u^2)``. Its error is O(u^2), so for ``u < 0.05`` one Newton step
    reaches ``|step| <= 1e-9`` and a second evaluation of ``stationarity`` confirms it: 2 evaluations on at
    least 195 of 200 instances (measured: 198). Without the correction, or with a wrong sign or factor in it,
    at most 48 of 200 manage (3 or more on the rest). For ``u`` up to 2 (the correction off above 1) every
    instance needs at most 5 (measured: 5; a start off by 1 in ``ln u`` needs 7)."""
    calls = _counted_stationarity(monkeypatch)
    two = 0
    for seed in range(200):
        g, sg, r_min = _u_family(seed, 0.05)
        calls[0] = 0
        assert alk.kkt_joint(g, sg, N0, r_min) is not None
        two += calls[0] == 2
    assert two >= 195, two
    for seed in range(200):
        g, sg, r_min = _u_family(seed, 2.0)
        calls[0] = 0
        assert alk.kkt_joint(g, sg, N0, r_min) is not None and calls[0] <= 5, (seed, calls[0])


def _one_tx(g: list[float], budget: float) -> alk.Segments:
    return alk.Segments(np.zeros(len(g), dtype=int), np.array([budget]), np.ones(1))


@pytest.mark.parametrize(
    "g, budget, r_min",
    [([1.0], 1e-170, 1 / LN2), ([1.0, 3.0], 1e-170, 1 / LN2), ([1.0, 3.0], 1.185e-170, 1 / LN2),
     ([5.459644013833082e-05], 2.0907324145004782e-188, 5.5434544200483495)],
)  # fmt: skip
def test_kkt_underflowing_weights_are_silent(g, budget, r_min, monkeypatch):
    """A budget far below ``ln2 R_min`` (``u = a / b ~ 1e170``): the weights ``b / (dF / d ln u) ~ b^2 / a``
    and ``dG / dt`` underflow to 0, so the joint iteration's ``t`` and the nested search's Newton step are
    ``x / 0`` (``0 / 0`` where the gap rounds to exactly 0: the last two instances). Both handle it without a
    RuntimeWarning: the joint iteration gives up (``None``), the nested search bisects to
    ``b_j = B / n`` (``F(u) ~ u``: the ``ln 3`` between the links is nothing against ``u``)."""
    g_arr, sg = np.array(g), _one_tx(g, budget)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert alk.kkt_joint(g_arr, sg, 1.0, r_min) is None
        monkeypatch.setattr(alk, "kkt_joint", lambda *a: None)
        b, messages = alk.kkt_bandwidth(g_arr, sg, 1.0, r_min)
    assert messages == [] and b == pytest.approx([budget / len(g)] * len(g), rel=1e-12)


def test_kkt_overflowing_bandwidth_falls_back_to_the_equal_split():
    """``B = 1e300`` MHz against ``ln2 R_min = 1e-16``: the optimum ``b = (2/3, 1/3) B`` (``R_min << b``:
    ``b ~ sqrt(c)``, c = (1, 1/4)) is a float, but the iterate ``b = a e^(-ln u)`` overflows
    (``ln u < -709``). The joint iteration returns ``None`` without a warning; the nested search's last check
    (``b`` finite and > 0) then gives the equal split ``B / n`` with its message."""
    for g in ([1.0, 4.0], [1.0, 4.0, 9.0]):
        sg = _one_tx(g, 1e300)
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            assert alk.kkt_joint(np.array(g), sg, 1.0, 1e-16 / LN2) is None
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # the nested search's own b = a e^-ell overflows too
            b, messages = alk.kkt_bandwidth(np.array(g), sg, 1.0, 1e-16 / LN2)
        assert messages == ["kkt: non-finite bandwidth; equal split used instead"]
        assert b.tolist() == pytest.approx([1e300 / len(g)] * len(g), rel=1e-15)


def test_kkt_multiplier_search_reports_its_cap():
    """The nested search stops after 100 multiplier steps and says so with ``max_i |sum_j b_ij - B_i| / B_i``
    of its last iterate. An instance that reaches the cap (gains 1e-164..3e221: ``u`` up to 3e11 at the
    returned point, far beyond any finite power): the message, with a relative gap far above 1 (measured:
    3.69e8; the gap times B instead would be 0.1)."""
    g = np.array([1.3713079339966192e-37, 3.770809919671754e147, 9.571052005663422e-47, 2.933156301437818e115,
                  1.4242737858875474e-159, 1.4324333430369343e-42, 7.282647897776198e-111,
                  1.0939701012384156e-164, 3.268321876922701e221])  # fmt: skip
    budgets = np.array([8.732898832327714e-11, 1.2392835131553329e-06, 1.6616647237007203e-05])
    sg = alk.Segments(np.array([0, 0, 1, 1, 1, 2, 2, 2, 2]), budgets, np.ones(3))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        b, messages = alk.kkt_bandwidth(g, sg, 1.5244249649991716e-06, 0.00134623110927979)
    assert len(messages) == 1, messages
    head, _, value = messages[0].rpartition(" = ")
    assert head == "kkt: multiplier search stopped at max |sum b - B| / B"
    assert value == f"{float(value):.2e}" and float(value) > 1.0
    np.testing.assert_allclose(sg.sum(b), budgets, rtol=1e-14)


def test_directed_links_drop_self_pairs():
    """eq. eqActiveTxLinkSet: both directions of every retained pair ``i != j``, sorted; a pair ``(k, k)``
    is no link (decoded from ``key = i * base + j`` by ``key // base`` and ``key % base``)."""
    dec = Decision((), ((2, 2), (0, 3), (1, 1), (3, 0)), ())
    assert al.directed_links(dec).tolist() == [[0, 3], [3, 0]]
    assert al.directed_links(Decision((), ((0, 0),), ())).shape == (0, 2)


@pytest.mark.parametrize("seed, e", [(24, 60), (50, 100)])
def test_kkt_nested_search_ends_on_its_bracket(seed, e, monkeypatch):
    """Where rounding keeps ``|sum b - B|`` above ``1e-14 B`` (``|t| = |ln mu|`` 162 and 472 here: one ulp
    of ``t`` moves the gap by ~1e-14 B), the nested search ends when its bracket closes,
    ``hi - lo <= 4e-16 (1 + |t|)``; for that ``lo`` must rise to ``t`` on every positive gap, however small
    in MHz (2.8e-6 MHz of B = 2.3e8 MHz on the first instance, ``R_min << b``). Then it stops without a
    message at the KKT point (multipliers equal to 1e-12)."""
    g, sg, n0, r_min = _extreme(seed, e)
    monkeypatch.setattr(alk, "kkt_joint", lambda *a: None)
    b, messages = alk.kkt_bandwidth(g, sg, n0, r_min)
    assert messages == []
    np.testing.assert_allclose(sg.sum(b), sg.B, rtol=1e-14, atol=0)
    log_mu = _log_mu(b, g, n0, r_min)
    for s in range(sg.n):
        t = log_mu[sg.seg == s]
        assert np.ptp(t) <= 1e-12 * (1.0 + np.max(np.abs(t))), (s, t)


# ---------------------------------------------------------------------------------------------- exact / sca
GOLDEN = json.loads((Path(__file__).parent / "data" / "allocation_cases.json").read_text())["cases"]
EXACT_RETRY = (
    "exact: optimal only at tolerance 1e-10 without equilibration (tolerance 1e-10: Clarabel status "
)


@pytest.mark.parametrize("k", range(len(GOLDEN)))
def test_exact_solves_the_golden_cases_at_the_first_tolerance(k, monkeypatch):
    """The exact conic form (``y >= 0`` stated on the variable as well as implied by the exponential cone)
    reaches Clarabel's first tolerance, 1e-10, on every golden case, at most after the retry without
    equilibration (case 6), so no fallback and no looser tolerance: its bandwidths match the kkt optimum to
    1e-6 (measured: <= 1.5e-7; at 1e-8 the flat optimum leaves ~1e-4)."""
    monkeypatch.setattr(alc, "PROBLEMS", OrderedDict())  # built here, not taken from an earlier test
    sc = Scenario.from_dict(GOLDEN[k]["scenario"])
    dec = Decision.from_dict(GOLDEN[k]["decision"], sc)
    ex, kkt = allocate(sc, dec, "exact"), allocate(sc, dec)
    assert ex.method == "exact"
    assert ex.messages == () or (len(ex.messages) == 1 and ex.messages[0].startswith(EXACT_RETRY)), (
        ex.messages
    )
    assert ex.bandwidth == pytest.approx(kkt.bandwidth, rel=1e-6)


G4, B2 = (
    np.array([1.0, 1e4, 1.0, 1e2]),
    np.array([2.0, 4.0]),
)  # UAV 0: links 0, 1 (B = 2); UAV 1: 2, 3 (B = 4)


def _vertex_sca(monkeypatch, rho: float, max_iter: int, tol: float, decay: float):
    """:func:`sca_bandwidth` with each LP answered by the vertex ``beta = (1, 0)`` per transmitter (the whole
    budget on the costlier link), given with a round-off of 1e-3 outside ``[0, 1]`` that must be clipped."""
    monkeypatch.setattr(alc, "clarabel", lambda *a, **k: np.array([1.001, -0.001, 1.001, -0.001]))
    sg = alk.Segments(np.array([0, 0, 1, 1]), B2, np.full(2, 1e6))
    return alc.sca_bandwidth(G4, sg, N0, R_MIN, rho, max_iter, tol, decay)


def test_sca_damping_steps_from_the_equal_split(monkeypatch):
    """eq. eqDampingUpdate: ``b <- rho_q b* + (1 - rho_q) b^q``, ``rho_q = rho / (1 + decay q)`` for
    ``q = 0, 1, ...``, from ``b = B_i / n_i``, with ``b* = clip(beta, 0, 1) B_i``. rho = 0.5, decay = 1:
    rho_q = 1/2, 1/4, 1/6, so the cheap link's share is 1/2 -> 1/4 -> 3/16 -> 5/32 (b = 1.6875, 0.3125 of
    B = 2; 3.375, 0.625 of B = 4), every step better (the optimum share is ~0.01 / ~0.09), so the last
    iterate is returned, with no "kept" message. After max_iter = 3 the last change is
    ``max |db| / B_i`` = 1/32 of either budget. The power returned is the tangent of ``pmin`` at ``b^2``
    evaluated at ``b^3`` (eq. eqLinearizedPowerBound), below ``pmin(b^3)``."""
    b, p_lin, it, messages = _vertex_sca(monkeypatch, 0.5, 3, 1e-6, 1.0)
    np.testing.assert_allclose(b, [1.6875, 0.3125, 3.375, 0.625], rtol=1e-14)
    assert it == 3 and len(messages) == 1
    head, _, tail = messages[0].partition("(last relative change ")
    assert head == "sca: not converged after 3 iterations " and float(tail[:-1]) == pytest.approx(
        1 / 32, 1e-2
    )
    b2 = np.array([1.625, 0.375, 3.25, 0.75])
    tangent = pmin(b2, G4, N0, R_MIN) + pmin_derivative(b2, G4, N0, R_MIN) * (b - b2)
    np.testing.assert_allclose(p_lin, tangent, rtol=1e-12)
    assert np.all(p_lin < pmin(b, G4, N0, R_MIN))


def test_sca_keeps_the_best_iterate_per_transmitter(monkeypatch):
    """With the constant rho = 0.5 the cheap link's share halves each step (1/2^(q+1) after q steps) and
    overshoots the optimum; the iterate of least ``sum pmin`` is kept per transmitter: q = 5 for UAV 0
    (sum pmin 1.27035e-3 W, vs 1.27048e-3 at q = 4 and 1.27206e-3 at q = 6) and q = 2 for UAV 1 (1.27348e-3
    vs 1.27511e-3 and 1.27365e-3), and both are named. The change ``max |db| / B_i`` is 2^-(q+1) exactly, so
    with tol = 2^-9 the loop stops at q = 9 (strict ``<``: not at q = 8, where the change equals tol).
    An iterate that only ties the kept one does not replace it: with ``b* = b`` the first step repeats the
    start exactly (change 0), and the start (iterate 0) stays the one kept."""
    b, _, it, messages = _vertex_sca(monkeypatch, 0.5, 50, 2.0**-9, 0.0)
    np.testing.assert_array_equal(b, [2.0 - 2.0**-5, 2.0**-5, 3.5, 0.5])
    assert it == 9
    assert messages == ["sca: kept the best iterate per transmitter (UAV 0: 5, UAV 1: 2; last 9)"]
    monkeypatch.setattr(alc, "clarabel", lambda *a, **k: np.array([0.5, 0.5, 0.5, 0.5]))
    sg = alk.Segments(np.array([0, 0, 1, 1]), B2, np.full(2, 1e6))
    b, _, it, messages = alc.sca_bandwidth(G4, sg, N0, R_MIN, 0.5, 50, 1e-6, 0.0)
    np.testing.assert_array_equal(b, [1.0, 1.0, 2.0, 2.0])
    assert it == 1 and messages == ["sca: kept the best iterate per transmitter (UAV 0: 0, UAV 1: 0; last 1)"]


def test_sca_power_row_is_scaled_by_the_larger_of_budget_and_power():
    """eq. eqScaSubproblem's power budget row ``sum_j (p_j - pmin_j) <= P_i - sum pmin`` is divided by
    ``norm = max(P_i, sum pmin)``. Gains 1 and 1e3 on one transmitter, B = 2: the equal split needs
    ``sum pmin`` = 1.29321e-3 W, the optimum 1.27244e-3 W, and P = 1.28e-3 W lies between, so the first LP
    must cut the tangent power by >= 1.3e-5 W (feasible); sca keeps its iterates within P and solves it
    (a row scaled by ``norm`` instead of ``1 / norm`` would ask for a cut of ~8 W: infeasible, fallback)."""
    a = allocate_arrays([1.0, 1e3], [0, 0], [2.0], [1.28e-3], N0, R_MIN, [0.0, 0.0], "sca", max_iter=3)
    assert a.method == "sca" and a.iterations == 3 and a.feasible[0]
    assert not any("solver failed" in m for m in a.messages)
    assert 1.27244e-3 <= a.min_power[0] <= 1.28e-3


def test_sca_infeasible_lp_is_reported_with_its_iteration():
    """A power budget below every tangent (P = 1e-9 W): the first LP is infeasible, reported as
    ``sca iteration 1: Clarabel status 'infeasible'`` inside the fallback message, then solved by kkt."""
    z = allocate_arrays([2.0, 3.0], [0, 0], [10.0], [1e-9], N0, R_MIN, [1.0, 0.0], "sca")
    assert z.method == "kkt"
    assert z.messages[0] == (
        "sca: solver failed (SolverFailure: sca iteration 1: Clarabel status 'infeasible'); fell back to kkt"
    )


def test_cvx_problems_are_cached_by_method_and_size(monkeypatch):
    """One cvxpy problem per ``(method, n_tx, n_links)``: golden case 3 (5 transmitters, 18 links, all with
    >= 2 out-links) caches ``("exact", 5, 18)`` and ``("sca", 5, 18)``, in that order, and reuses them."""
    monkeypatch.setattr(alc, "PROBLEMS", OrderedDict())
    sc = Scenario.from_dict(GOLDEN[3]["scenario"])
    dec = Decision.from_dict(GOLDEN[3]["decision"], sc)
    allocate(sc, dec, "exact")
    allocate(sc, dec, "sca", max_iter=1)
    keys = list(alc.PROBLEMS)
    allocate(sc, dec, "sca", max_iter=1)
    assert keys == list(alc.PROBLEMS) == [("exact", 5, 18), ("sca", 5, 18)]


# ---------------------------------------------------------------- the plain-float iteration is the joint one


def _wide(seed: int) -> tuple[np.ndarray, float, float, float]:
    """One transmitter, 2-6 links: gains, budget, ``N0`` and ``R_min`` over ``10^-30 .. 10^30``."""
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 7))
    rng.uniform(size=n)  # the draw of :func:`_links`' gains: keeps the instances of the measurements
    lo, hi = sorted(rng.uniform(-30, 30, 2))
    g = 10 ** rng.uniform(lo, hi, n)
    return g, 10 ** rng.uniform(-30, 30), 10 ** rng.uniform(-30, 30), 10 ** rng.uniform(-30, 30)


def test_kkt_scalar_takes_the_joint_iterations_steps(monkeypatch):
    """:func:`kkt_scalar` runs the joint iteration of :func:`kkt_joint` in plain floats: the same start (the
    closed form ``u_j = a sum(root) / (B root_j)``, plus ``(n a / B - u_j) / 3`` when every ``u < 1``), the
    same steps and stop, and the same cap of 40 steps. So on every instance it converges exactly when the
    joint iteration does, after as many steps as that one evaluates ``stationarity``: each step calls
    ``exp`` once per link, and the final ``b = a e^(-ln u)`` once more, ``n (steps + 1)`` calls in all.
    100 ordinary transmitters (``_links``) and 260 over ``10^-30 .. 10^30`` (12 of them beyond the cap, 4 of
    which a 41st step would finish). A changed start (a wrong ``k``, ``u_j``, or correction) still converges,
    in other step counts, or not within the cap."""
    calls = _counted_stationarity(monkeypatch)
    exps = [0]

    def exp(x):
        exps[0] += 1
        return math.exp(x)

    monkeypatch.setattr(alk, "math", type("M", (), {"exp": exp, "log": math.log, "expm1": math.expm1}))
    capped = 0
    for k in range(360):
        g, budget, n0, r_min = (*_links(k), N0, R_MIN) if k < 100 else _wide(k - 100)
        c, n = n0 / g, len(g)
        exps[0] = calls[0] = 0
        b = alk.kkt_scalar(np.log(c).tolist(), np.sqrt(c).tolist(), budget, LN2 * r_min)
        with np.errstate(all="ignore"):
            joint = alk.kkt_joint(
                g, alk.Segments(np.zeros(n, dtype=int), np.array([budget]), np.ones(1)), n0, r_min
            )
        assert (b is None) == (joint is None), k
        if b is None:
            capped += 1
            assert calls[0] == 40 and exps[0] == 40 * n, k
        else:
            assert exps[0] == n * (calls[0] + 1), (k, exps[0], calls[0])
    assert capped == 12


def test_kkt_scalar_series_matches_the_vectorised_one_near_its_switch():
    """Below ``u = 0.01`` :func:`kkt_scalar` evaluates ``q(u) / u^2`` by the Taylor series of
    :func:`stationarity` (Horner form of ``1/2 - u/6 + u^2/24 - ... + u^6/40320``). With the largest ``u``
    of the start in [0.005, 0.0099) on 200 transmitters (B = 10 MHz, 2-6 links) its optimum equals the
    joint iteration's to 5e-15 relative (measured: 2.1e-15). A wrong sign of the ``u^5`` term moves
    ``q / u^2`` by ``u^5 / 360`` (~3e-13 at u = 0.0099; measured on b: 3.7e-14), ``c6 / u`` for ``c6 u``
    by ``~u^4 / 5040``."""
    worst = 0.0
    for seed in range(200):
        rng = np.random.default_rng(seed)
        n = int(rng.integers(2, 7))
        root = np.sqrt(N0 / np.exp(rng.uniform(np.log(1e-3), np.log(1e4), n)))
        r_min = 0.0099 * rng.uniform(0.5, 1.0) / (LN2 * root.sum() / 10.0 / root.min())
        b = alk.kkt_scalar((2.0 * np.log(root)).tolist(), root.tolist(), 10.0, LN2 * r_min)
        joint = alk.kkt_joint(N0 / root**2, _one_tx([1.0] * n, 10.0), N0, r_min)
        worst = max(worst, float(np.max(np.abs(np.array(b) / joint - 1.0))))
    assert worst <= 5e-15, worst


# ---------------------------------------------------------------- the plain-float path's per-transmitter part


def test_one_link_transmitter_takes_its_whole_budget_and_meets_p_max_with_equality():
    """A transmitter with one out-link takes ``b = B_i`` exactly (no iteration: the kkt optimum of one link,
    which an iteration would give as ``b (B / b)``, 1 ulp off for B = 0.7 or 3.7 MHz), also when it is not
    the first transmitter of the link list. Its minimum power ``pmin(B) = (N0 / g) B (2^(R_min / B) - 1)``
    (g = 1: 1.25942e-3 W for B = 3.7) is feasible when it equals ``p_max`` exactly (``sum p <= P_i``): no
    infeasibility message, the power is ``pmin(B)`` itself."""
    for budget in (0.7, 3.7):
        pw = N0 * budget * math.expm1(LN2 * R_MIN / budget)
        a = allocate_arrays([1.0, 2.0, 1.0], [0, 0, 1], [5.0, budget], [10.0, pw], N0, R_MIN, [1.0, 1.0, 1.0])
        assert a.base_bandwidth[2] == budget and a.base_power[2] == pw
        assert a.feasible.tolist() == [True, True] and a.min_power[1] == pw and a.messages == ()


def test_plain_float_path_hands_an_underflowing_power_to_log_space():
    """:func:`scalar_base` gives up (``None``: the vectorised path in log space takes over) when the
    minimum power ``sum c b (e^(a/b) - 1)`` is not a positive float: with ``c = N0 / g = 1e-320`` and
    ``a = ln2 1e-10`` one link on B = 1 needs ``1e-320 x 6.9e-11`` W, which rounds to 0 (in log space
    ``ln pmin`` ~ -760 stays finite, so ``p_max = 0`` is still found infeasible)."""
    c, a = 1e-320, LN2 * 1e-10
    assert c * math.expm1(a) == 0.0
    for pw in (0.0, 1.0):
        assert alk.scalar_base([c], [math.log(c)], [math.sqrt(c)], (0, 0, 1, 1.0, pw), a) is None
    assert alk.scalar_base([1e-3], [math.log(1e-3)], [math.sqrt(1e-3)], (0, 0, 1, 1.0, 1.0), a) is not None


# ---------------------------------------------------------------- the cvxpy helpers


class _FakeProblem:
    """A stand-in cvxpy problem: ``solve`` records its keywords, warns once per category, sets ``status``."""

    def __init__(self, status: str):
        self.calls: list[dict] = []
        self.status, self._status = None, status

    def solve(self, **settings):
        self.calls.append(settings)
        warnings.warn("a solver's UserWarning", UserWarning, stacklevel=1)
        warnings.warn("a RuntimeWarning", RuntimeWarning, stacklevel=1)
        self.status = self._status


def test_clarabel_solves_afresh_and_checks_status_and_finiteness():
    """:func:`clarabel` calls ``solve(solver=CLARABEL, warm_start=False, **settings)`` (a fresh solver each
    time), silences only UserWarnings (a RuntimeWarning still reaches the caller), and returns the value
    only if the status is "optimal" and every entry is finite; else a SolverFailure named ``what``."""
    import cvxpy as cp

    prob = _FakeProblem(cp.OPTIMAL)
    with warnings.catch_warnings(record=True) as seen:
        warnings.simplefilter("always")
        out = alc.clarabel(prob, type("V", (), {"value": [1.0, 2.0]})(), "w", max_iter=7)
    assert out.tolist() == [1.0, 2.0]
    assert prob.calls == [{"solver": cp.CLARABEL, "warm_start": False, "max_iter": 7}]
    assert [w.category for w in seen] == [RuntimeWarning]
    cases = [
        (cp.OPTIMAL_INACCURATE, [1.0], "w: Clarabel status 'optimal_inaccurate'"),
        (cp.OPTIMAL, None, "w: non-finite solution"),
        (cp.OPTIMAL, [1.0, math.nan], "w: non-finite solution"),
        (cp.OPTIMAL, [math.inf], "w: non-finite solution"),
    ]
    for status, value, reason in cases:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", RuntimeWarning)
            with pytest.raises(alc.SolverFailure) as exc:
                alc.clarabel(_FakeProblem(status), type("V", (), {"value": value})(), "w")
        assert str(exc.value) == reason


def test_exact_walks_its_tolerance_ladder_and_names_each_miss(monkeypatch):
    """``exact`` tries Clarabel at 1e-10, 1e-10 without equilibration, 1e-9, ... 1e-6 (``tol_gap_abs`` =
    ``tol_gap_rel`` = ``tol_feas`` = tol, 200 iterations), stops at the first optimum and names every miss:
    a SolverFailure by its own text, a cvxpy SolverError as ``"<what>: <error>"``, joined by "; ". If all
    ten fail, the SolverFailure holds the ten. One-link transmitters take their budget without a solve;
    the solver's ``y = 1`` is the equal split (UAV 0: B = 2 on 2 links)."""
    import cvxpy as cp

    ladder = [(tol, extra) for tol in alc.EXACT_TOLS for extra in ({}, {"equilibrate_enable": False})]
    whats = [f"tolerance {t:g}" + (" without equilibration" if x else "") for t, x in ladder]
    calls: list[tuple[str, dict]] = []

    def fake(problem, var, what, **settings):
        calls.append((what, settings))
        if len(calls) == 1:
            raise alc.SolverFailure(f"{what}: Clarabel status 'optimal_inaccurate'")
        if len(calls) < fails:
            raise cp.error.SolverError("stalled")
        return np.ones(var.shape)

    monkeypatch.setattr(alc, "clarabel", fake)
    sg = alk.Segments(np.array([0, 0, 1]), np.array([2.0, 3.0]), np.ones(2))
    fails = 3
    b, messages = alc.exact_bandwidth(np.array([1.0, 4.0, 2.0]), sg, N0, R_MIN)
    assert b.tolist() == [1.0, 1.0, 3.0]
    assert messages == [
        "exact: optimal only at tolerance 1e-09 (tolerance 1e-10: Clarabel status 'optimal_inaccurate'; "
        "tolerance 1e-10 without equilibration: stalled)"
    ]
    want = [dict(tol_gap_abs=t, tol_gap_rel=t, tol_feas=t, max_iter=200, **x) for t, x in ladder]
    assert calls == list(zip(whats[:3], want[:3], strict=True))
    calls.clear()
    fails = 99
    with pytest.raises(alc.SolverFailure) as exc:
        alc.exact_bandwidth(np.array([1.0, 4.0, 2.0]), sg, N0, R_MIN)
    misses = [f"{whats[0]}: Clarabel status 'optimal_inaccurate'"] + [f"{w}: stalled" for w in whats[1:]]
    assert str(exc.value) == "; ".join(misses) and len(calls) == 10


def test_clean_floors_at_1e_12_budget_and_scales_into_the_budget():
    """:func:`clean`: ``b <- max(b, 1e-12 B_i)``, then divided by ``max(sum b / B_i, 1)``. B = 4 MHz:
    (0, 4) -> floor 4e-12, sum 4 + 4e-12, so (4e-12, 4) / (1 + 1e-12); (3, 3) -> (2, 2); (1, 2) within the
    budget is kept."""
    sg = alk.Segments(np.zeros(2, dtype=int), np.array([4.0]), np.ones(1))
    np.testing.assert_allclose(
        alc.clean(np.array([0.0, 4.0]), sg), [4e-12, 4.0] / np.float64(1 + 1e-12), rtol=1e-15
    )
    np.testing.assert_array_equal(alc.clean(np.array([3.0, 3.0]), sg), [2.0, 2.0])
    np.testing.assert_array_equal(alc.clean(np.array([1.0, 2.0]), sg), [1.0, 2.0])


def test_cvx_problem_cache_keeps_the_32_most_recent(monkeypatch):
    """The cvxpy problem cache holds at most 32 problems and drops the least recently used: 32 keys are all
    kept; a 33rd drops the oldest, or the second oldest once the oldest was used again."""
    for touch in (False, True):
        monkeypatch.setattr(alc, "PROBLEMS", OrderedDict())
        for k in range(32):
            assert alc.cached(("t", k), lambda k=k: k) == k
        assert len(alc.PROBLEMS) == 32 and ("t", 0) in alc.PROBLEMS
        if touch:
            assert alc.cached(("t", 0), lambda: -1) == 0  # a hit: not rebuilt, now the most recent
        alc.cached(("t", 32), lambda: 32)
        gone = ("t", 1) if touch else ("t", 0)
        assert len(alc.PROBLEMS) == 32 and gone not in alc.PROBLEMS
        assert list(alc.PROBLEMS)[-1] == ("t", 32)


# ---------------------------------------------------------------- which path allocate takes


def _counted_paths(monkeypatch) -> dict[str, int]:
    """Count allocate's calls of the plain-float kernel and of the numpy path."""
    calls = {"scalar": 0, "arrays": 0}
    scalar, arrays = al.allocate_scalar, al.allocate_arrays

    def count_scalar(*args, **kwargs):
        calls["scalar"] += 1
        return scalar(*args, **kwargs)

    def count_arrays(*args, **kwargs):
        calls["arrays"] += 1
        return arrays(*args, **kwargs)

    monkeypatch.setattr(al, "allocate_scalar", count_scalar)
    monkeypatch.setattr(al, "allocate_arrays", count_arrays)
    return calls


def _four_uavs(**uav1) -> Scenario:
    """UAVs 0-3 (defaults: B = 30 MHz, P = 1 W) with the candidate links (0, 1), g_bar = 0.5, and (2, 3),
    g_bar = 2; ``uav1`` replaces fields of UAV 1. One task (10 Mbit)."""
    uavs = [UAV(pos=(10.0 * k, 0.0)) for k in range(4)]
    uavs[1] = dataclasses.replace(uavs[1], **uav1)
    links = (Link(0, 1, 0.5, 1.0), Link(2, 3, 2.0, 1.0))
    return Scenario(uavs=tuple(uavs), tasks=(Task(center=(0.0, 0.0)),), deps=(), links=links)


def test_allocate_takes_the_plain_float_path_up_to_small_links_directed_links(monkeypatch):
    """``allocate(method="kkt")`` is solved in plain floats iff ``2 len(topology) <= _SMALL_LINKS`` (96): 11
    UAVs, all 55 pairs candidate links, 48 retained pairs (one given reversed, ``(1, 0)``) -> 96 directed
    links, one plain-float solve and no numpy call. 49 pairs, or the same 48 with one repeated (49 entries,
    still 96 directed links: the rule counts the topology's entries), go to the numpy path."""
    assert ala._SMALL_LINKS == 96
    links = tuple(Link(i, j, 0.01 * (1 + (7 * i + j) % 5), 0.5) for i in range(11) for j in range(i + 1, 11))
    sc = Scenario(
        uavs=tuple(UAV(pos=(10.0 * k, 0.0)) for k in range(11)),
        tasks=tuple(Task(center=(0.0, 0.0)) for _ in range(4)),
        deps=(),
        links=links,
    )
    pairs = [(lk.i, lk.j) for lk in links]
    pairs[0] = (1, 0)
    calls = _counted_paths(monkeypatch)
    for topology, want in [
        (pairs[:48], {"scalar": 1, "arrays": 0}),
        (pairs[:49], {"scalar": 0, "arrays": 1}),
        ([*pairs[:48], pairs[5]], {"scalar": 0, "arrays": 1}),
    ]:
        calls.update(scalar=0, arrays=0)
        a = allocate(sc, mean_split_decision(sc, [0, 1, 2, 3], tuple(topology)))
        assert calls == want and a.method == "kkt" and len(a.rates) == 2 * len(set(topology))


def test_allocate_passes_eps_to_the_plain_float_path(monkeypatch):
    """eq. eqResidualDistribution's ``eps`` (the option) on the plain-float path: one link (0, 1) carrying
    D = 10 Mbit at g_bar = 0.5 (weight W = D g_bar = 5): the residual power ``P - sum pmin`` goes out in the
    share ``W / (W + eps)``, half of it at eps = 5, all of it at eps = 0 (the sum of powers is then P = 1 W
    exactly). Both are solved in plain floats; an eps that is not a Python number (np.float32) goes to the
    numpy path, with the same result to rounding."""
    sc = _four_uavs()
    dec = Decision(assign=(0,), topology=((0, 1),), split=(((1, 1.0),),))
    calls = _counted_paths(monkeypatch)
    for eps, share in [(5.0, 0.5), (0.0, 1.0), (5, 0.5)]:
        calls.update(scalar=0, arrays=0)
        a = allocate(sc, dec, eps=eps)
        assert calls == {"scalar": 1, "arrays": 0}
        m = a.min_power[0]
        assert a.power[0, 1] == pytest.approx(m + share * (1.0 - m), rel=1e-12)
    calls.update(scalar=0, arrays=0)
    a = allocate(sc, dec, eps=np.float32(5.0))
    assert calls == {"scalar": 0, "arrays": 1}
    assert a.power[0, 1] == pytest.approx(m + 0.5 * (1.0 - m), rel=1e-12)


def test_allocate_names_the_first_non_candidate_directed_link():
    """A retained link that is not a candidate link (``g_bar = 0``) is an error naming the first such
    directed link in sorted order: topology ((2, 3), (0, 1), (1, 3), (0, 2)) has the directed links (0, 1),
    (0, 2), (1, 0), (1, 3), ...; (0, 2) and (1, 3) are not candidates, so (0, 2) (index 1; the candidate
    (0, 1) before it has g_bar = 0.5 < 1) is named."""
    dec = Decision(assign=(0,), topology=((2, 3), (0, 1), (1, 3), (0, 2)), split=(((1, 1.0),),))
    with pytest.raises(ValueError) as e:
        allocate(_four_uavs(), dec)
    assert str(e.value) == "decision.topology: (0, 2) is not a candidate link (g_bar = 0)"


def test_allocate_sends_unusual_budgets_loads_and_parameters_to_the_numpy_path(monkeypatch):
    """The plain-float path takes only transmitters with ``0 < B < inf`` and ``0 <= P < inf`` (B = 0.5 MHz
    and P = 0 are ordinary: P = 0 is infeasible), finite N0 > 0, R_min > 0 and task data, and finite loads
    >= 0; anything else goes to the numpy path, which raises its own error (or, for an infinite N0 or R_min,
    returns NaN allocations marked infeasible)."""
    dec = Decision(assign=(0,), topology=((0, 1), (2, 3)), split=(((1, 1.0),),))
    local = Decision(assign=(0,), topology=((0, 1), (2, 3)), split=(((0, 1.0),),))
    budgets = "b_max / p_max: transmitters need finite b_max > 0 and p_max >= 0"
    loads = "g_bar / loads: must be finite, g_bar > 0 and loads >= 0"
    base = _four_uavs()
    errors = [
        (_four_uavs(b_max=0.0), dec, budgets),
        (_four_uavs(b_max=math.inf), dec, budgets),
        (_four_uavs(p_max=math.inf), dec, budgets),
        (dataclasses.replace(base, tasks=(Task(center=(0.0, 0.0), data=math.inf),)), dec, loads),
        (dataclasses.replace(base, tasks=(Task(center=(0.0, 0.0), data=-math.inf),)), local, loads),
        (base, Decision(assign=(0,), topology=dec.topology, split=(((1, -0.5),),)), loads),
        (base, Decision(assign=(0,), topology=dec.topology, split=(((1, 1e308),),)), loads),  # D = inf
        (dataclasses.replace(base, links=(Link(0, 1, math.inf, 1.0), base.links[1])), dec, loads),
        (
            dataclasses.replace(base, links=(), params=Params(N0=0.0)),
            Decision(assign=(0,), topology=(), split=(((0, 1.0),),)),
            "n0, r_min, eps: need > 0, > 0, >= 0; got 0.0, 0.1, 1e-12",
        ),
    ]
    calls = _counted_paths(monkeypatch)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for sc, d, reason in errors:
            calls.update(scalar=0, arrays=0)
            with pytest.raises(ValueError) as e:
                allocate(sc, d)
            assert str(e.value) == reason and calls == {"scalar": 0, "arrays": 1}
        for params in (Params(R_min=math.inf), Params(N0=math.inf)):
            calls.update(scalar=0, arrays=0)
            a = allocate(dataclasses.replace(base, params=params), dec)
            assert calls == {"scalar": 0, "arrays": 1} and not any(a.feasible_by_uav.values())
    for sc, feasible in [(_four_uavs(b_max=0.5), True), (_four_uavs(p_max=0.0), False)]:
        calls.update(scalar=0, arrays=0)
        a = allocate(sc, dec)
        assert calls == {"scalar": 1, "arrays": 0} and a.feasible_by_uav[1] is feasible
        assert a.bandwidth[1, 0] == sc.uavs[1].b_max  # its one out-link takes the whole budget


@pytest.mark.parametrize("x", [math.inf, -math.inf])
def test_allocate_rejects_an_infinite_local_split_entry(x):
    """A split entry must be finite even where it stays on the sensing UAV (``j = assign[m]``, no load):
    ``(0, inf)`` for task 0 sensed by UAV 0 is named as ``decision.split[0].0``."""
    dec = Decision(assign=(0,), topology=((0, 1),), split=(((0, x),),))
    with pytest.raises(ValidationError) as e:
        allocate(_four_uavs(), dec)
    assert (e.value.field, e.value.reason) == ("decision.split[0].0", f"must be finite, got {x}")


def test_stray_data_below_one_mbit_uses_the_absolute_threshold():
    """Below a total of 1 Mbit the stray-data threshold is the absolute 1e-9 Mbit (``max(1, total)``):
    1.5e-9 Mbit stray of 0.5 Mbit in total is reported (threshold 1e-9 x 1, not 0.5e-9), 0.5e-9 is not."""
    assert al._stray(0.5, 0.5 - 1.5e-9) != ()
    assert al._stray(1.5e-9, 0.0) == (
        "decision: 1.5e-09 Mbit split over links that are not retained (ignored)",
    )
    assert al._stray(0.5, 0.5 - 0.5e-9) == ()
