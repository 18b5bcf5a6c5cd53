"""Pinned rules of the timeline (docs/design.md#timeline, docs/design.md#environment), each on a hand-worked
instance at its boundary.

Every test here states one rule and the numbers it implies; each one fails if that rule is changed in
``dualgraph.physics.timeline`` (the mutants of the mutation run, ``make mutation``).
"""

from __future__ import annotations

import math

import pytest

from dualgraph import UAV, Decision, Link, Params, Scenario, Task, Timeline, simulate
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.timeline import flight_time, waypoint
from dualgraph.physics.timeline.simulate import check_rates, parse_rates


def _uav(x, y, f=8.0, v=10.0, a=4.0):
    return UAV(pos=(x, y), sense_rate=8.0, p_max=1.0, b_max=20.0, cpu_freq=f, kappa=1.0, v_max=v, a_max=a)


def _task(x, y, deadline=40.0, weight=1.0, data=8.0, radius=0.0):
    return Task(center=(x, y), radius=radius, data=data, cycles_per_bit=1.0, weight=weight, deadline=deadline)


def _scenario(uavs, tasks, deps=(), links=()):
    return Scenario(
        uavs=tuple(uavs), tasks=tuple(tasks), deps=tuple(deps), links=tuple(links), params=Params()
    )


# ---------------------------------------------------------------- flight


@pytest.mark.parametrize(
    ("dist", "expected"),
    [
        (0.0, 0.0),
        (0.5, 2.0 * math.sqrt(0.125)),  # short hops too: 0.707 s (not 0.5 / 10)
        (1.0, 1.0),  # 2 sqrt(1 / 4)
        (10.0, 2.0 * math.sqrt(2.5)),  # below v^2 / 2a = 12.5: a triangle
        (20.0, 2.0 * math.sqrt(5.0)),  # in [v^2 / 2a, v^2 / a) = [12.5, 25): still a triangle (peak 8.94 m/s)
        (25.0, 5.0),  # at v^2 / a the two forms meet: 2 sqrt(25 / 4) = 25 / 10 + 10 / 4 = 5
        (40.0, 6.5),  # above: cruise at v_max, 40 / 10 + 10 / 4
    ],
)
def test_trapezoid_flight_time_switches_at_v_squared_over_a(dist, expected):
    """Rest-to-rest flight with acceleration a = 4 m/s^2 and top speed v = 10 m/s: the UAV reaches v_max only
    if ``dist >= v^2 / a = 25 m`` (accelerating to v and braking from it takes v^2 / 2a each); then
    ``T = dist / v + v / a``, else the triangle ``T = 2 sqrt(dist / a)``. 20 m: 2 sqrt(5) = 4.472 s (a
    threshold of v^2 / 2a would give 20/10 + 10/4 = 4.5 s)."""
    assert flight_time(dist, 10.0, 4.0, "trapezoid") == pytest.approx(expected, rel=1e-12, abs=1e-15)
    assert flight_time(dist, 10.0, 4.0, "constant") == pytest.approx(dist / 10.0, rel=1e-12, abs=1e-15)


def test_trapezoid_flight_model_in_the_engine():
    """UAV0 at (0, 0), v = 10, a = 4; task at (20, 0), radius 0, L = 8 Mbit, rho = 8 -> sense 1 s; c = 1,
    f = 8 -> compute 1 s. Trapezoid: fly 2 sqrt(5) = 4.4721 s, C^sen = 5.4721, F = 6.4721. Constant: fly 2 s,
    F = 4."""
    sc = _scenario([_uav(0, 0)], [_task(20, 0)])
    dec = Decision(assign=(0,), topology=(), split=(((0, 1.0),),))
    trap = simulate(sc, dec, rates={}, flight_model="trapezoid")
    assert trap.fly_time[0] == pytest.approx(2.0 * math.sqrt(5.0), rel=1e-12)
    assert trap.sensing_done[0] == pytest.approx(1.0 + 2.0 * math.sqrt(5.0), rel=1e-12)
    assert trap.finish[0] == pytest.approx(2.0 + 2.0 * math.sqrt(5.0), rel=1e-12)
    const = simulate(sc, dec, rates={})
    assert const.finish[0] == pytest.approx(4.0, rel=1e-12)


# ---------------------------------------------------------------- blocks


