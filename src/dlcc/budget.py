"""Budgets of a run: Ctrl-C, the wall-clock limit, memory guards, quiet native libraries.

One place for what every solver loop asks between its steps:

* :func:`catch_interrupt` installs a SIGINT handler that raises
  ``KeyboardInterrupt`` at once in Python code and, inside a native call
  (IPOPT, CVODES, see :func:`native`), only sets a flag that the solver's
  own callbacks and loops read (:func:`interrupted`), so IPOPT stops at its
  next iteration and the interrupt is raised as soon as the call returns;
* :func:`sigint_blocked_for_children` starts worker processes that Ctrl-C
  does not reach (this process stops them);
* :class:`Budget` holds the wall-clock deadline of one solve
  (``solver.max_time``, s) and its progress hook; :meth:`Budget.check` raises
  :class:`TimeLimit` past the deadline;
* :func:`native` wraps a call into CasADi, IPOPT or CVODES: it marks the
  call as native for the SIGINT handler and, unless :func:`set_verbose` was
  called, sends what the libraries print on the file descriptors 1 and 2 to
  a buffer (:attr:`Captured.text`) that the caller words as a warning;
* :func:`require_fits` refuses a size (collocation intervals, pointwise
  samples, simulation steps) whose memory estimate exceeds the machine's
  available memory or ``solver.max_memory``, with one line giving the
  estimate and the largest size that fits.
"""

from __future__ import annotations

import contextlib
import ctypes
import math
import os
import re
import signal
import sys
import tempfile
import threading
import time
from collections.abc import Callable, Iterator

from dlcc.problem import ProblemError

_INTERRUPT = threading.Event()
_STATE = {"native_depth": 0, "verbose": False, "handler_depth": 0}
try:
    _LIBC = ctypes.CDLL(None)  # fflush(NULL): C stdio buffers before fds are swapped
except OSError:
    _LIBC = None


class TimeLimit(Exception):
    """The wall-clock budget (``solver.max_time``) of a solve is spent."""


# ---------------------------------------------------------------------------
# Ctrl-C
# ---------------------------------------------------------------------------


def interrupted() -> bool:
    """True once SIGINT arrived under :func:`catch_interrupt`."""
    return _INTERRUPT.is_set()


def _on_sigint(signum, frame) -> None:
    _INTERRUPT.set()
    if _STATE["native_depth"] == 0:
        raise KeyboardInterrupt


REDELIVER_S = 0.01
"""After a ``KeyboardInterrupt`` Python could not raise, SIGINT comes again this much later, s."""


def _on_unraisable(unraisable) -> None:
    """``sys.unraisablehook`` under :func:`catch_interrupt`: the handler's
    ``KeyboardInterrupt`` raised inside a finalizer or a weak-reference callback
    (matplotlib drops figures' transforms so), where Python can only print it
    ("Exception ignored in ...") and carry on, is delivered again instead, in
    silence: a thread sends SIGINT to the main thread :data:`REDELIVER_S` later,
    when it runs ordinary code again, and the handler raises it there (sent at
    once, the handler would run inside this hook). Other exceptions go to the
    hook that was there before."""
    if issubclass(unraisable.exc_type, KeyboardInterrupt):
        main = threading.main_thread().ident
        timer = threading.Timer(REDELIVER_S, signal.pthread_kill, (main, signal.SIGINT))
        timer.daemon = True
        timer.start()
        return
    _STATE["unraisable_hook"](unraisable)


@contextlib.contextmanager
def catch_interrupt() -> Iterator[None]:
    """Route SIGINT through dlcc's handler for the duration of the block.

    Only in the main thread and only over Python's default handler (a
    handler the caller installed is left alone). Nested blocks share the
    outermost handler. Every block raises ``KeyboardInterrupt`` on leaving
    when SIGINT arrived inside it (a native library may have swallowed the
    exception the handler raised). A ``KeyboardInterrupt`` that Python could
    not raise (in a finalizer) is delivered again (:func:`_on_unraisable`).
    """
    if _STATE["handler_depth"]:
        _STATE["handler_depth"] += 1
        try:
            yield
            raise_if_interrupted()
        finally:
            _STATE["handler_depth"] -= 1
        return
    if (
        threading.current_thread() is not threading.main_thread()
        or signal.getsignal(signal.SIGINT) is not signal.default_int_handler
    ):
        yield
        return
    _INTERRUPT.clear()
    previous = signal.signal(signal.SIGINT, _on_sigint)
    _STATE["handler_depth"] = 1
    _STATE["unraisable_hook"] = sys.unraisablehook
    if hasattr(signal, "pthread_kill"):
        sys.unraisablehook = _on_unraisable
    try:
        yield
        raise_if_interrupted()
    finally:
        _STATE["handler_depth"] = 0
        sys.unraisablehook = _STATE.pop("unraisable_hook")
        signal.signal(signal.SIGINT, previous)


