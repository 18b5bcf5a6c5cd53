"""Scenario records (UAVs, tasks, candidate links) with validated JSON I/O (docs/design.md#scenario,
docs/cli.md#file-formats).

The records are frozen dataclasses; array views used by the hot paths (allocator, timeline, env) are cached
on first access. Generation lives in :mod:`dualgraph.physics.generator`.

:meth:`Scenario.from_dict` rejects unknown keys (naming them) and bounds every physical field to
:data:`FIELD_RANGES` (units of docs/design.md#units): positive quantities lie in [1e-6, 1e6] (``deadline`` up
to
1e9 s), ``radius`` and ``weight`` in [0, 1e6], coordinates and velocity components in [-1e6, 1e6], link
``gain`` in [1e-12, 1e12], ``los`` in [1e-12, 1], ``N0`` in [1e-12, 1e6] W/MHz and ``R_min`` in [1e-6, 1e3]
Mbit/s. The paper's ranges (docs/design.md#scenario) lie far inside them; within them no single quantity
overflows a
float (a result that still does, e.g. ``2^(R_min/b)`` for ``R_min`` far above a tiny ``B_max``, is reported
as an error by the command line).
"""

from __future__ import annotations

import os
from collections.abc import Callable, Hashable
from dataclasses import dataclass, field
from enum import IntEnum
from functools import cached_property
from typing import Any, TypeVar

import numpy as np

from dualgraph.physics.errors import ValidationError
from dualgraph.physics.jsonio import read_json
from dualgraph.physics.validation import (
    require_int,
    require_list,
    require_mapping,
    require_range,
    require_vec2,
)

SCHEMA_VERSION = 1


class TaskCol(IntEnum):
    """Column index of :attr:`Scenario.task_array` by name (:data:`TASK_COLUMNS` in order)."""

    X = 0
    Y = 1
    RADIUS = 2
    DATA = 3
    CYCLES_PER_BIT = 4
    WEIGHT = 5
    DEADLINE = 6


class UavCol(IntEnum):
    """Column index of :attr:`Scenario.uav_array` by name (:data:`UAV_COLUMNS` in order)."""

    X = 0
    Y = 1
    VX = 2
    VY = 3
    SENSE_RATE = 4
    P_MAX = 5
    B_MAX = 6
    CPU_FREQ = 7
    KAPPA = 8
    V_MAX = 9
    A_MAX = 10


# (strict lower, inclusive lower, inclusive upper) bound per field; coordinates: |x| <= COORD_BOUND
FIELD_RANGES: dict[str, tuple[float | None, float | None, float]] = {
    **{k: (0.0, 1e-6, 1e6) for k in ("sense_rate", "p_max", "b_max", "cpu_freq", "kappa", "v_max", "a_max")},
    "radius": (None, 0.0, 1e6),
    "data": (0.0, 1e-6, 1e6),
    "cycles_per_bit": (0.0, 1e-6, 1e6),
    "weight": (None, 0.0, 1e6),
    "deadline": (0.0, 1e-6, 1e9),
    "gain": (0.0, 1e-12, 1e12),
    "los": (0.0, 1e-12, 1.0),
    "N0": (0.0, 1e-12, 1e6),
    "R_min": (0.0, 1e-6, 1e3),
}
COORD_BOUND = 1e6

TASK_COLUMNS = tuple(c.name.lower() for c in TaskCol)  # x, y, radius, data, cycles_per_bit, weight, deadline
UAV_COLUMNS = tuple(c.name.lower() for c in UavCol)  # x, y, vx, vy, sense_rate, ..., v_max, a_max


_T = TypeVar("_T")


@dataclass(frozen=True)
class UAV:
    """One UAV: the node feature of eq. eqUavFeature (units: m, m/s, Mbit/s, W, MHz, GHz, m/s²)."""

    pos: tuple[float, float]
    vel: tuple[float, float] = (0.0, 0.0)
    sense_rate: float = 8.0
    p_max: float = 1.0
    b_max: float = 30.0
    cpu_freq: float = 10.0
    kappa: float = 1.0
    v_max: float = 10.0
    a_max: float = 4.0


@dataclass(frozen=True)
class Task:
    """One sensing task: the node feature of eq. eqTaskFeature (m, Mbit, Gcycles/Mbit, -, s)."""

    center: tuple[float, float]
    radius: float = 4.0
    data: float = 10.0
    cycles_per_bit: float = 5.0
    weight: float = 1.0
    deadline: float = 40.0


