"""The task-graph JSON of the application case (paper Sec. IV-B; docs/cli.md#file-formats), validated as
untrusted input.

Format::

    {"tasks": [{"name": "A", "description": "survey", "center": [x, y], "radius": 4, "data": 10,
                "cycles_per_bit": 5, "weight": 1, "deadline": 60}, ...],
     "deps": [["A", "B"], ...]}

``["A", "B"]`` means "B after A". Only ``name`` and ``center`` are required; ``deps`` may be left out. The
defaults (:data:`DEFAULTS`) and units (docs/design.md#units): radius 4 m, data 10 Mbit, cycles_per_bit 5
Gcycles/Mbit,
weight 1, deadline 60 s, description "". Unknown keys are rejected, names are unique, deps must name known
tasks and form a DAG; every error is a :class:`~dualgraph.physics.errors.ValidationError` naming the field.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from dualgraph.physics.errors import ValidationError
from dualgraph.physics.scenario import find_cycle
from dualgraph.physics.validation import require_number, require_vec2

MAX_TASKS = 64
MAX_NAME = 64
MAX_DESCRIPTION = 500
DEFAULTS: dict[str, Any] = {
    "description": "",
    "radius": 4.0,
    "data": 10.0,
    "cycles_per_bit": 5.0,
    "weight": 1.0,
    "deadline": 60.0,
}
# field -> (lower bound, strict?)
_BOUNDS = {
    "radius": (0.0, False),
    "data": (0.0, True),
    "cycles_per_bit": (0.0, True),
    "weight": (0.0, False),
    "deadline": (0.0, True),
}
_TASK_KEYS = ("name", "description", "center", *_BOUNDS)
_UNITS = {"radius": "m", "data": "Mbit", "cycles_per_bit": "Gcycles/Mbit", "weight": "", "deadline": "s"}

TASK_GRAPH_JSON_SCHEMA: dict[str, Any] = {
    "$schema": "https://json-schema.org/draft/2020-12/schema",
    "title": "TaskGraph",
    "description": 'Sensing tasks and their precedence: ["A", "B"] in deps means task B starts after task A.',
    "type": "object",
    "additionalProperties": False,
    "required": ["tasks"],
    "properties": {
        "tasks": {
            "type": "array",
            "minItems": 1,
            "maxItems": MAX_TASKS,
            "items": {
                "type": "object",
                "additionalProperties": False,
                "required": ["name", "center"],
                "properties": {
                    "name": {"type": "string", "minLength": 1, "maxLength": MAX_NAME},
                    "description": {"type": "string", "maxLength": MAX_DESCRIPTION, "default": ""},
                    "center": {
                        "type": "array",
                        "items": {"type": "number"},
                        "minItems": 2,
                        "maxItems": 2,
                        "description": "task area centre [x, y] in m",
                    },
                    **{
                        k: {
                            "type": "number",
                            ("exclusiveMinimum" if strict else "minimum"): lo,
                            "default": DEFAULTS[k],
                            "description": f"unit: {_UNITS[k]}" if _UNITS[k] else "dimensionless",
                        }
                        for k, (lo, strict) in _BOUNDS.items()
                    },
                },
            },
        },
        "deps": {
            "type": "array",
            "default": [],
            "items": {"type": "array", "items": {"type": "string"}, "minItems": 2, "maxItems": 2},
        },
    },
}


@dataclass(frozen=True)
class NamedTask:
    """One task of a task graph; the numeric fields are those of :class:`dualgraph.physics.scenario.Task`."""

    name: str
    center: tuple[float, float]
    description: str = DEFAULTS["description"]
    radius: float = DEFAULTS["radius"]
    data: float = DEFAULTS["data"]
    cycles_per_bit: float = DEFAULTS["cycles_per_bit"]
    weight: float = DEFAULTS["weight"]
    deadline: float = DEFAULTS["deadline"]

    def to_dict(self) -> dict[str, Any]:
        return {
            "name": self.name,
            "description": self.description,
            "center": list(self.center),
            **{k: getattr(self, k) for k in _BOUNDS},
        }

    @classmethod
    def from_dict(cls, d: Any, field: str = "task") -> NamedTask:
        """Validate one task object (``field`` prefixes the error paths, e.g. ``tasks[1]``)."""
        if not isinstance(d, dict):
            raise ValidationError(field, f"must be an object, got {type(d).__name__}")
        for key in d:
            if key not in _TASK_KEYS:
                raise ValidationError(f"{field}.{key}", f"unknown key (allowed: {', '.join(_TASK_KEYS)})")
        for key in ("name", "center"):
            if key not in d:
                raise ValidationError(f"{field}.{key}", "is required")
        name = d["name"]
        if not isinstance(name, str) or not name.strip():
            raise ValidationError(f"{field}.name", f"must be a non-empty string, got {name!r}")
        if len(name) > MAX_NAME:
            raise ValidationError(f"{field}.name", f"must be at most {MAX_NAME} characters, got {len(name)}")
        desc = d.get("description", DEFAULTS["description"])
        if not isinstance(desc, str):
            raise ValidationError(f"{field}.description", f"must be a string, got {type(desc).__name__}")
        if len(desc) > MAX_DESCRIPTION:
            raise ValidationError(f"{field}.description", f"must be at most {MAX_DESCRIPTION} characters")
        vals = {
            k: _bounded(d.get(k, DEFAULTS[k]), f"{field}.{k}", lo, strict)
            for k, (lo, strict) in _BOUNDS.items()
        }
        return cls(
            name=name.strip(), center=_center(d["center"], f"{field}.center"), description=desc, **vals
        )


def _in_float_range(raw: Any, field: str) -> Any:
    """``raw`` unchanged, unless it is an integer too large for a float (ValidationError naming ``field``)."""
    if isinstance(raw, int) and not isinstance(raw, bool):
        try:
            float(raw)
        except OverflowError:
            digits = int(raw.bit_length() * 0.30103) + 1
            raise ValidationError(field, f"must be finite, got an integer of about {digits} digits") from None
    return raw


def _center(raw: Any, field: str) -> tuple[float, float]:
    if isinstance(raw, (list, tuple)) and len(raw) == 2:
        for k in (0, 1):
            _in_float_range(raw[k], f"{field}[{k}]")
    return require_vec2(raw, field)


def _bounded(raw: Any, field: str, lo: float, strict: bool) -> float:
    x = require_number(_in_float_range(raw, field), field)
    if (strict and not x > lo) or (not strict and not x >= lo):
        raise ValidationError(field, f"must be {'>' if strict else '>='} {lo:g}, got {raw!r}")
    return x


@dataclass(frozen=True)
class TaskGraph:
    """Named tasks and precedence edges ``(a, b)`` = "b after a". Build with :meth:`from_dict` (validated)."""

    tasks: tuple[NamedTask, ...]
    deps: tuple[tuple[str, str], ...] = ()

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(t.name for t in self.tasks)

    def index(self, name: str) -> int:
        """Position of the task called ``name``."""
        return self.names.index(name)

    def index_deps(self) -> tuple[tuple[int, int], ...]:
        """The deps as task-index pairs ``(p, m)`` (the scenario's form)."""
        pos = {n: k for k, n in enumerate(self.names)}
        return tuple((pos[a], pos[b]) for a, b in self.deps)

    def to_dict(self) -> dict[str, Any]:
        """The JSON form with every default filled in."""
        return {"tasks": [t.to_dict() for t in self.tasks], "deps": [[a, b] for a, b in self.deps]}

    @classmethod
    def from_dict(cls, d: Any) -> TaskGraph:
        """Parse and validate untrusted JSON data. Raises :class:`ValidationError` naming the field."""
        if not isinstance(d, dict):
            raise ValidationError("<root>", f"must be an object, got {type(d).__name__}")
        for key in d:
            if key not in ("tasks", "deps"):
                raise ValidationError(str(key), "unknown key (allowed: tasks, deps)")
        if "tasks" not in d:
            raise ValidationError("tasks", "is required")
        raw_tasks = d["tasks"]
        if not isinstance(raw_tasks, list):
            raise ValidationError("tasks", f"must be a list, got {type(raw_tasks).__name__}")
        if not raw_tasks:
            raise ValidationError("tasks", "must hold at least one task")
        if len(raw_tasks) > MAX_TASKS:
            raise ValidationError("tasks", f"must hold at most {MAX_TASKS} tasks, got {len(raw_tasks)}")
        tasks = []
        seen: dict[str, int] = {}
        for k, raw in enumerate(raw_tasks):
            t = NamedTask.from_dict(raw, f"tasks[{k}]")
            if t.name in seen:
                raise ValidationError(
                    f"tasks[{k}].name", f"duplicate name {t.name!r} (also tasks[{seen[t.name]}])"
                )
            seen[t.name] = k
            tasks.append(t)
        deps = _parse_deps(d.get("deps", []), seen)
        cycle = find_cycle(len(tasks), [(seen[a], seen[b]) for a, b in deps])
        if cycle is not None:
            raise ValidationError("deps", "cycle " + " -> ".join(tasks[k].name for k in cycle))
        return cls(tasks=tuple(tasks), deps=deps)


def _parse_deps(raw: Any, names: dict[str, int]) -> tuple[tuple[str, str], ...]:
    if not isinstance(raw, list):
        raise ValidationError("deps", f"must be a list, got {type(raw).__name__}")
    out: list[tuple[str, str]] = []
    seen: set[tuple[str, str]] = set()
    for k, e in enumerate(raw):
        f = f"deps[{k}]"
        if not isinstance(e, list) or len(e) != 2:
            raise ValidationError(f, f'must be a pair ["A", "B"] (B after A), got {e!r}')
        for s in (0, 1):
            if not isinstance(e[s], str):
                raise ValidationError(f"{f}[{s}]", f"must be a task name, got {e[s]!r}")
        a, b = e[0].strip(), e[1].strip()
        for s, nm in ((0, a), (1, b)):
            if nm not in names:
                raise ValidationError(f"{f}[{s}]", f"unknown task {nm!r}")
        if a == b:
            raise ValidationError(f, f"task {a!r} cannot depend on itself")
        if (a, b) in seen:
            raise ValidationError(f, f"duplicate dependency [{a!r}, {b!r}]")
        seen.add((a, b))
        out.append((a, b))
    return tuple(out)
