"""Evaluation of decision methods on fixed test seeds (DESIGN.md §8): episodes, metrics, 95 % CI, CSV, and
the scenario
files of the ``solve`` command.

- **Test seeds**: :data:`TEST_SEEDS` = ``10_000_000 + k``, ``k = 0..99`` (:func:`eval_seeds` for more);
  training uses seeds in ``[0, 10_000_000)`` (:data:`TRAIN_SEED_LIMIT`), so the two never overlap. The
  scenario of a seed is ``generate_scenario(np.random.default_rng(seed), n_uavs, n_tasks, complexity)``, the
  same for every method and for both modes.
- **Modes**: ``through_env=True`` (default) runs the episode in :class:`dualgraph.env.UAVTaskAllocationEnv`
  (``options={"scenario": ...}``), so the decision epochs and reconfiguration are the env's
  (``reconfigure`` True / False); ``through_env=False`` decides once at t = 0 and calls
  :func:`dualgraph.physics.timeline.simulate` (the same result as the env with ``reconfigure=False``).
- **Metrics** of one episode (:class:`EpisodeRecord`): ``n_success``, ``weighted_success``, ``makespan``,
  ``mean_completion`` (mean task finish time), ``comm_utilisation``, ``queue_length`` (mean over UAVs of
  ``Outcome.max_queue``), ``split_ratio`` (``Outcome.split_ratio``), ``reconfigurations`` (decisions after the
  first, the env's count), ``plan_changes`` (epochs after the first at which the decision for the pending
  tasks differed from the previous decision's), ``n_decisions``, ``infeasible_allocations``, ``objective``
  (``omega1 N_succ - omega2 T_total``), ``reward`` (episode return incl. connectivity penalties) and
  ``decision_time`` (mean wall-clock seconds per decision: the only non-deterministic field).
- **Communication resource utilisation**: for one allocation, the mean over transmitters (UAVs with a retained
  out-link) of ``sum_j p_ij / P_max,i`` (final powers after the residual distribution, the allocation of the
  pending tasks' loads as the env computes it); per episode, the mean over its decisions (0 without links).
- **Aggregation**: mean and a two-sided 95 % confidence interval ``mean ± t_{0.975, n-1} s / sqrt(n)`` (sample
  standard deviation, Student t from scipy.stats); the half width is NaN for n < 2.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import time
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from dualgraph.baselines import Method, make_method, objective
from dualgraph.physics.decision import Decision, pending_loads
from dualgraph.physics.errors import ValidationError, require_mapping
from dualgraph.physics.generator import generate_scenario
from dualgraph.physics.scenario import Scenario

TRAIN_SEED_LIMIT = 10_000_000
TEST_SEED_BASE = 10_000_000


def eval_seeds(n: int = 100, start: int = 0) -> tuple[int, ...]:
    """``n`` test seeds ``10_000_000 + k``, ``k = start .. start + n - 1`` (disjoint from training seeds)."""
    return tuple(TEST_SEED_BASE + k for k in range(start, start + n))


TEST_SEEDS = eval_seeds(100)
VALIDATION_SEED_BASE = 9_000_000  # model selection during training; never used for reported results


def validation_seeds(n: int = 20) -> tuple[int, ...]:
    """``n`` validation seeds ``9_000_000 + k``: disjoint from the test seeds; their scenarios are built by
    :func:`scenario_for_seed`, not drawn from a training env's stream."""
    return tuple(VALIDATION_SEED_BASE + k for k in range(n))


@dataclass(frozen=True)
class EpisodeRecord:
    """One (method, scenario) episode; see the module docstring for the metric definitions."""

    method: str
    seed: int
    n_uavs: int
    n_tasks: int
    complexity: float
    reconfigure: bool
    n_success: int
    weighted_success: float
    makespan: float
    mean_completion: float
    comm_utilisation: float
    queue_length: float
    split_ratio: float
    reconfigurations: int
    plan_changes: int
    n_decisions: int
    infeasible_allocations: int
    objective: float
    reward: float
    decision_time: float


METRICS = tuple(f.name for f in dataclasses.fields(EpisodeRecord))[6:]
GROUP_BY = ("method", "n_uavs", "n_tasks", "complexity", "reconfigure")


