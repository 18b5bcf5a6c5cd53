"""Pinned rules of :func:`dualgraph.physics.allocation.allocate_arrays`, the allocator on flat arrays of
directed links (docs/design.md#allocation).

What it pins: the input checks with their exact messages and the coercion of the inputs to flat float64
arrays; the result without links; the hand-over from the plain-float path (up to ``_SMALL_LINKS`` links:
exactly :func:`allocate_scalar`, links in their given order per transmitter) to the numpy path in log space
(:func:`finalize_base`, :func:`finalize_loads`): budgets met, residual budgets on the data links by
``w = D g_bar / (sum w + eps)``, ``pmin`` without overflow, no floating-point warnings; the ``sca`` options
and its ``p <- max(p, pmin(b))`` report; the ``kkt`` fallback's method, iterations and messages.
"""

from __future__ import annotations

import math
import re
import warnings
from fractions import Fraction

import numpy as np
import pytest

from dualgraph.physics.allocation import allocate_arrays
from dualgraph.physics.allocation import arrays as ala
from dualgraph.physics.allocation import cvx as alc
from dualgraph.physics.allocation import kkt as alk
from dualgraph.physics.channel import LN2, pmin, pmin_derivative

N0, R_MIN = 0.018, 0.1


@pytest.fixture
def vector(monkeypatch):
    """Every instance on the numpy path (as above ``_SMALL_LINKS`` directed links)."""
    monkeypatch.setattr(ala, "_SMALL_LINKS", 0)


def _scalar_reference(g, tx, b_max, p_max, loads, eps=ala.DEFAULT_EPS):
    """:func:`allocate_scalar` on the links grouped by transmitter in their given (stable) order, mapped
    back to the input order: ``(b_fin, p_fin, rates, b, p)`` per link and ``(min_power, feasible)`` per
    transmitter."""
    g, tx, loads = np.asarray(g, dtype=float), np.asarray(tx), np.asarray(loads, dtype=float)
    order = np.concatenate([np.flatnonzero(tx == i) for i in np.unique(tx)])
    gs, ds = g[order].tolist(), loads[order].tolist()
    c = [N0 / v for v in gs]
    groups, start = [], 0
    for i in np.unique(tx).tolist():
        stop = start + int(np.sum(tx == i))
        groups.append((i, start, stop, float(b_max[i]), float(p_max[i])))
        start = stop
    out = alk.allocate_scalar(
        gs, c, [math.log(v) for v in c], [math.sqrt(v) for v in c], ds, groups, N0, R_MIN, eps
    )
    assert out is not None
    inv = np.empty(len(order), dtype=int)
    inv[order] = np.arange(len(order))
    return [np.array(v)[inv] for v in out[:5]], (np.array(out[5]), np.array(out[6]))


def _single_links(n: int, b_max: float = 1.0, p_max: float = 1.0, g: float = 1.0):
    """``n`` UAVs, one out-link each (UAV i -> the next), with data on every link."""
    return (np.full(n, g), np.arange(n), np.full(n, b_max), np.full(n, p_max), N0, R_MIN, np.ones(n))


# ---------------------------------------------------------------------------------------------- input checks
def _raises(message: str, *args, **options):
    with pytest.raises(ValueError, match=f"^{re.escape(message)}$"):
        allocate_arrays(*args, **options)


def test_lengths_must_match_and_each_mismatch_is_reported():
    """``tx`` and ``loads`` need one entry per link, ``p_max`` one per UAV (as ``b_max``); each mismatch alone
    raises ``tx / loads / p_max: need L / L / N entries`` (here L = 2 links, N = 2 UAVs)."""
    ok = ([1.0, 2.0], [0, 1], [1.0, 1.0], [1.0, 1.0], N0, R_MIN, [0.0, 1.0])
    allocate_arrays(*ok)
    msg = "tx / loads / p_max: need 2 / 2 / 2 entries"
    _raises(msg, ok[0], [0], *ok[2:])
    _raises(msg, *ok[:6], [0.0])
    _raises(msg, *ok[:3], [1.0], *ok[4:])


def test_transmitters_must_be_integer_uav_indices():
    """``tx`` must be integers in ``0..N-1``: a negative index, an index N (here N = 1: ``0..0``) and float
    indices (even whole ones) raise ``tx: must hold UAV indices in 0..N-1``."""
    base = ([1.0, 2.0], [0, 0], [1.0], [1.0], N0, R_MIN, [1.0, 0.0])
    allocate_arrays(*base)
    for tx in ([-1, 0], [0, 1], [0.0, 0.0]):
        _raises("tx: must hold UAV indices in 0..0", base[0], tx, *base[2:])
    _raises("tx: must hold UAV indices in 0..2", [1.0], [3], [1.0] * 3, [1.0] * 3, N0, R_MIN, [0.0])


