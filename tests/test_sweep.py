"""Sweeps: grid order, warm starts, failures, CSV streaming and resume, backends.

Most tests use ``fake_solve`` (a deterministic stand-in for ``dlcc.solve``)
that logs every call, with the initial guess it received, to a JSON-lines
file, so calls can be counted across worker processes.
"""

from __future__ import annotations

import csv
import importlib.util
import itertools
import json
import os
import subprocess
import sys
import textwrap

import pytest
import tomli_w

import dlcc
from dlcc.problem import ProblemError, problem_from_dict
from dlcc.result import DLCCResult
from dlcc.sweep import RESULT_COLUMNS, read_csv, sweep
from dlcc.sweep.grid_points import snake_positions

RP = "constraints.deflection"
K2 = "robot.joints[1].drive.stiffness"

PROBLEM = {
    "problem": {"name": "two-link-elastic", "gravity": [0.0, -9.81, 0.0]},
    "robot": {
        "joints": [
            {
                "type": "revolute",
                "a": 1.0,
                "alpha": 0.0,
                "d": 0.0,
                "link": {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 0.0833, 0.0833, 0.0, 0.0, 0.0]},
                "drive": {"stiffness": 2000.0, "rotor_inertia": 0.05, "stall_torque": 60.0, "no_load_speed": 8.0},
            },
            {
                "type": "revolute",
                "a": 1.0,
                "alpha": 0.0,
                "d": 0.0,
                "link": {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 0.0833, 0.0833, 0.0, 0.0, 0.0]},
                "drive": {"stiffness": 2000.0, "rotor_inertia": 0.05, "stall_torque": 30.0, "no_load_speed": 10.0},
            },
        ]
    },
    "payload": {"tool": [0.0, 0.0, 0.0], "experimental_mass": 1.0},
    "trajectory": {
        "duration": 1.0,
        "space": "joint",
        "start": [-1.5707963267948966, 0.0],
        "goal": [0.0, 1.5707963267948966],
    },
    "constraints": {"deflection": 0.01},
    "solver": {"method": "pointwise", "nodes": 20},
}


@pytest.fixture(scope="module")
def problem():
    return problem_from_dict(PROBLEM)


def fake_solve(
    problem, method=None, initial_guess=None, log=None, fail_at=None, unsolved_at=None, interrupt_after=None, **options
):
    """Payload ``100 R_p + k_2 / 1000`` kg; logs the call and the guess's point."""
    point = [problem.constraints.deflection, problem.robot.joints[1].drive.stiffness]
    if log is not None:
        if interrupt_after is not None and len(read_log(log)) >= interrupt_after:
            raise KeyboardInterrupt
        guess = None if initial_guess is None else initial_guess["point"]
        entry = {"point": point, "guess": guess, "pid": os.getpid(), "method": method, "nodes": options.get("nodes")}
        with open(log, "a", encoding="utf-8") as handle:
            handle.write(json.dumps(entry) + "\n")
    if fail_at is not None and point[0] == fail_at:
        raise RuntimeError("boom\nsecond line")
    if unsolved_at is not None and point[0] == unsolved_at:
        return DLCCResult(
            payload=float("nan"),
            success=False,
            status="Infeasible_Problem_Detected",
            binding={},
            iterations=3,
            point=point,
        )
    joint = 1 if point[0] >= 0.01 else None
    kind = "torque-speed" if joint is not None else "cube"
    return DLCCResult(
        payload=100.0 * point[0] + point[1] / 1000.0,
        success=True,
        status="Solve_Succeeded",
        binding={"kind": kind, "joint": joint, "time_s": 0.25},
        iterations=7,
        solve_time_s=1e-3,
        point=point,
    )


def read_log(path):
    if not os.path.exists(path):
        return []
    with open(path, encoding="utf-8") as handle:
        return [json.loads(line) for line in handle if line.strip()]


def without_time(rows):
    return [{k: v for k, v in row.items() if k != "time_s"} for row in rows]


def csv_lines(path):
    with open(path, encoding="utf-8", newline="") as handle:
        return list(csv.reader(handle))


def test_snake_positions_step_one_index_at_a_time():
    shape = [3, 2, 4]
    positions = snake_positions(shape)
    assert sorted(positions) == list(range(24))
    grid = list(itertools.product(*[range(n) for n in shape]))
    for a, b in itertools.pairwise(positions):
        steps = [abs(i - j) for i, j in zip(grid[a], grid[b])]
        assert sorted(steps) == [0, 0, 1]