def scenario_for_seed(seed: int, n_uavs: int = 5, n_tasks: int = 6, complexity: float = 0.5) -> Scenario:
    """The test scenario of ``seed`` (the generator's draw order fixes it)."""
    return generate_scenario(np.random.default_rng(seed), n_uavs, n_tasks, complexity)


def utilisation(scenario: Scenario, alloc: Any) -> float:
    """Mean over transmitters of ``sum_j p_ij / P_max,i`` for one allocation (0 without links)."""
    used: dict[int, float] = {}
    for (i, _), p in alloc.power.items():
        used[i] = used.get(i, 0.0) + p
    if not used:
        return 0.0
    return float(np.mean([p / scenario.uavs[i].p_max for i, p in used.items()]))


def _pending_plan(decision: Decision, pending: Sequence[int]) -> tuple[tuple, dict]:
    return decision.topology, {m: (decision.assign[m], decision.split[m]) for m in pending}


def _changed(prev: tuple[tuple, dict], cur: tuple[tuple, dict]) -> bool:
    return prev[0] != cur[0] or any(prev[1].get(m) != v for m, v in cur[1].items())


def _record(method, seed, sc, c, reconfigure, out, utils, plans, n_infeasible, reward, times, w1, w2):
    return EpisodeRecord(
        method=method,
        seed=int(seed),
        n_uavs=sc.n_uavs,
        n_tasks=sc.n_tasks,
        complexity=float(c),
        reconfigure=bool(reconfigure),
        n_success=int(out.n_success),
        weighted_success=float(out.weighted_success),
        makespan=float(out.makespan),
        mean_completion=float(out.mean_completion),
        comm_utilisation=float(np.mean(utils)) if utils else 0.0,
        queue_length=float(np.mean(out.max_queue)),
        split_ratio=float(out.split_ratio),
        reconfigurations=len(times) - 1,
        plan_changes=sum(_changed(a, b) for a, b in zip(plans, plans[1:])),
        n_decisions=len(times),
        infeasible_allocations=int(n_infeasible),
        objective=float(objective(out, w1, w2)),
        reward=float(reward),
        decision_time=float(np.mean(times)),
    )


def run_episode(
    method: Method,
    scenario: Scenario,
    *,
    seed: int = 0,
    name: str | None = None,
    complexity: float = math.nan,
    through_env: bool = True,
    reconfigure: bool = True,
    env: Any = None,
    allocator: str = "kkt",
    omega: tuple[float, float, float] = (1.0, 0.05, 2.0),
) -> EpisodeRecord:
    """Run one episode of ``method`` on ``scenario`` and measure it.

    Args:
        method: a :mod:`dualgraph.baselines` method (or anything with ``decide`` / ``reset``).
        scenario: the instance.
        seed: recorded, and passed to ``method.reset`` (re-seeds randomised methods per episode).
        name: the record's method label (default ``method.name``).
        complexity: recorded task-graph complexity.
        through_env: run in the env (epochs, reconfiguration) or decide once and simulate.
        reconfigure: the env's ``reconfigure`` (ignored without the env: one decision).
        env: an existing :class:`~dualgraph.env.UAVTaskAllocationEnv` to reuse (its own settings apply).
        allocator: allocation method.
        omega: ``(omega1, omega2, omega3)`` of the reward.
    """
    from dualgraph.physics.allocation import allocate

    w1, w2, w3 = omega
    method.reset(seed)
    label = name or method.name
    sc = scenario
    utils, plans, times = [], [], []
    if not through_env:
        t0 = time.perf_counter()
        dec = method.decide(sc)
        times.append(time.perf_counter() - t0)
        from dualgraph.baselines.rules import is_connected
        from dualgraph.physics.timeline.simulate import simulate

        alloc = allocate(sc, dec, method=allocator)
        out = simulate(sc, dec, rates=alloc.rates)
        utils.append(utilisation(sc, alloc))
        reward = objective(out, w1, w2) - (0.0 if is_connected(sc.n_uavs, dec.topology) else w3)
        n_inf = int(not alloc.feasible)
        return _record(label, seed, sc, complexity, False, out, utils, [], n_inf, reward, times, w1, w2)
    if env is None:
        from dualgraph.env import UAVTaskAllocationEnv

        env = UAVTaskAllocationEnv(
            n_uavs=sc.n_uavs,
            n_tasks=sc.n_tasks,
            reconfigure=reconfigure,
            allocator=allocator,
            omega1=w1,
            omega2=w2,
            omega3=w3,
        )
    u = env.unwrapped
    env.reset(seed=seed, options={"scenario": sc})
    reward, done, info = 0.0, False, {}
    while not done:
        tl = u.timeline
        pending = list(tl.unstarted)
        t0 = time.perf_counter()
        dec = method.decide(u.scenario, tl)
        times.append(time.perf_counter() - t0)
        plans.append(_pending_plan(dec, pending))
        alloc = allocate(u.scenario, pending_loads(dec, pending), method=u.allocator)
        utils.append(utilisation(u.scenario, alloc))
        _, r, done, _, info = env.step(u.decision_to_action(dec))
        reward += r
    out = info["outcome"]
    n_inf = info["n_infeasible_allocations"]
    rec = u.reconfigure
    return _record(label, seed, sc, complexity, rec, out, utils, plans, n_inf, reward, times, w1, w2)


