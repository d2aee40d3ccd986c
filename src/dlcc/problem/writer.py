"""Writing a problem as a TOML file that :func:`dlcc.load_problem` reads back equal."""

from __future__ import annotations

import json
import math
import os
import re
import tempfile
from pathlib import Path
from typing import Any

from dlcc.labels import key_unit
from dlcc.model.urdf import ROBOT_DATA_PREFIX

_BARE_KEY = re.compile(r"[A-Za-z0-9_\-]+")
_COMMENT_COLUMN = 40


def save_problem(problem, path: str | os.PathLike) -> Path:
    """Write ``problem`` as a TOML problem file.

    The file holds :meth:`dlcc.Problem.to_dict`: the required keys and every value that
    differs from its default, each key with its unit as a comment (comments of the
    file the problem was read from are not kept). A URDF file is written relative to
    the new file's folder when it lies inside that folder, else as an absolute path.
    The file is written whole or not at all (a temporary file renamed into place).

    Parameters
    ----------
    problem : dlcc.Problem
    path : str or path-like
        The file to write (replaced if it exists).

    Returns
    -------
    pathlib.Path
        The file written; ``dlcc.load_problem(path) == problem``.

    Raises
    ------
    OSError
        The folder does not exist or cannot be written.
    """
    target = Path(path)
    tables = problem.to_dict()
    urdf = tables["robot"].get("urdf")
    if urdf is not None and not urdf.startswith(ROBOT_DATA_PREFIX):
        tables["robot"]["urdf"] = _urdf_reference(urdf, target.parent)
    text = problem_toml(tables, problem)
    folder = target.parent if str(target.parent) else Path(".")
    handle, temporary = tempfile.mkstemp(prefix=f".{target.name}.", suffix=".tmp", dir=folder)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as stream:
            stream.write(text)
        os.replace(temporary, target)
    except BaseException:
        Path(temporary).unlink(missing_ok=True)
        raise
    return target


def problem_toml(tables: dict, problem=None) -> str:
    """The TOML text of a problem's tables (:meth:`dlcc.Problem.to_dict`).

    Parameters
    ----------
    tables : dict
        Nested dicts and lists of numbers, strings and booleans.
    problem : dlcc.Problem, optional
        Resolves joint-type-dependent units in the comments (N m or N, ...).

    Returns
    -------
    str
    """
    lines = ["# A dlcc problem file (docs/problem-format.md); units in the comments."]
    for key, value in tables.items():
        if isinstance(value, dict):
            _table(lines, [key], key, value, problem)
        else:
            _array_of_tables(lines, [key], key, value, problem)
    return "\n".join(lines) + "\n"


def _table(lines: list, header: list, key_path: str, table: dict, problem) -> None:
    scalars = {k: v for k, v in table.items() if not _is_table(v) and not _is_table_array(v)}
    if scalars or not table:
        lines += ["", f"[{'.'.join(map(_key, header))}]"]
        for key, value in scalars.items():
            lines.append(_assignment(key, value, _unit(f"{key_path}.{key}", key, problem)))
    for key, value in table.items():
        if _is_table(value):
            _table(lines, header + [key], f"{key_path}.{key}", value, problem)
        elif _is_table_array(value):
            _array_of_tables(lines, header + [key], f"{key_path}.{key}", value, problem)


def _array_of_tables(lines: list, header: list, key_path: str, items: list, problem) -> None:
    for i, item in enumerate(items):
        lines += ["", f"[[{'.'.join(map(_key, header))}]]"]
        element = f"{key_path}[{i}]"
        nested = {k: v for k, v in item.items() if _is_table(v) or _is_table_array(v)}
        for key, value in item.items():
            if key not in nested:
                unit = _unit(key if key_path == "scenarios" else f"{element}.{key}", key, problem)
                lines.append(_assignment(key, value, unit))
        for key, value in nested.items():
            if _is_table(value):
                _table(lines, header + [key], f"{element}.{key}", value, problem)
            else:
                _array_of_tables(lines, header + [key], f"{element}.{key}", value, problem)


def _assignment(key: str, value: Any, unit: str) -> str:
    text = f"{_key(key)} = {_value(value)}"
    if unit and unit != "-":
        text = f"{text.ljust(_COMMENT_COLUMN - 1)} # {unit}"
    return text


def _unit(key_path: str, key: str, problem) -> str:
    if key == "name":
        return ""
    try:
        return key_unit(key_path, problem)
    except (IndexError, ValueError, TypeError):
        return ""


def _key(key: str) -> str:
    return key if _BARE_KEY.fullmatch(key) else json.dumps(key, ensure_ascii=False)


def _value(value: Any) -> str:
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            return "nan" if math.isnan(value) else ("inf" if value > 0 else "-inf")
        return repr(value)
    if isinstance(value, str):
        return json.dumps(value, ensure_ascii=False)
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_value(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_value(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"not TOML data: {value!r}")


def _is_table(value: Any) -> bool:
    return isinstance(value, dict)


def _is_table_array(value: Any) -> bool:
    return isinstance(value, list) and bool(value) and all(isinstance(v, dict) for v in value)


def _urdf_reference(urdf: str, folder: Path) -> str:
    """``urdf`` relative to ``folder`` when it lies inside it, else absolute."""
    absolute = Path(urdf).resolve()
    try:
        return absolute.relative_to(folder.resolve()).as_posix()
    except ValueError:
        return str(absolute)
