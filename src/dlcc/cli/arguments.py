"""The values of the ``dlcc`` command's arguments: argparse ``type`` converters.

Each one raises ``argparse.ArgumentTypeError`` with a one-line message naming the
expected value and the text given; :func:`dlcc.cli.build_parser` uses them.
"""

from __future__ import annotations

import argparse
import math
from typing import Callable

import numpy as np

from dlcc.sweep import grid


def integer(low: int) -> Callable[[str], int]:
    """An argparse ``type``: the argument as an integer >= ``low``.

    Parameters
    ----------
    low : int
        The smallest value accepted.

    Returns
    -------
    callable
        ``parse(text) -> int``, raising ``argparse.ArgumentTypeError`` with one line.
    """

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"expected an integer (got {text!r})") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be >= {low} (got {value})")
        return value

    parse.__name__ = "integer"
    return parse


def seconds(text: str) -> float:
    """An argparse ``type``: a finite time > 0, s."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a time in s (got {text!r})") from None
    if not math.isfinite(value) or value <= 0:
        raise argparse.ArgumentTypeError(f"must be a finite time > 0 s (got {text!r})")
    return value


def mass(text: str) -> float:
    """An argparse ``type``: a finite mass >= 0, kg."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a mass in kg (got {text!r})") from None
    if not math.isfinite(value) or value < 0:
        raise argparse.ArgumentTypeError(f"must be a finite mass >= 0 kg (got {text!r})")
    return value


def vary_range(text: str) -> tuple:
    """Parse ``KEY=START:STOP:COUNT`` into ``(key, values)``: :func:`dlcc.sweep.grid`, the
    linspace rounded to the decimals the grid is written with."""
    key, sep, spec = text.partition("=")
    parts = spec.split(":")
    if not sep or not key.strip() or len(parts) != 3:
        raise argparse.ArgumentTypeError(f"expected KEY=START:STOP:COUNT (got {text!r})")
    try:
        start, stop = float(parts[0]), float(parts[1])
        count = int(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"START and STOP must be numbers and COUNT an integer (got {text!r})"
        ) from None
    if not (math.isfinite(start) and math.isfinite(stop)):
        raise argparse.ArgumentTypeError(f"START and STOP must be finite (got {text!r})")
    if count < 1:
        raise argparse.ArgumentTypeError(f"COUNT must be >= 1 (got {text!r})")
    return key.strip(), grid(parts[0], parts[1], count)


vary_range.__name__ = "KEY=START:STOP:COUNT"


def offset_range(text: str) -> np.ndarray:
    """Parse ``START:STOP:COUNT`` (m) into ``numpy.linspace(START, STOP, COUNT)``."""
    parts = text.split(":")
    try:
        if len(parts) != 3:
            raise ValueError
        start, stop, count = float(parts[0]), float(parts[1]), int(parts[2])
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected START:STOP:COUNT, numbers in m and an integer (got {text!r})"
        ) from None
    if not (math.isfinite(start) and math.isfinite(stop)) or count < 1:
        raise argparse.ArgumentTypeError(f"START and STOP must be finite and COUNT >= 1 (got {text!r})")
    if count > 1 and start == stop:
        raise argparse.ArgumentTypeError(f"START = STOP gives the same offset {count} times (got {text!r})")
    return np.linspace(start, stop, count)


offset_range.__name__ = "START:STOP:COUNT"