def test_gains_and_loads_must_be_finite_positive_and_nonnegative():
    """``g_bar`` finite and > 0 (0 and inf raise), ``loads`` finite and >= 0 (inf and -1 raise; 0 is fine),
    each checked alone."""
    msg = "g_bar / loads: must be finite, g_bar > 0 and loads >= 0"
    for g, d in (([0.0], [1.0]), ([np.inf], [1.0]), ([np.nan], [1.0]), ([1.0], [np.inf]), ([1.0], [-1.0])):
        _raises(msg, g, [0], [1.0], [1.0], N0, R_MIN, d)
    allocate_arrays([1.0], [0], [1.0], [1.0], N0, R_MIN, [0.0])


def test_noise_rate_and_eps_checks():
    """``n0 > 0``, ``r_min > 0`` and ``eps >= 0`` (``eps = 0`` is allowed; ``n0 = 0`` is not); the message
    shows the three values."""
    args = ([1.0], [0], [1.0], [1.0])
    _raises("n0, r_min, eps: need > 0, > 0, >= 0; got 0.0, 0.1, 1e-12", *args, 0.0, R_MIN, [1.0])
    _raises("n0, r_min, eps: need > 0, > 0, >= 0; got 0.018, 0.1, -1.0", *args, N0, R_MIN, [1.0], eps=-1.0)
    assert allocate_arrays(*args, N0, R_MIN, [1.0], eps=0.0).feasible[0]


def test_transmitter_budgets_must_be_finite_bandwidth_positive_power_nonnegative():
    """Transmitters need finite ``b_max > 0`` and ``p_max >= 0``: b_max 0 or inf, p_max inf or -1 each raise;
    ``p_max = 0`` is allowed (infeasible), and a UAV without out-links may have any budgets (here UAV 1)."""
    msg = "b_max / p_max: transmitters need finite b_max > 0 and p_max >= 0"
    for bm, pm in ((0.0, 1.0), (np.inf, 1.0), (1.0, np.inf), (1.0, -1.0), (-1.0, 1.0)):
        _raises(msg, [1.0], [0], [bm, 1.0], [pm, 1.0], N0, R_MIN, [1.0])
    a = allocate_arrays([1.0], [0], [1.0, 0.0], [0.0, np.nan], N0, R_MIN, [1.0])
    assert a.feasible.tolist() == [False, True] and a.has_links.tolist() == [True, False]


def test_unknown_method_and_options_are_named():
    """``method`` must be one of ``ALLOCATORS``; options outside the method's set are listed sorted."""
    args = ([1.0], [0], [1.0], [1.0], N0, R_MIN, [0.0])
    _raises("method: must be one of ('kkt', 'exact', 'sca'), got 'lp'", *args, "lp")
    _raises("options ['rho', 'tol'] not accepted by method 'kkt'", *args, tol=1.0, rho=0.5)
    _raises("options ['decay'] not accepted by method 'exact'", *args, "exact", decay=0.0)


def test_inputs_are_coerced_to_flat_float_arrays():
    """Numbers of any numeric type and shape are taken as flat float64 arrays: scalars (one link), a column
    ``[[g]]``, Python ints, Fractions and ints beyond int64 give the float result; every result array is
    float64 (one-link transmitters with integer budgets too: ``b = B_i`` is stored as a float)."""
    want = allocate_arrays([2.0], [0], [3.0], [1.0], N0, R_MIN, [1.0])
    same = [
        allocate_arrays(2.0, 0, 3.0, 1.0, N0, R_MIN, 1.0),
        allocate_arrays([[2.0]], [[0]], [[3.0]], [[1.0]], N0, R_MIN, [[1.0]]),
        allocate_arrays([2], [0], [3], [1], N0, R_MIN, [1]),
        allocate_arrays([Fraction(2)], [0], [Fraction(3)], [Fraction(1)], N0, R_MIN, [Fraction(1)]),
    ]
    for a in same:
        for f in ("bandwidth", "power", "rates", "base_bandwidth", "base_power", "min_power"):
            assert getattr(a, f).dtype == np.float64, f
            np.testing.assert_array_equal(getattr(a, f), getattr(want, f), err_msg=f)
        assert a.feasible.tolist() == want.feasible.tolist()
    big = allocate_arrays([10**20], [0], [3.0], [10**20], N0, R_MIN, [10**20])
    assert big.base_bandwidth.tolist() == [3.0] and big.feasible[0]