@pytest.mark.parametrize(
    ("uav", "split", "rates"),
    [
        (0, ((0, 1.0), (1, 0.0)), {(0, 1): 4.0, (1, 0): 4.0}),  # an explicit zero to a neighbour
        (0, ((0, 1.0), (2, 0.0)), {(0, 1): 4.0, (1, 0): 4.0}),  # ... and to a UAV without a link (no rate)
        (1, ((0, 0.0), (1, 1.0)), {(0, 1): 4.0, (1, 0): 4.0}),  # a zero before the kept entry
    ],
)
def test_zero_split_entries_make_no_block(uav, split, rates):
    """Only entries ``x_jim > 0`` become compute blocks. The sensing UAV senses task 0 where it stands (fly
    0, sense 8 / 8 = 1 s) and keeps everything: one block (j = itself, D = 8, arrival 1, start 1, finish
    1 + 8 / 8 = 2). A zero entry adds no block, no transmission (no rate needed for UAV2, which has no link)
    and no time. The reference simulator follows the same rule."""
    from dualgraph.physics.timeline.reference import simulate_reference

    task = _task(50.0 * uav, 0)
    sc = _scenario([_uav(0, 0), _uav(50, 0), _uav(100, 0)], [task], links=[Link(0, 1, 1.0, 1.0)])
    dec = Decision(assign=(uav,), topology=((0, 1),), split=(split,))
    out = simulate(sc, dec, rates=rates)
    assert out.blocks[0] == ((uav, 8.0, 1.0, 1.0, 2.0),)
    assert out.finish == (2.0,) and out.makespan == 2.0
    ref = simulate_reference(sc, dec, rates)
    assert ref["blocks"][0] == [(uav, 8.0, 1.0, 1.0, 2.0)] and ref["finish"] == [2.0]


# ---------------------------------------------------------------- deadlines


@pytest.mark.parametrize(("deadline", "on_time"), [(2.0, True), (math.nextafter(2.0, 0.0), False)])
def test_task_finishing_exactly_at_its_deadline_is_on_time(deadline, on_time):
    """Eq. eqCompletionIndicatorSystemEn: ``chi_m = 1`` iff ``F_m <= deadline``. F = 0 + 8 / 8 (sense) +
    8 * 1 / 8 (compute) = 2.0 exactly: on time with deadline 2.0, late with the float just below it."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0, deadline=deadline)])
    out = simulate(sc, Decision(assign=(0,), topology=(), split=(((0, 1.0),),)), rates={})
    assert out.finish == (2.0,)
    assert out.on_time == (on_time,) and out.n_success == int(on_time)
    assert out.weighted_success == (1.0 if on_time else 0)


# ---------------------------------------------------------------- decision epochs
# (docs/design.md#environment)


def test_sensing_start_exactly_at_a_completion_is_still_decided_there():
    """A decision epoch is a completion time ``t`` at which some task has not started sensing; a task whose
    sensing would start exactly at ``t`` is still pending, so the policy can re-decide it.

    Task 0 by UAV0 (at its centre): sense 1 s, compute 8 / 8 = 1 s, F0 = 2. Task 1 (after task 0) at (0, 0)
    too: ready 2, UAV0 free since 1 -> it would start at S1 = 2 = F0. So the run stops at the epoch t = 2
    with task 1 unstarted; re-assigning it to UAV1 (at (30, 0)) then holds: fly 30 / 10 = 3, S1 = 2,
    C1 = 2 + 3 + 1 = 6, F1 = 7, task 1 decided at epoch 1."""
    sc = _scenario([_uav(0, 0), _uav(30, 0)], [_task(0, 0), _task(0, 0)], deps=[(0, 1)])
    tl = Timeline(sc)
    tl.apply((0, 0), (((0, 1.0),), ((0, 1.0),)), [[0.0, 0.0], [0.0, 0.0]])
    assert tl.run(stop_at_epoch=True) is False
    assert tl.now == 2.0 and tl.epoch == 1 and tl.unstarted == [1]
    tl.apply((0, 1), (((0, 1.0),), ((1, 1.0),)), [[0.0, 0.0], [0.0, 0.0]])
    assert tl.run(stop_at_epoch=True) is True
    out = tl.outcome()
    assert out.sensing_uav == (0, 1) and out.epoch == (0, 1)
    assert out.start == (0.0, 2.0) and out.sensing_done == (1.0, 6.0) and out.finish == (2.0, 7.0)


def test_simultaneous_completions_make_one_epoch():
    """Tasks finishing at the same instant give one decision epoch, not one per task.

    UAV0 and UAV1 each sense a task where they stand (1 s) and compute it (1 s): F0 = F1 = 2. Task 2 needs
    both and is pending at t = 2. One epoch at t = 2 (epoch counter 1), then the run ends: task 2 by UAV0
    starts at 2, senses until 3, computes until 4."""
    sc = _scenario([_uav(0, 0), _uav(30, 0)], [_task(0, 0), _task(30, 0), _task(0, 0)], deps=[(0, 2), (1, 2)])
    tl = Timeline(sc)
    decision = ((0, 1, 0), (((0, 1.0),), ((1, 1.0),), ((0, 1.0),)), [[0.0, 0.0], [0.0, 0.0]])
    tl.apply(*decision)
    stops = []
    while not tl.run(stop_at_epoch=True):
        stops.append((tl.now, tl.epoch))
        tl.apply(*decision)
    assert stops == [(2.0, 1)]
    out = tl.outcome()
    assert out.epoch == (0, 0, 1) and out.start[2] == 2.0 and out.finish == (2.0, 2.0, 4.0)


# ---------------------------------------------------------------- the compute stage fed from outside


def test_compute_until_includes_blocks_arriving_exactly_at_t():
    """:meth:`Timeline.compute_until` computes every block that arrives *by* ``t`` (``arrival <= t``).

    Task 0 sensed outside the engine, done at 1.0, one block to UAV0 arriving at 1.0 with 0.5 s of compute
    (and a block of task 1 arriving at 1.25). ``compute_until(1.0)`` computes the first: F0 = 1.5 is known;
    task 1's block waits for ``compute_until(1.25)`` and then queues behind it (FCFS): F1 = 1.5 + 0.5 = 2."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0), _task(0, 0)])
    tl = Timeline(sc)
    tl.sensed(0, 1.0, [(1.0, 0, 8.0, 0.5)])
    tl.sensed(1, 1.0, [(1.25, 0, 8.0, 0.5)])
    tl.compute_until(1.0)
    assert tl.finish == [1.5, None] and tl.is_done_by(0, 1.5) and not tl.is_done_by(0, 1.4)
    tl.compute_until(1.25)
    assert tl.finish == [1.5, 2.0]  # FCFS: UAV0 busy until 1.5, then 0.5 s


