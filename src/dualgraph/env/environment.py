"""Gymnasium environment of the paper's decision process (docs/design.md#environment); registered on import.

``import dualgraph.env`` registers ``dualgraph/UAVTaskAllocation-v0``; observation building and rendering live
in :mod:`dualgraph.env.observation`. The simulator is :class:`dualgraph.physics.timeline.Timeline`, the
allocator
:func:`dualgraph.physics.allocation.allocate`; the env adds no rules of its own.
"""

from __future__ import annotations

import math
import os
from collections.abc import Mapping, Sequence
from typing import Any

import gymnasium
import numpy as np
from gymnasium import spaces

from dualgraph import _register_env
from dualgraph.env import actions
from dualgraph.env.observation import (
    build_observation,
    obs_static,
    observation_space,
)
from dualgraph.env.render import render_ansi, render_rgb
from dualgraph.physics.decision import Decision, pending_loads
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.generator import ScenarioConfig, generate_scenario
from dualgraph.physics.objective import DEFAULT_WEIGHTS, LAMBDA2_TOL, algebraic_connectivity, objective
from dualgraph.physics.scenario import Scenario, load_scenario
from dualgraph.physics.timeline import Timeline, allocate_and_apply, hold

RESET_INFO_KEYS = ("epoch", "time", "n_tasks", "n_uavs", "scenario_index")
"""The keys of the ``info`` that ``reset`` returns (numpy scalars)."""
_I, _F, _B = np.int64, np.float64, np.bool_
STEP_INFO_KEYS: dict[str, type] = {
    "epoch": _I, "time": _F, "next_time": _F, "reconfigurations": _I, "n_pending": _I,
    "allocation_feasible": _B, "n_infeasible_allocations": _I, "lambda2": _F, "connected": _B,
    "masked_assign": _I, "masked_topology": _I, "masked_split": _I, "n_tasks": _I,
}  # fmt: skip
"""The numeric keys of every ``step``'s ``info`` and their numpy scalar types: what an info reader can read
at each step (TorchRL: ``default_info_dict_reader(list(STEP_INFO_KEYS), spec=...)`` with these dtypes)."""
STEP_INFO_OBJECTS = ("allocation_feasible_by_uav", "masked", "decision")
"""The non-numeric keys of every ``step``'s ``info``."""
FINAL_INFO_KEYS = ("n_success", "weighted_success", "makespan", "outcome")
"""The keys only the last step's ``info`` adds (``outcome`` is an object, the others numpy scalars)."""
ScenarioLike = Scenario | Mapping | str | os.PathLike