@dataclass(frozen=True)
class Link:
    """An undirected candidate link ``i < j`` with the edge feature of eq. eqUavEdgeFeature."""

    i: int
    j: int
    gain: float
    los: float

    @property
    def eq_gain(self) -> float:
        """Implements eq. eqEquivalentChannelGain: ``g_bar = g * rho_LOS``."""
        return self.gain * self.los


@dataclass(frozen=True)
class Params:
    """Global channel parameters: noise PSD ``N0`` (W/MHz) and minimum link rate ``R_min`` (Mbit/s)."""

    N0: float = 0.018
    R_min: float = 0.10


@dataclass(frozen=True)
class Scenario:
    """A problem instance: N UAVs, M tasks, the task DAG ``deps`` (p, m) = "m after p", candidate links."""

    uavs: tuple[UAV, ...]
    tasks: tuple[Task, ...]
    deps: tuple[tuple[int, int], ...]
    links: tuple[Link, ...]
    params: Params = field(default_factory=Params)

    # ------------------------------------------------------------------ sizes and cached views
    def memo(self, key: Hashable, build: Callable[[Scenario], _T]) -> _T:
        """``build(self)``, computed once per ``key`` and kept on this frozen instance (in its ``__dict__``,
        where ``functools.cached_property`` keeps its values): the per-scenario views other modules cache
        (allocator, timeline, observations). Not part of equality, hashing or JSON."""
        cache = self.__dict__.setdefault("_memo", {})
        value = cache.get(key)
        if value is None:
            value = cache[key] = build(self)
        return value

    @property
    def n_uavs(self) -> int:
        return len(self.uavs)

    @property
    def n_tasks(self) -> int:
        return len(self.tasks)

    @cached_property
    def preds(self) -> tuple[tuple[int, ...], ...]:
        """Implements eq. eqPredecessorSet: ``P(m)`` for each task."""
        out: list[list[int]] = [[] for _ in self.tasks]
        for p, m in self.deps:
            out[m].append(p)
        return tuple(tuple(sorted(x)) for x in out)

    @cached_property
    def succs(self) -> tuple[tuple[int, ...], ...]:
        out: list[list[int]] = [[] for _ in self.tasks]
        for p, m in self.deps:
            out[p].append(m)
        return tuple(tuple(sorted(x)) for x in out)

    @cached_property
    def task_adj(self) -> np.ndarray:
        """``A_Task[p, m] = 1`` iff p is a predecessor of m. Shape [M, M]."""
        a = np.zeros((self.n_tasks, self.n_tasks), dtype=bool)
        for p, m in self.deps:
            a[p, m] = True
        return a

    @cached_property
    def candidate_adj(self) -> np.ndarray:
        """Symmetric candidate adjacency. Shape [N, N], bool."""
        a = np.zeros((self.n_uavs, self.n_uavs), dtype=bool)
        for lk in self.links:
            a[lk.i, lk.j] = a[lk.j, lk.i] = True
        return a

    @cached_property
    def gain_matrix(self) -> np.ndarray:
        """Raw gain ``g_ij`` on candidate links, 0 elsewhere. Shape [N, N]."""
        g = np.zeros((self.n_uavs, self.n_uavs))
        for lk in self.links:
            g[lk.i, lk.j] = g[lk.j, lk.i] = lk.gain
        return g

    @cached_property
    def los_matrix(self) -> np.ndarray:
        """``rho_LOS`` on candidate links, 0 elsewhere. Shape [N, N]."""
        g = np.zeros((self.n_uavs, self.n_uavs))
        for lk in self.links:
            g[lk.i, lk.j] = g[lk.j, lk.i] = lk.los
        return g

    @cached_property
    def eq_gain_matrix(self) -> np.ndarray:
        """Equivalent gain ``g_bar_ij`` (eq. eqEquivalentChannelGain) on candidate links. Shape [N, N]."""
        return self.gain_matrix * self.los_matrix

    @cached_property
    def candidate_pairs(self) -> tuple[tuple[int, int], ...]:
        """All candidate links as sorted ``(i, j)`` pairs, ``i < j``."""
        return tuple(sorted((lk.i, lk.j) for lk in self.links))

    @cached_property
    def uav_array(self) -> np.ndarray:
        """UAV attributes as columns
        ``x, y, vx, vy, sense_rate, p_max, b_max, cpu_freq, kappa, v_max, a_max``.

        Shape [N, 11].
        """
        return np.array(
            [
                [*u.pos, *u.vel, u.sense_rate, u.p_max, u.b_max, u.cpu_freq, u.kappa, u.v_max, u.a_max]
                for u in self.uavs
            ],
            dtype=float,
        ).reshape(self.n_uavs, len(UAV_COLUMNS))

    @cached_property
    def task_array(self) -> np.ndarray:
        """Task attributes ``x, y, radius, data, cycles_per_bit, weight, deadline``. Shape [M, 7]."""
        return np.array(
            [[*t.center, t.radius, t.data, t.cycles_per_bit, t.weight, t.deadline] for t in self.tasks],
            dtype=float,
        ).reshape(self.n_tasks, len(TASK_COLUMNS))

    # ------------------------------------------------------------------ JSON
    def to_dict(self) -> dict[str, Any]:
        """The §9 JSON form (``version`` 1)."""
        return {
            "version": SCHEMA_VERSION,
            "uavs": [
                {
                    "pos": list(u.pos),
                    "vel": list(u.vel),
                    "sense_rate": u.sense_rate,
                    "p_max": u.p_max,
                    "b_max": u.b_max,
                    "cpu_freq": u.cpu_freq,
                    "kappa": u.kappa,
                    "v_max": u.v_max,
                    "a_max": u.a_max,
                }
                for u in self.uavs
            ],
            "tasks": [
                {
                    "center": list(t.center),
                    "radius": t.radius,
                    "data": t.data,
                    "cycles_per_bit": t.cycles_per_bit,
                    "weight": t.weight,
                    "deadline": t.deadline,
                }
                for t in self.tasks
            ],
            "deps": [[p, m] for p, m in self.deps],
            "links": [{"i": lk.i, "j": lk.j, "gain": lk.gain, "los": lk.los} for lk in self.links],
            "params": {"N0": self.params.N0, "R_min": self.params.R_min},
        }

    @classmethod
    def from_dict(cls, d: Any) -> Scenario:
        """Parse and validate the §9 JSON form. Raises :class:`ValidationError` naming the field."""
        require_mapping(d, "", ("version", "uavs", "tasks", "deps", "links", "params"), optional=())
        if type(d["version"]) is not int or d["version"] != SCHEMA_VERSION:  # not True, not 1.0
            raise ValidationError("version", f"must be the integer {SCHEMA_VERSION}, got {d['version']!r}")
        uavs = tuple(_parse_uav(u, f"uavs[{k}]") for k, u in enumerate(require_list(d["uavs"], "uavs")))
        if not uavs:
            raise ValidationError("uavs", "must hold at least one UAV")
        tasks = tuple(_parse_task(t, f"tasks[{k}]") for k, t in enumerate(require_list(d["tasks"], "tasks")))
        if not tasks:
            raise ValidationError("tasks", "must hold at least one task")
        deps = parse_deps(d["deps"], len(tasks))
        links = _parse_links(d["links"], len(uavs))
        p = require_mapping(d["params"], "params", ("N0", "R_min"), optional=())
        params = Params(N0=_field(p, "N0", "params"), R_min=_field(p, "R_min", "params"))
        return cls(uavs=uavs, tasks=tasks, deps=deps, links=links, params=params)


