"""Parameter sweeps: the DLCC over a grid of problem values.

A sweep varies any key path that :meth:`dlcc.Problem.with_values` takes
(``"constraints.deflection"``, ``"robot.joints[1].drive.stiffness"``, ...).
Several keys make the full grid. Points are solved in snake (boustrophedon)
order so that consecutive points differ in one parameter by one step and
each solve is warm-started from its neighbour. Work runs in this process,
in local worker processes or on a Dask cluster; rows are streamed to a CSV
file as points finish, and running the same sweep again resumes it.
See docs/sweeps.md.

This module holds :func:`sweep` and the solving of a chunk of points; by topic,
``grid_points`` holds the grid (:func:`grid`, the checks of ``vary``, the snake
order), ``rows`` the rows and their CSV file (:class:`SweepRows`,
:func:`read_csv`), ``workers`` the local worker processes and Dask, and
``report`` :func:`summary`; their public names are reachable from here.
"""

from __future__ import annotations

import itertools
import os
import statistics
import sys
import time
from collections.abc import Callable, Mapping, Sequence
from typing import Any

from dlcc.solvers import solve
from dlcc.solvers.collocation.driver import GRACE_FRACTION, GRACE_MIN_S
from dlcc.sweep.grid_points import (
    GRID_EXTRA_DECIMALS as GRID_EXTRA_DECIMALS,
)  # public names of dlcc.sweep before the split
from dlcc.sweep.grid_points import check_vary, point_key, snake_positions
from dlcc.sweep.grid_points import grid as grid
from dlcc.sweep.rows import RESULT_COLUMNS, TIME_LIMIT, SweepRows, field, format_line, open_append, parse_line
from dlcc.sweep.rows import failure_columns, prepare_csv, result_columns, write_line
from dlcc.sweep.rows import read_csv as read_csv
from dlcc.sweep.report import summary as summary
from dlcc.sweep.workers import check_workers, run_dask, run_processes, split


COLD_AFTER_ABANDONED = 2
"""Bad warm starts after which a worker solves the rest of its points cold: abandoned by
:func:`dlcc.solve` (it fell back to the cold start), or slower than the worker's cold
solves (the median of their times, plus :data:`SLACK_S`)."""
SLACK_S = 0.1
"""Wall-clock slack, s, before a warm-started point counts as slower than the cold ones."""


