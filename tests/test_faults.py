"""Faults as a user's machine produces them (issue 34): a damaged compile cache, Ctrl-C at
any moment, a tool offset in millimetres, and processes killed in the middle of a sweep.

The expectations come from outside the code under test: the payload of a solve from a
clean cache (a rebuilt library is the same C code compiled by the same command, so the
payload is the same to the last digit), sizes and SHA-256 digests computed here with
hashlib, the one-line and exit-code contract of the command line, the arm's reach in
closed form (the sum of the DH lengths), the PNG file format's signature and closing
IEND chunk, JSON that parses, and the grid of a sweep (every point exactly once).
"""

from __future__ import annotations

import csv
import hashlib
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import tomllib
import warnings
from pathlib import Path

import casadi as ca
import numpy as np
import pytest
import tomli_w
from faults import FaultInjector, victims

import dlcc
from dlcc import cli
from dlcc.problem.plausibility import arm_reach, check_tip_lengths
from dlcc.problem.schema import ProblemWarning
from dlcc.solvers.collocation.flat import compiled as compiled_module
from dlcc.solvers.collocation.flat import points, transcription as flat, verify as flat_verify

ROOT = Path(__file__).resolve().parents[1]
TWO_LINK = ROOT / "problems" / "two_link_elastic.toml"
UR5 = ROOT / "problems" / "ur5.toml"
HAS_GCC = shutil.which("gcc") is not None
needs_gcc = pytest.mark.skipif(not HAS_GCC, reason="needs the C compiler gcc")
needs_proc = pytest.mark.skipif(not Path("/proc/self/stat").exists(), reason="reads the process table in /proc")
PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
PNG_END = b"IEND\xaeB`\x82"  # the IEND chunk's type and CRC: the last 8 bytes of a PNG


def small_problem():
    """The two-link arm, flat scheme, 20 intervals, no refinement: a solve of ~0.3 s."""
    return dlcc.load_problem(TWO_LINK).with_values(
        {"solver.nodes": 20, "solver.refine": False, "solver.scheme": "flat"}
    )


def small_problem_file(folder: Path) -> Path:
    data = tomllib.loads(TWO_LINK.read_text())
    data["solver"].update(nodes=20, refine=False, scheme="flat")
    path = folder / "two_link_small.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def environment(cache: Path) -> dict:
    """The environment of a dlcc child process: this worktree's code, its own cache."""
    return dict(os.environ, PYTHONPATH=str(ROOT / "src"), DLCC_JIT_CACHE=str(cache))


def dlcc_command(*args) -> list[str]:
    """``python -m dlcc_entry ARGS``: what the installed ``dlcc`` command runs."""
    return [sys.executable, "-m", "dlcc_entry", *map(str, args)]


# ------------------------------------------------------------ damaged compile cache


def solve_from(cache: Path, monkeypatch) -> tuple[float, list[str]]:
    """Payload of :func:`small_problem` with ``cache`` as the compile cache and the
    process's own caches emptied (as in a new process), and every warning raised."""
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(cache))
    monkeypatch.setattr(points, "_POINTS", {})
    monkeypatch.setattr(flat, "_CACHE", {})
    monkeypatch.setattr(flat_verify, "_VERIFIERS", {})
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        result = dlcc.solve(small_problem(), sensitivities=False)
    assert result.success, result.status
    return result.payload, [str(w.message) for w in caught]


@pytest.fixture(scope="module")
def clean_cache(tmp_path_factory):
    """A compile cache filled by one solve, and that solve's payload."""
    if not HAS_GCC:
        pytest.skip("needs the C compiler gcc")
    cache = tmp_path_factory.mktemp("clean") / "cache"
    with pytest.MonkeyPatch.context() as patch:
        payload, caught = solve_from(cache, patch)
    assert caught == []
    names = sorted(p.name.split("-")[0] for p in cache.glob("*.so"))
    assert names == ["flat_point", "flat_point_hess", "flat_point_jac", "verify_ode"], names
    return cache, payload