def _as_list(v: Any) -> list:
    return list(v) if isinstance(v, (list, tuple)) else [v]


def evaluate(
    methods: Mapping[str, Method] | Sequence[Method | str],
    *,
    seeds: Iterable[int] = TEST_SEEDS,
    n_uavs: int | Sequence[int] = 5,
    n_tasks: int | Sequence[int] = 6,
    complexity: float | Sequence[float] = 0.5,
    through_env: bool = True,
    reconfigure: bool = True,
    allocator: str = "kkt",
    omega: tuple[float, float, float] = (1.0, 0.05, 2.0),
) -> list[EpisodeRecord]:
    """Run every method on every (config, seed); configs are the product of the ``n_uavs`` / ``n_tasks`` /
    ``complexity`` lists (scalars are one-element lists).

    Args:
        methods: ``{label: method}``, or methods / names of :data:`~dualgraph.baselines.METHOD_NAMES`.
        seeds: scenario seeds (default :data:`TEST_SEEDS`).
        through_env, reconfigure, allocator, omega: see :func:`run_episode`.

    Returns:
        Records ordered by config, then seed, then method.
    """
    if isinstance(methods, Mapping):
        named = list(methods.items())
    else:
        objs = [make_method(m) if isinstance(m, str) else m for m in methods]
        named = [(m.name, m) for m in objs]
    seeds = list(seeds)
    out = []
    for n in _as_list(n_uavs):
        for m in _as_list(n_tasks):
            env = None
            if through_env:
                from dualgraph.env import UAVTaskAllocationEnv

                w1, w2, w3 = omega
                env = UAVTaskAllocationEnv(
                    n_uavs=n, n_tasks=m, reconfigure=reconfigure, allocator=allocator,
                    omega1=w1, omega2=w2, omega3=w3,
                )  # fmt: skip
            for c in _as_list(complexity):
                for seed in seeds:
                    sc = scenario_for_seed(seed, n, m, c)
                    for label, meth in named:
                        out.append(
                            run_episode(
                                meth,
                                sc,
                                seed=seed,
                                name=label,
                                complexity=c,
                                through_env=through_env,
                                reconfigure=reconfigure,
                                env=env,
                                allocator=allocator,
                                omega=omega,
                            )  # fmt: skip
                        )
    return out


# ---------------------------------------------------------------------------------------------- aggregation
def mean_ci(values: Sequence[float], confidence: float = 0.95) -> tuple[float, float]:
    """``(mean, half width)`` of the two-sided Student-t interval; half width NaN for fewer than 2 values."""
    from scipy import stats

    x = np.asarray(values, dtype=float)
    if len(x) == 0:
        return math.nan, math.nan
    mean = float(x.mean())
    if len(x) < 2:
        return mean, math.nan
    t = float(stats.t.ppf(0.5 + confidence / 2.0, len(x) - 1))
    return mean, t * float(x.std(ddof=1)) / math.sqrt(len(x))