# ---------------------------------------------------------------- what-if runs: holding tasks back


def test_excluded_task_never_starts_and_include_releases_it():
    """:meth:`Timeline.exclude` holds unstarted tasks back (they never start, so neither do their
    successors); :meth:`Timeline.include` undoes it, ready when their predecessors finished.

    UAV0 at the centre of three tasks (each: sense 1 s, compute 1 s); task 1 after task 0, task 2
    independent. Holding back {0}: task 2 runs [0, 1] + [1, 2]; tasks 0 and 1 never start. Then include
    {0}: S0 = max(now = 2, ready 0) = 2, F0 = 4; task 1 ready at 4: S1 = 4, F1 = 6."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0), _task(0, 0), _task(0, 0)], deps=[(0, 1)])
    tl = Timeline(sc)
    tl.apply((0, 0, 0), (((0, 1.0),),) * 3, [[0.0]])
    tl.exclude(set())  # nothing held back: no change
    tl.exclude({0})
    assert tl.run() is True
    assert tl.start == [None, None, 0.0] and tl.finish == [None, None, 2.0] and tl.unstarted == [1]
    tl.include(set())
    tl.include({0})
    assert tl.unstarted == [0, 1] and tl.ready == [0.0, None, 0.0]
    assert tl.run() is True
    assert tl.start == [2.0, 4.0, 0.0] and tl.finish == [4.0, 6.0, 2.0]


def test_include_of_a_successor_after_its_predecessor_finished():
    """A held-back successor whose predecessors all finished meanwhile is ready at their last finish.
    Task 1 after task 0 (UAV0, each sense 1 s + compute 1 s): holding back {1}, task 0 ends at F0 = 2 and
    the run ends; include {1}: ready[1] = 2, S1 = 2, F1 = 4."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0), _task(0, 0)], deps=[(0, 1)])
    tl = Timeline(sc)
    tl.apply((0, 0), (((0, 1.0),),) * 2, [[0.0]])
    tl.exclude({1})
    assert tl.run() is True and tl.finish == [2.0, None] and tl.ready == [0.0, None]
    tl.include({1})
    assert tl.ready == [0.0, 2.0] and tl.unstarted == [1]
    assert tl.run() is True and tl.start == [0.0, 2.0] and tl.finish == [2.0, 4.0]


