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

import math
import re

from dualgraph.language.schema import NamedTask, TaskGraph
from dualgraph.physics.errors import ValidationError

_NUM = r"-?\d+(?:\.\d+)?"
_NAME = r"[A-Za-z_][\w\-]*"
# Every pattern below matches in time linear in the clause (no nested or overlapping repetition that can
# backtrack): the clause head is found with one search for "at (x, y)" instead of a lazy ``.*?`` head, and a
# number token is matched possessively and rejected by looking at the one character after it.
_THEN = re.compile(r"then\b\s*,?\s*", re.IGNORECASE)
_AT = re.compile(rf"\bat\s*+\(\s*+(?P<x>{_NUM})\s*+,\s*+(?P<y>{_NUM})\s*+\)", re.IGNORECASE)
_TOKEN = re.compile(r"\s*+(?:(?P<num>(?P<int>-?+\d++)(?:\.\d++)?+)|(?P<other>[A-Za-z_][\w\-/]*+|,|\S))")
_WORD_OR_DOT = re.compile(r"[\w.]")  # a number followed by one of these is not a number token
_MAX_NUM_CHARS = 300  # longer integer literals are converted through float (finite check) instead of int
_CTX_CHARS = 80  # a clause quoted in an error message is cut to this many characters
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
        ctx = _clause_context(k, clause)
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


def _clause_context(k: int, clause: str) -> str:
    """``clause k ('...')`` for error messages, the clause cut to :data:`_CTX_CHARS` characters."""
    shown = clause if len(clause) <= _CTX_CHARS else clause[:_CTX_CHARS] + "..."
    return f"clause {k} ({shown!r})"


def _tokens(rest: str) -> list[str]:
    """The items' tokens: numbers (not directly followed by a letter, digit, "_" or "."), words, "," and any
    other single character; whitespace separates them. Same tokens as the backtracking alternative
    ``NUM(?![\\w.])|WORD|,|\\S`` at every position, in one forward pass: a number directly followed by such a
    character yields its sign and integer digits one character each (no shorter number from inside them can
    succeed either), then its ".", and the scan resumes at its fraction digits (which may start a number)."""
    out: list[str] = []
    pos = 0
    while (t := _TOKEN.match(rest, pos)) is not None:
        if t["num"] is not None and _WORD_OR_DOT.match(rest, t.end()):
            out.extend(t["int"])
            if t.end("int") < t.end():  # a fraction: its "." is a token, its digits are scanned again
                out.append(".")
                pos = t.end("int") + 1
            else:
                pos = t.end()
        else:
            out.append(t["num"] if t["num"] is not None else t["other"])
            pos = t.end()
    return out


def _number(tok: str, what: str, ctx: str, as_float: bool = False) -> float | int:
    """A number token as the int (no ".", unless ``as_float``) or float it spells; a literal beyond the float
    range raises naming ``what`` (``int`` alone would take an unbounded number of digits)."""
    if not as_float and "." not in tok and len(tok) <= _MAX_NUM_CHARS:
        return int(tok)
    x = float(tok)
    if not math.isfinite(x):
        raise ValidationError("text", f"{ctx}: {what} is out of range ({len(tok)}-character number)")
    return x


def _split_head(clause: str) -> tuple[bool, list[str], str, str, str] | None:
    """``(then, head words, x, y, rest)`` of ``["then" [","]] head "at" "(" x "," y ")" rest`` with the first
    "at (x, y)" of the clause, or ``None`` when there is none. One search: linear in the clause."""
    then = _THEN.match(clause)
    start = then.end() if then else 0
    m = _AT.search(clause, start)
    if m is None:
        return None
    return then is not None, clause[start : m.start()].split(), m["x"], m["y"], clause[m.end() :]


def _parse_clause(clause: str, ctx: str) -> tuple[NamedTask, list[str], bool]:
    head = _split_head(clause)
    if head is None:
        raise ValidationError("text", f"{ctx}: expected '[verb] NAME at (x, y) ...'")
    then, words, x, y, rest = head
    if not words or not re.fullmatch(_NAME, words[-1]) or words[-1].lower() in _KEYS:
        raise ValidationError("text", f"{ctx}: expected a task name before 'at'")
    name, description = words[-1], " ".join(words[:-1])
    fields: dict[str, float | int] = {}
    after: list[str] = []
    toks = _tokens(rest)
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
            fields[_KEYS[low]] = _number(toks[i], f"'{tok}'", ctx)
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
    center = [_number(v, f"the {c} coordinate", ctx, as_float=True) for c, v in (("x", x), ("y", y))]
    raw = {"name": name, "description": description, "center": center, **fields}
    try:
        task = NamedTask.from_dict(raw, "task")
    except ValidationError as e:
        raise ValidationError("text", f"{ctx}: {e.field.removeprefix('task.')} {e.reason}") from None
    return task, after, then