def libraries_match_their_records(cache: Path) -> None:
    """Every library has a record whose size and SHA-256 are the file's (hashlib here)."""
    libraries = sorted(cache.glob("*.so"))
    assert len(libraries) == 4
    for library in libraries:
        record = json.loads(library.with_suffix(".json").read_text())
        content = library.read_bytes()
        assert record["size"] == len(content) and record["sha256"] == hashlib.sha256(content).hexdigest()
        assert record["loads"] is True
    assert not [p for p in cache.iterdir() if p.suffix not in (".so", ".json", ".lock")]


def truncate(cache: Path) -> None:
    for library in cache.glob("*.so"):
        library.write_bytes(library.read_bytes()[:3000])


def garbage(cache: Path) -> None:
    rng = np.random.default_rng(34)
    for library in cache.glob("*.so"):
        library.write_bytes(rng.integers(0, 256, library.stat().st_size, dtype=np.uint8).tobytes())


def foreign_records(cache: Path) -> None:
    """Records of another machine's build (CasADi 3.6.7 on aarch64), as a shared home gives."""
    for record in cache.glob("*.json"):
        data = json.loads(record.read_text())
        data.update(key="0" * 64, casadi="3.6.7", machine="aarch64")
        record.write_text(json.dumps(data))


def missing_records(cache: Path) -> None:
    for record in cache.glob("*.json"):
        record.unlink()


def half_written_records(cache: Path) -> None:
    for record in cache.glob("*.json"):
        record.write_bytes(record.read_bytes()[:40])


def truncated_with_untried_records(cache: Path) -> None:
    """Truncated libraries whose records match them but hold no trial-load verdict: only a
    trial load can tell, and the dlopen of such a library dies of SIGBUS."""
    for library in cache.glob("*.so"):
        content = library.read_bytes()[:3000]
        library.write_bytes(content)
        record = library.with_suffix(".json")
        data = json.loads(record.read_text())
        data.update(size=len(content), sha256=hashlib.sha256(content).hexdigest())
        del data["loads"]
        record.write_text(json.dumps(data))


DAMAGES = {
    "truncated to 3000 bytes": (truncate, "(truncated?)"),
    "garbage of the same size": (garbage, "does not match its record's SHA-256"),
    "records of another machine": (foreign_records, "record of another build (casadi 3.6.7"),
    "no records": (missing_records, "has no record"),
    "half-written records": (half_written_records, "unreadable record"),
    "truncated, records untried": (truncated_with_untried_records, "died of SIGBUS"),
}


@needs_gcc
@pytest.mark.parametrize("damage", list(DAMAGES))
def test_a_damaged_cache_is_rebuilt_with_one_warning_and_the_same_payload(clean_cache, tmp_path, monkeypatch, damage):
    source, clean_payload = clean_cache
    cache = tmp_path / "cache"
    shutil.copytree(source, cache)
    spoil, reason = DAMAGES[damage]
    spoil(cache)
    payload, caught = solve_from(cache, monkeypatch)
    assert payload == pytest.approx(clean_payload, rel=1e-12, abs=0.0)
    assert len(caught) == 1 and caught[0].startswith(f"compile cache {cache}: ") and reason in caught[0], caught
    libraries_match_their_records(cache)


@needs_gcc
def test_an_untried_sound_library_is_tried_once_and_keeps_the_verdict(clean_cache, tmp_path, monkeypatch):
    """A record without a verdict: a child process opens the library, the verdict goes into
    the record, nothing is rebuilt and nobody warns; the next process does not try again."""
    source, clean_payload = clean_cache
    cache = tmp_path / "cache"
    shutil.copytree(source, cache)
    for record in cache.glob("*.json"):
        data = json.loads(record.read_text())
        del data["loads"]
        record.write_text(json.dumps(data))

    def no_build(*args, **kwargs):
        raise AssertionError("built again")

    tried = []
    trial = compiled_module.loads_in_child
    monkeypatch.setattr(compiled_module, "_build", no_build)
    monkeypatch.setattr(compiled_module, "loads_in_child", lambda *a: tried.append(a) or trial(*a))
    payload, caught = solve_from(cache, monkeypatch)
    assert payload == pytest.approx(clean_payload, rel=1e-12, abs=0.0) and caught == []
    assert len(tried) == 4
    libraries_match_their_records(cache)
    again, caught = solve_from(cache, monkeypatch)
    assert len(tried) == 4 and caught == [] and again == payload