@contextlib.contextmanager
def sigint_blocked_for_children() -> Iterator[None]:
    """Start worker processes inside this block so that Ctrl-C reaches only this one.

    A terminal sends SIGINT to its whole foreground process group, worker
    processes included; a spawned Python worker would print a traceback of the
    import it was in. SIGINT is blocked in the calling thread for the block
    (``pthread_sigmask``), and processes started here keep the blocked mask
    across ``exec``, so they never receive it: this process answers Ctrl-C
    (another of its threads takes the signal meanwhile, or it is delivered when
    the block ends) and ends its workers itself. Does nothing where
    ``pthread_sigmask`` is missing.
    """
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def raise_if_interrupted() -> None:
    """Raise ``KeyboardInterrupt`` when SIGINT arrived during a native call."""
    if _INTERRUPT.is_set():
        raise KeyboardInterrupt


# ---------------------------------------------------------------------------
# Wall clock and progress
# ---------------------------------------------------------------------------


class Budget:
    """Wall-clock budget and progress hook of one solve.

    Parameters
    ----------
    max_time : float or None
        Seconds from now; ``None`` or 0: no limit.
    progress : callable, optional
        Called with one dict per event (:meth:`report`).
    """

    def __init__(self, max_time: float | None = None, progress: Callable | None = None):
        self.start = time.monotonic()
        self.max_time = float(max_time) if max_time else None
        self.deadline = self.start + self.max_time if self.max_time else math.inf
        self.progress = progress

    def elapsed(self) -> float:
        """Seconds since the budget started."""
        return time.monotonic() - self.start

    def remaining(self) -> float:
        """Seconds left (``inf`` without a limit)."""
        return self.deadline - time.monotonic()

    def expired(self) -> bool:
        return time.monotonic() >= self.deadline

    def stop_requested(self) -> bool:
        """True when a solver loop should stop now (Ctrl-C or the deadline)."""
        return _INTERRUPT.is_set() or time.monotonic() >= self.deadline

    def check(self, during: str | None = None) -> None:
        """Raise ``KeyboardInterrupt`` after Ctrl-C, :class:`TimeLimit` past the deadline
        (its message says what was under way, ``during``, when given)."""
        raise_if_interrupted()
        if time.monotonic() >= self.deadline:
            raise TimeLimit(
                f"solver.max_time = {self.max_time:g} s spent"
                if during is None
                else f"the time limit came while {during}"
            )

    def report(self, **event) -> None:
        """Hand one progress event (``stage`` plus its numbers) to the hook."""
        if self.progress is not None:
            self.progress(dict(event, elapsed_s=self.elapsed()))


UNLIMITED = Budget()


# ---------------------------------------------------------------------------
# Native calls: interrupt-aware and quiet
# ---------------------------------------------------------------------------


def set_verbose(verbose: bool) -> None:
    """Let the native libraries print (``dlcc --verbose``) or keep them quiet (default)."""
    _STATE["verbose"] = bool(verbose)


class Captured:
    """What the native libraries printed inside one :func:`native` block."""

    def __init__(self):
        self.text = ""

    def summary(self) -> str | None:
        """The captured output in one line of dlcc's words, or ``None`` if nothing was printed."""
        return describe_native(self.text)


def describe_native(text: str) -> str | None:
    """One line of dlcc's words for what CasADi, IPOPT or CVODES printed or raised."""
    text = text.strip()
    if not text:
        return None
    if "mxstep" in text or "CV_TOO_MUCH_WORK" in text:
        at = re.search(r"At t = ([-+0-9.eE]+)", text)
        where = f" (at local time {at.group(1)})" if at else ""
        return (
            "CVODES took its maximum number of steps before the end of an interval"
            f"{where}: the motion is too long or too stiff to re-integrate"
        )
    warning = re.search(r'WARNING\("(.*?)"\)', text)
    if warning:
        return "CasADi warned: " + warning.group(1)
    first = next(line.strip() for line in text.splitlines() if line.strip())
    return "the native solver said: " + " ".join(first.split())[:200]


