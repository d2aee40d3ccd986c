"""Check-point functions compiled to C once per machine, not once per process.

The flat scheme evaluates one check point's rows, Jacobian and Hessian at
every check point in every IPOPT iteration; compiled by gcc with ``-O1`` they
run 10-20 times faster than in CasADi's virtual machine, but gcc takes
seconds on the larger arms (PUMA 560 Hessian, 139 000 instructions: 13.6 s, measured in y).
Every new process (a second ``dlcc solve``, each worker of a local or Dask
sweep) paid that again. Here a function is generated as C, compiled into a shared
library under the cache directory and loaded with ``casadi.external``; the
library's name holds a hash of its key: the function's serialised form, the code
format and build command, the CasADi version, the compiler (the first line of
``gcc --version``), the machine (``platform.machine()``, the platform) and the
Python ABI, so a later process with the same function loads it instead of
compiling (the PUMA 560 Hessian: 0.13 s to serialise it for its key), and a
changed model, dlcc, CasADi or compiler never loads a stale one.

A library is checked before it is loaded (a truncated library can end the
process by SIGBUS inside ``dlopen``). Next to ``NAME-KEY.so`` its record
``NAME-KEY.json`` holds its full key, its size (bytes), its SHA-256 and the
verdict of a trial load; the build writes it, atomically, after the library.
The compiler runs in a child process (:data:`BUILD_SCRIPT`) that also opens
the new library with ``dlopen`` before it moves it into place, so the first
load of each library is tried in a child and the verdict is kept in the
record; a record without a verdict is tried so once (:func:`loads_in_child`)
and then carries one. A library whose record is missing, unreadable, of
another key, of another size or hash, or whose trial load failed is rebuilt,
with one warning per process and cache directory
(:class:`CompileCacheWarning`). Checking a library costs a read and a SHA-256
of it (under a millisecond for each of the two-link arm's, 20-50 kB).

The directory is ``$DLCC_JIT_CACHE``, else ``$XDG_CACHE_HOME/dlcc/jit``
(``~/.cache/dlcc/jit``). It is used only when it can be created and written,
belongs to this user and nobody else may write it (libraries are loaded into
the process), and a library only when it belongs to this user; otherwise the
libraries go to a temporary directory of the process, removed at exit, with
one warning saying why (none with ``DLCC_JIT_CACHE=off``, which asks for
that). Past :data:`MAX_CACHE_BYTES` the least recently used libraries are
removed. Processes that need the same new library at once build it once where
POSIX ``flock`` works: the first holds a lock on it while gcc runs, the others
wait and load it. gcc and that wait end at the deadline of the solve's budget
(``solver.max_time``): the caller gets :class:`dlcc.budget.TimeLimit`, and a
gcc already running finishes in the background, holding the lock, and moves
its library (and its record) into the cache for the next solve (only the
function under way at the deadline is finished so; the others are compiled by
a later solve). Ctrl-C stops gcc. A loaded library has no derivatives, so it
only serves functions that are evaluated, never differentiated (the
check-point rows, Jacobian and Hessian handed to IPOPT; CasADi differentiates
a plain copy of the rows for ``lam_p``), unless it is built with its Jacobian
(the flat re-integration's ODE, for CVODES).
"""

from __future__ import annotations

import atexit
import contextlib
import hashlib
import json
import os
import platform
import shutil
import signal
import stat
import subprocess
import sys
import sysconfig
import tempfile
import time
import warnings
from pathlib import Path

import casadi as ca

from dlcc.budget import UNLIMITED, TimeLimit

try:
    import fcntl
except ImportError:  # not POSIX: concurrent first builds are not serialised
    fcntl = None