# ---------------------------------------------------------------- the Outcome and its JSON form


def test_outcome_statistics_and_json_form():
    """The §9 Outcome JSON form and the per-UAV statistics on a hand-worked run (f = 8 GHz, c = 1).

    Task 0 (weight 2) by UAV0 at its centre: sense [0, 1]; half (4 Mbit) local [1, 1.5], half to UAV1 at
    R = 4 Mbit/s: arrives 2, computed [2, 2.5]: F0 = 2.5. Task 1 (L = 16, deadline 4) by UAV1 at its
    centre: sense [0, 2]; its block arrives at 2 too, after task 0's (ties: lower task index), so it waits:
    [2.5, 4.5], F1 = 4.5, late. Makespan 4.5, N_succ 1, weighted 2, mean F 3.5; sensing busy (1, 2),
    compute busy (0.5, 0.5 + 2), max queue (1, 2: two blocks at UAV1 at t = 2), split ratio 4 / 24."""
    sc = _scenario(
        [_uav(0, 0), _uav(100, 0)],
        [_task(0, 0, weight=2.0), _task(100, 0, deadline=4.0, data=16.0)],
        links=[Link(0, 1, 1.0, 1.0)],
    )
    dec = Decision(assign=(0, 1), topology=((0, 1),), split=(((0, 0.5), (1, 0.5)), ((1, 1.0),)))
    out = simulate(sc, dec, rates={(0, 1): 4.0, (1, 0): 4.0})
    assert out.sensing_busy == (1.0, 2.0) and out.compute_busy == (0.5, 2.5) and out.max_queue == (1, 2)
    assert out.split_ratio == pytest.approx(1 / 6, rel=1e-15)
    block = ("j", "data", "arrival", "start", "finish")
    assert out.to_dict() == {
        "makespan": 4.5,
        "n_success": 1,
        "weighted_success": 2.0,
        "mean_completion": 3.5,
        "tasks": [
            {
                "uav": 0,
                "start": 0.0,
                "sensing_done": 1.0,
                "finish": 2.5,
                "on_time": True,
                "epoch": 0,
                "blocks": [
                    dict(zip(block, (0, 4.0, 1.0, 1.0, 1.5))),
                    dict(zip(block, (1, 4.0, 2.0, 2.0, 2.5))),
                ],
            },
            {
                "uav": 1,
                "start": 0.0,
                "sensing_done": 2.0,
                "finish": 4.5,
                "on_time": False,
                "epoch": 0,
                "blocks": [dict(zip(block, (1, 16.0, 2.0, 2.5, 4.5)))],
            },
        ],
        "uavs": [
            {"sensing_busy": 1.0, "compute_busy": 0.5, "max_queue": 1},
            {"sensing_busy": 2.0, "compute_busy": 2.5, "max_queue": 2},
        ],
    }


# ---------------------------------------------------------------- the §9 rates list


def _rate(i, j, r):
    return {"i": i, "j": j, "rate": r}


def test_parse_rates_accepts_positive_rates():
    """``[{"i", "j", "rate"}]`` -> ``{(i, j): rate}``; any rate > 0 (also below 1 Mbit/s), UAV indices in
    ``[0, N)``."""
    assert parse_rates([_rate(0, 1, 0.5), _rate(1, 0, 2)], 2) == {(0, 1): 0.5, (1, 0): 2}
    assert parse_rates((), 2) == {}


