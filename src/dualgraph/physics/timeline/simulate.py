"""One-shot simulation: validate, then :func:`~dualgraph.physics.timeline.hold` the decision from t = 0
(allocate if rates are not given, run the timeline to the end)."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from dualgraph.physics.allocation import rates_to_list  # noqa: F401  (its home; re-exported here)
from dualgraph.physics.decision import Decision
from dualgraph.physics.errors import ValidationError
from dualgraph.physics.scenario import Scenario
from dualgraph.physics.timeline.holding import hold
from dualgraph.physics.timeline.outcome import Outcome
from dualgraph.physics.validation import require_int, require_list, require_mapping, require_number


def simulate(
    scenario: Scenario,
    decision: Decision,
    rates: Mapping[tuple[int, int], float] | None = None,
    allocator: str = "kkt",
    flight_model: str = "constant",
    validate: bool = True,
) -> Outcome:
    """Score a decision on the timeline of docs/design.md#timeline.

    Args:
        scenario: the instance.
        decision: (Y, A, X); validated against ``scenario`` unless ``validate=False``.
        rates: ``(i, j) -> Mbit/s`` per directed retained link; ``None`` allocates first with ``allocator``.
        allocator: ``"kkt"`` | ``"exact"`` | ``"sca"`` (see :func:`dualgraph.physics.allocation.allocate`).
        flight_model: ``"constant"`` or ``"trapezoid"``.
        validate: check the decision and the rates (raises :class:`ValidationError`).

    Returns:
        The :class:`~dualgraph.physics.timeline.Outcome`.
    """
    if validate:
        decision.validate(scenario)
    if rates is not None and validate:
        check_rates(scenario, decision, rates)
        rates = {k: float(r) for k, r in rates.items()}  # numpy scalars as plain floats (the same values)
    return hold(scenario, None, decision, rates=rates, allocator=allocator, flight_model=flight_model)


def check_rates(scenario: Scenario, decision: Decision, rates: Mapping[tuple[int, int], float]) -> None:
    """Rates must be a mapping ``{(i, j): rate}`` of finite numbers > 0 (numpy scalars allowed, ``bool`` not),
    only on retained directed links, and present on every link that carries data under the decision."""
    if not isinstance(rates, Mapping):
        raise TypeError(f"rates: must be a mapping {{(i, j): Mbit/s}}, got {type(rates).__name__}")
    retained = set()
    for i, j in decision.topology:
        retained.add((i, j))
        retained.add((j, i))
    for key, r in rates.items():
        if not (isinstance(key, tuple) and len(key) == 2):
            raise ValidationError(f"rates[{key!r}]", "a key must be a pair (i, j) of UAV indices")
        i, j = key
        f = f"rates[({i}, {j})]"
        if (i, j) not in retained:
            raise ValidationError(f, f"({i}, {j}) is not a retained directed link")
        try:
            ok = require_number(r, f) > 0
        except ValidationError:
            ok = False
        if not ok:
            raise ValidationError(f, f"must be a finite rate > 0, got {r!r}")
    for m, row in enumerate(decision.split):
        i = decision.assign[m]
        for j, x in row:
            if j != i and x > 0 and (i, j) not in rates:
                raise ValidationError("rates", f"missing rate for link ({i}, {j}) carrying task {m}'s data")


def parse_rates(raw: Any, n_uavs: int, field_name: str = "rates") -> dict[tuple[int, int], float]:
    """Parse the §9 rates list ``[{"i", "j", "rate"}, ...]`` into ``{(i, j): rate}``."""
    out: dict[tuple[int, int], float] = {}
    for k, e in enumerate(require_list(raw, field_name)):
        f = f"{field_name}[{k}]"
        require_mapping(e, f, ("i", "j", "rate"), optional=())
        i = require_int(e["i"], f"{f}.i", 0, n_uavs)
        j = require_int(e["j"], f"{f}.j", 0, n_uavs)
        r = require_number(e["rate"], f"{f}.rate")
        if r <= 0:
            raise ValidationError(f"{f}.rate", f"must be > 0, got {r!r}")
        if (i, j) in out:
            raise ValidationError(f, f"duplicate rate for link ({i}, {j})")
        out[(i, j)] = r
    return out