def test_no_links_gives_empty_arrays_and_feasible_idle_uavs():
    """Without links every per-link array is empty float64 and every UAV (here 3) has ``min_power`` 0,
    ``feasible`` True and ``has_links`` False."""
    a = allocate_arrays([], np.array([], dtype=int), [1.0, 2.0, 3.0], [1.0, 1.0, 1.0], N0, R_MIN, [])
    for f in ("bandwidth", "power", "rates", "base_bandwidth", "base_power"):
        assert getattr(a, f).shape == (0,) and getattr(a, f).dtype == np.float64, f
    assert a.min_power.tolist() == [0.0, 0.0, 0.0]
    assert a.feasible.tolist() == [True, True, True] and a.has_links.tolist() == [False, False, False]
    assert a.method == "kkt" and a.messages == () and a.iterations == 0


# ---------------------------------------------------------------------------------------------- paths
def _assert_equal_to_reference(a, g, tx, b_max, p_max, loads) -> None:
    (b_fin, p_fin, r_fin, b, p), (mins, oks) = _scalar_reference(g, tx, b_max, p_max, loads)
    for f, want in zip(
        ("bandwidth", "power", "rates", "base_bandwidth", "base_power"), (b_fin, p_fin, r_fin, b, p)
    ):
        np.testing.assert_array_equal(getattr(a, f), want, err_msg=f)
    np.testing.assert_array_equal(a.min_power[np.unique(tx)], mins)
    np.testing.assert_array_equal(a.feasible[np.unique(tx)], oks)


def _interleaved(seed: int, n_links: int, n_uavs: int = 5):
    rng = np.random.default_rng(seed)
    tx = rng.integers(0, n_uavs, n_links)
    g = np.exp(rng.uniform(np.log(1e-2), np.log(1e3), n_links))
    b_max = rng.uniform(0.5, 20.0, n_uavs)
    p_max = np.exp(rng.uniform(np.log(1e-3), np.log(1.0), n_uavs))
    loads = np.where(rng.random(n_links) < 0.5, rng.uniform(0, 10, n_links), 0.0)
    return g, tx, b_max, p_max, loads


@pytest.mark.parametrize("seed", [0, 1, 2])
def test_up_to_small_links_the_result_is_allocate_scalar_in_link_order(seed):
    """Up to and including ``_SMALL_LINKS`` = 96 directed links, ``allocate_arrays`` (kkt) returns exactly
    :func:`allocate_scalar` on the links grouped by transmitter in their given order (a stable sort: the
    links of one transmitter keep their relative order, whatever the interleaving), bit for bit; 96
    interleaved links of 5 UAVs."""
    assert ala._SMALL_LINKS == 96
    g, tx, b_max, p_max, loads = _interleaved(seed, 96)
    a = allocate_arrays(g, tx, b_max, p_max, N0, R_MIN, loads)
    _assert_equal_to_reference(a, g, tx, b_max, p_max, loads)


@pytest.mark.parametrize("seed", [0, 1])
def test_above_small_links_the_numpy_path_meets_the_kkt_conditions(seed):
    """Above 96 links (here 120 over 6 UAVs, some infeasible) the numpy path solves the same problem: each
    feasible transmitter spends its whole band (``sum b = B_i`` to 1e-13), has equal marginal power
    ``-pmin'(b)`` on its links (stationarity, 1e-9), ``rates >= R_min`` and ``sum p = P_i`` after the
    residual (its data links take ``P_i - sum pmin``); an infeasible one spends exactly ``P_i``; and it agrees
    with the plain-float path on the same links to 1e-12."""
    g, tx, b_max, p_max, loads = _interleaved(seed, 120, 6)
    loads[np.flatnonzero(tx == 0)[0]] = 1.0  # UAV 0 has a data link
    a = allocate_arrays(g, tx, b_max, p_max, N0, R_MIN, loads)
    assert a.has_links.all() and not a.feasible.all() and a.feasible.any()
    slope = -pmin_derivative(a.base_bandwidth, g, N0, R_MIN)
    for i in range(6):
        mine, data = tx == i, np.any(loads[tx == i] > 0)
        assert np.sum(a.base_bandwidth[mine]) == pytest.approx(b_max[i], rel=1e-13)
        if a.feasible[i]:
            np.testing.assert_allclose(slope[mine], slope[mine][0], rtol=1e-9)
            assert np.all(a.rates[mine] >= R_MIN * (1 - 1e-12))
            assert np.sum(a.base_power[mine]) == pytest.approx(a.min_power[i], rel=1e-13)
            assert np.sum(a.power[mine]) == pytest.approx(p_max[i] if data else a.min_power[i], rel=1e-12)
        else:
            assert np.sum(a.power[mine]) == pytest.approx(p_max[i], rel=1e-13)
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ala, "_SMALL_LINKS", 10**6)
        plain = allocate_arrays(g, tx, b_max, p_max, N0, R_MIN, loads)
    assert plain.messages == a.messages
    for f in ("bandwidth", "power", "base_bandwidth", "base_power", "min_power"):
        np.testing.assert_allclose(getattr(a, f), getattr(plain, f), rtol=1e-12, err_msg=f)


