"""The base of a problem's sections (:mod:`dlcc.problem.schema`): validation on
construction, the TOML table (:meth:`_Section.to_dict`, :func:`plain`), and building
sections without validating each one (:func:`trusted_sections`)."""

from __future__ import annotations

import contextlib
import contextvars
import dataclasses
from collections.abc import Mapping
from typing import Any

_TRUSTED = contextvars.ContextVar("dlcc_problem_trusted", default=False)


@contextlib.contextmanager
def trusted_sections():
    """Build sections without validating each one: the reader, which validates every
    value it reads, builds its sections inside this context."""
    token = _TRUSTED.set(True)
    try:
        yield
    finally:
        _TRUSTED.reset(token)


def plain(value: Any) -> Any:
    """A section value as TOML data: sections as tables, tuples (and NumPy arrays and
    scalars) as lists and numbers."""
    if isinstance(value, _Section):
        return value.to_dict()
    if type(value).__module__ == "numpy" and hasattr(value, "tolist"):
        return plain(value.tolist())
    if isinstance(value, Mapping):
        return {str(k): plain(v) for k, v in value.items() if v is not None}
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    return value


def _default(item: dataclasses.Field) -> Any:
    if item.default is not dataclasses.MISSING:
        return item.default
    if item.default_factory is not dataclasses.MISSING:
        return item.default_factory()
    return dataclasses.MISSING


class _Section:
    """Base of the sections: validation on construction and the TOML table.

    ``_REQUIRED`` names the fields a table always writes (the file's required keys),
    ``_RENAMED`` maps a field to its TOML key, ``_OMITTED`` lists fields that are not keys
    of the section's own table.
    """

    _REQUIRED: tuple = ()
    _RENAMED: dict = {}
    _OMITTED: tuple = ()

    def __post_init__(self) -> None:
        if _TRUSTED.get():
            return
        from dlcc.problem.reader import validated  # the reader imports this module

        checked = validated(self)
        for item in dataclasses.fields(self):
            object.__setattr__(self, item.name, getattr(checked, item.name))

    def to_dict(self) -> dict:
        """The section as its TOML table: the required keys and every value that
        differs from its default (``None`` values are absent)."""
        table = {}
        for item in dataclasses.fields(self):
            if item.name in self._OMITTED:
                continue
            value = plain(getattr(self, item.name))
            if value is None:
                continue
            if item.name not in self._REQUIRED and value == plain(_default(item)):
                continue
            table[self._RENAMED.get(item.name, item.name)] = value
        return table
