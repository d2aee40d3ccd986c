"""The ``dlcc`` console command's entry point: Ctrl-C is answered from the first moment.

Importing :mod:`dlcc.cli` loads CasADi, NumPy, SciPy and matplotlib, which takes
0.6-2 s; a SIGINT then raises ``KeyboardInterrupt`` inside some import, which
Python would print as a traceback before ending by the signal. This module lies
outside the ``dlcc`` package (importing ``dlcc.anything`` runs ``dlcc/__init__.py``
and its heavy imports first) and imports only ``os``, ``signal`` and ``sys``, so
the console script reaches :func:`main` within milliseconds of the interpreter's
start. :func:`main` imports the command inside a ``try``: Ctrl-C during the
imports, or anywhere the command itself does not catch it, ends the process
with exit code 130 and the one line ``error: interrupted`` on stderr, the same
as :func:`dlcc.cli.main` answers Ctrl-C during a solve. After the command has
returned, a SIGINT during the interpreter's shutdown (threads, ``atexit``
clean-up) ends it the same way instead of printing a traceback there.
"""

import os
import signal
import sys

EXIT_INTERRUPTED = 130
"""Exit code after Ctrl-C (128 + SIGINT), as :data:`dlcc.cli.EXIT_INTERRUPTED`."""


def main() -> int:
    """Run the ``dlcc`` command (:func:`dlcc.cli.main` on ``sys.argv[1:]``).

    Returns
    -------
    int
        The command's exit code; 130 after Ctrl-C (the process ends at once
        when the command could not answer it itself).
    """
    try:
        # the heavy imports (CasADi, NumPy, SciPy, matplotlib), inside the try
        from dlcc.cli import main as command
        code = command()
    except KeyboardInterrupt:
        interrupted()
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        signal.signal(signal.SIGINT, interrupted)       # the shutdown: no traceback either
    return code


def interrupted(signum=None, frame=None) -> None:
    """Say ``error: interrupted`` once on stderr and end the process with exit code 130.

    Ends by ``os._exit`` after flushing stdout and stderr: the interpreter's
    shutdown of half-imported modules could print more."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):
            pass
    try:
        os.write(2, b"error: interrupted\n")
    except OSError:
        pass
    os._exit(EXIT_INTERRUPTED)


if __name__ == "__main__":
    sys.exit(main())