def test_eps_option_damps_the_residual_share():
    """eq. eqResidualDistribution: ``Delta p = P_res w / (sum w + eps)``. Two links of UAV 0 with g = 1 on
    B = 2 MHz: the equal split b = 1, ``p = 0.018 (2^0.1 - 1)`` = 1.29192e-3 W each; only link 0 carries data
    (D = 1: w = 1), P = 1 W. With ``eps = 1`` link 0 gets half of ``P_res = 1 - 2p``: ``p0 = p + (1 - 2p) / 2
    = 0.5`` W; with ``eps = 0`` all of it: ``p0 = 1 - p`` = 0.998708 W; link 1 keeps ``p``. Both paths."""
    p = N0 * math.expm1(LN2 * R_MIN)
    assert p == pytest.approx(1.29192e-3, rel=1e-5)
    args = ([1.0, 1.0], [0, 0], [2.0], [1.0], N0, R_MIN, [1.0, 0.0])
    for small in (96, 0):
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(ala, "_SMALL_LINKS", small)
            half, full = allocate_arrays(*args, eps=1.0), allocate_arrays(*args, eps=0.0)
        np.testing.assert_allclose(half.power, [0.5, p], rtol=1e-14)
        np.testing.assert_allclose(full.power, [1.0 - p, p], rtol=1e-14)
        np.testing.assert_allclose(half.bandwidth, [1.0, 1.0], rtol=1e-15)
        np.testing.assert_allclose(half.rates[0], math.log2(1.0 + 0.5 / N0), rtol=1e-14)


def test_zero_eps_without_data_links_leaves_the_base_allocation(vector):
    """With ``eps = 0`` a transmitter whose links carry no data divides ``0 / 0`` only in the masked-out
    branch: its links keep ``b = B_i / 2``, ``p = pmin(b)`` (finite, no warning), while UAV 1's data link
    takes all of its residual power ``P_1 - pmin(B_1)`` (one link: ``p = P_1 = 1`` W)."""
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        a = allocate_arrays(
            [1.0, 1.0, 2.0], [0, 0, 1], [2.0, 1.0], [1.0, 1.0], N0, R_MIN, [0.0, 0.0, 3.0], eps=0.0
        )
    p0 = N0 * math.expm1(LN2 * R_MIN)
    np.testing.assert_allclose(a.bandwidth, [1.0, 1.0, 1.0], rtol=1e-15)
    np.testing.assert_allclose(a.power, [p0, p0, 1.0], rtol=1e-14)
    np.testing.assert_array_equal(a.power[:2], a.base_power[:2])
    np.testing.assert_allclose(a.rates[:2], [R_MIN, R_MIN], rtol=1e-13)


def test_budget_equal_to_the_minimum_power_is_feasible(vector):
    """Feasible means ``sum pmin <= P_i`` (with equality): g = 1, B = 1 needs ``pmin(1) = 0.018 (2^0.1 - 1)``
    = 1.29192e-3 W; with exactly that ``p_max`` the transmitter is feasible, has no residual power and sends
    at ``R_min``; 1e-12 less is infeasible."""
    mp = allocate_arrays([1.0], [0], [1.0], [1.0], N0, R_MIN, [1.0]).min_power[0]
    assert mp == pytest.approx(N0 * math.expm1(LN2 * R_MIN), rel=1e-15)
    a = allocate_arrays([1.0], [0], [1.0], [mp], N0, R_MIN, [1.0])
    assert a.feasible[0] and a.messages == () and a.power[0] == mp
    assert a.rates[0] == pytest.approx(R_MIN, rel=1e-13)
    below = allocate_arrays([1.0], [0], [1.0], [mp * (1.0 - 1e-12)], N0, R_MIN, [1.0])
    assert not below.feasible[0] and below.messages[0].startswith("UAV 0: infeasible")


