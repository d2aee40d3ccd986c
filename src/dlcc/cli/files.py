"""The ``dlcc`` command's output files: written whole or not at all, and JSON data.

:func:`atomic_write` writes a file under a temporary name next to it and renames it;
:func:`write_json` writes data as JSON (plain values by :func:`jsonable`) to a file or
stdout.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import tempfile
from typing import Any, Callable


def atomic_write(path: str, write: Callable[[str], Any]) -> None:
    """Call ``write(tmp)`` on a temporary file next to ``path``, then rename it.

    The temporary name keeps the extension of ``path`` (matplotlib picks
    the format from it) and holds this process's id. On any failure the
    temporary file is removed and ``path`` is left untouched; a process killed
    while writing (SIGKILL, a power cut) leaves its temporary file, which the
    next write of ``path`` removes once its process is gone.
    """
    folder = os.path.dirname(os.path.abspath(path))
    root, ext = os.path.splitext(os.path.basename(path))
    remove_abandoned(folder, root, ext)
    fd, tmp = tempfile.mkstemp(dir=folder, prefix=f".{root}.{os.getpid()}.", suffix=f".tmp{ext}")
    os.close(fd)
    try:
        write(tmp)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        with contextlib.suppress(OSError):
            os.unlink(tmp)
        raise


def remove_abandoned(folder: str, root: str, ext: str) -> None:
    """Remove the temporary files of :func:`atomic_write` for ``root + ext`` in ``folder``
    whose process (the id in their name) no longer runs."""
    prefix, suffix = f".{root}.", f".tmp{ext}"
    try:
        names = os.listdir(folder)
    except OSError:
        return
    for name in names:
        if not (name.startswith(prefix) and name.endswith(suffix)):
            continue
        pid = name[len(prefix) : -len(suffix)].split(".", 1)[0]
        if not pid.isdigit() or running(int(pid)):
            continue
        with contextlib.suppress(OSError):
            os.unlink(os.path.join(folder, name))


def running(pid: int) -> bool:
    """True when a process ``pid`` exists (or may: one of another user)."""
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def write_text(path: str, text: str) -> None:
    """Write ``text`` to the file ``path`` (UTF-8), replacing it."""
    with open(path, "w", encoding="utf-8") as handle:
        handle.write(text)


def jsonable(value: Any) -> Any:
    """Plain JSON data: NumPy values to Python, non-finite floats to null."""
    if hasattr(value, "tolist") and type(value).__module__ == "numpy":
        value = value.tolist()
    if isinstance(value, dict):
        return {str(k): jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [jsonable(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if value is None or isinstance(value, (bool, int, float, str)):
        return value
    return str(value)


def write_json(path: str, data: dict) -> None:
    """``data`` as JSON to ``path`` (``"-"``: stdout), written whole or not at all."""
    text = json.dumps(jsonable(data), indent=2) + "\n"
    if path == "-":
        sys.stdout.write(text)
        sys.stdout.flush()
    else:
        atomic_write(path, lambda tmp: write_text(tmp, text))
