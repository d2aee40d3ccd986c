"""Budgets and hostile sizes: Ctrl-C, the wall-clock limit, memory guards, degenerate
problems, quiet native libraries and terminal progress (issue 12).

Every expectation comes from outside the code under test: exit codes and the
one-line contract of the CLI, closed-form physics (static holding torques of
the two-link arm), the linear memory model's closed-form inverse, measured
peak memory, wall-clock times and the pointwise algorithm as a second method.
"""

from __future__ import annotations

import json
import math
import os
import pty
import re
import select
import signal
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import pytest
import tomli_w

import dlcc
from dlcc.budget import TimeLimit, format_bytes
from dlcc.model import build_model
from dlcc.problem import ProblemError, ProblemWarning
from dlcc.problem.reader import parse_memory
from dlcc.solvers.collocation.guards import BYTES_PER_VARIABLE

ROOT = Path(__file__).resolve().parents[1]
TWO_LINK = ROOT / "problems" / "two_link_elastic.toml"
G = 9.81


def variant(tmp_path: Path, name: str, **changes) -> Path:
    """The two-link problem file with some ``section.key`` values changed."""
    data = tomllib.loads(TWO_LINK.read_text())
    for key, value in changes.items():
        section, field = key.split("__")
        data[section][field] = value
    path = tmp_path / f"{name}.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def _default_sigint():
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def dlcc_process(*args, **kwargs) -> subprocess.Popen:
    """``python -m dlcc ARGS`` with this worktree first on the path and SIGINT at its default."""
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    return subprocess.Popen(
        [sys.executable, "-m", "dlcc", *args], env=env, cwd=ROOT, preexec_fn=_default_sigint, **kwargs
    )