def test_minimum_power_in_log_space_is_exact_across_regimes(vector):
    """``pmin(B) = (N0 / g) B (e^u - 1)``, ``u = ln2 R_min / B``, is formed as ``exp(ln(N0 / g) + ln B +
    ln(e^u - 1))`` with ``ln(e^u - 1) = u + ln(1 - e^-u)`` above u = 30: one-link transmitters (b = B) with u
    from 1e-3 to 100 (30.05 and 30.5 just past the switch, where ``e^-u`` ~ 1e-13 still counts) match
    ``c B expm1(u)`` in plain floats to 2e-14."""
    us = np.array([1e-3, 0.5, 5.0, 29.9, 30.05, 30.5, 33.0, 60.0, 100.0])
    b_max = LN2 * R_MIN / us
    n = len(us)
    a = allocate_arrays(np.full(n, 1e6), np.arange(n), b_max, np.full(n, 1e40), N0, R_MIN, np.zeros(n))
    want = [N0 / 1e6 * b * math.expm1(LN2 * R_MIN / b) for b in b_max.tolist()]
    np.testing.assert_array_equal(a.base_bandwidth, b_max)
    np.testing.assert_allclose(a.base_power, want, rtol=2e-14)
    np.testing.assert_allclose(a.min_power, want, rtol=2e-14)


def test_extreme_budgets_raise_no_floating_point_warnings():
    """The log-space powers never warn: a band so narrow that ``e^u`` overflows (u = 720: pmin = 8.5e305 W
    at g = 10, infeasible at P = 1 W: the plain-float path overflows and hands over; the power is scaled to
    P), a zero power budget (``ln 0``, numpy path) and ``u`` ~ 7e-19 (``1 - e^-u`` = 0 in the unused
    branch)."""
    b720 = LN2 * R_MIN / 720.0
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        big = allocate_arrays([10.0], [0], [b720], [1.0], N0, R_MIN, [1.0])
        with pytest.MonkeyPatch.context() as mp:
            mp.setattr(ala, "_SMALL_LINKS", 0)
            zero = allocate_arrays([2.0, 3.0], [0, 0], [10.0], [0.0], N0, R_MIN, [1.0, 0.0])
            tiny = allocate_arrays([1.0], [0], [1.0], [1.0], N0, 1e-18, [1.0])
    log_pmin = math.log(N0 / 10.0) + math.log(b720) + 720.0
    assert big.min_power[0] == pytest.approx(math.exp(log_pmin), rel=1e-12) and big.min_power[0] > 8e305
    assert not big.feasible[0] and big.power[0] == pytest.approx(1.0, rel=1e-15)
    assert big.rates[0] == pytest.approx(b720 * math.log2(1.0 + 10.0 / (N0 * b720)), rel=1e-13)
    assert not zero.feasible[0] and zero.power.tolist() == [0.0, 0.0] and zero.rates.tolist() == [0.0, 0.0]
    assert tiny.feasible[0] and tiny.base_power[0] == pytest.approx(N0 * LN2 * 1e-18, rel=1e-12)


def test_exact_residual_bandwidth_goes_to_the_data_links():
    """``exact`` leaves ``B_i - sum b`` ~1e-9 B_i (solver tolerance, ``sum b <= B_i``); eq.
    eqResidualDistribution hands it to the data links, so the final bandwidths fill every budget to 1e-15."""
    rng = np.random.default_rng(0)
    tx, g, b_max = rng.integers(0, 3, 8), np.exp(rng.uniform(-3, 5, 8)), rng.uniform(1, 10, 3)
    loads = np.where(rng.random(8) < 0.6, rng.uniform(0, 5, 8), 0.0)
    a = allocate_arrays(g, tx, b_max, np.full(3, 10.0), N0, R_MIN, loads, "exact")
    assert a.method == "exact" and a.feasible.all()
    base, final = np.bincount(tx, a.base_bandwidth, 3), np.bincount(tx, a.bandwidth, 3)
    assert np.all(base <= b_max) and np.any(base < b_max * (1 - 1e-12))
    np.testing.assert_allclose(final, b_max, rtol=1e-15)
    np.testing.assert_array_equal(a.bandwidth[loads == 0], a.base_bandwidth[loads == 0])


