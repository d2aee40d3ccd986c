"""A sweep's grid: evenly spaced values as written (``--vary KEY=START:STOP:COUNT``),
the checks of ``vary``, the snake order the points are solved in, and the key a point
is matched by on resume. See docs/sweeps.md.
"""

from __future__ import annotations

import decimal
from collections.abc import Mapping, Sequence
from typing import Any

from dlcc.problem import ProblemError
from dlcc.sweep.rows import format_value

GRID_EXTRA_DECIMALS = 12
"""Decimals beyond its end points' a grid whose step does not terminate is rounded to."""


def grid(start: str | float, stop: str | float, count: int) -> list[float]:
    """``count`` evenly spaced values from ``start`` to ``stop``, as the grid states them.

    Each value is rounded to the grid's own decimals: the most decimals of
    ``start`` and ``stop`` as written, or more where the step needs them (up to
    :data:`GRID_EXTRA_DECIMALS` more when it does not terminate). So
    ``grid("1.0", "1.4", 3)`` is ``[1.0, 1.2, 1.4]``, not ``numpy.linspace``'s
    ``1.2000000000000002``, and the value solved is the value written to the CSV
    file (and matched on resume).

    Parameters
    ----------
    start, stop : str or float
        End points in the unit of the varied key; strings keep their decimals
        (``"0.10"``: two).
    count : int
        Number of values (>= 1; 1 gives ``[start]``).

    Returns
    -------
    list of float

    Raises
    ------
    ValueError
        An end point that is not a finite number, or ``count < 1``.
    """
    try:
        ends = [decimal.Decimal(str(value).strip()) for value in (start, stop)]
    except decimal.InvalidOperation:
        raise ValueError(f"expected numbers (got {start!r}, {stop!r})") from None
    if not all(end.is_finite() for end in ends) or int(count) < 1:
        raise ValueError(f"expected finite numbers and a count >= 1 (got {start!r}, {stop!r}, {count!r})")
    first, last = ends
    count = int(count)
    if count == 1:
        return [float(first)]
    context = decimal.Context(prec=40)
    step = context.divide(last - first, count - 1)
    exact = [context.add(first, context.multiply(step, i)) for i in range(count)]
    places = max(0, *(-end.as_tuple().exponent for end in ends))
    for extra in range(GRID_EXTRA_DECIMALS + 1):
        quantum = decimal.Decimal(1).scaleb(-(places + extra))
        rounded = [value.quantize(quantum, context=context) for value in exact]
        if all(r == value for r, value in zip(rounded, exact)):
            break
    return [float(value) for value in rounded]


def check_vary(vary: Any, label: str) -> tuple[list[str], list[list]]:
    """The key paths and value lists of a sweep's ``vary``, checked.

    Parameters
    ----------
    vary : mapping of str to sequence
        Key path -> values (a list, tuple, range or NumPy array; NumPy values
        become plain Python values), each in the unit of its key.
    label : str
        The problem's source or name, the prefix of the messages.

    Returns
    -------
    keys : list of str
        The key paths, in the order given.
    axes : list of list
        Their values.

    Raises
    ------
    ProblemError
        ``vary`` empty or not a mapping, a key that is not a non-empty string,
        values that are not a list, none, a value a CSV cell cannot hold, or a
        value given twice.
    """
    if not isinstance(vary, Mapping) or not vary:
        raise ProblemError(f"{label}: vary: give at least one key path and its values")
    keys, axes = [], []
    for key, values in vary.items():
        if not isinstance(key, str) or not key:
            raise ProblemError(f"{label}: vary: a key path must be a non-empty string (got {key!r})")
        if hasattr(values, "tolist"):
            values = values.tolist()
        if isinstance(values, (str, bytes)) or not isinstance(values, (Sequence, range)):
            raise ProblemError(f"{label}: {key}: expected a list of values to sweep (got {values!r})")
        values = [_plain(value) for value in values]
        if not values:
            raise ProblemError(f"{label}: {key}: no values to sweep")
        seen = set()
        for value in values:
            try:
                text = format_value(value)
            except TypeError:
                raise ProblemError(
                    f"{label}: {key}: value {value!r} cannot be written to "
                    "a CSV cell (use numbers, booleans, strings or lists)"
                ) from None
            if text in seen:
                raise ProblemError(f"{label}: {key}: value {text} is given twice")
            seen.add(text)
        keys.append(key)
        axes.append(values)
    return keys, axes


def snake_positions(shape: list[int]) -> list[int]:
    """Grid positions (``itertools.product`` order) in boustrophedon order.

    Consecutive entries differ by one step in exactly one index: the inner
    indices run forwards and backwards alternately.

    Parameters
    ----------
    shape : list of int
        The number of values of each varied key (counts).

    Returns
    -------
    list of int
        Every position of the grid (0-based, ``itertools.product`` order) once.
    """

    def walk(sizes):
        if not sizes:
            return [()]
        inner = walk(sizes[1:])
        out = []
        for i in range(sizes[0]):
            out.extend((i,) + rest for rest in (inner if i % 2 == 0 else inner[::-1]))
        return out

    positions = []
    for index in walk(shape):
        position = 0
        for i, size in zip(index, shape):
            position = position * size + i
        positions.append(position)
    return positions


def _plain(value: Any) -> Any:
    if hasattr(value, "tolist") and type(value).__module__ == "numpy":
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def point_key(values) -> tuple:
    """What a grid point is matched by on resume: its values as CSV cells.

    Parameters
    ----------
    values : sequence
        The point's values of the varied keys, in their order and units.

    Returns
    -------
    tuple of str
        :func:`dlcc.sweep.rows.format_value` of each value.
    """
    return tuple(format_value(value) for value in values)