def run_dlcc(*args, timeout=120):
    """Run the CLI; returns (exit code, stdout, stderr, wall seconds)."""
    start = time.monotonic()
    proc = dlcc_process(*args, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    out, err = proc.communicate(timeout=timeout)
    return proc.returncode, out.decode(), err.decode(), time.monotonic() - start


def only_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1, err
    return lines[0]


SUMMARY = re.compile(r"(problem|method|payload|status|bound by|verified|solver|warning) {2,}\S|warning: ")


def error_line(err: str) -> str:
    """The one ``error:`` line of a ``--json -`` run, whose stderr also holds the summary
    (and nothing else: no line from a native library)."""
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    others = [line for line in err.splitlines() if not line.startswith("error: ")]
    assert len(errors) == 1 and all(SUMMARY.match(line) for line in others), err
    return errors[0]


# ------------------------------------------------------------------ sizes of memory


@pytest.mark.parametrize(
    "text, expected", [("2 GiB", 2 * 2**30), ("500 MB", 500 * 10**6), ("1.5kib", 1536), (4096, 4096), ("1e3 B", 1000)]
)
def test_memory_sizes(text, expected):
    assert parse_memory(text) == expected


def test_bad_max_memory_is_one_line(tmp_path):
    path = variant(tmp_path, "bad", solver__max_memory="two gigs")
    code, _, err, _ = run_dlcc("check", str(path))
    assert code == 2
    assert re.fullmatch(r"error: .*bad\.toml: solver\.max_memory: .* \(got \"two gigs\"\)", only_line(err))


def test_hundred_million_nodes_refused_in_a_second(tmp_path):
    problem = dlcc.load_problem(variant(tmp_path, "huge", solver__nodes=100_000_000))
    start = time.monotonic()
    with pytest.raises(ProblemError, match=r"solver\.nodes: 100000000 collocation intervals .* at most \d+"):
        dlcc.solve(problem)
    assert time.monotonic() - start < 1.0
    code, out, err, _ = run_dlcc("solve", str(tmp_path / "huge.toml"))
    assert code == 2 and out == ""
    assert "need about" in only_line(err)


def test_largest_mesh_that_fits_max_memory(tmp_path):
    # two-link, Hermite-Simpson: nv = 1 + 8 + 2 + 4 = 15 variables at each of 2 N + 1 points;
    # 10 kB N_v (2 N + 1) <= 100 MB  <=>  N <= (1e8 / 1e4 / 15 - 1) / 2 = 332.8
    assert BYTES_PER_VARIABLE == 10000
    problem = dlcc.load_problem(
        variant(tmp_path, "capped", solver__max_memory="100 MB", solver__nodes=1000, solver__scheme="hermite-simpson")
    )
    with pytest.raises(
        ProblemError,
        match=r"more than solver\.max_memory \(95\.4 MiB\); "
        r"at most 332 collocation intervals fit \(got 1000\)",
    ):
        dlcc.solve(problem)


def peak_rss(nodes: int) -> int:
    """Peak resident memory (bytes) of a fresh process that solves the two-link NLP on
    ``nodes`` intervals (3 IPOPT iterations, no refinement).

    The peak is Linux's VmHWM, reset after the imports (``/proc/self/clear_refs``): the
    kernel's ``ru_maxrss`` of a child keeps the size of the forked parent (pytest itself).
    """
    script = (
        "import dlcc\n"
        "open('/proc/self/clear_refs', 'w').write('5')\n"
        f"dlcc.solve(dlcc.load_problem({str(TWO_LINK)!r}), nodes={nodes}, refine=False, "
        "max_iter=3, sensitivities=False, scheme='hermite-simpson')\n"
        "status = open('/proc/self/status').read().split('VmHWM:')[1].split()\n"
        "print(int(status[0]) * 1024)\n"
    )
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    out = subprocess.run(
        [sys.executable, "-c", script], env=env, capture_output=True, text=True, check=True, timeout=120
    ).stdout
    return int(out.split()[-1])


def test_memory_estimate_bounds_the_measured_peak():
    # two-link, Hermite-Simpson: 15 variables at each of 2 N + 1 points
    grown = peak_rss(600) - peak_rss(2)
    estimate = BYTES_PER_VARIABLE * 15 * (2 * 600 + 1)
    assert 0.3 * estimate < grown < estimate, (format_bytes(grown), format_bytes(estimate))


def test_pointwise_samples_refused(tmp_path):
    path = variant(tmp_path, "samples", solver__nodes=100_000_000, solver__method="pointwise")
    code, out, err, _ = run_dlcc("solve", str(path))
    assert code == 2 and out == ""
    assert re.search(
        r"solver\.nodes: 100000000 pointwise samples need about .* at most \d+ pointwise "
        r"samples fit",
        only_line(err),
    )


def test_simulate_steps_refused(tmp_path):
    path = variant(tmp_path, "forever", trajectory__duration=1e12)
    code, out, err, _ = run_dlcc("simulate", str(path), "--payload", "0.1")
    assert code == 2 and out == ""
    assert re.search(r"simulate: \d+ output samples over 1e\+12 s need about .* at most \d+", only_line(err))
    with pytest.raises(ProblemError, match=r"RK4 steps of 0\.01 s over 1e\+12 s"):
        dlcc.simulate(dlcc.load_problem(path), payload=0.1, method="rk4")


# ------------------------------------------------------------------ wall clock


def assert_carried(problem, payload, result):
    """``result.control`` carries ``payload`` kg: re-simulated with DOP853 (not the CVODES
    verification), the tool stays within 1.02 R_p and the torques within the envelope."""
    sim = dlcc.simulate(problem, payload=payload, control=result)
    assert sim.success
    deviation = np.max(np.abs(sim.tool - sim.tool_desired))
    assert deviation <= 1.02 * problem.constraints.deflection
    lower, upper = build_model(problem).envelope(sim.thetad)
    stall = np.array([j.drive.stall_torque for j in problem.robot.joints])
    assert np.all(sim.u <= upper + 1e-3 * stall) and np.all(sim.u >= lower - 1e-3 * stall)


def test_time_limit_stops_the_solve(tmp_path):
    # Hermite-Simpson builds 1500 intervals in well under the budget (flat's set-up takes ~7 s)
    problem = dlcc.load_problem(variant(tmp_path, "big", solver__nodes=1500, solver__scheme="hermite-simpson"))
    start = time.monotonic()
    result = dlcc.solve(problem, max_time=2.0)
    elapsed = time.monotonic() - start
    assert result.status == "time_limit" and not result.success and math.isnan(result.payload)
    assert elapsed < 2.0 + 2.0 * 0.5 + 1.5  # one iteration, the grace, the packaging
    data = result.to_dict()
    assert data["payload_kg"] is None
    if "best_verified_payload_kg" in data:
        assert "lower bound" in data["best_verified_note"]
        assert_carried(problem, data["best_verified_payload_kg"], result)


def test_unconverged_but_verified_iterate_is_a_marked_lower_bound():
    problem = dlcc.load_problem(TWO_LINK)
    result = dlcc.solve(problem, max_iter=2, scheme="hermite-simpson")
    data = result.to_dict()
    assert result.status == "Maximum_Iterations_Exceeded" and data["payload_kg"] is None
    best = data["best_verified_payload_kg"]
    assert best > 0 and "not the DLCC" in data["best_verified_note"]
    assert_carried(problem, best, result)


def test_max_time_flag_exit_one(tmp_path):
    path = variant(tmp_path, "big", solver__nodes=1500)
    code, out, err, seconds = run_dlcc("solve", str(path), "--max-time", "1", "--json", "-")
    assert code == 1
    data = json.loads(out)
    assert data["status"] == "time_limit" and data["success"] is False and data["payload_kg"] is None
    assert error_line(err) == "error: not solved: collocation: time_limit"


def test_time_limit_in_pointwise_simulation():
    with pytest.raises(TimeLimit):
        budget = dlcc.budget.Budget(1e-3)
        time.sleep(2e-3)
        dlcc.simulate(dlcc.load_problem(TWO_LINK), payload=0.1, budget=budget)
    result = dlcc.solve(dlcc.load_problem(TWO_LINK), method="pointwise", max_time=1e-3)
    assert result.status == "time_limit" and not result.success


def slow_solve(problem, method=None, initial_guess=None, max_time=None, **options):
    """A stand-in solver that needs 0.4 s and honours ``max_time`` as the real ones do."""
    if max_time is not None and max_time < 0.4:
        time.sleep(max_time)
        return {"success": False, "status": "time_limit", "payload": math.nan}
    time.sleep(0.4)
    return {"success": True, "status": "solved", "payload": problem.constraints.deflection}


def test_sweep_budget_leaves_points_for_a_resume(tmp_path):
    problem = dlcc.load_problem(TWO_LINK)
    out = tmp_path / "rows.csv"
    vary = {"constraints.deflection": [0.01, 0.02, 0.03, 0.04, 0.05, 0.06]}
    start = time.monotonic()
    rows = dlcc.sweep(problem, vary=vary, out=out, solve_fn=slow_solve, max_time=1.0)
    assert time.monotonic() - start < 1.5
    assert 1 <= len(rows) < 6 and rows[-1]["status"] in ("solved", "time_limit")
    written = out.read_text().splitlines()[1:]
    assert all("time_limit" not in line for line in written)
    assert len(written) == sum(row["status"] == "solved" for row in rows)
    again = dlcc.sweep(problem, vary=vary, out=out, solve_fn=slow_solve)
    assert [row["payload_kg"] for row in again] == vary["constraints.deflection"]
    assert len(again.kept) == len(written)


# ------------------------------------------------------------------ Ctrl-C


def test_ctrl_c_during_ipopt_exits_130_in_a_second(tmp_path):
    path = variant(tmp_path, "big", solver__nodes=1500)
    proc = dlcc_process("solve", str(path), stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    time.sleep(6.0)  # model, transcription, then IPOPT iterations
    assert proc.poll() is None
    proc.send_signal(signal.SIGINT)
    sent = time.monotonic()
    out, err = proc.communicate(timeout=30)
    assert time.monotonic() - sent < 2.0
    assert proc.returncode == 130
    assert err.decode() == "error: interrupted\n" and out == b""


def test_ctrl_c_in_python_api_raises_keyboard_interrupt(tmp_path):
    problem = dlcc.load_problem(variant(tmp_path, "big", solver__nodes=1500))
    state = {}

    def progress(event):
        if event["stage"] == "iteration" and event["iteration"] == 3 and "sent" not in state:
            state["sent"] = time.monotonic()
            os.kill(os.getpid(), signal.SIGINT)

    with pytest.raises(KeyboardInterrupt):
        dlcc.solve(problem, progress=progress)
    assert time.monotonic() - state["sent"] < 1.0
    assert signal.getsignal(signal.SIGINT) is signal.default_int_handler


@pytest.mark.slow
def test_ctrl_c_sweep_keeps_rows_and_resumes(tmp_path):
    path = variant(tmp_path, "sweep", solver__nodes=100, solver__refine=False)  # ~0.4 s a point
    out = tmp_path / "rows.csv"
    args = ("sweep", str(path), "--vary", "constraints.deflection=0.01:0.02:4", "--out", str(out))
    proc = dlcc_process(*args, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    deadline = time.monotonic() + 90
    while time.monotonic() < deadline and (not out.exists() or len(out.read_text().splitlines()) < 2):
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    sent = time.monotonic()
    _, err = proc.communicate(timeout=30)
    assert time.monotonic() - sent < 2.0 and proc.returncode == 130
    assert err.decode() == "error: interrupted\n"
    kept = out.read_text().splitlines()
    assert 2 <= len(kept) < 5 and out.read_text().endswith("\n")
    code, stdout, _, _ = run_dlcc(*args)
    lines = out.read_text().splitlines()
    assert lines[: len(kept)] == kept and len(lines) == 5
    assert len({line.split(",")[0] for line in lines[1:]}) == 4
    assert "sweep: 4 points" in stdout and code in (0, 1)


# ------------------------------------------------------------------ degenerate problems


def test_cube_that_never_binds_hanging_start_is_unbounded(tmp_path):
    # hanging straight down, the payload adds no torque: staying at rest carries any payload
    path = variant(tmp_path, "rp100", constraints__deflection=100.0)
    code, out, err, seconds = run_dlcc("solve", str(path), "--json", "-")
    assert code == 1 and seconds < 20
    data = json.loads(out)
    assert data["status"] == "unbounded" and data["payload_kg"] is None
    assert error_line(err) == "error: not solved: collocation: unbounded"


def test_cube_that_never_binds_is_the_static_holding_capacity(tmp_path):
    # start horizontal, q = (0, 0): unit rods, payload at 2 m. Holding torques
    # shoulder 9.81 (0.5 + 1.5 + 2 m), elbow 9.81 (0.5 + m):
    # m* = min((60 - 19.62) / 19.62, (30 - 4.905) / 9.81)
    with pytest.warns(ProblemWarning, match="R_p is 50 of the arm's reach 2 m"):
        problem = dlcc.load_problem(
            variant(tmp_path, "level", constraints__deflection=100.0, trajectory__start=[0.0, 0.0])
        )
    result = dlcc.solve(problem)
    expected = min((60.0 - G * 2.0) / (2.0 * G), (30.0 - G * 0.5) / G)
    assert result.success and result.status == "static_hold"
    assert result.payload == pytest.approx(expected, rel=1e-9)
    assert result.binding == {"kind": result.binding["kind"], "joint": 0, "time_s": 0.0}
    assert result.verification["max_state_derivative"] < 1e-9
    assert result.solve_time_s < 2.0


def test_unbounded_payload_is_reported_fast(tmp_path):
    # no gravity and no motion: no torque depends on the payload
    path = variant(tmp_path, "still", problem__gravity=[0.0, 0.0, 0.0], trajectory__goal=[-1.5707963267948966, 0.0])
    code, out, err, seconds = run_dlcc("solve", str(path), "--json", "-")
    assert code == 1 and seconds < 20
    assert json.loads(out)["status"] == "unbounded"
    assert error_line(err) == "error: not solved: collocation: unbounded"
    pointwise = dlcc.solve(dlcc.load_problem(path), method="pointwise")
    assert pointwise.status == "unbounded"


def test_very_long_duration_answers_quickly(tmp_path):
    path = variant(tmp_path, "long", trajectory__duration=1e12)
    code, out, err, seconds = run_dlcc("solve", str(path), "--json", "-")
    assert code == 1 and seconds < 20
    data = json.loads(out)
    assert data["status"] == "unverifiable" and data["payload_kg"] is None
    # 1e12 s at sqrt(2000 / 0.05) = 200 rad/s
    assert data["spring_periods"] == pytest.approx(1e12 * 200.0 / (2 * math.pi))
    assert error_line(err) == "error: not solved: collocation: unverifiable"
    code, _, err, _ = run_dlcc("solve", str(path), "--method", "pointwise")
    assert code == 1 and only_line(err) == "error: not solved: pointwise: unverifiable"


def test_very_short_duration_answers_quickly(tmp_path):
    path = variant(tmp_path, "short", trajectory__duration=1e-6)
    code, out, err, seconds = run_dlcc("solve", str(path), "--json", "-")
    assert code == 1 and seconds < 30
    data = json.loads(out)
    assert data["payload_kg"] is None
    assert any("too fast for the drives" in w for w in data["warnings"])
    assert error_line(err).startswith("error: not solved: collocation: ")


# ------------------------------------------------------------------ quiet libraries


def test_native_output_stays_quiet_and_becomes_a_warning(tmp_path):
    # 2e4 s on 10 intervals: CVODES runs out of steps inside every interval
    path = variant(tmp_path, "mxstep", trajectory__duration=2e4, solver__nodes=10)
    code, out, err, _ = run_dlcc("solve", str(path), "--json", "-")
    assert code == 1
    assert error_line(err).startswith("error: not solved: collocation: ")
    data = json.loads(out)
    assert any("CVODES took its maximum number of steps" in w for w in data["warnings"])
    assert "mxstep" not in out and "Function verify" not in out
    code, _, loud, _ = run_dlcc("solve", str(path), "--verbose")
    assert code == 1 and "mxstep" in loud


# ------------------------------------------------------------------ progress


def test_progress_events_follow_the_refinements():
    events = []
    result = dlcc.solve(dlcc.load_problem(TWO_LINK), progress=events.append)
    meshes = [e for e in events if e["stage"] == "refinement"]
    assert [e["intervals"] for e in meshes] == [r["intervals"] for r in result.extra["refinements"]]
    assert meshes[-1]["verified"] and meshes[-1]["payload_kg"] == pytest.approx(result.payload)
    iterations = [e for e in events if e["stage"] == "iteration"]
    assert len(iterations) >= result.iterations - len(meshes)


def test_progress_on_a_terminal_only(tmp_path):
    """Shown on a terminal; without one, the ``--json -`` tests above find only our lines.
    Progress appears after 2 s, so the solve is one that refines for longer (R_p = 5 cm:
    about 500 intervals, 6-10 s; the reference problem itself now verifies in under 2 s)."""
    path = variant(tmp_path, "long", constraints__deflection=0.05)
    master, slave = pty.openpty()
    proc = dlcc_process("solve", str(path), "--json", "-", stdout=subprocess.PIPE, stderr=slave)
    os.close(slave)
    shown = b""
    while True:
        ready, _, _ = select.select([master], [], [], 60)
        if not ready:
            break
        try:
            chunk = os.read(master, 4096)
        except OSError:
            break
        if not chunk:
            break
        shown += chunk
    out = proc.communicate(timeout=120)[0]
    os.close(master)
    assert proc.returncode == 0
    assert json.loads(out)["success"] is True  # stdout is the JSON and nothing else
    assert re.search(rb"mesh \d+ intervals: payload [0-9.]+ kg, worst violation", shown)
    assert b"IPOPT iterations" in shown