def sweep(
    problem,
    vary: Mapping[str, Sequence],
    method: str | None = None,
    nodes: int | None = None,
    workers: int | None = 1,
    scheduler=None,
    out: str | os.PathLike | None = None,
    progress: bool = False,
    warm_start: bool = True,
    solve_fn: Callable | None = None,
    max_time: float | None = None,
    **solver_options,
) -> list[dict]:
    """Solve the DLCC at every point of a grid of problem values.

    Parameters
    ----------
    problem : dlcc.Problem
        The base problem; each point is ``problem.with_values({key: value})``.
    vary : mapping of str to sequence
        Key path -> values. Several keys make the full grid
        (``itertools.product`` of the value lists, in the order given).
    method : {"collocation", "pointwise"}, optional
        Passed to the solver; default: the problem's ``solver.method``.
    nodes : int, optional
        Collocation intervals or pointwise samples; default: the problem's.
    workers : int, optional
        Local worker processes (default 1: solve in this process). With
        ``scheduler``, the number of tasks the grid is split into (default:
        the cluster's thread count).
    scheduler : str or distributed.Client, optional
        Dask scheduler address (``"tcp://HOST:8786"``), an existing
        ``distributed.Client``, or ``"local"`` for a ``LocalCluster`` of
        ``workers`` single-threaded processes.
    out : str or path-like, optional
        CSV file; one complete line is appended (and fsynced) per finished
        point. If the file exists, its rows are kept and their points are
        not solved again (resume).
    progress : bool
        Show a tqdm progress bar on stderr.
    warm_start : bool
        Pass the last successful result of the same worker to the next
        solve as ``initial_guess``. :func:`dlcc.solve` falls back to a cold
        start when a warm start goes badly; after :data:`COLD_AFTER_ABANDONED`
        such fallbacks, or warm-started points slower than the worker's cold
        ones, a worker solves its remaining points cold.
    max_time : float, optional
        Wall-clock budget of the whole sweep, s. Each point gets what is left,
        less the grace a stopped solve takes to re-integrate its last iterate
        (:data:`dlcc.solvers.collocation.driver.GRACE_FRACTION`), as its
        ``solver.max_time`` (or its own if smaller); a point is not started
        when what is left is less than the median time of the points this
        worker has solved so far. Points not started are not solved, and rows
        with status ``"time_limit"`` are returned but not written, so running
        the sweep again resumes with them (:func:`summary` counts both as "not
        solved (time limit)").
    solve_fn : callable, optional
        ``solve_fn(problem, method=..., initial_guess=..., **options)`` ->
        result with ``payload``, ``success``, ``status``, ``binding``,
        ``iterations``; default :func:`dlcc.solve`. It must be importable by
        name in worker processes (a module-level function).
    **solver_options
        More keyword arguments for the solver (``mode=``, ``scheme=``, ...).

    Returns
    -------
    SweepRows
        A list with one dict per grid point in ``itertools.product`` order
        (its ``kept`` attribute lists the positions read back from ``out``
        rather than solved in this run, ``total`` is the grid's size): the varied
        values under their key paths, then ``payload_kg`` (kg, ``None``
        unless ``success``), ``success``, ``status``, ``binding_kind``,
        ``binding_joint`` (0-based, ``None`` for the tool), ``binding_time_s``
        (s), ``iterations`` and ``time_s`` (wall-clock time of the point, s).
        Rows read back from ``out`` are returned as well. With ``max_time``,
        points left unsolved have no row.

    Raises
    ------
    ProblemError
        Bad ``vary`` (unknown key path, a value ``with_values`` rejects,
        empty or repeated values), bad solver options, bad ``workers``, or an
        ``out`` file whose header does not match the varied keys. Raised
        before anything is solved or written.
    """
    label = problem.source or problem.name
    keys, axes = check_vary(vary, label)
    workers = check_workers(workers)
    grid = list(itertools.product(*axes))
    for values in grid:
        problem.with_values(dict(zip(keys, values)))
    if solve_fn is None:
        settings = {"method": method, "nodes": nodes, **solver_options}
        settings = {f"solver.{k}": v for k, v in settings.items() if v is not None}
        if settings:
            problem.with_values(settings)

    columns = list(keys) + list(RESULT_COLUMNS)
    position_of = {point_key(values): position for position, values in enumerate(grid)}
    rows: dict[int, dict] = {}
    fieldnames = columns
    if out is not None:
        fieldnames, previous = prepare_csv(out, columns)
        for row in previous:
            position = position_of.get(point_key([row[key] for key in keys]))
            if position is not None and position not in rows:
                rows[position] = row

    kept = tuple(rows)
    shape = [len(axis) for axis in axes]
    todo = [(position, grid[position]) for position in snake_positions(shape) if position not in rows]
    options = {
        "method": method,
        "nodes": nodes,
        "warm_start": bool(warm_start),
        "solve_fn": solve_fn,
        "solver_options": dict(solver_options),
        "deadline": time.time() + float(max_time) if max_time else None,
    }

    bar = None
    if progress:
        from tqdm import tqdm

        bar = tqdm(total=len(grid), initial=len(rows), desc="sweep", unit="point", file=sys.stderr)
    fd = open_append(out) if out is not None and todo else None

    def record(position: int, row: dict, persist: bool = True) -> None:
        if position in rows:
            return
        line = format_line(row, fieldnames)
        rows[position] = parse_line(line, fieldnames)
        if fd is not None and persist and row.get("status") != "time_limit":
            write_line(fd, line)
        if bar is not None:
            bar.update(1)

    try:
        if todo and scheduler is not None:
            run_dask(_solve_chunk, problem, keys, todo, options, scheduler, workers, record)
        elif workers > 1 and len(todo) > 1:
            run_processes(_solve_chunk, problem, keys, split(todo, workers), options, record)
        elif todo:
            _solve_chunk(problem, keys, todo, options, record)
    finally:
        if fd is not None:
            os.close(fd)
        if bar is not None:
            bar.close()
    present = [position for position in range(len(grid)) if position in rows]
    index = {position: i for i, position in enumerate(present)}
    return SweepRows([rows[position] for position in present], [index[p] for p in kept], len(grid))


