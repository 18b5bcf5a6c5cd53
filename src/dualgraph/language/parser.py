"""Offline parser for a controlled English phrasing of task graphs (no LLM needed).

Grammar (keywords are case-insensitive, names are case-sensitive)::

    text    := clause { (";" | newline) clause }          empty clauses are skipped
    clause  := ["then" [","]] [verb ...] NAME "at" "(" NUM "," NUM ")" { item }
    item    := "after" NAME { ("," | "and") NAME }        B after A: the dependency ["A", "B"]
             | KEY NUM [UNIT]                             KEY: radius (m), data (Mbit), cycles (Gcycles/Mbit),
             | "," | "and"                                     weight, deadline (s); units are optional
    NAME    := a letter or "_", then letters, digits, "_" or "-"
    NUM     := [-]digits[.digits]

"then" makes the task depend on the previous clause's task. The words before NAME (the verb phrase) become the
task's description. Unset fields take the schema defaults. Names may be used in "after" before or after their
own clause. Example::

    survey A at (20, 30) radius 5; then analyse B at (50, 60); C at (10, 80) after A and B;
    D at (70, 20) data 12 deadline 40

Errors are :class:`~dualgraph.physics.errors.ValidationError` with field ``text``, naming the clause.
"""

from __future__ import annotations

import re

from dualgraph.language.schema import NamedTask, TaskGraph
from dualgraph.physics.errors import ValidationError

_NUM = r"-?\d+(?:\.\d+)?"
_NAME = r"[A-Za-z_][\w\-]*"
_HEAD = re.compile(
    rf"^(?:(?P<then>then)\b\s*,?\s*)?(?P<head>.*?)\s*\bat\s*\(\s*(?P<x>{_NUM})\s*,\s*(?P<y>{_NUM})\s*\)(?P<rest>.*)$",
    re.IGNORECASE | re.DOTALL,
)
_TOKEN = re.compile(rf"{_NUM}(?![\w.])|[A-Za-z_][\w\-/]*|,|\S")
_KEYS = {
    "radius": "radius",
    "data": "data",
    "cycles": "cycles_per_bit",
    "weight": "weight",
    "deadline": "deadline",
}
_UNITS = {"radius": ("m",), "data": ("mbit",), "cycles": ("gcycles/mbit",), "weight": (), "deadline": ("s",)}
_ITEMS = "'after NAME', 'radius R', 'data D', 'cycles C', 'weight W' or 'deadline T'"


def parse_text(text: str) -> TaskGraph:
    """Parse the controlled phrasing (module docstring) into a validated :class:`TaskGraph`."""
    if not isinstance(text, str):
        raise ValidationError("text", f"must be a string, got {type(text).__name__}")
    clauses = [c.strip() for c in re.split(r"[;\n]", text)]
    clauses = [c for c in clauses if c]
    if not clauses:
        raise ValidationError("text", "no task clause found")
    tasks: list[NamedTask] = []
    deps: list[tuple[str, str]] = []
    where: dict[str, str] = {}  # name -> where it is defined
    used: dict[tuple[str, str], str] = {}  # dependency -> the clause that states it
    for k, clause in enumerate(clauses, start=1):
        ctx = f"clause {k} ({clause!r})"
        task, after, then = _parse_clause(clause, ctx)
        if task.name in where:
            raise ValidationError(
                "text", f"{ctx}: task {task.name!r} is already defined in {where[task.name]}"
            )
        where[task.name] = f"clause {k}"
        if then:
            if not tasks:
                raise ValidationError("text", f"{ctx}: 'then' needs a previous clause")
            after = [tasks[-1].name, *after]
        for a in after:
            if a == task.name:
                raise ValidationError("text", f"{ctx}: task {a!r} cannot come after itself")
            if (a, task.name) not in used:
                deps.append((a, task.name))
                used[(a, task.name)] = ctx
        tasks.append(task)
    for a, b in deps:
        if a not in where:
            raise ValidationError("text", f"{used[(a, b)]}: unknown task {a!r}")
    try:
        return TaskGraph.from_dict({"tasks": [t.to_dict() for t in tasks], "deps": [list(e) for e in deps]})
    except ValidationError as e:
        raise ValidationError("text", e.reason if e.field == "deps" else str(e)) from None


def _parse_clause(clause: str, ctx: str) -> tuple[NamedTask, list[str], bool]:
    m = _HEAD.match(clause)
    if m is None:
        raise ValidationError("text", f"{ctx}: expected '[verb] NAME at (x, y) ...'")
    words = m["head"].split()
    if not words or not re.fullmatch(_NAME, words[-1]) or words[-1].lower() in _KEYS:
        raise ValidationError("text", f"{ctx}: expected a task name before 'at'")
    name, description = words[-1], " ".join(words[:-1])
    fields: dict[str, float | int] = {}
    after: list[str] = []
    toks = _TOKEN.findall(m["rest"])
    i = 0
    while i < len(toks):
        tok, low = toks[i], toks[i].lower()
        i += 1
        if low in (",", "and"):
            continue
        if low in _KEYS:
            if i >= len(toks) or not re.fullmatch(_NUM, toks[i]):
                raise ValidationError("text", f"{ctx}: '{tok}' needs a number")
            if _KEYS[low] in fields:
                raise ValidationError("text", f"{ctx}: '{tok}' given twice")
            fields[_KEYS[low]] = int(toks[i]) if "." not in toks[i] else float(toks[i])
            i += 1
            if i < len(toks) and toks[i].lower() in _UNITS[low]:
                i += 1
        elif low == "after":
            start = len(after)
            while i < len(toks) and toks[i].lower() not in _KEYS and toks[i].lower() != "after":
                t = toks[i]
                i += 1
                if t.lower() in (",", "and"):
                    continue
                if not re.fullmatch(_NAME, t):
                    raise ValidationError("text", f"{ctx}: expected a task name after 'after', got {t!r}")
                after.append(t)
            if len(after) == start:
                raise ValidationError("text", f"{ctx}: 'after' needs at least one task name")
        else:
            raise ValidationError("text", f"{ctx}: unexpected {tok!r}; expected {_ITEMS}")
    raw = {"name": name, "description": description, "center": [float(m["x"]), float(m["y"])], **fields}
    try:
        task = NamedTask.from_dict(raw, "task")
    except ValidationError as e:
        raise ValidationError("text", f"{ctx}: {e.field.removeprefix('task.')} {e.reason}") from None
    return task, after, m["then"] is not None