def test_grid_rows_in_product_order_and_neighbours_warm_start(problem, tmp_path):
    log = tmp_path / "log.jsonl"
    rps = [0.005, 0.01, 0.015]
    ks = [1000.0, 2000.0, 3000.0, 4000.0]
    rows = sweep(problem, {RP: rps, K2: ks}, method="pointwise", nodes=12, solve_fn=fake_solve, log=str(log))
    assert [(row[RP], row[K2]) for row in rows] == list(itertools.product(rps, ks))
    assert all(row["success"] for row in rows)
    assert rows[0]["payload_kg"] == pytest.approx(100 * 0.005 + 1.0)
    assert list(rows[0]) == [RP, K2, *RESULT_COLUMNS]

    calls = read_log(log)
    assert len(calls) == 12
    assert calls[0]["guess"] is None
    for previous, call in itertools.pairwise(calls):
        assert call["guess"] == previous["point"]
        i = (rps.index(previous["point"][0]), ks.index(previous["point"][1]))
        j = (rps.index(call["point"][0]), ks.index(call["point"][1]))
        assert sorted(abs(a - b) for a, b in zip(i, j)) == [0, 1]
    assert {call["method"] for call in calls} == {"pointwise"}
    assert {call["nodes"] for call in calls} == {12}

    cold = tmp_path / "cold.jsonl"
    sweep(problem, {RP: rps}, solve_fn=fake_solve, warm_start=False, log=str(cold))
    assert [call["guess"] for call in read_log(cold)] == [None, None, None]


def test_failing_points_are_rows_and_do_not_abort(problem, tmp_path):
    log = tmp_path / "log.jsonl"
    out = tmp_path / "sweep.csv"
    rps = [0.005, 0.01, 0.015, 0.02]
    rows = sweep(problem, {RP: rps}, out=out, solve_fn=fake_solve, log=str(log), fail_at=0.01, unsolved_at=0.015)
    assert [row["success"] for row in rows] == [True, False, False, True]
    assert rows[1]["status"] == "error: RuntimeError: boom second line"
    assert rows[1]["payload_kg"] is None
    assert rows[2]["status"] == "Infeasible_Problem_Detected"
    assert rows[2]["payload_kg"] is None and rows[2]["iterations"] == 3
    assert read_log(log)[3]["guess"] == [0.005, 2000.0]
    assert len(csv_lines(out)) == 1 + len(rps)


def test_bad_key_path_or_value_raises_before_anything_runs(problem, tmp_path):
    log = tmp_path / "log.jsonl"
    out = tmp_path / "sweep.csv"
    with pytest.raises(ProblemError, match="constraints.deflektion"):
        sweep(problem, {"constraints.deflektion": [0.01]}, out=out, solve_fn=fake_solve, log=str(log))
    with pytest.raises(ProblemError, match="deflection"):
        sweep(problem, {RP: [0.01, -0.01]}, out=out, solve_fn=fake_solve, log=str(log))
    with pytest.raises(ProblemError, match="twice"):
        sweep(problem, {RP: [0.01, 0.01]}, out=out, solve_fn=fake_solve, log=str(log))
    with pytest.raises(ProblemError, match="no values"):
        sweep(problem, {RP: []}, out=out, solve_fn=fake_solve)
    with pytest.raises(ProblemError, match="solver.method"):
        sweep(problem, {RP: [0.01]}, method="newton", out=out)
    with pytest.raises(ProblemError, match="workers"):
        sweep(problem, {RP: [0.01]}, workers=0, out=out, solve_fn=fake_solve)
    assert not out.exists()
    assert not log.exists()


def test_csv_rows_stream_and_read_back_typed(problem, tmp_path):
    out = tmp_path / "sweep.csv"
    goals = [[0.0, 1.5], [0.1, 1.4]]
    rows = sweep(
        problem,
        {RP: [0.005, 0.02], "trajectory.goal": goals, "solver.inverse_model": ["rigid", "elastic"]},
        out=out,
        solve_fn=fake_solve,
    )
    lines = csv_lines(out)
    assert lines[0] == [RP, "trajectory.goal", "solver.inverse_model", *RESULT_COLUMNS]
    assert len(lines) == 9
    keys, back = read_csv(out)
    assert keys == [RP, "trajectory.goal", "solver.inverse_model"]

    def point(row):
        return row[RP], json.dumps(row["trajectory.goal"]), row["solver.inverse_model"]

    order = {point(row): row for row in back}
    for row in rows:
        assert order[point(row)] == row
    assert rows[0]["trajectory.goal"] == [0.0, 1.5]
    assert rows[0]["binding_joint"] is None and rows[-1]["binding_joint"] == 1
    assert isinstance(rows[0]["time_s"], float)


