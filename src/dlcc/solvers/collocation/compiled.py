"""Check-point derivatives compiled to C once per machine, not once per process.

The flat scheme evaluates one check point's Jacobian and Hessian at every
check point in every IPOPT iteration; compiled by gcc they run 4-10 times
faster than in CasADi's virtual machine, but gcc takes seconds on the larger
arms (PUMA 560 Hessian, 139 000 instructions: 4.6 s at ``-O0``). Every new
process (a second ``dlcc solve``, each worker of a local or Dask sweep) paid
that again. Here a function is generated as C, compiled into a shared library
under the cache directory and loaded with ``casadi.external``; the library's
name holds a hash of the function's serialised form, the compiler flags, the
CasADi version and the platform, so a later process with the same function
loads it in about a millisecond, and a changed model or CasADi can never load
a stale one.

The directory is ``$DLCC_JIT_CACHE``, else ``$XDG_CACHE_HOME/dlcc/jit``
(``~/.cache/dlcc/jit``); ``DLCC_JIT_CACHE=off`` keeps the libraries in a
temporary directory of the process, as does a directory that cannot be
written. Past :data:`MAX_CACHE_BYTES` the least recently used libraries are
removed. A loaded library has no derivatives, so it only serves functions
that are evaluated, never differentiated (the check-point Jacobian and
Hessian handed to IPOPT).
"""

from __future__ import annotations

import hashlib
import os
import subprocess
import sysconfig
import tempfile
from pathlib import Path

import casadi as ca

CACHE_ENV = "DLCC_JIT_CACHE"
MAX_CACHE_BYTES = 2 * 1024 ** 3      # bytes: the oldest libraries go past this
COMPILER = "gcc"
_OFF = ("off", "0", "false", "no", "none")
_SESSION: dict = {}


def cache_directory() -> Path:
    """Where compiled libraries are kept (created on first use); a temporary directory of
    this process when the cache is off or its directory cannot be written."""
    value = os.environ.get(CACHE_ENV, "").strip()
    if value.lower() not in _OFF:
        if value:
            root = Path(value).expanduser()
        else:
            root = Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "dlcc" / "jit"
        try:
            root.mkdir(parents=True, exist_ok=True)
            if os.access(root, os.W_OK):
                return root
        except OSError:
            pass
    if "directory" not in _SESSION:
        _SESSION["directory"] = Path(tempfile.mkdtemp(prefix="dlcc_jit_"))
    return _SESSION["directory"]


def library_key(function: ca.Function, flags) -> str:
    """Hex digest naming ``function`` compiled with ``flags`` by this CasADi on this platform."""
    digest = hashlib.sha256()
    for part in (ca.__version__, sysconfig.get_platform(), COMPILER, " ".join(flags), function.serialize()):
        digest.update(part.encode())
        digest.update(b"\0")
    return digest.hexdigest()[:32]


def compiled(function: ca.Function, flags) -> ca.Function:
    """``function`` (an SX function) compiled with ``flags``, from the cache when it is there.

    Returns a ``casadi.external`` of the same name, inputs, outputs and
    sparsity, without derivatives. Raises ``RuntimeError``, ``OSError`` or
    ``subprocess.CalledProcessError`` when it can be neither loaded nor built
    (the caller falls back to CasADi's own JIT or virtual machine).
    """
    directory = cache_directory()
    library = directory / f"{function.name()}-{library_key(function, flags)}.so"
    if library.exists():
        try:
            os.utime(library)
            return ca.external(function.name(), str(library))
        except (RuntimeError, OSError):
            library.unlink(missing_ok=True)       # unreadable: build it again
    _build(function, flags, library)
    _evict(directory, keep=library)
    return ca.external(function.name(), str(library))


def _build(function: ca.Function, flags, library: Path) -> None:
    """Generate C, compile it next to ``library`` under temporary names, then move the
    library into place in one step (two processes building the same one both succeed)."""
    handle, source = tempfile.mkstemp(suffix=".c", prefix=f"{function.name()}-", dir=library.parent)
    partial = source[:-2] + ".so.partial"
    try:
        generator = ca.CodeGenerator(f"{function.name()}.c", {"with_header": False})
        generator.add(function)
        with os.fdopen(handle, "w") as out:
            out.write(generator.dump())
        subprocess.run([COMPILER, "-shared", "-fPIC", *flags, source, "-o", partial, "-lm"],
                       check=True, capture_output=True)
        os.replace(partial, library)
    finally:
        for leftover in (source, partial):
            Path(leftover).unlink(missing_ok=True)


def _evict(directory: Path, keep: Path) -> None:
    """Remove the least recently used libraries while the directory holds more than
    :data:`MAX_CACHE_BYTES`; ``keep`` stays."""
    try:
        entries = [(p.stat().st_mtime, p.stat().st_size, p) for p in directory.glob("*.so")]
    except OSError:
        return
    total = sum(size for _, size, _ in entries)
    for _, size, path in sorted(entries, key=lambda e: e[0]):
        if total <= MAX_CACHE_BYTES:
            break
        if path == keep:
            continue
        try:
            path.unlink()
            total -= size
        except OSError:
            pass