CACHE_ENV = "DLCC_JIT_CACHE"
MAX_CACHE_BYTES = 2 * 1024**3  # bytes: the least recently used libraries go past this
BUILD_WAIT = 600.0  # s: past this a process stops waiting for another's build and builds
TRIAL_WAIT = 60.0  # s: a trial load in a child that takes longer counts as failed
COMPILER = "gcc"
CODEGEN_OPTIONS = {"with_header": False}
FORMAT = "2"  # bump when the generated code, the build or the record changes
UNLOADABLE = 3  # exit status of BUILD_SCRIPT: built, but dlopen refused it
_OFF = ("off", "0", "false", "no", "none")
_SESSION: dict = {"warned": set(), "compilers": {}}
_BACKGROUND: list = []  # builds left running at a deadline (their Popen objects, polled)
POLL = 0.05  # s: how often a build or a lock wait looks at the budget

TRIAL_SCRIPT = "import ctypes, sys; library = ctypes.CDLL(sys.argv[1]); [getattr(library, n) for n in sys.argv[2:]]"
"""``python -c`` of a trial load: ``dlopen`` the library (argv[1]) and find its symbols."""

BUILD_SCRIPT = rf"""
import ctypes, hashlib, json, os, subprocess, sys
partial, library, source, log, record, written, names, fields = sys.argv[1:9]
command = sys.argv[9:]
status = 1
try:
    status = subprocess.call(command, stdin=subprocess.DEVNULL, stdout=sys.stderr)
    if status == 0:
        try:
            handle = ctypes.CDLL(os.path.abspath(partial))
            for name in json.loads(names):
                getattr(handle, name)
        except (OSError, AttributeError) as exc:
            print(exc, file=sys.stderr)
            sys.exit({UNLOADABLE})
        with open(partial, "rb") as built:
            content = built.read()
        fields = dict(json.loads(fields), size=len(content), sha256=hashlib.sha256(content).hexdigest(), loads=True)
        os.replace(partial, library)
        with os.fdopen(os.open(written, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600), "w") as out:
            json.dump(fields, out, indent=1)
        os.replace(written, record)
        os.unlink(log)
finally:
    for leftover in (source, partial, written):
        try:
            os.unlink(leftover)
        except OSError:
            pass
sys.exit(status)
"""
"""``python -c`` of a build, run in its own session: the compiler (argv[9:]) writes the
partial library; a trial ``dlopen`` of it (exit :data:`UNLOADABLE` when refused); the
library moved into place in one step, then its record (size, SHA-256, ``loads``) written
and moved likewise (also when the caller has stopped waiting); the source and the partial
files removed. The log (the compiler's messages) stays on failure, for the caller to read."""


class CompileCacheWarning(UserWarning):
    """The compile cache was not used as it is (damaged libraries rebuilt, a directory
    that cannot be used replaced by a temporary one)."""