@pytest.mark.parametrize(
    ("raw", "message"),
    [
        ([_rate(0, 1, 0)], "rates[0].rate: must be > 0, got 0"),
        ([_rate(0, 1, 1.0), _rate(1, 0, -1.0)], "rates[1].rate: must be > 0, got -1.0"),
        ([_rate(0, 1, "fast")], "rates[0].rate: must be a number, got 'fast'"),
        ([_rate(2, 1, 1.0)], "rates[0].i: must be < 2, got 2"),
        ([_rate(-1, 1, 1.0)], "rates[0].i: must be >= 0, got -1"),
        ([_rate(0, 2, 1.0)], "rates[0].j: must be < 2, got 2"),
        ([_rate(0, -1, 1.0)], "rates[0].j: must be >= 0, got -1"),
        ([_rate(0, 1, 1.0), _rate(0, 1, 2.0)], "rates[1]: duplicate rate for link (0, 1)"),
        ([{"i": 0, "j": 1}], "rates[0].rate: is required"),
        ([{**_rate(0, 1, 1.0), "snr": 3}], "rates[0].snr: unknown key (allowed: i, j, rate)"),
        ({"i": 0}, "rates: must be a list, got dict"),
    ],
)
def test_parse_rates_names_the_bad_entry(raw, message):
    """Bad input is a :class:`ValidationError` naming the entry and the reason (``"<field>: <reason>"``):
    rates must be > 0, indices integers in ``[0, N)``, one rate per directed link, exactly the keys
    ``i, j, rate``."""
    with pytest.raises(ValidationError) as err:
        parse_rates(raw, 2)
    assert str(err.value).startswith(message)
    assert err.value.field == message.split(": ")[0]


def test_parse_rates_field_name():
    """The field path starts with ``field_name`` (a rates list inside a larger file)."""
    with pytest.raises(ValidationError, match=r"^case\.rates\[0\]\.rate: must be > 0"):
        parse_rates([_rate(0, 1, 0.0)], 2, field_name="case.rates")


def test_include_before_the_predecessor_finished_waits_for_it():
    """Holding back task 1 (after task 0) and including it again before task 0 ran changes nothing: it
    becomes ready only when task 0 finishes (F0 = 2, then S1 = 2, F1 = 4)."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0), _task(0, 0)], deps=[(0, 1)])
    tl = Timeline(sc)
    tl.apply((0, 0), (((0, 1.0),),) * 2, [[0.0]])
    tl.exclude({1})
    tl.include({1})
    assert tl.ready == [0.0, None]
    assert tl.run() is True and tl.start == [0.0, 2.0] and tl.finish == [2.0, 4.0]


def test_sensed_task_without_blocks_finishes_when_sensed():
    """:meth:`Timeline.sensed` with no blocks: the task is done when sensed (``F = C^sen``) and releases its
    successors. Task 0 sensed until 1.5 outside the engine: F0 = 1.5, task 1 (after it) ready at 1.5."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0), _task(0, 0)], deps=[(0, 1)])
    tl = Timeline(sc)
    tl.sensed(0, 1.5, [])
    assert tl.sensing_done == [1.5, None] and tl.finish == [1.5, None] and tl.ready == [0.0, 1.5]
    tl.sensed(1, 3.0, [(3.25, 0, 8.0, 1.0)])
    assert tl.sensing_done == [1.5, 3.0] and tl.finish == [1.5, None]
    tl.compute_until(10.0)
    assert tl.finish == [1.5, 4.25] and tl.blocks[1] == [(0, 8.0, 3.25, 3.25, 4.25)]


def _two_uav_case():
    sc = _scenario([_uav(0, 0), _uav(50, 0), _uav(100, 0)], [_task(0, 0)], links=[Link(0, 1, 1.0, 1.0)])
    return sc, Decision(assign=(0,), topology=((0, 1),), split=(((0, 0.5), (1, 0.5)),))


@pytest.mark.parametrize(
    ("rates", "error", "message"),
    [
        ([((0, 1), 4.0)], TypeError, "rates: must be a mapping {(i, j): Mbit/s}, got list"),
        ({(0, 1, 2): 4.0}, ValidationError, "rates[(0, 1, 2)]: a key must be a pair (i, j) of UAV indices"),
        ({5: 4.0}, ValidationError, "rates[5]: a key must be a pair (i, j) of UAV indices"),
        ({(0, 2): 4.0}, ValidationError, "rates[(0, 2)]: (0, 2) is not a retained directed link"),
        ({(0, 1): 0.0}, ValidationError, "rates[(0, 1)]: must be a finite rate > 0, got 0.0"),
        ({(0, 1): -2}, ValidationError, "rates[(0, 1)]: must be a finite rate > 0, got -2"),
        ({(0, 1): math.inf}, ValidationError, "rates[(0, 1)]: must be a finite rate > 0, got inf"),
        ({(0, 1): "4"}, ValidationError, "rates[(0, 1)]: must be a finite rate > 0, got '4'"),
        ({(1, 0): 4.0}, ValidationError, "rates: missing rate for link (0, 1) carrying task 0's data"),
    ],
)
def test_check_rates_names_the_bad_rate(rates, error, message):
    """Given rates must be a mapping ``{(i, j): rate}`` of finite rates > 0 on retained directed links, with
    a rate on every link that carries data (task 0 sends half of its data from UAV0 to UAV1)."""
    sc, dec = _two_uav_case()
    with pytest.raises(error) as err:
        check_rates(sc, dec, rates)
    assert str(err.value) == message
    with pytest.raises(error):
        simulate(sc, dec, rates=rates)