_UAV_POSITIVE = ("sense_rate", "p_max", "b_max", "cpu_freq", "kappa", "v_max", "a_max")
_TASK_FIELDS = ("center", "radius", "data", "cycles_per_bit", "weight", "deadline")


def _field(d: dict, key: str, f: str) -> float:
    """``d[key]`` as a finite float in its :data:`FIELD_RANGES` range, or raise naming ``f.key``."""
    gt, ge, le = FIELD_RANGES[key]
    return require_range(d[key], f"{f}.{key}", gt=gt, ge=ge, le=le)


def _parse_uav(u: Any, f: str) -> UAV:
    require_mapping(u, f, ("pos", "vel", *_UAV_POSITIVE), optional=())
    vals = {k: _field(u, k, f) for k in _UAV_POSITIVE}
    return UAV(
        pos=require_vec2(u["pos"], f"{f}.pos", COORD_BOUND),
        vel=require_vec2(u["vel"], f"{f}.vel", COORD_BOUND),
        **vals,
    )


def _parse_task(t: Any, f: str) -> Task:
    require_mapping(t, f, _TASK_FIELDS, optional=())
    return Task(
        center=require_vec2(t["center"], f"{f}.center", COORD_BOUND),
        **{k: _field(t, k, f) for k in _TASK_FIELDS[1:]},
    )


