"""The rows of a sweep: their columns, the CSV file they are streamed to, and reading it back.

Each finished point is one complete CSV line, appended and fsynced
(:func:`format_line`, :func:`write_line`), so a killed sweep leaves at most a
partial last line, which :func:`prepare_csv` drops when the sweep is run again
(resume). Cells are JSON for numbers, booleans and lists and plain text for
strings; :func:`read_csv` gives the typed rows back. See docs/sweeps.md.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
from collections.abc import Mapping
from typing import Any

from dlcc.problem import ProblemError

RESULT_COLUMNS = (
    "payload_kg",
    "success",
    "status",
    "binding_kind",
    "binding_joint",
    "binding_time_s",
    "iterations",
    "time_s",
)
"""Columns after the varied key paths, in this order."""

_FLOAT_COLUMNS = ("payload_kg", "binding_time_s", "time_s")
_INT_COLUMNS = ("binding_joint", "iterations")
TIME_LIMIT = "time_limit"
"""Status of a point that ``max_time`` stopped (or did not let start): not solved, resumed later."""


class SweepRows(list):
    """The rows of a sweep (a list of dicts) and which of them were kept from ``out``.

    Attributes
    ----------
    kept : tuple of int
        Grid positions (indices into the list) whose rows were read back from
        an existing ``out`` file instead of being solved in this run.
    total : int
        Points of the grid (rows are missing for points ``max_time`` did not
        let start).
    """

    def __init__(self, rows=(), kept=(), total=None):
        super().__init__(rows)
        self.kept = tuple(sorted(kept))
        self.total = len(self) if total is None else int(total)


def read_csv(path: str | os.PathLike) -> tuple[list[str], list[dict]]:
    """Read a sweep CSV file written by :func:`dlcc.sweep.sweep`.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    keys : list of str
        The varied key paths (the columns that are not result columns).
    rows : list of dict
        Typed rows in file order (as :func:`dlcc.sweep.sweep` returns them); a trailing
        partial line is ignored.

    Raises
    ------
    ProblemError
        Missing file, no header, or a malformed line.
    """
    label = os.fspath(path)
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
    except OSError as exc:
        raise ProblemError(f"{label}: cannot read the file: {exc.strerror or exc}") from None
    header, rows = _parse_csv(raw[: raw.rfind(b"\n") + 1], label)
    if header is None:
        raise ProblemError(f"{label}: not a sweep CSV file (no header line)")
    missing = [column for column in RESULT_COLUMNS if column not in header]
    if missing:
        raise ProblemError(f"{label}: not a sweep CSV file (no column {missing[0]})")
    return [column for column in header if column not in RESULT_COLUMNS], rows


def field(result, name: str, default=None):
    """``result[name]`` of a mapping, ``result.name`` otherwise, or ``default``.

    Parameters
    ----------
    result : mapping or object
        What a solve returned (a :class:`dlcc.DLCCResult` or a ``solve_fn``'s dict).
    name : str
        The field, as ``"payload"`` (kg) or ``"iterations"``.
    default : optional
        Returned when the field is missing.

    Returns
    -------
    object
        The field's value, in its own unit.
    """
    if isinstance(result, Mapping):
        return result.get(name, default)
    return getattr(result, name, default)


def result_columns(result) -> dict:
    """The result columns of a solved point's row (all but ``time_s``).

    Parameters
    ----------
    result : mapping or object
        What the solve returned: ``payload`` (kg), ``success``, ``status``,
        ``binding`` (``kind``, ``joint``, ``time_s`` in s) and ``iterations``.

    Returns
    -------
    dict
        ``payload_kg`` (kg; ``None`` unless the solve succeeded with a finite
        payload), ``success``, ``status``, ``binding_kind``, ``binding_joint``
        (0-based, ``None`` for the tool), ``binding_time_s`` (s, ``None`` if not
        finite) and ``iterations``.
    """
    success = bool(field(result, "success", False))
    binding = field(result, "binding") or {}
    payload = _finite(field(result, "payload"))
    joint = binding.get("joint")
    return {
        "payload_kg": payload if success else None,
        "success": success and payload is not None,
        "status": str(field(result, "status", "") or ""),
        "binding_kind": binding.get("kind") or None,
        "binding_joint": None if joint is None else int(joint),
        "binding_time_s": _finite(binding.get("time_s")),
        "iterations": int(field(result, "iterations", 0) or 0),
    }


def failure_columns(status: str) -> dict:
    """The result columns of a point that gave no result (all but ``time_s``).

    Parameters
    ----------
    status : str
        The row's status, as ``"error: ValueError: ..."``.

    Returns
    -------
    dict
        ``payload_kg``, ``binding_kind``, ``binding_joint`` and ``binding_time_s``
        ``None``, ``success`` false, ``iterations`` 0.
    """
    return {
        "payload_kg": None,
        "success": False,
        "status": status,
        "binding_kind": None,
        "binding_joint": None,
        "binding_time_s": None,
        "iterations": 0,
    }


def _finite(value) -> float | None:
    if value is None:
        return None
    value = float(value)
    return value if math.isfinite(value) else None


# ---------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------


def format_value(value: Any) -> str:
    """One cell: JSON for numbers, booleans and lists; strings as they are.

    Parameters
    ----------
    value : object
        A varied value (in the unit of its key) or ``None`` (an empty cell).

    Returns
    -------
    str
        The cell's text; also the value's identity on resume.

    Raises
    ------
    TypeError
        A value JSON cannot write.
    """
    if value is None:
        return ""
    if isinstance(value, str):
        try:
            json.loads(value)
        except ValueError:
            return value
    return json.dumps(value)


def _parse_value(text: str) -> Any:
    if text == "":
        return None
    try:
        return json.loads(text)
    except ValueError:
        return text


def format_line(row: Mapping, fieldnames: list[str]) -> str:
    """One row as a complete CSV line, its cells in the order of ``fieldnames``.

    Parameters
    ----------
    row : mapping
        Column -> value (``payload_kg`` in kg, ``binding_time_s`` and ``time_s``
        in s); a missing column is an empty cell.
    fieldnames : list of str
        The file's columns.

    Returns
    -------
    str
        The line, ending with a newline; whitespace in ``status`` and
        ``binding_kind`` is collapsed to single spaces.
    """
    cells = []
    for name in fieldnames:
        value = row.get(name)
        if name == "status":
            cells.append(" ".join(str(value or "").split()))
        elif name == "binding_kind":
            cells.append("" if value is None else " ".join(str(value).split()))
        elif name in _FLOAT_COLUMNS:
            value = _finite(value)
            cells.append("" if value is None else repr(value))
        elif name in _INT_COLUMNS:
            cells.append("" if value is None else str(int(value)))
        elif name == "success":
            cells.append("true" if value else "false")
        else:
            cells.append(format_value(value))
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(cells)
    return buffer.getvalue()


def parse_line(line: str, fieldnames: list[str]) -> dict:
    """The typed row of one CSV line (as :func:`read_csv` reads it).

    Parameters
    ----------
    line : str
        A line :func:`format_line` wrote.
    fieldnames : list of str
        The file's columns.

    Returns
    -------
    dict
        Column -> value (``payload_kg`` in kg, times in s).
    """
    cells = next(csv.reader([line]))
    return _typed_row(dict(zip(fieldnames, cells)))


def _typed_row(cells: Mapping[str, str]) -> dict:
    row = {}
    for name, text in cells.items():
        if name == "status":
            row[name] = text
        elif name == "binding_kind":
            row[name] = text or None
        elif name in _FLOAT_COLUMNS:
            row[name] = float(text) if text else None
        elif name in _INT_COLUMNS:
            row[name] = int(text) if text else None
        elif name == "success":
            row[name] = text.strip().lower() == "true"
        else:
            row[name] = _parse_value(text)
    return row


def _parse_csv(raw: bytes, label: str) -> tuple[list[str] | None, list[dict]]:
    """Header and typed rows of complete CSV lines (``raw`` ends with a newline)."""
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ProblemError(f"{label}: not a UTF-8 text file") from None
    lines = csv.reader(io.StringIO(text, newline=""))
    header = next(lines, None)
    if header is None:
        return None, []
    rows = []
    for number, cells in enumerate(lines, start=2):
        if not cells:
            continue
        if len(cells) != len(header):
            raise ProblemError(f"{label}: line {number}: expected {len(header)} fields, found {len(cells)}")
        try:
            rows.append(_typed_row(dict(zip(header, cells))))
        except ValueError as exc:
            raise ProblemError(f"{label}: line {number}: {exc}") from None
    return header, rows


def prepare_csv(path, columns: list[str]) -> tuple[list[str], list[dict]]:
    """Check an existing sweep file, drop a trailing partial line, or start a new one.

    Returns the file's column order and its complete rows.

    Parameters
    ----------
    path : str or path-like
        The sweep's CSV file (its folder is made if missing).
    columns : list of str
        The sweep's columns: the varied key paths, then :data:`RESULT_COLUMNS`.

    Returns
    -------
    fieldnames : list of str
        The file's column order (``columns`` for a new file, which gets the header line).
    rows : list of dict
        The typed complete rows already in the file.

    Raises
    ------
    ProblemError
        ``path`` is a folder, cannot be read or written, is not UTF-8, has a
        malformed line or a header with other columns.
    """
    label = os.fspath(path)
    if os.path.isdir(path):
        raise ProblemError(f"{label}: is a folder, expected a CSV file name")
    try:
        with open(path, "rb") as handle:
            raw = handle.read()
    except FileNotFoundError:
        raw = b""
    except OSError as exc:
        raise ProblemError(f"{label}: cannot read the file: {exc.strerror or exc}") from None
    complete = raw.rfind(b"\n") + 1
    header, rows = _parse_csv(raw[:complete], label)
    if header is not None and sorted(header) != sorted(columns):
        raise ProblemError(
            f"{label}: the header does not match this sweep: expected columns "
            f"{','.join(columns)}, found {','.join(header)}"
        )
    try:
        if complete < len(raw):
            os.truncate(path, complete)
        if header is None:
            fd = open_append(path)
            try:
                write_line(fd, _header_line(columns))
            finally:
                os.close(fd)
    except OSError as exc:
        raise ProblemError(f"{label}: cannot write the file: {exc.strerror or exc}") from None
    return (columns if header is None else header), rows


def _header_line(columns: list[str]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(columns)
    return buffer.getvalue()


def open_append(path) -> int:
    """Open ``path`` for appending (made, with its folder, if missing).

    Parameters
    ----------
    path : str or path-like
        The sweep's CSV file.

    Returns
    -------
    int
        An OS file descriptor; the caller closes it.

    Raises
    ------
    ProblemError
        The file cannot be opened for writing.
    """
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
        return os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    except OSError as exc:
        raise ProblemError(f"{os.fspath(path)}: cannot write the file: {exc.strerror or exc}") from None


def write_line(fd: int, line: str) -> None:
    """Append ``line`` (UTF-8) in full to ``fd`` and fsync it.

    Parameters
    ----------
    fd : int
        A descriptor from :func:`open_append`.
    line : str
        A complete line (:func:`format_line`).
    """
    data = line.encode("utf-8")
    written = os.write(fd, data)
    while written < len(data):
        written += os.write(fd, data[written:])
    os.fsync(fd)