def test_check_rates_accepts_a_valid_mapping():
    sc, dec = _two_uav_case()
    check_rates(sc, dec, {(0, 1): 0.5, (1, 0): 2})
    assert simulate(sc, dec, rates={(0, 1): 0.5}).finish == (9.5,)  # 4 Mbit at 0.5 Mbit/s: 1 + 8, + 0.5


def test_simulate_validates_and_allocates_by_default():
    """``simulate`` checks the decision unless ``validate=False`` and allocates with the named ``allocator``
    when no rates are given (an unknown allocator is an error)."""
    sc, dec = _two_uav_case()
    bad = Decision(assign=(3,), topology=((0, 1),), split=(((0, 1.0),),))
    with pytest.raises(ValidationError, match=r"^assign\[0\]"):
        simulate(sc, bad, rates={})
    with pytest.raises(ValueError, match="method"):
        simulate(sc, dec, allocator="fastest")
    auto = simulate(sc, dec)
    assert auto.finish == simulate(sc, dec, allocator="kkt").finish and auto.finish[0] > 1.5


# ---------------------------------------------------------------- waypoints, misuse, pauses


def test_waypoint_on_the_circle_and_at_the_centre():
    """``q_{i->m}``: the nearest point of the task circle, or the UAV's own position inside it (also on the
    circle, and at the centre of a radius-0 task). From (0, 0) to the circle of radius 2 around (10, 0):
    (8, 0), 8 m."""
    assert waypoint(0.0, 0.0, 10.0, 0.0, 2.0) == (8.0, 0.0, 8.0)
    assert waypoint(8.0, 0.0, 10.0, 0.0, 2.0) == (8.0, 0.0, 0.0)  # on the circle
    assert waypoint(5.0, 5.0, 5.0, 5.0, 0.0) == (5.0, 5.0, 0.0)  # at the centre of a point task


def test_run_and_outcome_refuse_out_of_order_calls():
    sc = _scenario([_uav(0, 0)], [_task(0, 0)])
    tl = Timeline(sc)
    with pytest.raises(RuntimeError, match=r"^Timeline\.run: call apply\(\) with a decision first$"):
        tl.run()
    tl.apply((0,), (((0, 1.0),),), [[0.0]])
    with pytest.raises(
        RuntimeError, match=r"^Timeline\.outcome: the run has not finished; call run\(\) until it"
    ):
        tl.outcome()


def test_paused_runs_resume_where_they_stopped():
    """``run(before=t)`` stops before the first event at or after t, ``run(until_finished=m)`` once F_m is
    known; calling ``run()`` again continues with the same events as one uninterrupted run. UAV0 senses
    tasks 0, 1, 2 where it stands (sense 1 s, compute 1 s each): S = (0, 1, 2), F = (2, 3, 4)."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0)] * 3)
    decision = ((0, 0, 0), (((0, 1.0),),) * 3, [[0.0]])
    whole = Timeline(sc)
    whole.apply(*decision)
    assert whole.run() is True
    assert whole.outcome().start == (0.0, 1.0, 2.0) and whole.outcome().finish == (2.0, 3.0, 4.0)
    tl = Timeline(sc)
    tl.apply(*decision)
    assert tl.run(before=0.0) is False and tl.start == [None, None, None]  # the first start is at 0
    assert tl.run(before=1.5) is False and tl.start == [0.0, 1.0, None] and tl.now == 1.0
    assert tl.run(until_finished=1) is False and tl.finish[1] == 3.0 and tl.start[2] == 2.0
    assert tl.run() is True and tl.outcome() == whole.outcome()


def test_pauses_at_coinciding_events():
    """Same three tasks as above. At t = 1 task 0's block arrives and task 1 starts sensing: sensing starts
    are committed before arrivals at the same instant, so ``run(until_finished=0)`` pauses with task 1
    started; ``run(before=1.0)`` pauses before both (events at ``before`` are not processed)."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0)] * 3)
    decision = ((0, 0, 0), (((0, 1.0),),) * 3, [[0.0]])
    tl = Timeline(sc)
    tl.apply(*decision)
    assert tl.run(before=1.0) is False and tl.start == [0.0, None, None] and tl.blocks[0] == []
    assert tl.run(until_finished=0) is False
    assert tl.start == [0.0, 1.0, None] and tl.finish == [2.0, None, None] and tl.now == 1.0
    assert tl.run() is True and tl.finish == [2.0, 3.0, 4.0]