def test_resume_after_interrupt_and_half_written_line(problem, tmp_path):
    log = tmp_path / "log.jsonl"
    out = tmp_path / "sweep.csv"
    vary = {RP: [0.005, 0.01, 0.015], K2: [1000.0, 2000.0]}
    with pytest.raises(KeyboardInterrupt):
        sweep(problem, vary, out=out, solve_fn=fake_solve, log=str(log), interrupt_after=4)
    assert len(csv_lines(out)) == 1 + 4
    with open(out, "a", encoding="utf-8") as handle:
        handle.write("0.015,1000.0,2.5,tr")
    finished = {tuple(call["point"]) for call in read_log(log)}

    log2 = tmp_path / "log2.jsonl"
    rows = sweep(problem, vary, out=out, solve_fn=fake_solve, log=str(log2))
    solved_again = [tuple(call["point"]) for call in read_log(log2)]
    assert len(solved_again) == 2
    assert not finished & set(solved_again)
    with open(out, "rb") as handle:
        assert handle.read().endswith(b"\n")
    lines = csv_lines(out)
    assert lines[0] == [RP, K2, *RESULT_COLUMNS]
    assert sorted((float(a), float(b)) for a, b, *_ in lines[1:]) == sorted(itertools.product(*vary.values()))
    assert all(row["success"] for row in rows)
    grid = list(itertools.product(*vary.values()))
    assert {grid[position] for position in rows.kept} == finished  # read back, not solved

    log3 = tmp_path / "log3.jsonl"
    again = sweep(problem, vary, out=out, solve_fn=fake_solve, log=str(log3))
    assert not log3.exists()
    assert again == rows
    assert again.kept == tuple(range(len(grid)))


def test_resume_after_process_killed_mid_sweep(problem, tmp_path):
    out = tmp_path / "sweep.csv"
    script = tmp_path / "killed.py"
    script.write_text(
        textwrap.dedent(f"""
        import os
        from dlcc.problem import problem_from_dict
        from dlcc.result import DLCCResult
        from dlcc.sweep import sweep

        calls = []

        def dying_solve(problem, method=None, initial_guess=None, **options):
            if len(calls) == 3:
                os._exit(9)
            calls.append(problem.constraints.deflection)
            return DLCCResult(payload=1.0, success=True, status="ok", binding={{}})

        problem = problem_from_dict({PROBLEM!r})
        sweep(problem, {{{RP!r}: [0.005, 0.01, 0.015, 0.02, 0.025]}}, out={str(out)!r},
              solve_fn=dying_solve)
    """)
    )
    done = subprocess.run([sys.executable, str(script)], capture_output=True, timeout=60, check=False)
    assert done.returncode == 9, done.stderr.decode()
    assert len(csv_lines(out)) == 1 + 3

    log = tmp_path / "log.jsonl"
    rows = sweep(problem, {RP: [0.005, 0.01, 0.015, 0.02, 0.025]}, out=out, solve_fn=fake_solve, log=str(log))
    assert [call["point"][0] for call in read_log(log)] == [0.02, 0.025]
    assert [row[RP] for row in rows] == [0.005, 0.01, 0.015, 0.02, 0.025]
    assert [row["payload_kg"] for row in rows[:3]] == [1.0, 1.0, 1.0]
    assert len(csv_lines(out)) == 1 + 5


def test_header_that_does_not_match_is_refused(problem, tmp_path):
    out = tmp_path / "sweep.csv"
    sweep(problem, {RP: [0.005, 0.01]}, out=out, solve_fn=fake_solve)
    before = out.read_bytes()
    with pytest.raises(ProblemError) as error:
        sweep(problem, {K2: [1000.0, 2000.0]}, out=out, solve_fn=fake_solve)
    message = str(error.value)
    assert str(out) in message and "header" in message and "\n" not in message
    assert out.read_bytes() == before


def test_progress_bar_only_when_asked(problem, capsys):
    sweep(problem, {RP: [0.005, 0.01]}, solve_fn=fake_solve)
    assert capsys.readouterr().err == ""
    sweep(problem, {RP: [0.005, 0.01]}, solve_fn=fake_solve, progress=True)
    captured = capsys.readouterr()
    assert "2/2" in captured.err and captured.out == ""