@contextlib.contextmanager
def native() -> Iterator[Captured]:
    """Mark a call into CasADi / IPOPT / CVODES and silence what they print.

    SIGINT inside the block only sets the flag of :func:`interrupted`. The
    file descriptors 1 and 2 go to a temporary file for the outermost
    block (not with :func:`set_verbose`); its text is in the yielded
    :class:`Captured` after the block.
    """
    captured = Captured()
    _STATE["native_depth"] += 1
    redirect = _STATE["native_depth"] == 1 and not _STATE["verbose"]
    saved = []
    sink = None
    try:
        if redirect:
            _flush()
            sink = tempfile.TemporaryFile(mode="w+b")
            for fd in (1, 2):
                try:
                    saved.append((fd, os.dup(fd)))
                    os.dup2(sink.fileno(), fd)
                except OSError:
                    break
        yield captured
    finally:
        if sink is not None:
            _flush()
            for fd, copy in saved:
                os.dup2(copy, fd)
                os.close(copy)
            sink.seek(0)
            captured.text = sink.read().decode("utf-8", "replace")
            sink.close()
        _STATE["native_depth"] -= 1


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        with contextlib.suppress(Exception):
            stream.flush()
    if _LIBC is not None:
        _LIBC.fflush(None)


# ---------------------------------------------------------------------------
# Sizes
# ---------------------------------------------------------------------------

MAX_SPRING_PERIODS = 1e6
"""Most periods of the fastest spring mode a re-integration is asked to follow
(CVODES at 1e-10 needs some 30 steps per period, DOP853 some 10)."""


def spring_periods(model, duration: float) -> float:
    """Periods of the fastest spring mode ``sqrt(k / J_r)`` over ``duration`` s (0: rigid)."""
    if not model.ne:
        return 0.0
    return float(duration * model.natural_frequency().max() / (2 * math.pi))


def format_bytes(size: float) -> str:
    """``1.5 GiB``-style text of a size in bytes."""
    for unit, scale in (("TiB", 2**40), ("GiB", 2**30), ("MiB", 2**20), ("KiB", 2**10)):
        if size >= scale:
            return f"{size / scale:.3g} {unit}"
    return f"{size:.0f} B"


def available_memory() -> int:
    """Memory this process may still use, bytes: ``MemAvailable`` of /proc/meminfo,
    capped by the cgroup limit when there is one (containers)."""
    found = []
    with contextlib.suppress(OSError, ValueError):
        with open("/proc/meminfo", encoding="ascii") as handle:
            for line in handle:
                if line.startswith("MemAvailable:"):
                    found.append(int(line.split()[1]) * 1024)
    with contextlib.suppress(OSError, ValueError):
        with open("/sys/fs/cgroup/memory.max", encoding="ascii") as handle:
            limit = handle.read().strip()
        if limit != "max":
            with open("/sys/fs/cgroup/memory.current", encoding="ascii") as handle:
                found.append(int(limit) - int(handle.read().strip()))
    if not found:
        with contextlib.suppress(OSError, ValueError, AttributeError):
            found.append(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    return max(min(found), 0) if found else 2**62


def memory_limit(problem) -> tuple[int, str]:
    """Bytes a solve of ``problem`` may use and where that limit comes from."""
    available = available_memory()
    wanted = problem.solver.max_memory
    if wanted is not None and wanted < available:
        return int(wanted), "solver.max_memory"
    return available, "the available memory"


def require_fits(
    bytes_of: Callable[[int], float], size: int, limit: tuple[int, str], where: str, what: str, detail: str = ""
) -> None:
    """Refuse ``size`` when ``bytes_of(size)`` exceeds ``limit``, in one line.

    Parameters
    ----------
    bytes_of : callable
        Estimated peak memory (bytes) of a size; non-decreasing.
    size : int
        The requested size.
    limit : (int, str)
        Bytes allowed and their origin (:func:`memory_limit`).
    where : str
        Start of the message: file and key path, e.g. ``"p.toml: solver.nodes"``.
    what : str
        Unit of the size, e.g. ``"collocation intervals"``.
    detail : str
        Said of the requested size after ``what``, e.g. its variable count.

    Raises
    ------
    ProblemError
        The estimate does not fit; the message gives the estimate and the
        largest size that fits.
    """
    need = bytes_of(size)
    allowed, origin = limit
    if need <= allowed:
        return
    low, high = 0, size
    while high - low > 1:
        middle = (low + high) // 2
        if bytes_of(middle) <= allowed:
            low = middle
        else:
            high = middle
    fits = f"at most {low} {what} fit" if low > 0 else f"not even one of the {what} fits"
    detail = f" ({detail})" if detail else ""
    raise ProblemError(
        f"{where}: {size} {what}{detail} need about {format_bytes(need)}, more than "
        f"{origin} ({format_bytes(allowed)}); {fits} (got {size})"
    )