@needs_gcc
@pytest.mark.parametrize("how", ["below a file", "read-only"])
def test_a_cache_that_cannot_be_written_falls_back_to_a_temporary_one_with_a_warning(
    clean_cache, tmp_path, monkeypatch, how
):
    if how == "read-only":
        if hasattr(os, "geteuid") and os.geteuid() == 0:
            pytest.skip("root writes into a read-only folder (the case 'below a file' covers root)")
        cache = tmp_path / "cache"
        cache.mkdir(mode=0o500)
    else:
        (tmp_path / "file").write_text("not a folder")
        cache = tmp_path / "file" / "jit"
    payload, caught = solve_from(cache, monkeypatch)
    assert payload == pytest.approx(clean_cache[1], rel=1e-12, abs=0.0)
    assert len(caught) == 1 and caught[0].startswith(f"compile cache {cache}: cannot be "), caught
    assert "compiles into the temporary" in caught[0]


@needs_gcc
def test_a_built_library_that_does_not_load_never_enters_the_cache(tmp_path, monkeypatch):
    """A compiler whose output is not a shared library: the build's own trial load refuses
    it, compiled() raises RuntimeError (the solvers then fall back to CasADi) and the cache
    holds neither the library nor a record."""
    script = tmp_path / "bad-gcc"
    script.write_text(
        '#!/bin/sh\n[ "$1" = --version ] && exec gcc --version\n'
        'while [ $# -gt 0 ]; do [ "$1" = -o ] && printf "not ELF" > "$2"; shift; done\n'
    )
    script.chmod(0o755)
    cache = tmp_path / "cache"
    monkeypatch.setenv(compiled_module.CACHE_ENV, str(cache))
    monkeypatch.setattr(compiled_module, "COMPILER", str(script))
    monkeypatch.setitem(compiled_module._SESSION, "unloadable", False)
    x = ca.SX.sym("x", 2)
    with pytest.raises(RuntimeError, match="was built but does not load"):
        compiled_module.compiled(ca.Function("f", [x], [ca.sin(x) * x[1]]), ["-O1"])
    assert [p.suffix for p in cache.iterdir()] == [".lock"]


@needs_gcc
def test_the_issues_truncated_cache_solves_from_the_command_line(tmp_path):
    """The issue's reproduction: one solve fills the cache, each library is cut to its first
    3000 bytes, the same solve again gives the same payload, exit 0, one warning line."""
    cache = tmp_path / "cache"
    errors, payloads = [], []
    for name in ("clean", "truncated"):
        out = tmp_path / f"{name}.json"
        run = subprocess.run(
            dlcc_command("solve", TWO_LINK, "--sensitivities", "none", "--json", out),
            check=False,
            capture_output=True,
            text=True,
            env=environment(cache),
            cwd=ROOT,
            timeout=300,
        )
        assert run.returncode == 0, run.stderr
        errors.append(run.stderr)
        payloads.append(json.loads(out.read_text())["payload_kg"])
        truncate(cache)
    assert errors[0] == ""
    assert payloads[1] == pytest.approx(payloads[0], rel=1e-12, abs=0.0)
    lines = errors[1].splitlines()
    assert len(lines) == 1 and lines[0].startswith(f"warning: compile cache {cache}: ") and "truncated" in lines[0]


# ------------------------------------------------------------------- Ctrl-C


def test_the_command_entry_imports_nothing_heavy():
    """The console script's module answers Ctrl-C before CasADi, NumPy or matplotlib load."""
    script = (
        "import sys, dlcc_entry; print(sorted(m for m in ('dlcc', 'casadi', 'numpy', 'scipy', "
        "'matplotlib') if m in sys.modules))"
    )
    run = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        check=True,
        env=dict(os.environ, PYTHONPATH=str(ROOT / "src")),
    )
    assert run.stdout.strip() == "[]"
    scripts = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["scripts"]
    assert scripts["dlcc"] == "dlcc_entry:main"