def _warn(directory: Path, text: str) -> None:
    """One :class:`CompileCacheWarning` per process and cache directory."""
    if directory in _SESSION["warned"]:
        return
    _SESSION["warned"].add(directory)
    warnings.warn(f"compile cache {directory}: {text}", CompileCacheWarning, stacklevel=4)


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
    directory of this process when the cache is off, or its directory cannot be created
    or written or is not private to this user (with a :class:`CompileCacheWarning`), or
    a library built there could not be loaded."""
    value = os.environ.get(CACHE_ENV, "").strip()
    if value.lower() in _OFF or _SESSION.get("unloadable"):
        return _session_directory()
    if value:
        root = Path(value).expanduser()
    else:
        root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dlcc" / "jit"
    try:
        root.mkdir(mode=0o700, parents=True, exist_ok=True)
        if not os.access(root, os.W_OK | os.X_OK):
            problem = "cannot be written"
        elif not _private(root):
            problem = "others may write it (libraries from it are loaded into the process)"
        else:
            return root
    except OSError as exc:
        problem = f"cannot be created ({exc.strerror or exc})"
    directory = _session_directory()
    _warn(root, f"{problem}; this process compiles into the temporary {directory} instead")
    return directory


def compiler_identity() -> str:
    """The first line of ``COMPILER --version`` (once per process and compiler).

    Raises ``OSError`` when the compiler cannot be run (the caller falls back)."""
    found = _SESSION["compilers"].get(COMPILER)
    if found is None:
        try:
            run = subprocess.run(
                [COMPILER, "--version"],
                check=False,
                stdin=subprocess.DEVNULL,
                capture_output=True,
                text=True,
                timeout=30,
            )
        except subprocess.TimeoutExpired as exc:
            raise OSError(f"{COMPILER} --version did not answer within 30 s") from exc
        lines = run.stdout.strip().splitlines()
        if run.returncode != 0 or not lines:
            raise OSError(f"{COMPILER} --version failed (status {run.returncode})")
        found = _SESSION["compilers"][COMPILER] = lines[0].strip()
    return found


def build_fields() -> dict:
    """What a library's key holds besides the function and its flags, by name (also
    written to its record, for a reader): code format, CasADi version, compiler,
    machine, platform, Python ABI."""
    return {
        "format": FORMAT,
        "codegen": repr(sorted(CODEGEN_OPTIONS.items())),
        "casadi": ca.__version__,
        "compiler": f"{COMPILER}: {compiler_identity()}",
        "machine": platform.machine(),
        "platform": sysconfig.get_platform(),
        "python": sysconfig.get_config_var("SOABI") or sys.implementation.cache_tag,
    }


def full_key(function: ca.Function, flags, jacobian: bool = False) -> str:
    """SHA-256 (64 hex digits) naming ``function`` (with its Jacobian when ``jacobian``)
    compiled with ``flags`` by this compiler and CasADi on this machine."""
    digest = hashlib.sha256()
    fields = build_fields()
    for part in (
        *[f"{name}={fields[name]}" for name in sorted(fields)],
        " ".join(flags),
        "jacobian" if jacobian else "",
        function.serialize(),
    ):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()


def library_key(function: ca.Function, flags, jacobian: bool = False) -> str:
    """The first 32 hex digits of :func:`full_key`: the key in the library's file name."""
    return full_key(function, flags, jacobian)[:32]


def record_path(library: Path) -> Path:
    """The record (size, hash, key, trial-load verdict) of ``library``."""
    return library.with_suffix(".json")


def compiled(function: ca.Function, flags, budget=UNLIMITED, jacobian: bool = False) -> ca.Function:
    """``function`` (an SX function) compiled with ``flags``, from the cache when it is there.

    Returns a ``casadi.external`` of the same name, inputs, outputs and
    sparsity, without derivatives; with ``jacobian`` the library also holds
    ``function.jacobian()`` (as ``jac_<name>``, which the external loads as
    its Jacobian: CVODES asks for one when it is set up). A cached library is
    loaded only when it matches its record (:func:`check_library`); one that
    does not is rebuilt, with one :class:`CompileCacheWarning` per process
    and directory. Raises ``RuntimeError``, ``OSError`` or
    ``subprocess.CalledProcessError`` when it can be neither loaded nor built
    (the caller falls back to CasADi's own JIT or virtual machine);
    :class:`dlcc.budget.TimeLimit` when ``budget``'s deadline passes while
    gcc runs (it goes on in the background and completes the cache) or while
    another process builds the library; ``KeyboardInterrupt`` on Ctrl-C (gcc
    is stopped).
    """
    _BACKGROUND[:] = [process for process in _BACKGROUND if process.poll() is None]
    directory = cache_directory()
    key = full_key(function, flags, jacobian)
    library = directory / f"{function.name()}-{key[:32]}.so"
    names = [function.name()] + ([f"jac_{function.name()}"] if jacobian else [])
    found, _ = _load(names, library, key)
    if found is not None:
        return found
    with _build_lock(library, budget) as lock:
        found, damage = _load(names, library, key)  # built by another process while this one waited
        if found is not None:
            return found
        if damage is not None:  # only under the lock: not one another just built
            _warn(
                directory,
                f"{library.name} {damage}: rebuilding it (and any other library there that does not match its record)",
            )
            library.unlink(missing_ok=True)
            record_path(library).unlink(missing_ok=True)
        _build(function, flags, library, budget, lock, jacobian, key)
    _evict(directory, keep=library)
    try:
        return ca.external(function.name(), str(library))
    except RuntimeError:
        _SESSION["unloadable"] = True  # e.g. a noexec directory: the process's own from now on
        raise


