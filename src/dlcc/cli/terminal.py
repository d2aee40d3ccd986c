"""The ``dlcc`` command's terminal: Ctrl-C honoured in time, and the progress of a solve.

:class:`Watchdog` ends the process when the solvers do not stop after Ctrl-C;
:func:`progress` shows a solve's or a design study's progress on stderr when
stderr is a terminal. The times come from the caller (:mod:`dlcc.cli` passes
its :data:`~dlcc.cli.INTERRUPT_GRACE_S` and :data:`~dlcc.cli.PROGRESS_DELAY_S`).
"""

from __future__ import annotations

import contextlib
import os
import signal
import socket
import sys
import threading

from tqdm import tqdm

from dlcc.cli.report import evaluation_line


class Watchdog:
    """Ends the process (exit 130, one line) when Ctrl-C is not honoured in time.

    The C-level signal handler writes to a wake-up socket even while a native
    call runs; this thread then gives the solvers' own checks ``grace_s``
    to raise ``KeyboardInterrupt`` before it exits with ``code``.
    Only in the main thread (Python delivers signals there).

    Parameters
    ----------
    grace_s : float
        Time the solvers get to stop after Ctrl-C, s.
    code : int
        Exit code when they do not (130).
    """

    def __init__(self, grace_s: float, code: int):
        self.grace_s = grace_s
        self.code = code
        self.done = threading.Event()
        self.sockets = None
        self.previous = -1
        self.stderr = -1

    def __enter__(self):
        if threading.current_thread() is not threading.main_thread():
            return self
        reader, writer = socket.socketpair()
        writer.setblocking(False)
        try:
            self.previous = signal.set_wakeup_fd(writer.fileno(), warn_on_full_buffer=False)
        except ValueError:
            reader.close()
            writer.close()
            return self
        self.sockets = (reader, writer)
        self.stderr = os.dup(2)
        threading.Thread(target=self._watch, name="dlcc-interrupt-watchdog", daemon=True).start()
        return self

    def _watch(self) -> None:
        reader = self.sockets[0]
        while True:
            try:
                data = reader.recv(64)
            except OSError:
                return
            if not data or self.done.is_set():
                return
            if signal.SIGINT in data and not self.done.wait(self.grace_s):
                os.write(self.stderr, b"error: interrupted\n")
                os._exit(self.code)

    def __exit__(self, *exc) -> None:
        self.done.set()
        if self.sockets is not None:
            signal.set_wakeup_fd(self.previous)
            for sock in self.sockets:
                sock.close()
            os.close(self.stderr)


class Progress:
    """Terminal progress of a solve (tqdm on a copy of stderr, so quiet native
    calls do not hide it): IPOPT iterations on the bar, one line per refined
    mesh. Nothing appears before ``delay_s``.

    Parameters
    ----------
    label : str
        The bar's label (the method or the command).
    delay_s : float
        Nothing shows for a solve shorter than this, s.
    """

    def __init__(self, label: str, delay_s: float):
        self.delay_s = delay_s
        self.stream = os.fdopen(os.dup(2), "w", buffering=1)
        self.bar = tqdm(
            desc=label,
            unit=" it",
            file=self.stream,
            delay=delay_s,
            leave=False,
            bar_format="{desc}: {n_fmt} IPOPT iterations [{elapsed}]{postfix}",
        )
        self.pending: list[str] = []

    def __call__(self, event: dict) -> None:
        stage = event.get("stage")
        if stage == "iteration":
            self.bar.set_postfix_str(f"iterate {event['payload_kg']:.6g} kg", refresh=False)
            self.bar.update(1)
        elif stage == "refinement":
            ratio = event.get("max_violation_ratio")
            self._line(
                f"mesh {event['intervals']} intervals: payload {event['payload_kg']:.6g} kg, "
                f"worst violation {ratio:.3g} x tolerance, {event['status']}"
                + (", verified" if event.get("verified") else ""),
                event["elapsed_s"],
            )
        elif stage == "simulation":
            self._line(f"accuracy simulation with {event['payload_kg']:.6g} kg", event["elapsed_s"])
        elif stage == "evaluation":
            self._line(evaluation_line(event), event["elapsed_s"])

    def _line(self, text: str, elapsed: float) -> None:
        self.pending.append(text)
        if elapsed >= self.delay_s:
            for line in self.pending:
                self.bar.write(line, file=self.stream)
            self.pending.clear()

    def close(self) -> None:
        self.bar.close()
        self.stream.close()


@contextlib.contextmanager
def progress(label: str, delay_s: float):
    """A :class:`Progress` when stderr is a terminal, else ``None``.

    Parameters
    ----------
    label : str
        The bar's label (the method or the command).
    delay_s : float
        Nothing shows for a solve shorter than this, s.
    """
    if not sys.stderr.isatty():
        yield None
        return
    shown = Progress(label, delay_s)
    try:
        yield shown
    finally:
        shown.close()
