"""Parameter sweeps: the DLCC over a grid of problem values.

A sweep varies any key path that :meth:`dlcc.Problem.with_values` takes
(``"constraints.deflection"``, ``"robot.joints[1].drive.stiffness"``, ...).
Several keys make the full grid. Points are solved in snake (boustrophedon)
order so that consecutive points differ in one parameter by one step and
each solve is warm-started from its neighbour. Work runs in this process,
in local worker processes or on a Dask cluster; rows are streamed to a CSV
file as points finish, and running the same sweep again resumes it.
See docs/sweeps.md.
"""

from __future__ import annotations

import csv
import decimal
import functools
import io
import itertools
import json
import math
import multiprocessing
import os
import queue as queue_module
import signal
import statistics
import sys
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from dlcc.budget import sigint_blocked_for_children
from dlcc.problem import ProblemError
from dlcc.solvers import solve
from dlcc.solvers.collocation.driver import GRACE_FRACTION, GRACE_MIN_S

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
_POLL_S = 0.05
TIME_LIMIT = "time_limit"
"""Status of a point that ``max_time`` stopped (or did not let start): not solved, resumed later."""
GRID_EXTRA_DECIMALS = 12
"""Decimals beyond its end points' a grid whose step does not terminate is rounded to."""
COLD_AFTER_ABANDONED = 2
"""Bad warm starts after which a worker solves the rest of its points cold: abandoned by
:func:`dlcc.solve` (it fell back to the cold start), or slower than the worker's cold
solves (the median of their times, plus :data:`SLACK_S`)."""
SLACK_S = 0.1
"""Wall-clock slack, s, before a warm-started point counts as slower than the cold ones."""

_WORKER_QUEUE = None
_DASK_QUEUES: dict = {}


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
    keys, axes = _check_vary(vary, label)
    workers = _check_workers(workers)
    grid = list(itertools.product(*axes))
    for values in grid:
        problem.with_values(dict(zip(keys, values)))
    if solve_fn is None:
        settings = {"method": method, "nodes": nodes, **solver_options}
        settings = {f"solver.{k}": v for k, v in settings.items() if v is not None}
        if settings:
            problem.with_values(settings)

    columns = list(keys) + list(RESULT_COLUMNS)
    position_of = {_point_key(values): position for position, values in enumerate(grid)}
    rows: dict[int, dict] = {}
    fieldnames = columns
    if out is not None:
        fieldnames, previous = _prepare_csv(out, columns)
        for row in previous:
            position = position_of.get(_point_key([row[key] for key in keys]))
            if position is not None and position not in rows:
                rows[position] = row

    kept = tuple(rows)
    shape = [len(axis) for axis in axes]
    todo = [(position, grid[position]) for position in _snake_positions(shape) if position not in rows]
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
    fd = _open_append(out) if out is not None and todo else None

    def record(position: int, row: dict, persist: bool = True) -> None:
        if position in rows:
            return
        line = _format_line(row, fieldnames)
        rows[position] = _parse_line(line, fieldnames)
        if fd is not None and persist and row.get("status") != "time_limit":
            _write_line(fd, line)
        if bar is not None:
            bar.update(1)

    try:
        if todo and scheduler is not None:
            _run_dask(problem, keys, todo, options, scheduler, workers, record)
        elif workers > 1 and len(todo) > 1:
            _run_processes(problem, keys, _split(todo, workers), options, record)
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


def summary(rows, out: str | os.PathLike | None = None) -> str:
    """One line on a sweep's points, counted by status.

    Points stopped by ``max_time`` (status ``"time_limit"``) and points it did
    not let start are "not solved (time limit)", not failed: running the sweep
    again resumes them. Failed points are counted per status. Rows kept from
    ``out`` are counted apart.

    Parameters
    ----------
    rows : SweepRows or list of dict
        What :func:`sweep` returned.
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


def read_csv(path: str | os.PathLike) -> tuple[list[str], list[dict]]:
    """Read a sweep CSV file written by :func:`sweep`.

    Parameters
    ----------
    path : str or path-like

    Returns
    -------
    keys : list of str
        The varied key paths (the columns that are not result columns).
    rows : list of dict
        Typed rows in file order (as :func:`sweep` returns them); a trailing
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


