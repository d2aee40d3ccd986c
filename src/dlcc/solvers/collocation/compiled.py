"""Check-point functions compiled to C once per machine, not once per process.

The flat scheme evaluates one check point's rows, Jacobian and Hessian at
every check point in every IPOPT iteration; compiled by gcc with ``-O1`` they
run 10-20 times faster than in CasADi's virtual machine, but gcc takes
seconds on the larger arms (PUMA 560 Hessian, 139 000 instructions: 13.6 s, measured in y).
Every new process (a second ``dlcc solve``, each worker of a local or Dask
sweep) paid that again. Here a function is generated as C, compiled into a shared
library under the cache directory and loaded with ``casadi.external``; the
library's name holds a hash of the function's serialised form, the code
format and build command, the CasADi version and the platform, so a later
process with the same function loads it instead of compiling (the PUMA 560
Hessian: 0.13 s to serialise it for its key), and a changed model, dlcc or
CasADi never loads a stale one.

The directory is ``$DLCC_JIT_CACHE``, else ``$XDG_CACHE_HOME/dlcc/jit``
(``~/.cache/dlcc/jit``). It is used only when it belongs to this user and
nobody else may write it (libraries are loaded into the process), and a
library only when it belongs to this user; otherwise, and with
``DLCC_JIT_CACHE=off``, the libraries go to a temporary directory of the
process, removed at exit. Past :data:`MAX_CACHE_BYTES` the least recently
used libraries are removed. Processes that need the same new library at
once build it once where POSIX ``flock`` works: the first holds a lock on it
while gcc runs, the others wait and load it. gcc and that wait end at the
deadline of the solve's budget (``solver.max_time``): the caller gets
:class:`dlcc.budget.TimeLimit`, and a gcc already running finishes in the
background, holding the lock, and moves its library into the cache for the
next solve (only the function under way at the deadline is finished so; the
others are compiled by a later solve). Ctrl-C stops gcc. A loaded library has
no derivatives, so it only serves functions that are evaluated, never
differentiated (the check-point rows, Jacobian and Hessian handed to IPOPT;
CasADi differentiates a plain copy of the rows for ``lam_p``), unless it is
built with its Jacobian (the flat re-integration's ODE, for CVODES).
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import os
import shutil
import signal
import stat
import subprocess
import sysconfig
import tempfile
import time
from pathlib import Path

import casadi as ca

from dlcc.budget import UNLIMITED, TimeLimit

try:
    import fcntl
except ImportError:                  # not POSIX: concurrent first builds are not serialised
    fcntl = None

CACHE_ENV = "DLCC_JIT_CACHE"
MAX_CACHE_BYTES = 2 * 1024 ** 3      # bytes: the least recently used libraries go past this
BUILD_WAIT = 600.0                   # s: past this a process stops waiting for another's build and builds
COMPILER = "gcc"
CODEGEN_OPTIONS = {"with_header": False}
FORMAT = "1"                         # bump when the generated code or the build command changes
_OFF = ("off", "0", "false", "no", "none")
_SESSION: dict = {}
_BACKGROUND: list = []               # builds left running at a deadline (their Popen objects, polled)
POLL = 0.05                          # s: how often a build or a lock wait looks at the budget
# gcc to a temporary name, then the library moved into place in one step (also when the
# caller has stopped waiting), the source and the partial output removed; the log stays on
# failure, for the caller to read
_BUILD_SCRIPT = ('partial=$1 library=$2 source=$3 log=$4; shift 4; "$@" && mv -f "$partial" "$library" '
                 '&& rm -f "$log"; status=$?; rm -f "$source" "$partial"; exit $status')


def _private(path: Path) -> bool:
    """True when ``path`` belongs to this user and no one else may write it."""
    info = path.stat()
    owner = not hasattr(os, "getuid") or info.st_uid == os.getuid()
    return owner and not info.st_mode & (stat.S_IWGRP | stat.S_IWOTH)


def _session_directory() -> Path:
    if "directory" not in _SESSION:
        _SESSION["directory"] = Path(tempfile.mkdtemp(prefix="dlcc_jit_"))
        atexit.register(shutil.rmtree, _SESSION["directory"], True)
    return _SESSION["directory"]


def cache_directory() -> Path:
    """Where compiled libraries are kept (created on first use, mode 700); a temporary
    directory of this process when the cache is off, or its directory cannot be written
    or is not private to this user, or a library built there could not be loaded."""
    value = os.environ.get(CACHE_ENV, "").strip()
    if value.lower() not in _OFF and not _SESSION.get("unloadable"):
        if value:
            root = Path(value).expanduser()
        else:
            root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dlcc" / "jit"
        try:
            root.mkdir(mode=0o700, parents=True, exist_ok=True)
            if os.access(root, os.W_OK) and _private(root):
                return root
        except OSError:
            pass
    return _session_directory()


def library_key(function: ca.Function, flags, jacobian: bool = False) -> str:
    """Hex digest naming ``function`` (with its Jacobian when ``jacobian``) compiled with
    ``flags`` by this CasADi on this platform."""
    digest = hashlib.sha256()
    for part in (FORMAT, repr(sorted(CODEGEN_OPTIONS.items())), ca.__version__, sysconfig.get_platform(),
                 COMPILER, " ".join(flags), "jacobian" if jacobian else "", function.serialize()):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()[:32]


def compiled(function: ca.Function, flags, budget=UNLIMITED, jacobian: bool = False) -> ca.Function:
    """``function`` (an SX function) compiled with ``flags``, from the cache when it is there.

    Returns a ``casadi.external`` of the same name, inputs, outputs and
    sparsity, without derivatives; with ``jacobian`` the library also holds
    ``function.jacobian()`` (as ``jac_<name>``, which the external loads as
    its Jacobian: CVODES asks for one when it is set up). Raises ``RuntimeError``, ``OSError`` or
    ``subprocess.CalledProcessError`` when it can be neither loaded nor built
    (the caller falls back to CasADi's own JIT or virtual machine);
    :class:`dlcc.budget.TimeLimit` when ``budget``'s deadline passes while
    gcc runs (it goes on in the background and completes the cache) or while
    another process builds the library; ``KeyboardInterrupt`` on Ctrl-C (gcc
    is stopped).
    """
    _BACKGROUND[:] = [process for process in _BACKGROUND if process.poll() is None]
    directory = cache_directory()
    library = directory / f"{function.name()}-{library_key(function, flags, jacobian)}.so"
    found = _load(function.name(), library, remove_damaged=False)
    if found is not None:
        return found
    with _build_lock(library, budget) as lock:
        found = _load(function.name(), library)  # built by another process while this one waited
        if found is not None:
            return found
        _build(function, flags, library, budget, lock, jacobian)
    _evict(directory, keep=library)
    try:
        return ca.external(function.name(), str(library))
    except RuntimeError:
        _SESSION["unloadable"] = True            # e.g. a noexec directory: the process's own from now on
        raise


def _load(name: str, library: Path, remove_damaged: bool = True):
    """The external ``name`` in ``library`` when it is there, belongs to this user and loads;
    else None. A damaged library is removed, to be built again (``remove_damaged``:
    only under the build lock, so that no process removes one another has just built)."""
    try:
        if _private(library):
            try:
                os.utime(library)
            except OSError:
                pass
            return ca.external(name, str(library))
    except FileNotFoundError:
        pass
    except RuntimeError:
        if remove_damaged:
            library.unlink(missing_ok=True)
    return None


@contextlib.contextmanager
def _build_lock(library: Path, budget=UNLIMITED):
    """Hold an exclusive lock (``flock``) on ``library``'s lock file while it is built, so
    that processes needing the same library at once (the workers of a sweep that start
    on a new model together) build it once: the others wait, then load it. Without
    ``fcntl``, when the lock file cannot be opened or locked (a file system without
    ``flock``), or after :data:`BUILD_WAIT` seconds of waiting, it goes on unlocked
    (two builds of one library are harmless: each moves its own file into place).
    The wait ends with ``budget`` (:meth:`dlcc.budget.Budget.check`). Yields a dict whose
    ``handle`` is the locked descriptor (None when unlocked); a build that sets
    ``handed_over`` passed it to its background compiler, which keeps the lock until
    it is done (a lock belongs to the open file, not to the process)."""
    handle = None
    if fcntl is not None:
        try:
            handle = os.open(library.with_suffix(".lock"), os.O_RDWR | os.O_CREAT, 0o600)
        except OSError:
            handle = None
    locked = False
    state = {"handle": None, "handed_over": False}
    try:
        deadline = time.monotonic() + BUILD_WAIT
        while handle is not None and not locked:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
                locked = True
            except BlockingIOError:
                budget.check(f"another process compiled {library.name}")
                if time.monotonic() > deadline:
                    break
                time.sleep(POLL)
            except OSError:
                break
        state["handle"] = handle if locked else None
        yield state
    finally:
        if handle is not None:
            if locked and not state["handed_over"]:
                fcntl.flock(handle, fcntl.LOCK_UN)   # before close: a forked child may hold a copy
            os.close(handle)


def _build(function: ca.Function, flags, library: Path, budget=UNLIMITED, lock=None, jacobian=False) -> None:
    """Generate C, compile it next to ``library`` under temporary names, then move the
    library into place in one step (two processes building the same one both succeed).

    The compiler runs in a shell (:data:`_BUILD_SCRIPT`) that does the move and the
    clean-up itself, so that past ``budget``'s deadline this returns
    (:class:`dlcc.budget.TimeLimit`) and the build still completes the cache; the
    shell holds ``lock`` (:func:`_build_lock`'s state) meanwhile, so that later
    callers wait for it instead of compiling again.
    """
    generator = ca.CodeGenerator(f"{function.name()}.c", CODEGEN_OPTIONS)
    generator.add(function)
    if jacobian:
        generator.add(function.jacobian())
    code = generator.dump()
    handle, source = tempfile.mkstemp(suffix=".c", prefix=f"{function.name()}-", dir=library.parent)
    partial = source[:-2] + ".so.partial"
    log = source[:-2] + ".log"
    command = [COMPILER, "-shared", "-fPIC", *flags, source, "-o", partial, "-lm"]
    held = () if lock is None or lock["handle"] is None else (lock["handle"],)
    process = None
    detached = False
    try:
        with os.fdopen(handle, "w") as out:
            out.write(code)
        with open(log, "wb") as errors:
            process = subprocess.Popen(["sh", "-c", _BUILD_SCRIPT, "sh", partial, str(library), source, log,
                                        *command], stdin=subprocess.DEVNULL, stdout=subprocess.DEVNULL,
                                       stderr=errors, start_new_session=True, pass_fds=held)
        while True:
            try:
                process.wait(timeout=POLL)
                break
            except subprocess.TimeoutExpired:
                pass
            try:
                budget.check(f"gcc compiled {function.name()} (it goes on in the background "
                             "and the next solve loads it)")
            except TimeLimit:
                _BACKGROUND.append(process)
                detached = True
                if held:
                    lock["handed_over"] = True
                raise
        if process.returncode != 0:
            raise subprocess.CalledProcessError(process.returncode, command,
                                                stderr=Path(log).read_bytes())
    finally:
        if not detached:
            if process is not None and process.poll() is None:     # Ctrl-C or an error: stop sh and gcc
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
            for leftover in (source, partial, log):
                Path(leftover).unlink(missing_ok=True)


def _evict(directory: Path, keep: Path) -> None:
    """Remove the least recently used libraries while the directory holds more than
    :data:`MAX_CACHE_BYTES`; ``keep`` stays. What a background build that failed left
    (its source, log, partial output) goes once it is older than :data:`BUILD_WAIT`."""
    for pattern in ("*.c", "*.log", "*.so.partial"):
        for path in directory.glob(pattern):
            try:
                if time.time() - path.stat().st_mtime > BUILD_WAIT:
                    path.unlink()
            except OSError:
                pass
    entries = []
    for path in directory.glob("*.so"):
        try:
            info = path.stat()
        except OSError:
            continue
        entries.append((info.st_mtime, info.st_size, path))
    total = sum(size for _, size, _ in entries)
    for _, size, path in sorted(entries, key=lambda entry: entry[0]):
        if total <= MAX_CACHE_BYTES:
            break
        if path == keep:
            continue
        try:
            path.unlink()
            total -= size
            path.with_suffix(".lock").unlink(missing_ok=True)
        except OSError:
            pass