# ---------------------------------------------------------------------------
# Solving
# ---------------------------------------------------------------------------


def _solve_chunk(problem, keys: list[str], points: list, options: dict, report: Callable | None = None) -> list:
    """Solve ``points`` (``(position, values)`` pairs) in order, warm-starting each.

    Runs in a worker (process, Dask task) or in the caller. ``report`` is
    called with ``(position, row)`` as each point finishes.

    Returns
    -------
    list of (int, dict)
    """
    solve_fn = options["solve_fn"] or solve
    deadline = options.get("deadline")
    guess = None
    warm = options["warm_start"]
    bad = 0
    rows = []
    times = []
    cold_times = []
    for position, values in points:
        extra = {}
        if deadline is not None:
            budget = point_budget(deadline - time.time(), times)
            if budget is None:
                break
            own = problem.solver.max_time
            extra["max_time"] = min(budget, own) if own else budget
        row, result = _solve_point(problem, keys, values, options, guess, solve_fn, extra)
        if guess is None:
            cold_times.append(row["time_s"])
        elif _warm_start_abandoned(result) or row["time_s"] > statistics.median(cold_times) + SLACK_S:
            bad += 1
            warm = warm and bad < COLD_AFTER_ABANDONED
        guess = result if warm and result is not None and row["success"] else (guess if warm else None)
        if row.get("status") != TIME_LIMIT:
            times.append(row["time_s"])
        rows.append((position, row))
        if report is not None:
            report(position, row)
    return rows


def point_budget(left: float, times: list) -> float | None:
    """``solver.max_time`` (s) of the next point with ``left`` s of the sweep's budget,
    or ``None`` when it should not start.

    A solve stopped at its ``max_time`` may take a grace of
    :data:`~dlcc.solvers.collocation.driver.GRACE_FRACTION` of it (at least
    :data:`~dlcc.solvers.collocation.driver.GRACE_MIN_S`) to re-integrate its last
    iterate, so the point gets ``(left - GRACE_MIN_S) / (1 + GRACE_FRACTION)``. A
    point whose expected time, the median of ``times`` (the wall-clock times, s,
    of the points solved before it), exceeds what is left is not started.
    """
    if left <= GRACE_MIN_S or (times and statistics.median(times) > left):
        return None
    return (left - GRACE_MIN_S) / (1.0 + GRACE_FRACTION)


def _warm_start_abandoned(result) -> bool:
    extra = field(result, "extra") or {} if result is not None else {}
    return bool((extra.get("warm_start") or {}).get("abandoned")) if isinstance(extra, Mapping) else False


def _solve_point(problem, keys, values, options, guess, solve_fn, extra=None) -> tuple[dict, Any]:
    row = dict(zip(keys, values))
    start = time.perf_counter()
    result = None
    try:
        point = problem.with_values(row)
        kwargs = {**options["solver_options"], **(extra or {})}
        if options["nodes"] is not None:
            kwargs["nodes"] = options["nodes"]
        if solve_fn is solve:
            kwargs.setdefault("sensitivities", False)  # a row holds no sensitivities
        result = solve_fn(point, method=options["method"], initial_guess=guess, **kwargs)
        row.update(result_columns(result))
    except Exception as exc:  # noqa: BLE001 - a failing point is a row, never an abort
        row.update(failure_columns(f"error: {type(exc).__name__}: {exc}"))
        result = None
    row["time_s"] = time.perf_counter() - start
    return row, result