# ---------------------------------------------------------------------------
# Grid
# ---------------------------------------------------------------------------


def _check_vary(vary: Any, label: str) -> tuple[list[str], list[list]]:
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
                text = _format_value(value)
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


def _check_workers(workers: Any) -> int:
    if workers is None:
        return 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ProblemError(f"workers: must be an integer >= 1 (got {workers!r})")
    return workers


def _snake_positions(shape: list[int]) -> list[int]:
    """Grid positions (``itertools.product`` order) in boustrophedon order.

    Consecutive entries differ by one step in exactly one index: the inner
    indices run forwards and backwards alternately.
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


def _split(todo: list, parts: int) -> list[list]:
    """Split ``todo`` into at most ``parts`` contiguous chunks of near-equal size."""
    parts = max(1, min(parts, len(todo)))
    size, extra = divmod(len(todo), parts)
    chunks, start = [], 0
    for part in range(parts):
        stop = start + size + (1 if part < extra else 0)
        chunks.append(todo[start:stop])
        start = stop
    return chunks


def _plain(value: Any) -> Any:
    if hasattr(value, "tolist") and type(value).__module__ == "numpy":
        return value.tolist()
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    return value


def _point_key(values) -> tuple:
    return tuple(_format_value(value) for value in values)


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
    extra = _field(result, "extra") or {} if result is not None else {}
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
        row.update(_result_columns(result))
    except Exception as exc:  # noqa: BLE001 - a failing point is a row, never an abort
        row.update(_failure_columns(f"error: {type(exc).__name__}: {exc}"))
        result = None
    row["time_s"] = time.perf_counter() - start
    return row, result


def _field(result, name: str, default=None):
    if isinstance(result, Mapping):
        return result.get(name, default)
    return getattr(result, name, default)


def _result_columns(result) -> dict:
    success = bool(_field(result, "success", False))
    binding = _field(result, "binding") or {}
    payload = _finite(_field(result, "payload"))
    joint = binding.get("joint")
    return {
        "payload_kg": payload if success else None,
        "success": success and payload is not None,
        "status": str(_field(result, "status", "") or ""),
        "binding_kind": binding.get("kind") or None,
        "binding_joint": None if joint is None else int(joint),
        "binding_time_s": _finite(binding.get("time_s")),
        "iterations": int(_field(result, "iterations", 0) or 0),
    }


def _failure_columns(status: str) -> dict:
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
# Backends
# ---------------------------------------------------------------------------


def _init_worker(queue) -> None:
    # Ctrl-C reaches the whole process group: the parent alone handles it and ends the workers
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    global _WORKER_QUEUE
    queue.cancel_join_thread()
    _WORKER_QUEUE = queue
    warnings.showwarning = _one_line_warning


def _one_line_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """A worker's warning (a rebuilt compile cache, say) as the dlcc command words one."""
    print("warning: " + " ".join(str(message).split()), file=sys.stderr if file is None else file)


def _report_to_worker_queue(position: int, row: dict) -> None:
    _WORKER_QUEUE.put((position, row))


def _report_to_dask_queue(name: str, position: int, row: dict) -> None:
    from distributed import Queue

    queue = _DASK_QUEUES.get(name)
    if queue is None:
        _DASK_QUEUES.clear()
        queue = _DASK_QUEUES[name] = Queue(name)
    queue.put((position, row))


def _drain(queue) -> list:
    items = []
    while True:
        try:
            items.append(queue.get_nowait())
        except queue_module.Empty:
            return items


def _collect(futures: dict, drain: Callable[[], list], record: Callable, keys: list[str]) -> None:
    """Record rows as they stream in (``drain``) and as chunks finish.

    ``futures`` maps each future to its chunk. A chunk that fails as a whole
    (a worker died) gives failure rows for its unreported points; they are
    returned but not written, so a re-run retries them.
    """
    pending = dict(futures)
    while pending:
        for position, row in drain():
            record(position, row)
        for future in [f for f in pending if f.done()]:
            chunk = pending.pop(future)
            error = future.exception()
            if error is None:
                for position, row in future.result():
                    record(position, row)
                continue
            for position, row in drain():
                record(position, row)
            status = f"worker failed: {type(error).__name__}: {error}"
            for position, values in chunk:
                row = dict(zip(keys, values))
                row.update(_failure_columns(status))
                row["time_s"] = None
                record(position, row, persist=False)
        if pending:
            time.sleep(_POLL_S)
    for position, row in drain():
        record(position, row)