def parse_deps(raw: Any, n_tasks: int, field_name: str = "deps") -> tuple[tuple[int, int], ...]:
    """Validate precedence edges ``[p, m]`` (m after p): in range, no self-loop or duplicate, acyclic."""
    seen: set[tuple[int, int]] = set()
    out = []
    for k, e in enumerate(require_list(raw, field_name)):
        f = f"{field_name}[{k}]"
        if not isinstance(e, (list, tuple)) or len(e) != 2:
            raise ValidationError(f, f"must be a pair [p, m], got {e!r}")
        p = require_int(e[0], f"{f}[0]", 0, n_tasks)
        m = require_int(e[1], f"{f}[1]", 0, n_tasks)
        if p == m:
            raise ValidationError(f, f"self-dependency of task {p}")
        if (p, m) in seen:
            raise ValidationError(f, f"duplicate dependency [{p}, {m}]")
        seen.add((p, m))
        out.append((p, m))
    cycle = find_cycle(n_tasks, out)
    if cycle is not None:
        raise ValidationError(field_name, "must be acyclic; cycle " + " -> ".join(map(str, cycle)))
    return tuple(out)


def find_cycle(n: int, edges: list[tuple[int, int]]) -> list[int] | None:
    """Return one directed cycle as a node list ``[a, b, ..., a]``, or ``None`` if the graph is a DAG."""
    succ: list[list[int]] = [[] for _ in range(n)]
    for p, m in edges:
        succ[p].append(m)
    color = [0] * n  # 0 new, 1 on stack, 2 done
    parent = [-1] * n
    for root in range(n):
        if color[root]:
            continue
        stack = [(root, iter(succ[root]))]
        color[root] = 1
        while stack:
            v, it = stack[-1]
            nxt = next(it, None)
            if nxt is None:
                color[v] = 2
                stack.pop()
            elif color[nxt] == 0:
                color[nxt] = 1
                parent[nxt] = v
                stack.append((nxt, iter(succ[nxt])))
            elif color[nxt] == 1:
                cyc = [nxt]
                w = v
                while w != nxt:
                    cyc.append(w)
                    w = parent[w]
                cyc.append(nxt)
                return cyc[::-1]
    return None


def _parse_links(raw: Any, n_uavs: int) -> tuple[Link, ...]:
    out = []
    seen: set[tuple[int, int]] = set()
    for k, lk in enumerate(require_list(raw, "links")):
        f = f"links[{k}]"
        require_mapping(lk, f, ("i", "j", "gain", "los"), optional=())
        i = require_int(lk["i"], f"{f}.i", 0, n_uavs)
        j = require_int(lk["j"], f"{f}.j", 0, n_uavs)
        if i == j:
            raise ValidationError(f, f"self-link of UAV {i}")
        key = (min(i, j), max(i, j))
        if key in seen:
            raise ValidationError(f, f"duplicate link {key}")
        seen.add(key)
        gain, los = _field(lk, "gain", f), _field(lk, "los", f)
        out.append(Link(i=key[0], j=key[1], gain=gain, los=los))
    return tuple(out)


CASE_KEYS = ("scenario", "decision", "rates")


def load_scenario(path: str | os.PathLike) -> Scenario:
    """The scenario of a §9 JSON file, or of a case file holding one under ``"scenario"``.

    A case file may hold only ``scenario``, ``decision`` and ``rates`` (:data:`CASE_KEYS`).

    Raises:
        ValidationError: an unreadable file (:func:`~dualgraph.physics.jsonio.read_json`), invalid JSON, an
            unknown key or an invalid scenario (the field prefixed by the path).
    """
    raw = read_json(path)
    if isinstance(raw, dict) and "scenario" in raw and "uavs" not in raw:  # a case file
        try:
            require_mapping(raw, "", ("scenario",), optional=CASE_KEYS[1:])
        except ValidationError as e:
            raise ValidationError(f"{path}: {e.field}", e.reason) from None
        raw = raw["scenario"]
    require_mapping(raw, str(path), ())
    try:
        return Scenario.from_dict(raw)
    except ValidationError as e:
        raise ValidationError(f"{path}: {e.field}", e.reason) from None
