"""Progress bars of the long steps (oracle labelling, fitting, PPO updates): tqdm with ETA, quiet when
asked (``progress=False``), in CI (the ``CI`` environment variable set to a true value, as CI services do)
or when stderr is neither a terminal nor a Jupyter kernel's (logs, pipes, Hydra's joblib workers)."""

from __future__ import annotations

import os
import sys
from typing import Any

FALSE_VALUES = ("", "0", "false", "no", "off")


def progress_enabled(progress: bool = True) -> bool:
    """Whether bars are shown: ``progress`` and not in CI (``CI`` set and not one of :data:`FALSE_VALUES`)
    and stderr is a terminal (or this is a Jupyter kernel, where ``tqdm.auto`` draws a widget)."""
    if not progress or os.environ.get("CI", "").strip().lower() not in FALSE_VALUES:
        return False
    if _in_jupyter():
        return True
    try:
        return sys.stderr.isatty()
    except (AttributeError, ValueError):  # a replaced or closed stderr
        return False


def _in_jupyter() -> bool:
    ipython = sys.modules.get("IPython")
    if ipython is None:
        return False
    try:
        shell = ipython.get_ipython()
    except Exception:  # an IPython that cannot say
        return False
    return type(shell).__name__ == "ZMQInteractiveShell"


def progress_bar(total: int, desc: str, progress: bool = True, leave: bool = True, unit: str = "it") -> Any:
    """A ``tqdm`` bar (``update``, ``set_postfix``, ``close``) over ``total`` units, drawn on stderr at most
    twice a second; a disabled (silent, no-op) bar when :func:`progress_enabled` says no."""
    from tqdm.auto import tqdm

    return tqdm(
        total=total,
        desc=desc,
        unit=unit,
        leave=leave,
        mininterval=0.5,
        dynamic_ncols=True,
        disable=not progress_enabled(progress),
    )