def _run_processes(problem, keys, chunks: list, options: dict, record: Callable) -> None:
    context = multiprocessing.get_context("spawn")
    queue = context.Queue()
    executor = ProcessPoolExecutor(
        max_workers=len(chunks), mp_context=context, initializer=_init_worker, initargs=(queue,)
    )
    finished = False
    try:
        futures = {}
        with sigint_blocked_for_children():  # Ctrl-C: this process stops the workers
            for chunk in chunks:
                future = executor.submit(_solve_chunk, problem, keys, chunk, options, _report_to_worker_queue)
                futures[future] = chunk
        _collect(futures, lambda: _drain(queue), record, keys)
        finished = True
    finally:
        if not finished:
            for process in list((executor._processes or {}).values()):
                process.terminate()
        executor.shutdown(wait=finished, cancel_futures=True)
        queue.close()


def _run_dask(problem, keys, todo: list, options: dict, scheduler, workers: int, record: Callable) -> None:
    from distributed import Client, LocalCluster, Queue

    cluster = None
    client = scheduler if isinstance(scheduler, Client) else None
    futures = {}
    try:
        if client is None and scheduler == "local":
            cluster = LocalCluster(n_workers=workers, threads_per_worker=1, dashboard_address=None)
            client = Client(cluster)
        elif client is None:
            try:
                client = Client(scheduler, timeout="10s")
            except (OSError, TimeoutError) as exc:
                raise ProblemError(f"scheduler: cannot connect to {scheduler}: {exc}") from None
        parts = workers if workers > 1 else max(1, sum(client.nthreads().values()))
        chunks = _split(todo, parts)
        queue = Queue(client=client)
        report = functools.partial(_report_to_dask_queue, queue.name)
        for chunk in chunks:
            future = client.submit(_solve_chunk, problem, keys, chunk, options, report, pure=False)
            futures[future] = chunk
        _collect(futures, lambda: queue.get(batch=True), record, keys)
    finally:
        if futures and client is not None:
            client.cancel(list(futures))
        if client is not None and client is not scheduler:
            client.close()
        if cluster is not None:
            cluster.close()


# ---------------------------------------------------------------------------
# CSV
# ---------------------------------------------------------------------------


def _format_value(value: Any) -> str:
    """One cell: JSON for numbers, booleans and lists; strings as they are."""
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


def _format_line(row: Mapping, fieldnames: list[str]) -> str:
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
            cells.append(_format_value(value))
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(cells)
    return buffer.getvalue()


def _parse_line(line: str, fieldnames: list[str]) -> dict:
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


def _prepare_csv(path, columns: list[str]) -> tuple[list[str], list[dict]]:
    """Check an existing sweep file, drop a trailing partial line, or start a new one.

    Returns the file's column order and its complete rows.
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
            fd = _open_append(path)
            try:
                _write_line(fd, _header_line(columns))
            finally:
                os.close(fd)
    except OSError as exc:
        raise ProblemError(f"{label}: cannot write the file: {exc.strerror or exc}") from None
    return (columns if header is None else header), rows


def _header_line(columns: list[str]) -> str:
    buffer = io.StringIO()
    csv.writer(buffer, lineterminator="\n").writerow(columns)
    return buffer.getvalue()


def _open_append(path) -> int:
    folder = os.path.dirname(os.path.abspath(path))
    try:
        os.makedirs(folder, exist_ok=True)
        return os.open(path, os.O_WRONLY | os.O_APPEND | os.O_CREAT, 0o666)
    except OSError as exc:
        raise ProblemError(f"{os.fspath(path)}: cannot write the file: {exc.strerror or exc}") from None


def _write_line(fd: int, line: str) -> None:
    data = line.encode("utf-8")
    written = os.write(fd, data)
    while written < len(data):
        written += os.write(fd, data[written:])
    os.fsync(fd)