class UAVTaskAllocationEnv(gymnasium.Env):
    """
    ## Description
    Multi-UAV sensing-task allocation of the dual-graph paper. N UAVs sense M tasks (a DAG), send parts of the
    data over a chosen communication topology and compute them in FCFS queues (docs/design.md#timeline). At
    each decision
    epoch (t = 0, then every task completion while some task has not started sensing) the agent decides the
    assignment Y, topology A and split X of the *pending* tasks; tasks that started sensing keep the decision
    and link rates of their epoch. Rates come from `allocate(scenario, decision, method=allocator)` on the
    chosen topology with the loads of the pending tasks only: the allocation decision has the split rows
    of started tasks replaced by local rows `((i, 1.0),)`. With `reconfigure=False` there is one decision at
    t = 0 and the episode is one step (the outcome equals `dualgraph.physics.timeline.simulate` on that
    decision).

    ## Action Space
    `Dict(assign=MultiDiscrete([N_max] * M_max), topology=MultiBinary(N_max (N_max - 1) / 2),
    split=Box(0, 1, (M_max, N_max)))`; topology bits follow `np.triu_indices(N_max, 1)`.
    - `assign[m]`: sensing UAV of task m; ignored for started and padded tasks. A padded UAV (`>= n`) is
      masked to `assign[m] % n` and reported.
    - `topology`: bits on non-candidate pairs (padded UAVs included) are masked off and reported.
    - `split[m]`: restricted to `C_{i,m} = {i} ∪ N_i(A)` (i = assign[m], A the masked topology) and
      renormalised (all zero -> local `x_ii = 1`); positive entries outside C reported.
    A missing / unknown key, a wrong shape or dtype, a NaN or an entry outside the space raises `ValueError`
    naming the field. `step_decision(decision)` executes a :class:`Decision` directly.

    ## Observation Space
    A `Dict` of float32 `Box`es (see :mod:`dualgraph.env.observation` for features and scaling constants):
    `task_features [M_max, 14]`, `uav_features [N_max, 13]`, `edge_features [N_max, N_max, 2]`,
    `task_adj [M_max, M_max]`, `candidate_adj [N_max, N_max]`, `topology_mask [P]`,
    `started_uav [M_max, N_max]`, masks `task_mask`, `pending`, `ready`, `finished` `[M_max]`,
    `uav_mask [N_max]`, and `time [1]`. No key is one of the names RL libraries reserve for the step's
    flags (`done`, `terminated`, `truncated`, `reward`, `action`, `next`; TorchRL puts observation keys
    beside them): the finished-tasks mask is `finished`.

    ## Rewards
    Each step: `-omega3 * 1[lambda2(L(A_k)) <= 1e-9]` (eq. eqConnectivityPenalty on the masked topology; no
    penalty for a single UAV). The last step adds `omega1 * N_succ - omega2 * T_total` (eq. eqTerminalReward,
    `N_succ = n_success`; `weighted_success` is in `info`). Defaults 1, 0.05 /s, 2.

    ## Starting State
    `reset` draws a scenario from `self.np_random`: with `scenarios` given, one of them (`scenario_order=
    "sample"`: uniformly; `"cycle"`: in order, restarting at the first on every seeded reset); otherwise from
    the generator with `n_uavs`, `n_tasks ~ U{lo..hi}`, `complexity ~ U(lo, hi)`, `config`.
    `options={"scenario": s}` overrides (a Scenario, its JSON dict or a JSON path). All UAVs idle at t = 0.

    ## Episode End
    Terminates when every task has finished (at most M steps). Never truncates. `info["outcome"]` then holds
    the :class:`~dualgraph.physics.timeline.Outcome`.

    ## Arguments
    `scenarios`, `n_uavs=5`, `n_tasks=(1, 6)`, `complexity=(0.05, 0.95)`, `config=None`,
    `scenario_order="sample"`, `max_tasks=None` / `max_uavs=None` (padding; default the largest sizes, at
    least 2 UAV slots), `reconfigure=True`, `allocator="kkt"`, `flight_model="constant"`, `omega1=1.0`,
    `omega2=0.05`, `omega3=2.0`, `render_mode=None | "ansi" | "rgb_array"`, `predictor_labels=False` (add
    `info["label_makespan"]` / `info["label_finish"]` (padded to `max_tasks`): the outcome of holding the
    step's decision to the end, the completion-time predictor's training labels).

    ## Info
    Numbers in `info` are numpy scalars (`np.int64`, `np.float64`, `np.bool_`), so readers that need a
    `dtype` (TorchRL's `default_info_dict_reader`, vector envs) take them as they are.
    - `reset` (:data:`RESET_INFO_KEYS`): `epoch` (0), `time` (0.0), `n_tasks`, `n_uavs`, `scenario_index`
      (-1 unless drawn from `scenarios`).
    - every `step` (:data:`STEP_INFO_KEYS`, numbers): `epoch`, `time` (decision time), `next_time`,
      `reconfigurations` (decisions after the first), `n_pending`, `allocation_feasible`,
      `n_infeasible_allocations`, `lambda2`, `connected`, `masked_assign` / `masked_topology` /
      `masked_split` (counts), `n_tasks`; and objects (:data:`STEP_INFO_OBJECTS`):
      `allocation_feasible_by_uav` (`((uav, bool), ...)`), `masked` (`assign`: (m, given, used),
      `topology`: (i, j), `split`: (m, j)), `decision` (the executed :class:`Decision`;
      rows of started tasks hold their frozen values).
    - the last step adds (:data:`FINAL_INFO_KEYS`) `n_success`, `weighted_success`, `makespan` (numbers)
      and `outcome` (the :class:`~dualgraph.physics.timeline.Outcome`).
    - `predictor_labels=True` adds `label_makespan` (number) and `label_finish` (array) to every step.

    ## Version History
    * v0: initial version.
    """

    metadata = {"render_modes": ["ansi", "rgb_array"], "render_fps": 1}

    def __init__(
        self,
        scenarios: Sequence[ScenarioLike] | ScenarioLike | None = None,
        *,
        n_uavs: int = 5,
        n_tasks: int | Sequence[int] = (1, 6),
        complexity: float | Sequence[float] = (0.05, 0.95),
        config: ScenarioConfig | None = None,
        scenario_order: str = "sample",
        max_tasks: int | None = None,
        max_uavs: int | None = None,
        reconfigure: bool = True,
        allocator: str = "kkt",
        flight_model: str = "constant",
        omega1: float = DEFAULT_WEIGHTS.success,
        omega2: float = DEFAULT_WEIGHTS.time,
        omega3: float = DEFAULT_WEIGHTS.connectivity,
        render_mode: str | None = None,
        predictor_labels: bool = False,
    ):
        if render_mode is not None and render_mode not in self.metadata["render_modes"]:
            raise ValueError(
                f"render_mode: must be one of {self.metadata['render_modes']}, got {render_mode!r}"
            )
        if scenario_order not in ("sample", "cycle"):
            raise ValueError(f"scenario_order: must be 'sample' or 'cycle', got {scenario_order!r}")
        if allocator not in ("kkt", "exact", "sca"):
            raise ValueError(f"allocator: must be one of kkt, exact, sca, got {allocator!r}")
        if flight_model not in ("constant", "trapezoid"):
            raise ValueError(f"flight_model: must be constant or trapezoid, got {flight_model!r}")
        self.render_mode = render_mode
        self.predictor_labels = bool(predictor_labels)
        self.reconfigure, self.allocator, self.flight_model = bool(reconfigure), allocator, flight_model
        self.omega1, self.omega2, self.omega3 = (
            _finite(omega1, "omega1"),
            _finite(omega2, "omega2"),
            _finite(omega3, "omega3"),
        )
        self.scenario_order = scenario_order
        self._scenarios: tuple[Scenario, ...] | None = None
        if scenarios is not None:
            seq = [scenarios] if isinstance(scenarios, (Scenario, Mapping, str, os.PathLike)) else scenarios
            self._scenarios = tuple(_as_scenario(s) for s in seq)
            if not self._scenarios:
                raise ValueError("scenarios: must hold at least one scenario")
            m_hi = max(s.n_tasks for s in self._scenarios)
            n_hi = max(s.n_uavs for s in self._scenarios)
        else:
            self._task_range = _int_range(n_tasks, "n_tasks")
            self._complexity = _float_range(complexity, "complexity")
            if (
                isinstance(n_uavs, (bool, np.bool_))
                or not isinstance(n_uavs, (int, np.integer))
                or n_uavs < 1
            ):
                raise ValueError(f"n_uavs: must be an integer >= 1, got {n_uavs!r}")
            self.n_uavs, self.config = int(n_uavs), config or ScenarioConfig()
            m_hi, n_hi = self._task_range[1], self.n_uavs
        self.max_tasks = int(max_tasks) if max_tasks is not None else m_hi
        self.max_uavs = int(max_uavs) if max_uavs is not None else max(n_hi, 2)
        if self.max_tasks < m_hi or self.max_uavs < max(n_hi, 2):
            raise ValueError(
                f"max_tasks / max_uavs: need >= {m_hi} / {max(n_hi, 2)}, "
                f"got {self.max_tasks} / {self.max_uavs}"
            )
        self.n_pairs = self.max_uavs * (self.max_uavs - 1) // 2
        self.observation_space = observation_space(self.max_tasks, self.max_uavs)
        self.action_space = spaces.Dict(
            {
                "assign": spaces.MultiDiscrete(np.full(self.max_tasks, self.max_uavs, dtype=np.int64)),
                "topology": spaces.MultiBinary(self.n_pairs),
                "split": spaces.Box(0.0, 1.0, (self.max_tasks, self.max_uavs), dtype=np.float32),
            }
        )
        self._cycle = 0
        self._scenario: Scenario | None = None
        self._timeline: Timeline | None = None
        self.last_decision: Decision | None = None
        self._done = True

    # ------------------------------------------------------------------ gymnasium API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start an episode on a new scenario (see Starting State); returns ``(observation, info)``."""
        if options is not None and not isinstance(options, Mapping):
            raise TypeError(
                f"options: must be a dict such as {{'scenario': ...}} or None, got {type(options).__name__}"
            )
        unknown = sorted(map(repr, set(options or ()) - {"scenario"}))
        if unknown:
            raise ValueError(f"options: unknown keys {', '.join(unknown)} (allowed: 'scenario')")
        super().reset(seed=seed)
        index = -1
        if options and options.get("scenario") is not None:
            sc = _as_scenario(options["scenario"], "options['scenario']")
        elif self._scenarios is not None:
            if self.scenario_order == "sample":
                index = int(self.np_random.integers(len(self._scenarios)))
            else:
                self._cycle = 0 if seed is not None else self._cycle
                index = self._cycle % len(self._scenarios)
                self._cycle += 1
            sc = self._scenarios[index]
        else:
            lo, hi = self._task_range
            m = int(self.np_random.integers(lo, hi + 1))
            c_lo, c_hi = self._complexity
            c = float(self.np_random.uniform(c_lo, c_hi)) if c_hi > c_lo else c_lo
            sc = generate_scenario(self.np_random, self.n_uavs, m, c, self.config)
        if sc.n_tasks > self.max_tasks or sc.n_uavs > self.max_uavs:
            raise ValueError(
                f"options['scenario']: {sc.n_uavs} UAVs / {sc.n_tasks} tasks exceed max_uavs / max_tasks "
                f"{self.max_uavs} / {self.max_tasks}"
            )
        self._scenario, self._timeline = sc, Timeline(sc, flight_model=self.flight_model)
        self._static = obs_static(sc, self.max_tasks, self.max_uavs)
        self._step, self._n_infeasible, self._done, self.last_decision = 0, 0, False, None
        info = {"epoch": 0, "time": 0.0, "n_tasks": sc.n_tasks, "n_uavs": sc.n_uavs, "scenario_index": index}
        return build_observation(self._static, self.timeline), numpy_info(info)

    def step(self, action: Mapping[str, Any]):
        """Decide the pending tasks and run the timeline to the next epoch (or the end).

        Returns:
            ``(observation, reward, terminated, truncated=False, info)``; see the class docstring.
        """
        decision, masked = self.action_to_decision(action)
        return self._execute(decision, masked)

    def step_decision(self, decision: Decision):
        """Execute a :class:`Decision` (length M) at the current epoch; rows of started tasks are ignored.

        Raises:
            ValueError: the pending rows do not form a valid decision (a :class:`ValidationError`).
        """
        self._check_running()
        tl = self.timeline
        if not isinstance(decision, Decision):
            raise TypeError(f"decision: must be a Decision, got {type(decision).__name__}")
        if len(decision.assign) != tl.n_tasks or len(decision.split) != tl.n_tasks:
            raise ValueError(f"decision: needs {tl.n_tasks} assign entries and split rows")
        pending = set(tl.unstarted)
        for m in sorted(pending):
            row = decision.split[m]
            if not isinstance(row, (tuple, list)) or not all(
                isinstance(e, (tuple, list)) and len(e) == 2 for e in row
            ):
                raise ValueError(
                    f"decision.split[{m}]: must be a sequence of (uav, fraction) pairs, got {row!r}"
                )
            a = decision.assign[m]
            if isinstance(a, bool) or not isinstance(a, (int, np.integer)):
                raise ValueError(f"decision.assign[{m}]: must be a UAV index, got {a!r}")
        decision = Decision(
            assign=tuple(int(a) if m in pending else tl.assign[m] for m, a in enumerate(decision.assign)),
            topology=decision.topology,
            split=tuple(
                tuple(r) if m in pending else tuple(tl.split[m]) for m, r in enumerate(decision.split)
            ),
        )
        self._allocation_decision(decision).validate(self.scenario)
        return self._execute(decision, {"assign": (), "topology": (), "split": ()})

    def render(self):
        """``"ansi"``: the timeline table (str); ``"rgb_array"``: map + Gantt image (uint8 ``[H, W, 3]``)."""
        if self.render_mode is None or self._timeline is None:
            return None
        if self.render_mode == "ansi":
            return render_ansi(self.timeline, self.last_decision, self._step)
        return render_rgb(self.timeline, self.last_decision)

    @property
    def scenario(self) -> Scenario:
        """The current episode's scenario (set by :meth:`reset`; a ``RuntimeError`` before it)."""
        if self._scenario is None:
            raise RuntimeError("UAVTaskAllocationEnv: call reset() first")
        return self._scenario

    @property
    def timeline(self) -> Timeline:
        """The current episode's :class:`Timeline` (set by :meth:`reset`; a ``RuntimeError`` before it)."""
        if self._timeline is None:
            raise RuntimeError("UAVTaskAllocationEnv: call reset() first")
        return self._timeline

    # ------------------------------------------------------------------ the decision process
    def _check_running(self) -> None:
        if self._timeline is None or self._done:
            raise RuntimeError("UAVTaskAllocationEnv: call reset() before step() (the episode has ended)")

    def _allocation_decision(self, decision: Decision) -> Decision:
        """The decision the allocator sees: started tasks keep their sensing UAV and get a local split row, so
        only pending tasks load the links (docs/design.md#environment)."""
        tl = self.timeline
        if len(tl.unstarted) == tl.n_tasks:
            return decision
        pending = set(tl.unstarted)
        assign = tuple(a if m in pending else tl.assign[m] for m, a in enumerate(decision.assign))
        return pending_loads(Decision(assign, decision.topology, decision.split), pending)

    def _execute(self, decision: Decision, masked: dict[str, tuple]):
        tl, sc = self.timeline, self.scenario
        epoch, now, n_pending = self._step, tl.now, len(tl.unstarted)
        # the decision's rows of started tasks hold their frozen values (action_to_decision, step_decision),
        # so the allocation sees the loads of _allocation_decision
        alloc = allocate_and_apply(sc, tl, decision, self.allocator)
        lam2 = algebraic_connectivity(sc.n_uavs, decision.topology)
        connected = sc.n_uavs < 2 or lam2 > LAMBDA2_TOL
        if self.predictor_labels:  # outcome of holding this decision to the end (the predictor's label)
            lab = hold(sc, tl, decision, rates=alloc.rates)
            label_finish = np.zeros(self.max_tasks, dtype=np.float32)
            label_finish[: sc.n_tasks] = lab.finish
        done = tl.run(stop_at_epoch=self.reconfigure)
        self._n_infeasible += not alloc.feasible
        self._step += 1
        self._done = done
        self.last_decision = decision
        reward = 0.0 if connected else -self.omega3
        info: dict[str, Any] = {
            "epoch": epoch,
            "time": now,
            "next_time": tl.now,
            "reconfigurations": epoch,
            "n_pending": n_pending,
            "allocation_feasible": alloc.feasible,
            "allocation_feasible_by_uav": tuple(sorted(alloc.feasible_by_uav.items())),
            "n_infeasible_allocations": self._n_infeasible,
            "lambda2": lam2,
            "connected": connected,
            "masked_assign": len(masked["assign"]),
            "masked_topology": len(masked["topology"]),
            "masked_split": len(masked["split"]),
            "masked": dict(masked),
            "decision": decision,
            "n_tasks": sc.n_tasks,
        }
        if self.predictor_labels:
            info["label_makespan"], info["label_finish"] = lab.makespan, label_finish
        if done:
            out = tl.outcome()
            reward += objective(out, self.omega1, self.omega2)
            info.update(outcome=out, n_success=out.n_success, weighted_success=out.weighted_success)
            info["makespan"] = out.makespan
        return build_observation(self._static, tl), float(reward), bool(done), False, numpy_info(info)

    # ------------------------------------------------------------------ action <-> decision
    def action_to_decision(self, action: Mapping[str, Any]) -> tuple[Decision, dict[str, tuple]]:
        """Interpret an action (see the class docstring) at the current epoch.

        Returns:
            The :class:`Decision` (rows of started tasks hold their frozen values) and the masked parts:
            ``{"assign": ((m, given, used), ...), "topology": ((i, j), ...), "split": ((m, j), ...)}``.

        Raises:
            ValueError: a missing / unknown key, a wrong shape or an invalid entry, naming the field.
        """
        self._check_running()
        return actions.action_to_decision(
            action, self.timeline, self._static, self.max_tasks, self.max_uavs, self.n_pairs
        )

    def decision_to_action(self, decision: Decision) -> dict[str, np.ndarray]:
        """Encode a :class:`Decision` as an element of the action space (split in float32)."""
        if self._scenario is None:
            raise RuntimeError("UAVTaskAllocationEnv: call reset() first")
        return actions.decision_to_action(decision, self._static, self.max_tasks, self.max_uavs, self.n_pairs)


