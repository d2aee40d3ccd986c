"""The ``dlcc`` console command's entry point: Ctrl-C is answered from the first moment.

Importing :mod:`dlcc.cli` loads CasADi, NumPy, SciPy and matplotlib, which takes
0.6-2 s; a SIGINT then raises ``KeyboardInterrupt`` inside some import, which
Python would print as a traceback before ending by the signal. This module lies
outside the ``dlcc`` package (importing ``dlcc.anything`` runs ``dlcc/__init__.py``
and its heavy imports first) and imports only ``atexit``, ``os``, ``signal`` and ``sys``, so
the console script reaches :func:`main` within milliseconds of the interpreter's
start. :func:`main` sets :func:`interrupted` as the SIGINT handler for the
imports: Ctrl-C then ends the process at once with exit code 130 and the one line
``error: interrupted`` on stderr (a ``KeyboardInterrupt`` raised inside an
import can be swallowed by a finalizer or a bare ``except``, or turned into an
``ImportError`` by an extension module, and nothing is half-done yet). The
command then runs under Python's own handler, which :func:`dlcc.cli.main`
replaces with dlcc's (the solvers stop, temporary files go, the same line and
exit code); a ``KeyboardInterrupt`` the command lets through ends it the same way.
After the command has returned, a SIGINT during the clean-up (``atexit``) ends it
the same way instead of printing a traceback there, and the process then ends
without the interpreter's teardown (:func:`finish`).
"""

import atexit
import os
import signal
import sys

EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT), as :data:`dlcc.cli.EXIT_INTERRUPTED`."""


def main() -> int:
    """Run the ``dlcc`` command (:func:`dlcc.cli.main` on ``sys.argv[1:]``) and end the process.

    After the command, the ``atexit`` callbacks run and the process ends with
    ``os._exit`` (:func:`finish`): the interpreter's own teardown of CasADi,
    IPOPT and matplotlib objects is skipped (after Ctrl-C in the NLP it could
    abort the process, "Fatal Python error ... finalizing"), and with it the
    moment at its end where SIGINT would kill the process without a word.

    Returns
    -------
    int
        Never, where ``atexit`` can run its callbacks on request (CPython);
        elsewhere the command's exit code. 130 after Ctrl-C.
    """
    default = signal.getsignal(signal.SIGINT) is signal.default_int_handler
    if default:
        signal.signal(signal.SIGINT, interrupted)
    # the heavy imports (CasADi, NumPy, SciPy, matplotlib): Ctrl-C ends the process at once
    from dlcc.cli import main as command

    if default:
        signal.signal(signal.SIGINT, signal.default_int_handler)  # dlcc.cli installs its own
    try:
        code = command()
    except KeyboardInterrupt:
        interrupted()
    except Exception as exc:
        if caused_by_interrupt(exc):
            interrupted()
        raise
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, interrupted)  # the clean-up: no traceback either
    return finish(code)


def interrupted(signum=None, frame=None) -> None:
    """Say ``error: interrupted`` once on stderr and end the process with exit code 130.

    Ends by ``os._exit`` after flushing stdout and stderr: the interpreter's
    shutdown of half-imported modules could print more."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _flush()
    try:
        os.write(2, b"error: interrupted\n")
    except OSError:
        pass
    os._exit(EXIT_INTERRUPTED)


def caused_by_interrupt(exc: BaseException) -> bool:
    """True when ``KeyboardInterrupt`` is ``exc`` or its cause or context (and so on): a
    C extension interrupted while it initialises raises ``ImportError: initialization
    failed`` from it."""
    seen = set()
    while exc is not None and id(exc) not in seen:
        if isinstance(exc, KeyboardInterrupt):
            return True
        seen.add(id(exc))
        exc = exc.__cause__ or exc.__context__
    return False


def finish(code: int) -> int:
    """Run the ``atexit`` callbacks (temporary folders removed, pools joined), flush stdout
    and stderr, and end the process with ``code`` without the interpreter's teardown."""
    run_callbacks = getattr(atexit, "_run_exitfuncs", None)
    if run_callbacks is None:
        return code
    run_callbacks()
    _flush()
    os._exit(code)


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass


if __name__ == "__main__":
    sys.exit(main())