def test_two_local_workers_give_the_same_rows_as_one(problem, tmp_path):
    vary = {RP: [0.005, 0.01, 0.015], K2: [1000.0, 2000.0]}
    serial = sweep(problem, vary, solve_fn=fake_solve)
    log = tmp_path / "log.jsonl"
    out = tmp_path / "sweep.csv"
    parallel = sweep(problem, vary, workers=2, out=out, solve_fn=fake_solve, log=str(log))
    assert without_time(parallel) == without_time(serial)
    calls = read_log(log)
    assert len(calls) == 6
    assert os.getpid() not in {call["pid"] for call in calls}
    assert sum(call["guess"] is None for call in calls) == 2
    for pid in {call["pid"] for call in calls}:
        chain = [call for call in calls if call["pid"] == pid]
        assert chain[0]["guess"] is None
        for previous, call in itertools.pairwise(chain):
            assert call["guess"] in (None, previous["point"])
    written = sorted(read_csv(out)[1], key=lambda row: (row[RP], row[K2]))
    assert without_time(written) == without_time(serial)


@pytest.mark.dask
def test_dask_local_cluster_gives_the_same_rows(problem, tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask.distributed is not installed")
    vary = {RP: [0.005, 0.01, 0.015, 0.02], K2: [1000.0, 3000.0]}
    serial = sweep(problem, vary, solve_fn=fake_solve)
    log = tmp_path / "log.jsonl"
    out = tmp_path / "sweep.csv"
    with distributed.LocalCluster(
        n_workers=2, threads_per_worker=1, processes=False, dashboard_address=None
    ) as cluster:
        rows = sweep(problem, vary, scheduler=cluster.scheduler_address, out=out, solve_fn=fake_solve, log=str(log))
    assert without_time(rows) == without_time(serial)
    assert len(read_log(log)) == 8
    assert len(csv_lines(out)) == 1 + 8
    assert sum(call["guess"] is None for call in read_log(log)) == 2


@pytest.mark.skipif(
    importlib.util.find_spec("dlcc.solvers.pointwise") is None,
    reason="the pointwise solver (dlcc.solvers.pointwise) is not there yet",
)
def test_real_pointwise_sweep_end_to_end(problem, tmp_path):
    rigid = problem.with_values({"robot.joints[0].drive.stiffness": None, "robot.joints[1].drive.stiffness": None})
    vary = {"robot.joints[0].drive.stall_torque": [60.0, 70.0, 80.0]}
    out = tmp_path / "sweep.csv"
    rows = sweep(rigid, vary, method="pointwise", nodes=10, out=out)
    assert [row["success"] for row in rows] == [True, True, True], [r["status"] for r in rows]
    payloads = [row["payload_kg"] for row in rows]
    assert all(p > 0 for p in payloads)
    assert payloads == sorted(payloads)
    assert rows[0]["binding_kind"] == "torque-speed"
    assert len(csv_lines(out)) == 4
    parallel = sweep(rigid, vary, method="pointwise", nodes=10, workers=2)
    assert [row["payload_kg"] for row in parallel] == pytest.approx(payloads, rel=1e-12)


def test_cli_sweep_scheme_sets_every_point(tmp_path):
    """``dlcc sweep --scheme hermite-simpson``: the rows are the Hermite-Simpson solves of
    their points (one NLP on 20 intervals: the spring modes are not resolved, so it fails
    verification, where the default flat scheme verifies), status and iterations as
    ``dlcc.solve`` gives them with that scheme."""
    data = json.loads(json.dumps(PROBLEM))
    data["solver"] = {"method": "collocation", "nodes": 20, "refine": False}
    path = tmp_path / "p.toml"
    path.write_text(tomli_w.dumps(data))
    out = tmp_path / "rows.csv"
    done = subprocess.run(
        [
            sys.executable,
            "-m",
            "dlcc",
            "sweep",
            str(path),
            "--vary",
            "constraints.deflection=0.01:0.02:2",
            "--scheme",
            "hermite-simpson",
            "--out",
            str(out),
        ],
        capture_output=True,
        text=True,
        timeout=300,
    )
    assert done.returncode == 1, done.stderr  # not every point verified
    keys, rows = read_csv(out)
    assert keys == ["constraints.deflection"] and len(rows) == 2
    first = rows[0]
    one_nlp = problem_from_dict(data)
    hermite = dlcc.solve(one_nlp, scheme="hermite-simpson")
    flat = dlcc.solve(one_nlp)
    assert flat.success and flat.extra["scheme"] == "flat"
    assert first["status"] == hermite.status == "verification_failed"
    assert first["payload_kg"] is None and first["iterations"] == hermite.iterations