# ---------------------------------------------------------------------------------------------- helpers
def _as_scenario(s: ScenarioLike, field: str = "scenario") -> Scenario:
    """A Scenario, its JSON dict or a JSON path as a Scenario; errors name ``field`` (and the file)."""
    if isinstance(s, Scenario):
        return s
    try:
        if isinstance(s, Mapping):
            return Scenario.from_dict(dict(s))
        if isinstance(s, (str, os.PathLike)):
            return load_scenario(s)
    except ValidationError as e:
        raise ValidationError(f"{field}: {e.field}" if e.field else field, e.reason) from None
    raise ValueError(f"{field}: expected a Scenario, its JSON dict or a JSON path, got {type(s).__name__}")


def numpy_info(info: dict[str, Any]) -> dict[str, Any]:
    """``info`` with its Python numbers as numpy scalars (``bool`` -> ``np.bool_``, ``int`` -> ``np.int64``,
    ``float`` -> ``np.float64``), in place: readers such as TorchRL's info-dict reader need a ``dtype``.
    Other values (arrays, the decision, the outcome, tuples) are kept."""
    for k, v in info.items():
        if isinstance(v, bool):
            info[k] = np.bool_(v)
        elif isinstance(v, int):
            info[k] = np.int64(v)
        elif isinstance(v, float):
            info[k] = np.float64(v)
    return info


