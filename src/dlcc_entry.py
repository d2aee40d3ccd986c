"""The ``dlcc`` console command's entry point: Ctrl-C is answered from the first moment.

Importing :mod:`dlcc.cli` loads CasADi, NumPy, SciPy and matplotlib, which takes
0.6-2 s; a SIGINT then raises ``KeyboardInterrupt`` inside some import, which
Python would print as a traceback before ending by the signal. This module lies
outside the ``dlcc`` package (importing ``dlcc.anything`` runs ``dlcc/__init__.py``
and its heavy imports first) and imports only ``atexit``, ``os``, ``signal`` and ``sys``, so
the console script reaches :func:`main` within milliseconds of the interpreter's
start. :func:`main` imports the command inside a ``try``: Ctrl-C during the
imports, or anywhere the command itself does not catch it, ends the process
with exit code 130 and the one line ``error: interrupted`` on stderr, the same
as :func:`dlcc.cli.main` answers Ctrl-C during a solve. After the command has
returned, a SIGINT during the interpreter's shutdown (threads, ``atexit``
clean-up) ends it the same way instead of printing a traceback there, and the
process then ends without the interpreter's teardown (:func:`finish`).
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
    try:
        # the heavy imports (CasADi, NumPy, SciPy, matplotlib), inside the try
        from dlcc.cli import main as command
        code = command()
    except KeyboardInterrupt:
        interrupted()
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, interrupted)       # the clean-up: no traceback either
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
