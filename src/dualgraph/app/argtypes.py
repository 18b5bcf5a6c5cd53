"""argparse argument types shared by the subcommands (a module of its own, so that ``cli`` and the
subcommand modules it imports do not import each other)."""

from __future__ import annotations

import argparse
from collections.abc import Callable, Sequence

from dualgraph.app.errors import CLIError
from dualgraph.physics.allocation import ALLOCATORS


def positive_int(text: str) -> int:
    """argparse type: an integer >= 1."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be an integer >= 1, got {value}")
    return value


def bounded_int(lo: int, hi: int) -> Callable[[str], int]:
    """argparse type: an integer in ``lo..hi``."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an integer in {lo}..{hi}, got {text!r}") from None
        if not lo <= value <= hi:
            shown = str(value) if len(str(value)) <= 30 else f"an integer of {len(str(value))} digits"
            raise argparse.ArgumentTypeError(f"must be an integer in {lo}..{hi}, got {shown}")
        return value

    return parse


def method_name(names: Sequence[str]) -> Callable[[str], str]:
    """argparse type of ``--method``: a decision method of ``names``; an allocator name (the old meaning of
    ``--method`` in ``allocate``) says to use ``--allocator``."""

    def parse(text: str) -> str:
        if text in ALLOCATORS:
            raise argparse.ArgumentTypeError(
                f"{text!r} is an allocator: use --allocator {text} (--method is the decision method)"
            )
        if text not in names:
            raise argparse.ArgumentTypeError(f"must be one of {', '.join(names)}, got {text!r}")
        return text

    return parse


class Renamed(argparse.Action):
    """A removed flag: using it is a one-line error naming its new spelling."""

    def __init__(self, option_strings, dest, new: str = "", **kwargs):
        super().__init__(option_strings, dest, help=argparse.SUPPRESS, **kwargs)
        self.new = new

    def __call__(self, parser, namespace, values, option_string=None):
        raise CLIError(f"{option_string}: was renamed; use {self.new}")
