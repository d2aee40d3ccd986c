"""Where a sweep's points are solved: local worker processes or a Dask cluster.

:func:`dlcc.sweep.sweep` splits the points still to solve into chunks
(:func:`split`) and hands each to a worker, which solves it with the chunk
function it is given (``dlcc.sweep``'s, importable by name in the workers) and
reports each finished row back through a queue, so rows stream in as points
finish. Ctrl-C is handled by the parent alone, which ends the workers.
See docs/sweeps.md.
"""

from __future__ import annotations

import functools
import multiprocessing
import queue as queue_module
import signal
import sys
import time
import warnings
from collections.abc import Callable
from concurrent.futures import ProcessPoolExecutor
from typing import Any

from dlcc.budget import sigint_blocked_for_children
from dlcc.problem import ProblemError
from dlcc.sweep.rows import failure_columns

_POLL_S = 0.05

_WORKER_QUEUE = None
_DASK_QUEUES: dict = {}


def check_workers(workers: Any) -> int:
    """The number of local worker processes ``workers`` asks for.

    Parameters
    ----------
    workers : int or None
        What :func:`dlcc.sweep.sweep` was given (``None``: 1).

    Returns
    -------
    int
        Worker processes (a count, >= 1).

    Raises
    ------
    ProblemError
        ``workers`` is not an integer >= 1 (a bool is not).
    """
    if workers is None:
        return 1
    if isinstance(workers, bool) or not isinstance(workers, int) or workers < 1:
        raise ProblemError(f"workers: must be an integer >= 1 (got {workers!r})")
    return workers


def split(todo: list, parts: int) -> list[list]:
    """Split ``todo`` into at most ``parts`` contiguous chunks of near-equal size.

    Parameters
    ----------
    todo : list
        The points to solve, ``(position, values)`` pairs in solving order.
    parts : int
        The most chunks wanted (a count; fewer when ``todo`` is shorter, at least 1).

    Returns
    -------
    list of list
        The chunks in order; their lengths differ by at most one point.
    """
    parts = max(1, min(parts, len(todo)))
    size, extra = divmod(len(todo), parts)
    chunks, start = [], 0
    for part in range(parts):
        stop = start + size + (1 if part < extra else 0)
        chunks.append(todo[start:stop])
        start = stop
    return chunks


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
                row.update(failure_columns(status))
                row["time_s"] = None
                record(position, row, persist=False)
        if pending:
            time.sleep(_POLL_S)
    for position, row in drain():
        record(position, row)


def run_processes(solve_chunk: Callable, problem, keys, chunks: list, options: dict, record: Callable) -> None:
    """Solve ``chunks`` in local worker processes (``spawn``), one process per chunk.

    Parameters
    ----------
    solve_chunk : callable
        ``solve_chunk(problem, keys, chunk, options, report)`` -> list of
        ``(position, row)``; a module-level function, so that the workers can
        import it by name. ``report(position, row)`` sends a finished row back.
    problem : dlcc.Problem
        The sweep's base problem.
    keys : list of str
        The varied key paths.
    chunks : list of list
        ``(position, values)`` pairs per worker (:func:`split`).
    options : dict
        The sweep's solve options, passed to ``solve_chunk`` (``deadline``:
        wall-clock time, s since the epoch, or ``None``).
    record : callable
        ``record(position, row, persist=True)``, called in this process for
        every row as it arrives; the rows of a chunk whose worker failed come
        with ``persist=False`` (they are not written, so a re-run retries them).

    Notes
    -----
    The workers ignore SIGINT (Ctrl-C reaches the whole process group); when
    this function is left by an exception (Ctrl-C included), the workers are
    terminated and the queued chunks cancelled.
    """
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
                future = executor.submit(solve_chunk, problem, keys, chunk, options, _report_to_worker_queue)
                futures[future] = chunk
        _collect(futures, lambda: _drain(queue), record, keys)
        finished = True
    finally:
        if not finished:
            for process in list((executor._processes or {}).values()):
                process.terminate()
        executor.shutdown(wait=finished, cancel_futures=True)
        queue.close()


def run_dask(
    solve_chunk: Callable, problem, keys, todo: list, options: dict, scheduler, workers: int, record: Callable
) -> None:
    """Solve ``todo`` on a Dask cluster, in chunks that stream their rows back through a Dask queue.

    Parameters
    ----------
    solve_chunk : callable
        As for :func:`run_processes`; it runs in the Dask workers.
    problem : dlcc.Problem
        The sweep's base problem.
    keys : list of str
        The varied key paths.
    todo : list
        ``(position, values)`` pairs in solving order.
    options : dict
        The sweep's solve options, passed to ``solve_chunk``.
    scheduler : str or distributed.Client
        A scheduler address, an existing client (not closed here) or
        ``"local"`` for a ``LocalCluster`` of ``workers`` single-threaded
        processes (closed here).
    workers : int
        The number of chunks (a count); 1: the cluster's thread count.
    record : callable
        As for :func:`run_processes`.

    Raises
    ------
    ProblemError
        The scheduler cannot be reached within 10 s.
    """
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
        chunks = split(todo, parts)
        queue = Queue(client=client)
        report = functools.partial(_report_to_dask_queue, queue.name)
        for chunk in chunks:
            future = client.submit(solve_chunk, problem, keys, chunk, options, report, pure=False)
            futures[future] = chunk
        _collect(futures, lambda: queue.get(batch=True), record, keys)
    finally:
        if futures and client is not None:
            client.cancel(list(futures))
        if client is not None and client is not scheduler:
            client.close()
        if cluster is not None:
            cluster.close()
