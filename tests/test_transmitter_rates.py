"""Pinned rules of the transmitter-level ``kkt`` rates (``physics.allocation.incremental.TransmitterRates``):
per transmitter and per set of sensed tasks, the same numbers as ``allocate`` on the whole decision, on each
of its paths (plain floats, numpy, and the per-call ``allocate`` fallback), from single calls, from
``many`` (keys as split rows) and from ``many_masks`` (keys as bit masks over the pending tasks).

Each test states one rule with numbers and fails if that rule is changed (the mutants of the mutation run,
``make mutation``).
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

from dualgraph import generate_scenario
from dualgraph.baselines.oracle import STRONG_RULE
from dualgraph.physics.allocation import allocate
from dualgraph.physics.allocation.incremental import TransmitterRates
from dualgraph.physics.decision import Decision, pending_loads
from dualgraph.physics.scenario import UAV, Link, Params, Scenario, Task
from dualgraph.physics.timeline.batch import RuleTable


# ---------------------------------------------------------------------------------------------- helpers
def _rows(sc: Scenario, topo, rng: np.random.Generator) -> list[list[tuple]]:
    """Split rows ``rows[m][i]`` that load the links unevenly: a first entry to a neighbour, the same
    neighbour again (``0.1 + 0.2`` of L: summed per entry in plain floats, as ``0 + 0.1 + 0.2`` by the split
    matrix), a stray part to a UAV that is not a neighbour (sent over no retained link: ignored) and a local
    part last."""
    n = sc.n_uavs
    nb = [sorted({b for a, b in topo if a == i} | {a for a, b in topo if b == i}) for i in range(n)]
    rows = []
    for _m in range(sc.n_tasks):
        per = []
        for i in range(n):
            if not nb[i]:
                per.append(((i, 1.0),))
                continue
            j, k = (int(v) for v in rng.choice(nb[i], 2))
            far = [u for u in range(n) if u != i and u not in nb[i]]
            stray = ((far[int(rng.integers(len(far)))], 0.05),) if far else ()
            x = float(rng.uniform(0.05, 0.3))
            per.append(((j, 0.1), (j, 0.2), *stray, (k, x), (i, 0.7 - x - 0.05 * len(stray))))
        rows.append(per)
    return rows


def _keys(rows, pending, tx, masks) -> list[tuple[int, list]]:
    return [
        (int(i), [(t, rows[t][int(i)]) for a, t in enumerate(pending) if int(mk) >> a & 1])
        for i, mk in zip(tx, masks, strict=True)
    ]


def _fallback_scenario() -> Scenario:
    """UAVs 0-2 fully linked (g_bar = 21.875, 10, 4); UAVs 3-4 on one weak link (g_bar = 1e-9) and UAV 4
    with B = 9.8e-5 MHz: its minimum power ``(N0 / g_bar) B (2^(R_min / B) - 1) = 1.8e7 * 9.8e-5 *
    (2^1020.4 - 1) ~ 1764 * 1.5e307 = 2.6e310`` overflows a float (> 1.8e308), so its plain-float base does
    not exist."""
    uavs = (
        UAV(pos=(0.0, 0.0)),
        UAV(pos=(10.0, 0.0), p_max=0.8, b_max=15.0),
        UAV(pos=(0.0, 10.0), p_max=0.5, b_max=20.0),
        UAV(pos=(500.0, 0.0)),
        UAV(pos=(500.0, 10.0), b_max=9.8e-5),
    )
    tasks = tuple(Task(center=(float(k), 0.0), data=d) for k, d in enumerate((10.0, 4.0, 6.0, 8.0)))
    links = (
        Link(0, 1, gain=25.0, los=0.875),
        Link(0, 2, gain=10.0, los=1.0),
        Link(1, 2, gain=4.0, los=1.0),
        Link(3, 4, gain=1e-9, los=1.0),
    )
    return Scenario(uavs=uavs, tasks=tasks, deps=(), links=links, params=Params(N0=0.018, R_min=0.1))


# ---------------------------------------------------------------------------------------------- tests
@pytest.mark.parametrize("n, m", [(4, 5), (20, 12)])
def test_rates_equal_allocate_with_repeated_and_stray_destinations(n, m):
    """``rates(decision, active)`` equals ``allocate(pending_loads(decision, active)).rates`` to the bit on
    allocate's plain-float path (N = 4) and numpy path (N = 20, > 96 directed links), also for split rows
    that name one neighbour twice (plain floats: ``0.1 L + 0.2 L``; numpy: ``(0 + 0.1 + 0.2) L``, e.g.
    ``3.0`` vs ``3.0000000000000004`` at L = 10) and send a part to a non-neighbour (no link: ignored)."""
    rng = np.random.default_rng(100 + n)
    sc = generate_scenario(rng, n, m, 0.5)
    topo, _ = STRONG_RULE.table(sc)
    tr = TransmitterRates(sc, topo)
    assert tr.path == ("arrays" if n == 20 else "scalar") and tr.compiled
    rows = _rows(sc, topo, rng)
    for _ in range(6):
        assign = rng.integers(0, n, m).tolist()
        dec = Decision(tuple(assign), tuple(topo), tuple(rows[t][i] for t, i in enumerate(assign)))
        active = sorted(rng.choice(m, size=int(rng.integers(1, m + 1)), replace=False).tolist())
        want = allocate(sc, pending_loads(dec, active)).rates
        assert tr.rates(dec, active) == want
        assert tr.rates(dec) == allocate(sc, dec).rates


@pytest.mark.parametrize("n, m", [(5, 5), (20, 12)])
def test_batches_equal_single_calls_in_any_order(n, m):
    """``many`` (keys as split rows) and ``many_masks`` (keys as bit masks over the pending tasks of a rule
    table) give each key's row exactly as ``transmitter`` does, whatever the order of the keys and whether
    a key was asked before (no state between calls; a returned row is a fresh array: writing into it
    changes no later answer). The first key senses tasks (its first entry loads a link); at N = 5 not all
    pairs are linked, so the stray parts of the rows name UAVs without a link (they load nothing)."""
    rng = np.random.default_rng(200 + n)
    sc = generate_scenario(rng, n, m, 0.5)
    topo, _ = STRONG_RULE.table(sc)
    tr = TransmitterRates(sc, topo)
    rows = _rows(sc, topo, rng)
    table = RuleTable(topo, rows)
    pending = sorted(rng.choice(m, size=m - 1, replace=False).tolist())
    tx = rng.integers(0, n, 30)
    masks = rng.integers(1, 1 << len(pending), 30)
    masks[[4, 9]] = 0  # transmitters sensing nothing
    keys = _keys(rows, pending, tx, masks)
    want = np.stack([tr.transmitter(i, r) for i, r in keys])
    assert keys[0][1] and len({r.tobytes() for r in want}) > 20  # the rows do depend on the keys
    got = tr.many(keys)
    assert np.array_equal(got, want)
    assert np.array_equal(tr.many_masks(tx, masks, pending, table.arrays), want)
    back = np.arange(30)[::-1]
    assert np.array_equal(tr.many([keys[q] for q in back]), want[back])
    assert np.array_equal(tr.many_masks(tx[back], masks[back], pending, table.arrays), want[back])
    got[:] = -1.0
    one = tr.transmitter(*keys[0])
    one[:] = -1.0
    assert np.array_equal(tr.many(keys[:5]), want[:5])
    assert np.array_equal(tr.transmitter(*keys[0]), want[0])


def test_batches_of_keys_without_entries():
    """Keys whose transmitters sense no task (no split entries at all) and empty key lists, as plain
    lists: each row is ``transmitter(i, [])`` (R_min = 0.1 Mbit/s on links without data), ``[0, N]`` for no
    keys."""
    rng = np.random.default_rng(7)
    sc = generate_scenario(rng, 4, 5, 0.5)
    topo, _ = STRONG_RULE.table(sc)
    tr = TransmitterRates(sc, topo)
    rows = _rows(sc, topo, rng)
    arrays = RuleTable(topo, rows).arrays
    want = np.stack([tr.transmitter(i, []) for i in range(4)])
    assert np.array_equal(tr.many([(i, []) for i in range(4)]), want)
    assert want[0, tr.out[0]] == pytest.approx(0.1, rel=1e-9)
    assert np.array_equal(tr.many_masks([0, 1, 2, 3], [0, 0, 0, 0], [0, 1, 2], arrays), want)
    assert tr.many_masks([], [], [0, 1, 2], arrays).shape == (0, 4)
    assert tr.many([]).shape == (0, 4)


def test_allocate_fallback_when_a_transmitter_has_no_plain_float_base():
    """A transmitter whose plain-float base overflows (see :func:`_fallback_scenario`) sends every call to
    ``allocate`` (path ``"allocate"``, nothing compiled): ``transmitter``, ``many`` and ``many_masks`` still
    give ``allocate``'s rates, key by key, with the loads of each key's own tasks only."""
    sc = _fallback_scenario()
    topo = ((0, 1), (0, 2), (1, 2), (3, 4))
    tr = TransmitterRates(sc, topo)
    assert tr.path == "allocate" and not tr.compiled
    rng = np.random.default_rng(3)
    rows = _rows(sc, topo, rng)
    table = RuleTable(topo, rows)
    pending = [0, 2, 3]
    tx = np.array([0, 1, 2, 0, 2, 1, 0, 3, 4, 2])
    masks = np.array([5, 3, 6, 2, 1, 7, 0, 3, 5, 7])
    keys = _keys(rows, pending, tx, masks)
    with np.errstate(over="ignore"):  # UAV 4's minimum power is inf in allocate's numpy path
        want = np.stack([tr.transmitter(i, r) for i, r in keys])
        for (i, r), row in zip(keys, want, strict=True):
            assign = [i] * 4
            split = [((i, 1.0),)] * 4
            for t, s in r:
                split[t] = s
            rates = allocate(sc, Decision(tuple(assign), topo, tuple(split))).rates
            assert row.tolist() == [rates.get((i, j), 0.0) for j in range(5)]
        assert np.array_equal(tr.many(keys), want)
        assert np.array_equal(tr.many_masks(tx, masks, pending, table.arrays), want)
        dec = Decision((0, 1, 0, 2), topo, tuple(rows[t][i] for t, i in enumerate((0, 1, 0, 2))))
        assert tr.rates(dec, (0, 3)) == allocate(sc, pending_loads(dec, (0, 3))).rates
    assert len({r.tobytes() for r in want[[0, 3, 6]]}) == 3  # UAV 0's rates follow its loads


def test_parameters_that_allocate_rejects_are_rejected_per_transmitter():
    """R_min = 0 (outside the scenario range): ``allocate`` raises ValueError (it needs r_min > 0), so on
    > 96 directed links (49 links of N = 20) TransmitterRates takes no numpy shortcut (path ``"allocate"``)
    and ``transmitter`` raises the same error instead of giving numbers."""
    sc = generate_scenario(np.random.default_rng(19), 20, 10, 0.5)
    bad = dataclasses.replace(sc, params=Params(N0=sc.params.N0, R_min=0.0))
    topo = tuple(sc.candidate_pairs[:49])
    tr = TransmitterRates(bad, topo)
    assert tr.path == "allocate"
    i, j = topo[0]
    with pytest.raises(ValueError, match="r_min"):
        allocate(bad, Decision((i,) * 10, topo, (((j, 1.0),),) * 10))
    with pytest.raises(ValueError, match="r_min"):
        tr.transmitter(i, [(0, ((j, 1.0),))])


@pytest.mark.parametrize("n", [5, 20])
def test_many_masks_needs_one_mask_per_key(n):
    """Transmitters and masks are paired one to one on every path (the compiled gather reads ``masks[q]``
    for each ``tx[q]``): 3 keys with 4 masks, or 3 with 2, are a ValueError naming ``masks`` — on the
    plain-float path (N = 5) as on the numpy one (N = 20)."""
    sc = generate_scenario(np.random.default_rng(21), n, 6, 0.5)
    topo, rows = STRONG_RULE.table(sc)
    tr = TransmitterRates(sc, topo)
    assert tr.path == ("arrays" if n == 20 else "scalar")
    for masks in ([1, 2, 3, 1], [1, 2]):
        with pytest.raises(ValueError, match="masks: one mask per transmitter expected"):
            tr.many_masks(np.array([0, 1, 2]), np.array(masks), range(6), RuleTable(topo, rows).arrays)