@needs_gcc
@pytest.mark.parametrize("plot", [False, True], ids=["solve", "solve --plot"])
@pytest.mark.parametrize("after", [0.2, 0.6, 1.5, 3.0])
def test_ctrl_c_at_any_moment_exits_130_with_one_line(tmp_path, after, plot):
    """SIGINT to the command's process group (as a terminal's Ctrl-C) at a given time after
    the start: the imports, then model, gcc (a fresh cache), the NLP, verification, report and
    figure. Exit 130 within 2 s, stderr exactly ``error: interrupted``, no figure half-written."""
    figure = tmp_path / "out" / "result.png"
    figure.parent.mkdir()
    args = ["solve", TWO_LINK] + (["--plot", figure] if plot else [])
    proc = subprocess.Popen(
        dlcc_command(*args),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=ROOT,
        env=environment(tmp_path / "cache"),
        start_new_session=True,
    )
    try:
        time.sleep(after)
        assert proc.poll() is None, "the solve ended before the signal: choose a longer run"
        os.killpg(proc.pid, signal.SIGINT)
        sent = time.monotonic()
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert time.monotonic() - sent < 2.0
    assert proc.returncode == 130 and err.decode() == "error: interrupted\n", (proc.returncode, err)
    for path in figure.parent.iterdir():
        assert path.suffix == ".png" and not path.name.startswith("."), path
        assert path.read_bytes().startswith(PNG_SIGNATURE) and path.read_bytes().endswith(PNG_END)


def test_an_import_error_from_an_interrupted_extension_counts_as_the_interrupt():
    """pybind11 modules (SciPy's HiGHS) interrupted in their initialisation raise
    ``ImportError: initialization failed`` from the KeyboardInterrupt: exit 130 too."""
    from dlcc_entry import caused_by_interrupt

    def interrupted_import():
        try:
            raise KeyboardInterrupt
        except KeyboardInterrupt as exc:
            raise ImportError("initialization failed") from exc

    with pytest.raises(ImportError) as caught:
        interrupted_import()
    assert caused_by_interrupt(caught.value) and caused_by_interrupt(KeyboardInterrupt())
    assert not caused_by_interrupt(ImportError("No module named 'x'"))


def test_an_interrupt_inside_a_finalizer_is_raised_again_in_silence(capfd):
    """SIGINT landing in a finalizer (matplotlib's weak-reference callbacks, say) raises
    KeyboardInterrupt where Python can only print "Exception ignored" and carry on; under
    catch_interrupt it is raised again in the code that follows, and nothing is printed."""
    from dlcc import budget

    class Dropped:
        def __del__(self):
            raise KeyboardInterrupt  # what the handler raises there

    hook = sys.unraisablehook
    reached = []
    with pytest.raises(KeyboardInterrupt), budget.catch_interrupt():
        Dropped()  # finalized at once
        for i in range(10**7):  # ordinary code (~1 s), where it is raised again
            if i == 10**7 - 1:
                reached.append(i)
    assert reached == [] and sys.unraisablehook is hook
    assert capfd.readouterr().err == ""


@needs_gcc
def test_ctrl_c_while_the_figure_is_drawn_leaves_no_file(sweep_setup, tmp_path):
    """SIGINT the moment the figure's temporary file appears (the plotting, after the solve):
    exit 130, one line, and neither the figure nor its temporary file is left."""
    problem, warm, _ = sweep_setup
    cache = tmp_path / "cache"
    shutil.copytree(warm, cache)
    out = tmp_path / "out"
    out.mkdir()
    proc = subprocess.Popen(
        dlcc_command("solve", problem, "--plot", out / "result.png"),
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=ROOT,
        env=environment(cache),
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 120
        while not any(out.iterdir()) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.005)
        assert proc.poll() is None and [p.name.startswith(".") for p in out.iterdir()] == [True]
        os.killpg(proc.pid, signal.SIGINT)
        _, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130 and err.decode() == "error: interrupted\n", (proc.returncode, err)
    assert list(out.iterdir()) == []


