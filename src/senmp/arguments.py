"""Number arguments of the command line, read by the same rules as the experiment files: plain
ASCII decimals (no ``1_000``, ``١٠``, ``nan`` or ``inf``) within a range, one message each."""

from __future__ import annotations

import argparse
from collections.abc import Callable

from senmp.config.schema import Attr


def _typed(attr: Attr) -> Callable[[str], int | float]:
    def parse(text: str) -> int | float:
        try:
            return attr.parse(text)
        except ValueError as exc:
            raise argparse.ArgumentTypeError(f"{exc} ({attr.allowed()})") from None

    return parse


def at_least(low: int) -> Callable[[str], int]:
    """An integer of at least ``low``."""
    return _typed(Attr("value", "int", low=low))  # type: ignore[return-value]


def between(low: int, high: int) -> Callable[[str], int]:
    """An integer from ``low`` to ``high``."""
    return _typed(Attr("value", "int", low=low, high=high))  # type: ignore[return-value]


def positive_float(text: str) -> float:
    """A finite number greater than 0."""
    return float(_typed(Attr("value", "float", low=0, low_open=True))(text))


positive = at_least(1)


def float_between(low: float, high: float) -> Callable[[str], float]:
    """A finite number from ``low`` to ``high`` (e.g. a step size a library asserts on
    beyond that)."""
    parse = _typed(Attr("value", "float", low=low, high=high))
    return lambda text: float(parse(text))


def generation_choice(text: str) -> int | str:
    """``best`` or a generation number >= 1: the ``--generation`` of the commands that take one
    network of a run (export, play, drive, ros-bridge)."""
    if text == "best":
        return text
    value: int | str = at_least(1)(text)
    return value


def network_choice(text: str) -> int | str:
    """``champion`` or a network index >= 0 (``--network``, as :func:`generation_choice`)."""
    if text == "champion":
        return text
    value: int | str = at_least(0)(text)
    return value
