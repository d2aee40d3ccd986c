"""Typed access to the tables of a problem: the ``_Reader`` that every section's reading
uses (every failure is one line)."""

from __future__ import annotations

import difflib
import math
import warnings
from collections.abc import Mapping
from typing import Any

from dlcc.problem.keypaths import _join, _key_text, _show
from dlcc.problem.schema import ProblemError, ProblemWarning

_REQUIRED = object()


class _Reader:
    """Typed access to problem tables; every failure is a one-line ProblemError.

    Parameters
    ----------
    label : str
        File name (or problem name) that starts every message.
    """

    def __init__(self, label: str):
        self.label = label

    def error(self, path: str, what: str, value: Any = _REQUIRED) -> ProblemError:
        got = "nothing" if value is _REQUIRED else _show(value)
        where = f"{path}: " if path else ""
        return ProblemError(f"{self.prefix}{where}{what} (got {got})")

    @property
    def prefix(self) -> str:
        """``"<label>: "``, or nothing for a section built in Python (no label)."""
        return f"{self.label}: " if self.label else ""

    def warn(self, path: str, what: str, value: Any) -> None:
        warnings.warn(f"{self.prefix}{path}: {what} (got {_show(value)})", ProblemWarning, stacklevel=5)

    def mapping(self, value: Any, path: str) -> Mapping:
        """A table with names of the user's choosing as keys (``robot.hold``, ``robot.drives``)."""
        if not isinstance(value, Mapping):
            raise self.error(path, "expected a table", value)
        return value

    def table(self, value: Any, path: str, allowed: tuple, required: tuple = ()) -> Mapping:
        if not isinstance(value, Mapping):
            raise self.error(path, "expected a table", value)
        for key in value:
            if key not in allowed:
                hint = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
                what = (
                    f"unknown key, did you mean '{hint[0]}'?"
                    if hint
                    else "unknown key, valid keys: " + ", ".join(allowed)
                )
                raise self.error(_join(path, _key_text(key)), what, value[key])
        for key in required:
            if value.get(key) is None:
                raise self.error(_join(path, key), "missing required key")
        return value

    def as_number(self, value: Any, path: str, bound: str | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(path, "expected a number", value)
        try:
            number = float(value)
        except OverflowError:
            raise self.error(path, "number out of range", value) from None
        if not math.isfinite(number):
            raise self.error(path, "must be a finite number", value)
        if bound == ">0" and not number > 0.0:
            raise self.error(path, "must be > 0", value)
        if bound == ">=0" and number < 0.0:
            raise self.error(path, "must be >= 0", value)
        return number

    def number(
        self, table: Mapping, path: str, key: str, default: Any = _REQUIRED, bound: str | None = None
    ) -> float | None:
        value = table.get(key)
        if value is None:
            if default is _REQUIRED:
                raise self.error(_join(path, key), "missing required key")
            return default
        return self.as_number(value, _join(path, key), bound)

    def integer(
        self, table: Mapping, path: str, key: str, default: int, low: int | None = None, high: int | None = None
    ) -> int:
        value = table.get(key)
        if value is None:
            return default
        where = _join(path, key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(where, "expected an integer", value)
        if low is not None and value < low:
            raise self.error(where, f"must be >= {low}", value)
        if high is not None and value > high:
            raise self.error(where, f"must be <= {high}", value)
        return int(value)

    def boolean(self, table: Mapping, path: str, key: str, default: bool) -> bool:
        value = table.get(key)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self.error(_join(path, key), "expected true or false", value)
        return value

    def string(self, table: Mapping, path: str, key: str, default: str) -> str:
        value = table.get(key)
        if value is None:
            return default
        if not isinstance(value, str) or not value.strip():
            raise self.error(_join(path, key), "expected a non-empty string", value)
        return value

    def choice(self, table: Mapping, path: str, key: str, options: tuple, default: Any = _REQUIRED) -> str | None:
        value = table.get(key)
        where = _join(path, key)
        if value is None:
            if default is _REQUIRED:
                raise self.error(where, "missing required key")
            return default
        if not isinstance(value, str) or value not in options:
            allowed = " or ".join(f'"{option}"' for option in options)
            raise self.error(where, f"must be {allowed}", value)
        return value

    def vector(
        self, table: Mapping, path: str, key: str, length: int, default: Any = _REQUIRED, bound: str | None = None
    ) -> tuple | None:
        value = table.get(key)
        where = _join(path, key)
        if value is None:
            if default is _REQUIRED:
                raise self.error(where, "missing required key")
            return default
        if not isinstance(value, (list, tuple)):
            raise self.error(where, f"expected a list of {length} numbers", value)
        if len(value) != length:
            raise self.error(where, f"expected {length} numbers, found {len(value)}", value)
        return tuple(self.as_number(v, f"{where}[{i}]", bound) for i, v in enumerate(value))

    def coefficients(self, table: Mapping, path: str, key: str) -> tuple:
        value = table.get(key)
        where = _join(path, key)
        if value is None:
            raise self.error(where, "missing required key")
        if not isinstance(value, (list, tuple)) or not value:
            raise self.error(where, "expected a non-empty list of numbers", value)
        return tuple(self.as_number(v, f"{where}[{i}]") for i, v in enumerate(value))
