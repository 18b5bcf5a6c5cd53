"""What the command line writes: strict JSON only (a non-finite result is a user error naming the quantity),
to stdout or to a file, and a quiet exit when the reader of stdout goes away (``dualgraph ... | head -1``)."""

from __future__ import annotations

import math
import os
import sys
from typing import Any

from dualgraph.app.errors import CLIError

# the exit status of a command killed by SIGPIPE in a shell (128 + 13), what `yes | head -1` leaves
BROKEN_PIPE_EXIT = 141


def find_nonfinite(obj: Any, path: str = "") -> tuple[str, float] | None:
    """The dotted / indexed path and value of the first NaN or infinite float in ``obj``, else None."""
    if isinstance(obj, float):
        return None if math.isfinite(obj) else (path or "<result>", obj)
    if isinstance(obj, dict):
        for k, v in obj.items():
            hit = find_nonfinite(v, f"{path}.{k}" if path else str(k))
            if hit is not None:
                return hit
    elif isinstance(obj, (list, tuple)):
        for k, v in enumerate(obj):
            hit = find_nonfinite(v, f"{path}[{k}]")
            if hit is not None:
                return hit
    return None


def to_json(obj: Any, where: str = "", **dumps: Any) -> str:
    """``json.dumps(obj, allow_nan=False)``; a NaN / inf anywhere raises :class:`CLIError` naming it.

    ``where`` prefixes the quantity's path (e.g. the scenario file of a ``solve`` line).
    """
    import json

    hit = find_nonfinite(obj)
    if hit is not None:
        name, value = hit
        raise CLIError(
            f"{where + ': ' if where else ''}{name}: the result is not finite ({value}); the inputs "
            "overflow a float (see the scenario field ranges in the README's command-line section)"
        )
    return json.dumps(obj, allow_nan=False, **dumps)


def write_text(path: str, text: str) -> None:
    """Write ``text`` to ``path``; a missing folder, a directory or no permission is a :class:`CLIError`."""
    folder = os.path.dirname(os.path.abspath(path))
    if not os.path.isdir(folder):
        raise CLIError(f"{path}: cannot write: no such folder {folder}")
    try:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
    except IsADirectoryError:
        raise CLIError(f"{path}: cannot write: is a directory") from None
    except OSError as e:
        raise CLIError(f"{path}: cannot write: {e.strerror or e}") from None


def silence_stdout() -> None:
    """After a ``BrokenPipeError``: point stdout at /dev/null so Python's flush at exit cannot fail again."""
    try:
        fd = sys.stdout.fileno()
    except (AttributeError, OSError, ValueError):  # a captured stream (tests): nothing to redirect
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)