# ---------------------------------------------------------------------------------------------- sca
SCA = ([1.0, 1e3, 2.0, 5.0, 0.5], [0, 0, 1, 1, 2], [2.0, 4.0, 1.0], [1.0, 1.0, 1.0], N0, R_MIN, [1.0] * 5)


def test_sca_options_are_checked_and_used():
    """``sca`` takes ``0 < rho <= 1`` (1 is allowed), ``max_iter >= 1``, ``tol > 0``, ``decay >= 0``, and
    names the offending options. ``tol = 1`` stops after the first LP (its change ``max |db| / B_i`` < 1);
    ``decay`` defaults to 0, the paper's constant damping: the same iterates as ``decay = 0`` (bit for bit),
    not those of ``decay = 1`` (``rho_q = rho / (1 + q - 1)`` from the second step on)."""
    for bad in ({"rho": 1.5}, {"rho": 0.0}, {"tol": 0.0}, {"max_iter": 0}, {"decay": -1.0}):
        msg = f"sca options: need 0 < rho <= 1, max_iter >= 1, tol > 0, decay >= 0; {bad}"
        _raises(msg, *SCA, "sca", **bad)
    assert allocate_arrays(*SCA, "sca", rho=1.0, max_iter=1).method == "sca"
    assert allocate_arrays(*SCA, "sca", tol=1.0).iterations == 1
    default, const, decayed = (
        allocate_arrays(*SCA, "sca", max_iter=4, **kw) for kw in ({}, {"decay": 0.0}, {"decay": 1.0})
    )
    np.testing.assert_array_equal(default.base_bandwidth, const.base_bandwidth)
    assert default.messages == const.messages and default.iterations == const.iterations == 4
    assert not np.array_equal(default.base_bandwidth, decayed.base_bandwidth)


def test_sca_reports_the_links_raised_to_pmin():
    """sca's powers are ``max(p_lin, pmin(b))`` with ``p_lin`` its tangent at the kept iterate (below
    ``pmin`` by convexity); the report counts the links raised by more than 1e-12 p_lin and sums the raise:
    after 4 LPs, 4 of 5 links (UAV 1's second link by 3.7e-7 W on 1.9e-6 W; not UAV 2's single link, which
    keeps its start ``b = B``: raised by exactly 0), recomputed here from :func:`sca_bandwidth`."""
    a = allocate_arrays(*SCA, "sca", max_iter=4)
    g, tx = np.array(SCA[0]), np.array(SCA[1])
    sg = alk.Segments(tx, np.array(SCA[2]), np.array(SCA[3]))
    b, p_lin, it, _ = alc.sca_bandwidth(g, sg, N0, R_MIN, 0.5, 4, 1e-6, 0.0)
    short = pmin(b, g, N0, R_MIN) - p_lin
    assert it == 4 and short[4] == 0.0 and 0 < short[1] < 1e-12 / p_lin[1] and np.all(short >= 0)
    np.testing.assert_array_equal(a.base_bandwidth, b)
    np.testing.assert_allclose(a.base_power, pmin(b, g, N0, R_MIN), rtol=1e-14)
    assert a.messages[-1] == f"sca: p <- max(p, pmin(b)) raised 4 of 5 links (+{short.sum():.3e} W)"
    assert a.messages[-1] == "sca: p <- max(p, pmin(b)) raised 4 of 5 links (+7.864e-06 W)"


def test_kkt_fallback_on_the_numpy_path_keeps_its_message_and_zero_iterations(vector):
    """A failed ``sca`` (its first LP is infeasible at P = 1e-9 W) falls back to kkt on the numpy path as on
    the plain-float one: method ``kkt``, 0 iterations, the fallback message first, then the infeasibility
    report, and the same allocation."""
    args = ([2.0, 3.0], [0, 0], [10.0], [1e-9], N0, R_MIN, [1.0, 0.0])
    z = allocate_arrays(*args, "sca")
    assert z.method == "kkt" and z.iterations == 0 and len(z.messages) == 2
    assert z.messages[0] == (
        "sca: solver failed (SolverFailure: sca iteration 1: Clarabel status 'infeasible'); fell back to kkt"
    )
    assert z.messages[1].startswith("UAV 0: infeasible, minimum power ")
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(ala, "_SMALL_LINKS", 96)
        small = allocate_arrays(*args, "sca")
    assert small.messages == z.messages and small.iterations == 0
    np.testing.assert_allclose(z.power, small.power, rtol=1e-13)