def check_library(library: Path, key: str, names=()) -> str | None:
    """Why ``library`` must not be loaded, or None when it matches its record.

    It must belong to this user, its record (:func:`record_path`) must name
    ``key`` (:func:`full_key`) and give its size and SHA-256, and a trial
    load must have succeeded. A record without that verdict gets one here: a
    child process opens the library (:func:`loads_in_child`, finding
    ``names``) and the verdict is written into the record, so the next
    process does not try again. Raises ``FileNotFoundError`` when there is
    no library.
    """
    info = library.stat()
    if not _private(library):
        return "belongs to another user or others may write it"
    try:
        record = json.loads(record_path(library).read_text(encoding="utf-8"))
    except FileNotFoundError:
        return "has no record of its size and hash"
    except (OSError, ValueError):
        return "has an unreadable record"
    if not isinstance(record, dict):
        return "has an unreadable record"
    if record.get("key") != key:
        built = ", ".join(
            f"{name} {record.get(name)}" for name in ("casadi", "compiler", "machine") if record.get(name) is not None
        )
        return f"has the record of another build ({built or 'another key'})"
    if record.get("size") != info.st_size:
        return f"is {info.st_size} bytes where its record says {record.get('size')} (truncated?)"
    if _sha256(library) != record.get("sha256"):
        return "does not match its record's SHA-256 (overwritten or damaged)"
    if record.get("loads") is not True:
        failure = loads_in_child(library, names)
        if failure is not None:
            return f"failed its trial load ({failure})"
        _write_record(library, dict(record, loads=True))
    return None


def loads_in_child(library: Path, names=()) -> str | None:
    """Open ``library`` (``dlopen``) in a child process and find ``names`` in it: None
    when that works, else what went wrong (a damaged library can end a process by a
    signal, SIGBUS for a truncated one, which then ends only the child)."""
    if not sys.executable:
        return "no Python interpreter to try it in"
    try:
        run = subprocess.run(
            [sys.executable, "-I", "-S", "-c", TRIAL_SCRIPT, str(library.resolve()), *names],
            check=False,
            stdin=subprocess.DEVNULL,
            capture_output=True,
            text=True,
            timeout=TRIAL_WAIT,
        )
    except subprocess.TimeoutExpired:
        return f"no answer within {TRIAL_WAIT:g} s"
    if run.returncode == 0:
        return None
    if run.returncode < 0:
        return f"the loader died of {signal.Signals(-run.returncode).name}"
    last = (run.stderr.strip().splitlines() or [f"status {run.returncode}"])[-1]
    return " ".join(last.split())[:200]


def _sha256(path: Path) -> str:
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def _write_record(library: Path, record: dict) -> None:
    """Replace ``library``'s record in one step (a temporary file, then a rename)."""
    target = record_path(library)
    handle, partial = tempfile.mkstemp(prefix=target.name + ".", suffix=".partial", dir=library.parent)
    try:
        with os.fdopen(handle, "w", encoding="utf-8") as out:
            json.dump(record, out, indent=1)
        os.replace(partial, target)
    except BaseException:
        Path(partial).unlink(missing_ok=True)
        raise


def _load(names, library: Path, key: str):
    """``(external, None)`` when ``library`` is there, matches its record
    (:func:`check_library`) and loads; ``(None, why)`` when it is there but
    must be rebuilt; ``(None, None)`` when it is not there."""
    try:
        damage = check_library(library, key, names)
    except FileNotFoundError:
        return None, None
    except OSError as exc:
        return None, f"cannot be read ({exc.strerror or exc})"
    if damage is not None:
        return None, damage
    with contextlib.suppress(OSError):
        os.utime(library)
    try:
        return ca.external(names[0], str(library)), None
    except RuntimeError as exc:
        return None, "does not load ({})".format(" ".join(str(exc).split())[:200])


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
                fcntl.flock(handle, fcntl.LOCK_UN)  # before close: a forked child may hold a copy
            os.close(handle)