def _finite(v: float, name: str) -> float:
    """``float(v)``, or a ``ValueError`` naming ``name`` if it is not a finite number."""
    try:
        x = float(v)
    except OverflowError:  # an int beyond the float range
        x = math.inf
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a number, got {type(v).__name__}") from None
    if isinstance(v, bool) or not math.isfinite(x):
        raise ValueError(f"{name}: must be a finite number, got {x if not isinstance(v, bool) else v!r}")
    return x


def _int_range(v: int | Sequence[int], name: str) -> tuple[int, int]:
    vals: tuple[Any, ...] = (v,) * 2 if np.isscalar(v) else tuple(v)  # type: ignore[arg-type]
    if len(vals) != 2:
        raise ValueError(f"{name}: must be an integer or a [low, high] pair, got {v!r}")
    if any(isinstance(x, (bool, np.bool_)) or not isinstance(x, (int, np.integer)) for x in vals):
        raise ValueError(f"{name}: must hold integers, got {v!r}")
    lo, hi = int(vals[0]), int(vals[1])
    if not 1 <= lo <= hi:
        raise ValueError(f"{name}: need 1 <= lo <= hi, got {v!r}")
    return lo, hi


def _float_range(v: float | Sequence[float], name: str) -> tuple[float, float]:
    vals: tuple[Any, ...] = (v,) * 2 if np.isscalar(v) else tuple(v)  # type: ignore[arg-type]
    if len(vals) != 2:
        raise ValueError(f"{name}: must be a number or a [low, high] pair, got {v!r}")
    lo, hi = float(vals[0]), float(vals[1])
    if not 0.0 <= lo <= hi <= 1.0:
        raise ValueError(f"{name}: need 0 <= lo <= hi <= 1, got {v!r}")
    return lo, hi


def register() -> None:
    """Register :data:`~dualgraph.ENV_ID` with gymnasium; a no-op when already registered (called on import).
    The id, the entry point and the rule live in :mod:`dualgraph` (which registers without importing the
    env)."""
    _register_env(gymnasium)
