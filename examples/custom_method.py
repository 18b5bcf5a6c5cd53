"""A new decision method, evaluated against HEFT and the shipped policy on the test seeds.

    python examples/custom_method.py              # 20 test seeds, N = 5 UAVs, M = 4 tasks
    python examples/custom_method.py --seeds 5    # faster

A method is any object with ``decide(scenario, timeline=None) -> Decision`` (``name`` and ``reset(seed)`` are
optional; subclassing :class:`dualgraph.baselines.Method` gives their defaults). ``timeline`` is ``None`` at
t = 0, else the env's live timeline at the decision epoch: decide the pending tasks ``timeline.unstarted`` and
copy ``timeline.assign[m]`` for the started ones.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from dualgraph.baselines import Method, make_method
from dualgraph.evaluation import aggregate, eval_seeds, evaluate, paired
from dualgraph.nn.method import PolicyMethod
from dualgraph.nn.policy import DualGraphPolicy
from dualgraph.physics.decision import Decision
from dualgraph.physics.scenario import Scenario, TaskCol, UavCol
from dualgraph.physics.timeline import Timeline

CHECKPOINT = Path(__file__).resolve().parents[1] / "checkpoints" / "default.pt"


class BalancedFastest(Method):
    """Each pending task, by deadline, to the UAV with the least estimated busy time (sensing + local compute
    of the tasks given to it so far); no links, so every task computes where it is sensed."""

    name = "balanced"

    def decide(self, scenario: Scenario, timeline: Timeline | None = None) -> Decision:
        m_count, uavs = scenario.n_tasks, scenario.uav_array
        pending = list(range(m_count)) if timeline is None else list(timeline.unstarted)
        assign = [0] * m_count if timeline is None else list(timeline.assign)
        busy = np.zeros(scenario.n_uavs) if timeline is None else np.maximum(
            np.asarray(timeline.omega_cmp) - timeline.now, 0.0
        )  # fmt: skip
        tasks = scenario.task_array
        for m in sorted(pending, key=lambda m: tasks[m, TaskCol.DEADLINE]):
            data, cycles = tasks[m, TaskCol.DATA], tasks[m, TaskCol.CYCLES_PER_BIT]
            cost = data / uavs[:, UavCol.SENSE_RATE] + uavs[:, UavCol.KAPPA] * cycles * data / uavs[
                :, UavCol.CPU_FREQ
            ]  # fmt: skip
            i = int(np.argmin(busy + cost))
            assign[m] = i
            busy[i] += cost[i]
        return Decision(tuple(int(i) for i in assign), (), tuple(((int(i), 1.0),) for i in assign))


def main(argv: list[str] | None = None) -> str:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--seeds", type=int, default=20, help="test seeds (default 20)")
    ap.add_argument("--n-tasks", type=int, default=4)
    args = ap.parse_args(argv)
    methods = {
        "balanced": BalancedFastest(),
        "heft": make_method("heft"),
        "policy": PolicyMethod(DualGraphPolicy.from_checkpoint(CHECKPOINT)),
    }
    records = evaluate(methods, seeds=eval_seeds(args.seeds), n_uavs=5, n_tasks=args.n_tasks, complexity=0.5)
    lines = [f"{'method':<10}{'makespan (s)':>20}{'completed tasks':>20}"]
    for r in aggregate(records, by=("method",)):
        lines.append(
            f"{r['method']:<10}{r['makespan_mean']:>12.2f} ± {r['makespan_ci']:<5.2f}"
            f"{r['n_success_mean']:>13.2f} ± {r['n_success_ci']:<5.2f}"
        )
    for rival in ("heft", "policy"):
        d, h, n = paired(records, "balanced", rival, "makespan")
        lines.append(f"balanced - {rival}: makespan {d:+.2f} ± {h:.2f} s over {n} paired scenarios")
    text = "\n".join(lines)
    print(text)
    return text


if __name__ == "__main__":
    main()