def _build(
    function: ca.Function, flags, library: Path, budget=UNLIMITED, lock=None, jacobian=False, key: str = ""
) -> None:
    """Generate C, compile it next to ``library`` under temporary names, try to load
    it, then move the library and its record (``key`` and :func:`build_fields`) into
    place, each in one step (two processes building the same one both succeed).

    The compiler runs in a child Python (:data:`BUILD_SCRIPT`, its own session)
    that does the trial load, the moves and the clean-up itself, so that past
    ``budget``'s deadline this returns (:class:`dlcc.budget.TimeLimit`) and the
    build still completes the cache; the child holds ``lock``
    (:func:`_build_lock`'s state) meanwhile, so that later callers wait for it
    instead of compiling again. Raises ``RuntimeError`` when the library was
    built but does not load (a ``noexec`` directory, say).
    """
    if not sys.executable:
        raise OSError("no Python interpreter to run the compiler from")
    generator = ca.CodeGenerator(f"{function.name()}.c", CODEGEN_OPTIONS)
    generator.add(function)
    names = [function.name()]
    if jacobian:
        generator.add(function.jacobian())
        names.append(f"jac_{function.name()}")
    code = generator.dump()
    fields = json.dumps(
        {"library": library.name, "key": key, **build_fields(), "flags": list(flags), "jacobian": bool(jacobian)}
    )
    handle, source = tempfile.mkstemp(suffix=".c", prefix=f"{function.name()}-", dir=library.parent)
    partial = source[:-2] + ".so.partial"
    log = source[:-2] + ".log"
    written = source[:-2] + ".json.partial"
    command = [COMPILER, "-shared", "-fPIC", *flags, source, "-o", partial, "-lm"]
    held = () if lock is None or lock["handle"] is None else (lock["handle"],)
    process = None
    detached = False
    try:
        with os.fdopen(handle, "w") as out:
            out.write(code)
        with open(log, "wb") as errors:
            process = subprocess.Popen(
                [
                    sys.executable,
                    "-I",
                    "-S",
                    "-c",
                    BUILD_SCRIPT,
                    partial,
                    str(library),
                    source,
                    log,
                    str(record_path(library)),
                    written,
                    json.dumps(names),
                    fields,
                    *command,
                ],
                stdin=subprocess.DEVNULL,
                stdout=subprocess.DEVNULL,
                stderr=errors,
                start_new_session=True,
                pass_fds=held,
            )
        while True:
            try:
                process.wait(timeout=POLL)
                break
            except subprocess.TimeoutExpired:
                pass
            try:
                budget.check(
                    f"gcc compiled {function.name()} (it goes on in the background and the next solve loads it)"
                )
            except TimeLimit:
                _BACKGROUND.append(process)
                detached = True
                if held:
                    lock["handed_over"] = True
                raise
        if process.returncode == UNLOADABLE:
            _SESSION["unloadable"] = True  # e.g. a noexec directory: the process's own from now on
            raise RuntimeError(
                f"{library.name} was built but does not load: " + Path(log).read_text(errors="replace").strip()[-200:]
            )
        if process.returncode != 0:
            raise subprocess.CalledProcessError(process.returncode, command, stderr=Path(log).read_bytes())
    finally:
        if not detached:
            if process is not None and process.poll() is None:  # Ctrl-C or an error: stop it and gcc
                os.killpg(process.pid, signal.SIGKILL)
                process.wait()
            for leftover in (source, partial, log, written):
                Path(leftover).unlink(missing_ok=True)


def _evict(directory: Path, keep: Path) -> None:
    """Remove the least recently used libraries while the directory holds more than
    :data:`MAX_CACHE_BYTES`; ``keep`` stays, a removed library's record and lock go with
    it. What a background build that failed or was killed left (its source, log,
    partial library or record) goes once it is older than :data:`BUILD_WAIT`."""
    for pattern in ("*.c", "*.log", "*.partial"):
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
            record_path(path).unlink(missing_ok=True)
            path.with_suffix(".lock").unlink(missing_ok=True)
        except OSError:
            pass