def test_epoch_state_includes_arrivals_at_the_epoch_time():
    """At an epoch t every block arriving by t has been computed (the state the policy sees is complete at
    t); epochs are counted.

    UAV0 at (0, 0) senses task 0 [0, 1] and computes it [1, 2]: F0 = 2. UAV2 at (60, 0) senses task 1
    (16 Mbit) [0, 2]; its block arrives at 2 and is computed [2, 4]. UAV1 at (30, 0) senses task 2 (24 Mbit)
    [0, 3], computed [3, 6]. Task 3 (after 0, UAV1, 16 Mbit) is pending at the epoch t = 2 (UAV1 is busy
    until 3), where task 1's block is already computed: F1 = 4 known. Task 3: S3 = 3, sensed [3, 5], its
    block waits for UAV1 until 6: [6, 8]. Task 4 (after 1, UAV0) is pending at the second epoch t = 4:
    sensed [4, 5], computed [5, 6]."""
    sc = _scenario(
        [_uav(0, 0), _uav(30, 0), _uav(60, 0)],
        [_task(0, 0), _task(60, 0, data=16.0), _task(30, 0, data=24.0), _task(30, 0, data=16.0), _task(0, 0)],
        deps=[(0, 3), (1, 4)],
    )
    tl = Timeline(sc)
    local = tuple(((i, 1.0),) for i in (0, 2, 1, 1, 0))
    decision = ((0, 2, 1, 1, 0), local, [[0.0] * 3] * 3)
    tl.apply(*decision)
    assert tl.run(stop_at_epoch=True) is False and (tl.now, tl.epoch) == (2.0, 1)
    assert tl.blocks[1] == [(2, 16.0, 2.0, 2.0, 4.0)] and tl.finish[1] == 4.0 and tl.unstarted == [3, 4]
    tl.apply(*decision)
    assert tl.run(stop_at_epoch=True) is False and (tl.now, tl.epoch) == (4.0, 2) and tl.unstarted == [4]
    tl.apply(*decision)
    assert tl.run(stop_at_epoch=True) is True
    out = tl.outcome()
    assert out.epoch == (0, 0, 0, 1, 2) and out.start == (0.0, 0.0, 0.0, 3.0, 4.0)
    assert out.finish == (2.0, 4.0, 6.0, 8.0, 6.0)


