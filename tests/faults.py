"""Fault injection for the tests: kill a sweep worker, the dlcc process or the compiler.

:class:`FaultInjector` starts a ``dlcc`` command in its own session, waits for a
trigger (a number of finished rows, a file appearing, a compiler running) and
a random delay drawn from its seeded generator, then kills one process of the
chosen kind with SIGKILL (no clean-up can run: the hardest way for a process
to end). The process table is read from ``/proc`` (Linux), so the helper needs
no package of its own; :func:`descendants` follows the parent ids.

Kinds of victim (:data:`KINDS`):

* ``"worker"``: a ``multiprocessing`` worker of ``dlcc sweep --workers N``;
* ``"parent"``: the dlcc process itself (its workers are then orphans, which
  :meth:`FaultInjector.finish` ends);
* ``"compiler"``: gcc or one of its stages (``cc1``, ``as``, ``collect2``,
  ``ld``) run by the compile cache's build, in the dlcc process or a worker.
"""

from __future__ import annotations

import os
import random
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path

KINDS = ("worker", "parent", "compiler")
COMPILER_STAGES = frozenset({"gcc", "cc1", "as", "collect2", "ld"})
POLL_S = 0.02


@dataclass
class Fault:
    """One injected fault: what was killed and when (s after the command started)."""

    kind: str
    pid: int
    name: str
    at_s: float


@dataclass
class Run:
    """A finished command: exit code, output, the fault injected (None: it ended first)."""

    returncode: int
    stdout: str
    stderr: str
    fault: Fault | None
    seen: dict = field(default_factory=dict)


def process_table() -> dict[int, tuple[int, str, str, int]]:
    """pid -> (parent pid, command name, command line, start time in clock ticks) of every
    process, from /proc (the start time tells a process from a later one with its pid)."""
    table = {}
    for entry in os.listdir("/proc"):
        if not entry.isdigit():
            continue
        try:
            stat = Path(f"/proc/{entry}/stat").read_text()
            cmdline = Path(f"/proc/{entry}/cmdline").read_bytes().replace(b"\0", b" ").decode(errors="replace")
        except OSError:
            continue
        name = stat[stat.index("(") + 1 : stat.rindex(")")]
        fields = stat[stat.rindex(")") + 2 :].split()
        table[int(entry)] = (int(fields[1]), name, cmdline, int(fields[19]))
    return table


def descendants(pid: int, table: dict | None = None) -> dict[int, tuple[int, str, str, int]]:
    """The processes below ``pid`` (children, their children, ...), as in :func:`process_table`."""
    table = process_table() if table is None else table
    below, frontier = {}, {pid}
    while frontier:
        frontier = {child for child, row in table.items() if row[0] in frontier and child not in below}
        below.update((child, table[child]) for child in frontier)
    return below


def victims(kind: str, proc: subprocess.Popen) -> dict[int, str]:
    """pid -> name of the processes of ``kind`` that are alive now under ``proc``."""
    if proc.poll() is not None:
        return {}
    if kind == "parent":
        return {proc.pid: "dlcc"}
    found = descendants(proc.pid)
    if kind == "worker":
        return {pid: "worker" for pid, row in found.items() if "spawn_main" in row[2]}
    if kind == "compiler":
        return {pid: row[1] for pid, row in found.items() if row[1] in COMPILER_STAGES}
    raise ValueError(f"unknown kind of fault {kind!r} (one of {', '.join(KINDS)})")


class FaultInjector:
    """Kills one process per run at a random moment drawn from ``random.Random(seed)``.

    Parameters
    ----------
    seed : int
        Seeds the delays and the choice among several victims.
    """

    def __init__(self, seed: int):
        self.rng = random.Random(seed)
        self.faults: list[Fault] = []

    def run(
        self, command, kind: str, ready=None, jitter_s: float = 0.3, env=None, cwd=None, timeout_s: float = 120.0
    ) -> Run:
        """Run ``command``; once ``ready()`` is true (default at once) and a delay drawn
        uniformly in ``[0, jitter_s]`` s has passed, SIGKILL one process of ``kind``
        (:data:`KINDS`; the first to appear when none runs yet). Waits for the
        command to end (at most ``timeout_s``), then :meth:`finish`."""
        start = time.monotonic()
        # files, not pipes: orphaned workers keep a pipe open after their parent is killed
        with tempfile.TemporaryFile() as out, tempfile.TemporaryFile() as err:
            proc = subprocess.Popen(command, stdout=out, stderr=err, env=env, cwd=cwd, start_new_session=True)
            seen: dict[int, int] = {}
            fault = None
            try:
                while proc.poll() is None and ready is not None and not ready():
                    _remember(seen, proc)
                    time.sleep(POLL_S)
                wake = time.monotonic() + self.rng.uniform(0.0, jitter_s)
                while proc.poll() is None and time.monotonic() < wake:
                    time.sleep(POLL_S / 2)
                while fault is None and proc.poll() is None and time.monotonic() - start < timeout_s:
                    _remember(seen, proc)
                    alive = victims(kind, proc)
                    if not alive:
                        time.sleep(POLL_S / 2)
                        continue
                    pid = self.rng.choice(sorted(alive))
                    try:
                        os.kill(pid, signal.SIGKILL)
                    except ProcessLookupError:
                        continue
                    fault = Fault(kind, pid, alive[pid], time.monotonic() - start)
                    self.faults.append(fault)
                while proc.poll() is None and time.monotonic() - start < timeout_s:
                    _remember(seen, proc)
                    time.sleep(POLL_S)
            finally:
                self.finish(proc, seen)
            out.seek(0)
            err.seek(0)
            return Run(
                proc.returncode, out.read().decode(errors="replace"), err.read().decode(errors="replace"), fault, seen
            )

    @staticmethod
    def finish(proc: subprocess.Popen, seen: dict, wait_s: float = 30.0) -> None:
        """End what the run left: the processes of its session (orphaned workers) at once;
        builds of the compile cache (sessions of their own) get ``wait_s`` to finish, then
        are killed. ``seen``: pid -> start time of the descendants seen while it ran; only
        those very processes are waited for or killed, never a later one with the same pid."""
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        deadline = time.monotonic() + wait_s
        for pid, started in sorted(seen.items(), key=lambda item: _group(*item) != proc.pid):
            while _group(pid, started) not in (None, proc.pid) and time.monotonic() < deadline:
                time.sleep(POLL_S)
            if _group(pid, started) is not None:
                try:
                    os.kill(pid, signal.SIGKILL)
                except ProcessLookupError:
                    pass


def _remember(seen: dict, proc: subprocess.Popen) -> None:
    for pid, row in descendants(proc.pid).items():
        seen.setdefault(pid, row[3])


def _group(pid: int, started: int) -> int | None:
    """The process group of the process ``pid`` that started at ``started`` while it runs
    (not a zombie); None once it is gone."""
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return None
    fields = stat[stat.rindex(")") + 2 :].split()
    if fields[0] == "Z" or int(fields[19]) != started:
        return None
    return int(fields[2])
