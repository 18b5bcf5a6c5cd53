"""One (method, scenario) episode as a tidy record (:class:`EpisodeRecord`), and its CSV I/O."""

from __future__ import annotations

import csv
import dataclasses
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from typing import Any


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
    conv: dict[str, Callable[[str], Any]] = {
        "int": int,
        "float": float,
        "str": str,
        "bool": lambda s: s == "True",
    }
    types = {f.name: conv[str(f.type)] for f in dataclasses.fields(EpisodeRecord)}
    with open(path, newline="", encoding="utf-8") as fh:
        return [EpisodeRecord(**{k: types[k](v) for k, v in row.items()}) for row in csv.DictReader(fh)]
