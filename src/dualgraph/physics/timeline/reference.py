"""A plain, readable heapq event loop of the same timeline rules (docs/design.md#timeline).

Not used by the library's hot paths: it is the independent reference that tests compare
:class:`dualgraph.physics.timeline.Timeline` against, and the baseline of ``scripts/bench_core.py``. Every
state
change is an explicit event; after all events of one instant are handled, idle CPUs and idle sensing UAVs
dispatch their next job.
"""

from __future__ import annotations

import heapq
import math
from collections.abc import Mapping

from dualgraph.physics.decision import Decision
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline.engine import flight_time, waypoint

READY, SENSE_DONE, ARRIVAL, BLOCK_DONE = range(4)


def simulate_reference(
    scenario: Scenario,
    decision: Decision,
    rates: Mapping[tuple[int, int], float],
    flight_model: str = "constant",
) -> dict[str, list]:
    """Run the event loop; returns ``start``, ``sensing_done``, ``finish`` lists and ``blocks`` per task
    as ``(j, data, arrival, start, finish)`` tuples sorted by ``j``."""
    n, m_count = scenario.n_uavs, scenario.n_tasks
    uavs, tasks = scenario.uavs, scenario.tasks
    pos = [u.pos for u in uavs]
    preds_left = [len(p) for p in scenario.preds]
    ready_queue: list[list[tuple[float, int]]] = [[] for _ in range(n)]
    sensing_idle = [True] * n
    cpu_idle = [True] * n
    cpu_queue: list[list[tuple[float, int, int, float]]] = [[] for _ in range(n)]
    blocks_left = [0] * m_count
    start = [math.nan] * m_count
    sdone = [math.nan] * m_count
    finish = [0.0] * m_count
    blocks: list[list[tuple]] = [[] for _ in range(m_count)]
    heap: list[tuple] = []
    seq = 0

    def push(t: float, kind: int, payload: tuple) -> None:
        nonlocal seq
        heapq.heappush(heap, (t, kind, seq, payload))
        seq += 1

    for m in range(m_count):
        if preds_left[m] == 0:
            push(0.0, READY, (m,))
    while heap:
        t = heap[0][0]
        while heap and heap[0][0] == t:
            _, kind, _, payload = heapq.heappop(heap)
            if kind == READY:
                (m,) = payload
                ready_queue[decision.assign[m]].append((t, m))
            elif kind == SENSE_DONE:
                (m,) = payload
                i = decision.assign[m]
                sensing_idle[i] = True
                sdone[m] = t
                for j, x in decision.split[m]:
                    if x <= 0:
                        continue
                    d = x * tasks[m].data
                    arr = t if j == i else t + d / rates[(i, j)]
                    blocks_left[m] += 1
                    push(arr, ARRIVAL, (m, i, j, d))
            elif kind == ARRIVAL:
                m, i, j, d = payload
                cpu_queue[j].append((t, m, i, d))
            else:  # BLOCK_DONE
                m, j, d, arr, st = payload
                cpu_idle[j] = True
                blocks[m].append((j, d, arr, st, t))
                blocks_left[m] -= 1
                if blocks_left[m] == 0:
                    finish[m] = t
                    for s in scenario.succs[m]:
                        preds_left[s] -= 1
                        if preds_left[s] == 0:
                            push(t, READY, (s,))
        for j in range(n):  # dispatch compute, FCFS by (arrival, task, sender)
            if cpu_idle[j] and cpu_queue[j]:
                cpu_queue[j].sort()
                arr, m, _i, d = cpu_queue[j].pop(0)
                u = uavs[j]
                cpu_idle[j] = False
                push(t + u.kappa * d * tasks[m].cycles_per_bit / u.cpu_freq, BLOCK_DONE, (m, j, d, arr, t))
        for i in range(n):  # dispatch sensing, by (ready time, task)
            if sensing_idle[i] and ready_queue[i]:
                ready_queue[i].sort()
                _r, m = ready_queue[i].pop(0)
                u, tk = uavs[i], tasks[m]
                wx, wy, dist = waypoint(pos[i][0], pos[i][1], tk.center[0], tk.center[1], tk.radius)
                pos[i] = (wx, wy)
                sensing_idle[i] = False
                start[m] = t
                push(
                    t + flight_time(dist, u.v_max, u.a_max, flight_model) + tk.data / u.sense_rate,
                    SENSE_DONE,
                    (m,),
                )
    return {
        "start": start,
        "sensing_done": sdone,
        "finish": finish,
        "blocks": [sorted(b) for b in blocks],
    }