def test_task_without_positive_split_is_done_when_sensed():
    """An unvalidated decision may give a task no positive split entry: nothing is computed, the task is
    done when its sensing ends and releases its successors. Task 0 (split ((0, 0.0),)) by UAV0 at its
    centre: F0 = C0 = 1; task 1 after it: S1 = 1, C1 = 2, F1 = 3."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0), _task(0, 0)], deps=[(0, 1)])
    tl = Timeline(sc)
    tl.apply((0, 0), (((0, 0.0),), ((0, 1.0),)), [[0.0]])
    assert tl.run() is True
    out = tl.outcome()
    assert (
        out.blocks[0] == () and out.finish == (1.0, 3.0) and out.start == (0.0, 1.0) and out.makespan == 3.0
    )


def test_completion_of_a_task_without_blocks_is_an_epoch():
    """A task done when sensed (no positive split entry) completes at ``C^sen``: an epoch if a task is still
    pending. Task 0 (split ((0, 0.0),)) sensed [0, 1]: epoch at t = 1 with task 1 (after it) pending."""
    sc = _scenario([_uav(0, 0)], [_task(0, 0), _task(0, 0)], deps=[(0, 1)])
    tl = Timeline(sc)
    assert tl.scenario is sc
    tl.apply((0, 0), (((0, 0.0),), ((0, 1.0),)), [[0.0]])
    assert tl.run(stop_at_epoch=True) is False and (tl.now, tl.epoch, tl.unstarted) == (1.0, 1, [1])
    assert tl.run(stop_at_epoch=True) is True and tl.outcome().finish == (1.0, 3.0)


def test_task_finishing_before_one_second():
    """F is the last block's finish whatever its size: UAV0 (rho = 32 Mbit/s, f = 32 GHz) senses 8 Mbit in
    0.25 s and computes it in 0.25 s: F = 0.5."""
    uav = UAV(pos=(0.0, 0.0), sense_rate=32.0, cpu_freq=32.0)
    sc = _scenario([uav], [_task(0, 0)])
    out = simulate(sc, Decision(assign=(0,), topology=(), split=(((0, 1.0),),)), rates={})
    assert out.sensing_done == (0.25,) and out.finish == (0.5,) and out.makespan == 0.5


def test_epoch_when_a_completion_an_arrival_and_a_sensing_start_coincide():
    """At a completion time t the run stops before any sensing start at t, also when a block arrives at t
    (the arrival is computed first; it belongs to the state at t).

    UAV0 at (0, 0) senses task 0 [0, 1] and computes it [1, 2]: F0 = 2. UAV1 at (30, 0) senses task 1
    (16 Mbit) [0, 2]; its block arrives at 2 and is computed [2, 4]. Task 2 (after 0, UAV0, at (0, 0)) would
    start at S2 = max(F0, Omega0) = 2: the epoch t = 2 comes first, task 2 pending and task 1's block
    computed (F1 = 4 known). Re-deciding it to UAV1 then holds: UAV1 free since 2, flies 30 / 10 = 3 s,
    senses [5, 6], its block waits for UAV1's compute until 4 -> [6, 7]."""
    sc = _scenario(
        [_uav(0, 0), _uav(30, 0)], [_task(0, 0), _task(30, 0, data=16.0), _task(0, 0)], deps=[(0, 2)]
    )
    tl = Timeline(sc)
    tl.apply((0, 1, 0), (((0, 1.0),), ((1, 1.0),), ((0, 1.0),)), [[0.0, 0.0], [0.0, 0.0]])
    assert tl.run(stop_at_epoch=True) is False
    assert (tl.now, tl.epoch) == (2.0, 1) and tl.unstarted == [2]
    assert tl.blocks[1] == [(1, 16.0, 2.0, 2.0, 4.0)] and tl.finish[1] == 4.0
    tl.apply((0, 1, 1), (((0, 1.0),), ((1, 1.0),), ((1, 1.0),)), [[0.0, 0.0], [0.0, 0.0]])
    assert tl.run(stop_at_epoch=True) is True
    out = tl.outcome()
    assert out.epoch == (0, 0, 1) and out.start == (0.0, 0.0, 2.0)
    assert out.sensing_done == (1.0, 2.0, 6.0) and out.finish == (2.0, 4.0, 7.0)
    # without epochs the same decision is one run: task 2 starts at 2 by UAV0
    local = (((0, 1.0),), ((1, 1.0),), ((0, 1.0),))
    held = simulate(sc, Decision(assign=(0, 1, 0), topology=(), split=local), rates={})
    assert held.start == (0.0, 0.0, 2.0) and held.finish == (2.0, 4.0, 4.0)


def test_events_of_different_kinds_at_one_instant():
    """Events at one instant are all handled before any dispatch, whatever their kind. UAV0 senses task 0
    (8 Mbit) where it stands: sensing done at 1, computed 8 / 8 = 1 s, done at 2. UAV1 senses task 1
    (16 Mbit) where it stands: sensing done at 16 / 8 = 2, the instant task 0's block is done, which makes
    task 2 (after task 0; 8 Mbit at UAV1's place) ready: three kinds of event at t = 2. UAV1 senses task 2
    from 2 to 3; its CPU computes task 1's block 2 -> 4, then task 2's 4 -> 5. Engine and reference agree.
    """
    from dualgraph.physics.timeline.reference import simulate_reference

    tasks = [_task(0, 0), _task(50, 0, data=16.0), _task(50, 0)]
    sc = _scenario([_uav(0, 0), _uav(50, 0)], tasks, deps=[(0, 2)])
    dec = Decision(assign=(0, 1, 1), topology=(), split=(((0, 1.0),), ((1, 1.0),), ((1, 1.0),)))
    out = simulate(sc, dec, rates={})
    assert out.sensing_done == (1.0, 2.0, 3.0) and out.finish == (2.0, 4.0, 5.0)
    ref = simulate_reference(sc, dec, {})
    assert ref["sensing_done"] == [1.0, 2.0, 3.0] and ref["finish"] == [2.0, 4.0, 5.0]
