"""Provenance of a job: ``metadata.json`` with the git commit, config, seeds and library versions."""

from __future__ import annotations

import json
import os
import platform
import subprocess
import time
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from dualgraph.evaluation.files import atomic_path, write_text

LIBRARIES = ("dualgraph", "numpy", "scipy", "networkx", "cvxpy", "clarabel", "gymnasium", "torch")


LIBRARIES += ("hydra-core", "omegaconf", "matplotlib", "hydra-joblib-launcher", "hydra-submitit-launcher")


METADATA = "metadata.json"
__all__ = [
    "METADATA",
    "atomic_path",
    "git_info",
    "library_versions",
    "write_json",
    "write_metadata",
    "write_text",
]


# ---------------------------------------------------------------------------------------------- metadata
def write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write JSON atomically (:func:`dualgraph.evaluation.files.atomic_path`: a unique temporary file in
    the folder, ``fsync``, rename; concurrent writers of one folder never collide)."""
    write_text(path, json.dumps(obj, indent=2, sort_keys=True, default=str))


def git_info(root: str | os.PathLike = ".") -> dict[str, Any]:
    """``{"commit", "dirty"}`` of the repository at ``root`` (None values outside a git checkout)."""

    def git(*args: str) -> str | None:
        try:
            p = subprocess.run(["git", *args], cwd=root, capture_output=True, text=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired):
            return None
        return p.stdout.strip() if p.returncode == 0 else None

    commit = git("rev-parse", "HEAD")
    status = git("status", "--porcelain", "--untracked-files=no")
    return {"commit": commit, "dirty": None if status is None else bool(status)}


def library_versions(names: Sequence[str] = LIBRARIES) -> dict[str, str | None]:
    """Installed versions of ``names`` (None when missing), plus the Python version."""
    from importlib.metadata import PackageNotFoundError, version

    out: dict[str, str | None] = {"python": platform.python_version()}
    for n in names:
        try:
            out[n] = version(n)
        except PackageNotFoundError:
            out[n] = None
    return out


def write_metadata(job_dir: str | os.PathLike, **fields: Any) -> Path:
    """Write ``metadata.json`` (the job's finish mark) with ``fields`` plus git, versions, host and time."""
    root = Path(__file__).resolve().parents[2]
    meta = {
        **fields,
        "git": git_info(root),
        "versions": library_versions(),
        "host": {"cpus": os.cpu_count(), "platform": platform.platform()},
        "finished_at": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    path = Path(job_dir) / METADATA
    write_json(path, meta)
    return path
