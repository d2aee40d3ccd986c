"""The one-line summary of a sweep's points, counted by status (``dlcc sweep`` prints it)."""

from __future__ import annotations

import os

from dlcc.sweep.rows import TIME_LIMIT


def summary(rows, out: str | os.PathLike | None = None) -> str:
    """One line on a sweep's points, counted by status.

    Points stopped by ``max_time`` (status ``"time_limit"``) and points it did
    not let start are "not solved (time limit)", not failed: running the sweep
    again resumes them. Failed points are counted per status. Rows kept from
    ``out`` are counted apart.

    Parameters
    ----------
    rows : dlcc.sweep.SweepRows or list of dict
        What :func:`dlcc.sweep.sweep` returned.
    out : str or path-like, optional
        The sweep's CSV file.

    Returns
    -------
    str
        For example ``"sweep: 6 points: 3 solved, 1 failed (verification_failed),
        2 not solved (time limit); rows in rp.csv; run again to resume"``.
    """
    kept = set(getattr(rows, "kept", ()))
    total = getattr(rows, "total", len(rows))
    new = [row for i, row in enumerate(rows) if i not in kept]
    text = f"sweep: {total} points: {_counts(new, total - len(rows))}"
    if kept:
        text += f" in this run, {len(kept)} kept from {os.fspath(out)} ({_counts([rows[i] for i in kept])})"
    elif out is not None:
        text += f"; rows in {os.fspath(out)}"
    if total - len(rows) or any(row.get("status") == TIME_LIMIT for row in new):
        text += "; run again to resume"
    return text


def _counts(rows, not_started: int = 0) -> str:
    solved = sum(1 for row in rows if _truthy(row.get("success")))
    timed_out = sum(1 for row in rows if row.get("status") == TIME_LIMIT) + not_started
    failed = {}
    for row in rows:
        if not _truthy(row.get("success")) and row.get("status") != TIME_LIMIT:
            status = str(row.get("status") or "unknown")
            failed[status] = failed.get(status, 0) + 1
    text = f"{solved} solved, {sum(failed.values())} failed"
    if failed:
        text += (
            " ("
            + ", ".join(status if count == 1 else f"{status}: {count}" for status, count in sorted(failed.items()))
            + ")"
        )
    if timed_out:
        text += f", {timed_out} not solved (time limit)"
    return text


def _truthy(value) -> bool:
    if isinstance(value, str):
        return value.strip().lower() in ("true", "1", "yes")
    return bool(value)
