"""Progress of a Hydra sweep (``-m``): a Hydra callback (``hydra.callbacks.sweep_progress`` in
``configs/config.yaml``) that prints the number of jobs when the sweep starts and, as each job ends, one
line with the jobs done so far, the elapsed time and the ETA (elapsed time per finished job x jobs left:
the throughput so far, so a parallel launcher is accounted for). It counts finished jobs through marker
files in the sweep directory (``<sweep dir>/.progress/``), so it works with every launcher (basic, joblib,
submitit) whose jobs share the file system."""

from __future__ import annotations

import itertools
import json
import logging
import math
import time
from pathlib import Path
from typing import Any

from hydra.experimental.callback import Callback
from omegaconf import DictConfig, OmegaConf

log = logging.getLogger(__name__)


def count_jobs(config: DictConfig) -> int:
    """The number of jobs of the sweep: the product of the sweep overrides' sizes, from the command line
    (``hydra.overrides.task``) over ``hydra.sweeper.params`` (the basic sweeper's rule: the command line wins
    per key)."""
    from hydra.core.override_parser.overrides_parser import OverridesParser

    params = OmegaConf.select(config, "hydra.sweeper.params", default=None) or {}
    args = [f"{k}={v}" for k, v in params.items()] + list(config.hydra.overrides.task)
    sizes: dict[str, int] = {}
    for o in OverridesParser.create().parse_overrides(args):
        n = len(list(o.sweep_string_iterator())) if o.is_sweep_override() else 1
        sizes[o.get_key_element()] = n
    return math.prod(sizes.values()) if sizes else 1


def eta_text(done: int, total: int, elapsed: float) -> str:
    """``"done/total jobs, elapsed, ETA"``; ETA = ``elapsed / done * (total - done)`` (``?`` before the first
    job ends)."""
    left = max(total - done, 0)
    eta = "?" if done == 0 else _clock(elapsed / done * left)
    return f"{done}/{total} jobs, {_clock(elapsed)} elapsed, ETA {eta}"


def _clock(seconds: float) -> str:
    s = int(round(seconds))
    return f"{s // 3600:d}:{s % 3600 // 60:02d}:{s % 60:02d}"


class SweepProgress(Callback):
    """Hydra callback: one line per finished job of a ``-m`` sweep with the count and the ETA."""

    def __init__(self, enabled: bool = True):
        self.enabled = bool(enabled)

    def _dir(self, config: DictConfig) -> Path:
        return Path(str(config.hydra.sweep.dir)) / ".progress"

    def on_multirun_start(self, config: DictConfig, **kwargs: Any) -> None:
        if not self.enabled:
            return
        d = self._dir(config)
        d.mkdir(parents=True, exist_ok=True)
        n = count_jobs(config)
        (d / "sweep.json").write_text(json.dumps({"start": time.time(), "n_jobs": n}))
        print(f"sweep: {n} jobs -> {config.hydra.sweep.dir}", flush=True)

    def on_job_end(self, config: DictConfig, job_return: Any = None, **kwargs: Any) -> None:
        if not self.enabled:
            return
        d = self._dir(config)
        try:
            info = json.loads((d / "sweep.json").read_text())
        except (OSError, ValueError):  # not a sweep (a single run) or its start was not recorded
            return
        num = OmegaConf.select(config, "hydra.job.num", default=0)
        (d / f"job{num}.done").touch()
        done = len(list(d.glob("job*.done")))
        elapsed = time.time() - float(info["start"])
        overrides = " ".join(itertools.islice(config.hydra.overrides.task, 8))
        status = getattr(getattr(job_return, "status", None), "name", "COMPLETED")
        text = eta_text(done, int(info["n_jobs"]), elapsed)
        print(f"sweep: job #{num} {status.lower()} ({overrides}); {text}", flush=True)