@needs_gcc
@needs_proc
def test_ctrl_c_reaches_a_sweep_but_not_its_workers(tmp_path):
    """Ctrl-C to the group of ``dlcc sweep --workers 2`` while its workers import: the workers
    print nothing (SIGINT is blocked in them), the sweep stops them, exit 130 and one line."""
    problem = small_problem_file(tmp_path)
    command = dlcc_command(
        "sweep",
        problem,
        "--vary",
        "constraints.deflection=0.005:0.02:4",
        "--workers",
        "2",
        "--out",
        tmp_path / "rows.csv",
    )
    proc = subprocess.Popen(
        command,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        cwd=ROOT,
        env=environment(tmp_path / "cache"),
        start_new_session=True,
    )
    try:
        deadline = time.monotonic() + 60
        while not victims("worker", proc) and proc.poll() is None and time.monotonic() < deadline:
            time.sleep(0.02)
        time.sleep(0.3)  # the workers are importing dlcc
        assert proc.poll() is None, proc.communicate()
        os.killpg(proc.pid, signal.SIGINT)
        out, err = proc.communicate(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130 and err.decode() == "error: interrupted\n", (proc.returncode, out, err)


# ------------------------------------------------------------ tip-frame lengths


class Collect:
    """A stand-in for the problem reader: collects the warnings' key paths and values."""

    def __init__(self):
        self.warnings = []

    def warn(self, path, what, value):
        self.warnings.append((path, what, value))


def test_check_tip_lengths_against_the_reach_in_closed_form():
    """Two-link arm, a = 1 m each: the reach without the tool is 2 m; lengths just above it
    (the documented bound) are reported with their key, those just below are not."""
    problem = dlcc.load_problem(TWO_LINK)
    reach, unknown = arm_reach(problem.robot, None, problem.trajectory)
    assert reach == pytest.approx(2.0) and unknown == []
    bound = 2.0
    reader = Collect()
    check_tip_lengths(
        reader,
        problem.robot,
        reach,
        {
            "payload.tool": [0.0, 0.0, 1.01 * bound],
            "tool.cog": [0.0, 0.99 * bound, 0.0],
            "tool.tcp": [0.75 * bound, 0.0, 0.75 * bound],
        },
    )  # |tcp| = 1.06 bound
    assert [(path, value) for path, _, value in reader.warnings] == [
        ("payload.tool", [0.0, 0.0, 1.01 * bound]),
        ("tool.tcp", [0.75 * bound, 0.0, 0.75 * bound]),
    ]
    assert all("millimetres meant?" in what and "2 m" in what for _, what, _ in reader.warnings)


def ur5_with_tool(tmp_path, tool) -> Path:
    data = tomllib.loads(UR5.read_text())
    data["payload"]["tool"] = tool
    path = tmp_path / "ur5.toml"
    path.write_text(tomli_w.dumps(data))
    return path


@pytest.mark.parametrize("tool, warns", [([0.0, 0.0, 150.0], True), ([0.0, 0.0, 0.1], False)])
def test_a_tool_offset_in_millimetres_on_the_ur5_warns_once(tmp_path, capsys, tool, warns):
    """The UR5 file (example-robot-data, in the test extra) with its tool 150 mm in front of
    the flange written as 150: one warning naming payload.tool; 0.1 m: none."""
    path = ur5_with_tool(tmp_path, tool)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dlcc.load_problem(path)
    slips = [str(w.message) for w in caught if issubclass(w.category, ProblemWarning)]
    assert len(slips) == int(warns), slips
    code = cli.main(["check", str(path)])
    err = capsys.readouterr().err.splitlines()
    assert code == 0
    if not warns:
        assert err == []
        return
    assert slips[0].startswith(f"{path}: payload.tool: ") and "150 m" in slips[0]
    assert slips[0].endswith("(millimetres meant?) (got [0.0, 0.0, 150.0])")
    assert err == ["warning: " + slips[0]]


# --------------------------------------------------------------- fault injection

GRID = "constraints.deflection=0.005:0.02:4"
GRID_VALUES = [0.005, 0.01, 0.015, 0.02]
SEED = 34


@pytest.fixture(scope="module")
def sweep_setup(tmp_path_factory):
    """The small two-link problem file, a warm compile cache and a fault-free sweep's rows."""
    if not HAS_GCC:
        pytest.skip("needs the C compiler gcc")
    folder = tmp_path_factory.mktemp("faults")
    problem = small_problem_file(folder)
    cache = folder / "cache"
    reference = folder / "reference.csv"
    run = subprocess.run(
        dlcc_command("sweep", problem, "--vary", GRID, "--out", reference),
        check=False,
        capture_output=True,
        text=True,
        env=environment(cache),
        cwd=ROOT,
        timeout=300,
    )
    assert run.returncode == 0, run.stderr
    return problem, cache, read_rows(reference)


def read_rows(path: Path) -> dict:
    """deflection -> payload of a sweep CSV, checking every line is complete and each point
    appears once (the CSV module, not dlcc's reader)."""
    text = path.read_text()
    assert text.endswith("\n")
    lines = list(csv.DictReader(text.splitlines()))
    values = [float(line["constraints.deflection"]) for line in lines]
    assert len(values) == len(set(values)), values
    assert all(len(line) == 9 and None not in line.values() for line in lines)
    return {
        value: float(line["payload_kg"]) if line["success"] == "true" else None for value, line in zip(values, lines)
    }


def assert_nothing_lost(folder: Path, rows_file: Path, reference: dict) -> dict:
    """After a resumed sweep: every grid point exactly once, solved, with the fault-free
    sweep's payload (warm starts from other neighbours move it by up to 4e-5 relative),
    and no file in the output folder but the CSV."""
    rows = read_rows(rows_file)
    assert sorted(rows) == pytest.approx(GRID_VALUES)
    for value, payload in rows.items():
        assert payload == pytest.approx(reference[min(reference, key=lambda v: abs(v - value))], rel=1e-3)
    assert sorted(p.name for p in folder.iterdir()) == [rows_file.name]
    return rows


def assert_cache_whole(cache: Path) -> None:
    """No partial file in the cache; each library matches the size and SHA-256 of its record."""
    for path in cache.iterdir():
        assert path.suffix in (".so", ".json", ".lock"), path
    for library in cache.glob("*.so"):
        record = json.loads(library.with_suffix(".json").read_text())
        content = library.read_bytes()
        assert record["size"] == len(content) and record["sha256"] == hashlib.sha256(content).hexdigest()


FAULTS = {
    # kind, workers, fresh cache (the compiler runs only then)
    "worker": ("worker", 2, False),
    "parent": ("parent", 1, False),
    "compiler": ("compiler", 1, True),
}


def fault_round(injector, kind, workers, fresh, setup, folder: Path) -> dict:
    """One sweep with ``workers`` processes killed as ``kind`` says (:mod:`faults`), after a
    random number of finished rows and a random delay, then resumed by a sweep in one
    process; returns the counts: faults, rows kept from the faulted run, rows, rows lost."""
    problem, warm, reference = setup
    folder.mkdir(parents=True, exist_ok=True)
    cache = folder / "cache"
    if not fresh:
        shutil.copytree(warm, cache)
    out = folder / "out"
    out.mkdir()
    rows_file = out / "rows.csv"

    def command(workers):
        return dlcc_command("sweep", problem, "--vary", GRID, "--workers", workers, "--out", rows_file)

    after_rows = injector.rng.randrange(0, len(GRID_VALUES) - 1)

    def ready():
        if kind == "compiler":
            return True
        return rows_file.exists() and len(rows_file.read_bytes().splitlines()) - 1 >= after_rows

    faulted = injector.run(command(workers), kind, ready=ready, jitter_s=0.3, env=environment(cache), cwd=ROOT)
    assert faulted.fault is not None, f"the sweep ended before the {kind} fault"
    kept = len(read_rows(rows_file)) if rows_file.exists() else 0
    resumed = subprocess.run(
        command(1), check=False, capture_output=True, text=True, env=environment(cache), cwd=ROOT, timeout=300
    )
    assert resumed.returncode == 0, resumed.stdout + resumed.stderr
    assert resumed.stdout.startswith(f"sweep: {len(GRID_VALUES)} points: ")
    rows = assert_nothing_lost(out, rows_file, reference)
    assert_cache_whole(cache)
    return {
        "faults": 1,
        "kept": kept,
        "rows": len(rows),
        "lost": len(GRID_VALUES) - len(rows),
        "after_rows": after_rows,
    }


@needs_gcc
@needs_proc
@pytest.mark.parametrize("kind", list(FAULTS))
def test_a_sweep_killed_at_a_random_moment_resumes_with_every_row_once(sweep_setup, tmp_path, kind):
    injector = FaultInjector(SEED + list(FAULTS).index(kind))
    counts = fault_round(injector, *FAULTS[kind], sweep_setup, tmp_path)
    assert counts["lost"] == 0 and counts["rows"] == len(GRID_VALUES)


@needs_gcc
@needs_proc
@pytest.mark.slow
def test_many_faults_lose_no_row(sweep_setup, tmp_path):
    """``DLCC_FAULT_ROUNDS`` (default 3) rounds of each kind, seeded; prints the counts."""
    rounds = int(os.environ.get("DLCC_FAULT_ROUNDS", "3"))
    totals = {"faults": 0, "kept": 0, "rows": 0, "lost": 0}
    faults = []
    for i in range(rounds):
        for k, (kind, setting) in enumerate(FAULTS.items()):
            injector = FaultInjector(SEED + 100 * (i + 1) + k)
            counts = fault_round(injector, *setting, sweep_setup, tmp_path / f"{kind}-{i}")
            for key in totals:
                totals[key] += counts[key]
            fault = injector.faults[0]
            faults.append((fault.name, counts["after_rows"], round(fault.at_s, 2), counts["kept"]))
    print(
        f"fault injection: {totals['faults']} faults ({rounds} rounds of {', '.join(FAULTS)}), "
        f"{totals['kept']} rows kept from the faulted runs, {totals['rows']} rows after the resumes, "
        f"{totals['lost']} lost; (victim, rows awaited, s, rows kept): {faults}"
    )
    assert totals["lost"] == 0


def assert_complete(path: Path) -> None:
    """JSON that parses to a result, or a PNG from its signature to its IEND chunk."""
    content = path.read_bytes()
    if path.suffix == ".json":
        assert "payload_kg" in json.loads(content), path
    else:
        assert path.suffix == ".png" and content.startswith(PNG_SIGNATURE) and content.endswith(PNG_END), path


def complete_outputs(folder: Path) -> list[str]:
    """The names of the files in ``folder``, each complete; a temporary (hidden) file fails."""
    for path in folder.iterdir():
        assert not path.name.startswith("."), f"left behind: {path.name}"
        assert_complete(path)
    return sorted(p.name for p in folder.iterdir())


@needs_gcc
@needs_proc
@pytest.mark.parametrize(
    "moment",
    [
        pytest.param("any", marks=pytest.mark.slow),
        "figure temporary",
        pytest.param("json written", marks=pytest.mark.slow),
    ],
)
def test_a_solve_killed_while_writing_leaves_no_half_written_json_or_png(sweep_setup, tmp_path, moment):
    """``dlcc solve --json --plot`` killed (SIGKILL) at a random moment, or just after a
    figure's temporary file appears, or after the JSON is in place: what is at the output
    names is complete; a second run writes everything and removes the killed one's
    temporary file."""
    problem, warm, _ = sweep_setup
    cache = tmp_path / "cache"
    shutil.copytree(warm, cache)
    out = tmp_path / "out"
    out.mkdir()
    command = dlcc_command("solve", problem, "--json", out / "result.json", "--plot", out / "result.png")
    ready = {
        "any": None,
        "figure temporary": lambda: any(p.name.startswith(".") for p in out.iterdir()),
        "json written": lambda: (out / "result.json").exists(),
    }[moment]
    injector = FaultInjector(SEED + len(moment))
    faulted = injector.run(
        command, "parent", ready=ready, jitter_s=3.0 if moment == "any" else 0.05, env=environment(cache), cwd=ROOT
    )
    assert faulted.fault is not None, "the solve ended before the fault"
    left = [p.name for p in out.iterdir() if p.name.startswith(".")]
    assert all(".tmp." in name for name in left), left  # only the killed run's temporary
    for path in out.iterdir():
        if not path.name.startswith("."):
            assert_complete(path)
    again = subprocess.run(
        command, check=False, capture_output=True, text=True, env=environment(cache), cwd=ROOT, timeout=300
    )
    assert again.returncode == 0, again.stderr
    assert complete_outputs(out) == ["result-sensitivities.png", "result-utilization.png", "result.json", "result.png"]
