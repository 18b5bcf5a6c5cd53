"""Atomic, durable output files (one home): :func:`atomic_path` and :func:`atomic_write`.

Every result, job and checkpoint file is written to a uniquely named temporary file in its target folder
(:func:`tempfile.mkstemp`, so concurrent writers never share one), flushed to disk (``fsync``) and renamed
over the target; a reader sees the old file or the whole new one, never a part, and a crash leaves at
most a hidden ``.<name>.*.tmp<ext>`` file behind.
"""

from __future__ import annotations

import contextlib
import os
import tempfile
from collections.abc import Callable, Iterator
from typing import IO


@contextlib.contextmanager
def atomic_path(path: str | os.PathLike) -> Iterator[str]:
    """A temporary path next to ``path`` to write to; on leaving the block it is ``fsync`` ed and renamed
    to ``path`` (on an error it is removed and ``path`` is untouched). The temporary name keeps the
    extension, so writers that infer the format from it (figures) work."""
    path = os.fspath(path)
    folder = os.path.dirname(os.path.abspath(path))
    stem, ext = os.path.splitext(os.path.basename(path))
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{stem}.", suffix=f".tmp{ext}")
    os.close(fd)
    try:
        yield tmp
        with open(tmp, "rb+") as fh:
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise
    with contextlib.suppress(OSError):  # make the rename itself durable
        dfd = os.open(folder, os.O_RDONLY)
        try:
            os.fsync(dfd)
        finally:
            os.close(dfd)


def atomic_write(path: str | os.PathLike, write: Callable[[IO[bytes]], object]) -> None:
    """Fill ``path`` atomically: ``write(fh)`` writes to the open temporary file (:func:`atomic_path`)."""
    with atomic_path(path) as tmp, open(tmp, "wb") as fh:
        write(fh)


def write_text(path: str | os.PathLike, text: str) -> None:
    """Write UTF-8 ``text`` to ``path`` atomically."""
    atomic_write(path, lambda fh: fh.write(text.encode("utf-8")))