def aggregate(
    records: Iterable[EpisodeRecord | Mapping[str, Any]],
    by: Sequence[str] = GROUP_BY,
    metrics: Sequence[str] = METRICS,
    confidence: float = 0.95,
) -> list[dict[str, Any]]:
    """One row per group: the ``by`` keys, ``n``, and per metric ``<metric>_mean``, ``<metric>_ci`` (half
    width), ``<metric>_lo``, ``<metric>_hi``. Groups in first-seen order."""
    groups: dict[tuple, list[Mapping[str, Any]]] = {}
    for r in records:
        d = dataclasses.asdict(r) if dataclasses.is_dataclass(r) else r
        groups.setdefault(tuple(d[k] for k in by), []).append(d)
    rows = []
    for key, rs in groups.items():
        row: dict[str, Any] = dict(zip(by, key, strict=True))
        row["n"] = len(rs)
        for m in metrics:
            mean, half = mean_ci([float(r[m]) for r in rs], confidence)
            row.update({f"{m}_mean": mean, f"{m}_ci": half, f"{m}_lo": mean - half, f"{m}_hi": mean + half})
        rows.append(row)
    return rows


def write_csv(rows: Iterable[EpisodeRecord | Mapping[str, Any]], path: str) -> None:
    """Write records or aggregate rows as CSV with a header (columns of the first row)."""
    dicts = [dataclasses.asdict(r) if dataclasses.is_dataclass(r) else dict(r) for r in rows]
    with open(path, "w", newline="", encoding="utf-8") as fh:
        if not dicts:
            return
        w = csv.DictWriter(fh, fieldnames=list(dicts[0]))
        w.writeheader()
        w.writerows(dicts)


def read_records(path: str) -> list[EpisodeRecord]:
    """Read a CSV written by :func:`write_csv` from :class:`EpisodeRecord` s back into records."""
    conv = {"int": int, "float": float, "str": str, "bool": lambda s: s == "True"}
    types = {f.name: conv[str(f.type)] for f in dataclasses.fields(EpisodeRecord)}
    with open(path, newline="", encoding="utf-8") as fh:
        return [EpisodeRecord(**{k: types[k](v) for k, v in row.items()}) for row in csv.DictReader(fh)]


# ---------------------------------------------------------------------------------------------- solve command
def _load_scenario(path: str) -> Scenario:
    try:
        with open(path, encoding="utf-8") as fh:
            raw = json.load(fh)
    except FileNotFoundError:
        raise ValidationError(path, "no such file") from None
    except json.JSONDecodeError as e:
        raise ValidationError(path, f"invalid JSON at line {e.lineno} column {e.colno}: {e.msg}") from None
    if isinstance(raw, dict) and "scenario" in raw and "uavs" not in raw:  # a case file
        raw = raw["scenario"]
    require_mapping(raw, "", ())
    try:
        return Scenario.from_dict(raw)
    except ValidationError as e:
        raise ValidationError(f"{path}: {e.field}", e.reason) from None


def solve_files(
    paths: Sequence[str], method: str | Method, allocator: str = "kkt", **method_kwargs: Any
) -> list[dict[str, Any]]:
    """Decide each scenario file with ``method`` at t = 0, allocate and simulate.

    Returns:
        Per file ``{"file", "method", "decision" (§9), "rates" (§9 list), "feasible", "outcome"}``.
    """
    from dualgraph.physics.allocation import allocate
    from dualgraph.physics.timeline.simulate import simulate

    meth = make_method(method, **method_kwargs) if isinstance(method, str) else method
    out = []
    for path in paths:
        sc = _load_scenario(path)
        meth.reset(0)
        dec = meth.decide(sc)
        alloc = allocate(sc, dec, method=allocator)
        res = simulate(sc, dec, rates=alloc.rates)
        out.append(
            {
                "file": str(path),
                "method": meth.name,
                "decision": dec.to_dict(),
                "rates": alloc.rates_list(),
                "feasible": alloc.feasible,
                "outcome": res.to_dict(),
            }
        )
    return out
