"""What a new user tripped over on a six-joint arm (issue 36).

Defaulted torque caps, unnamed causes of "no payload", name suggestions, warm starts
and study progress, sweep wording, keys and budgets, docs and figures. Expectations
come from outside the code under test: the URDF file read with ``xml.etree``, closed
forms of the quintic path, Pinocchio's inverse dynamics with finite differences, the
wall clock, the README's own text.
"""

from __future__ import annotations

import copy
import json
import os
import re
import signal
import subprocess
import sys
import time
import tomllib
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import tomli_w

import dlcc
from dlcc import cli, plots
from dlcc.model.urdf import robot_data_dir
from dlcc.problem import ProblemError, ProblemWarning, load_problem, problem_from_dict
from dlcc.sweep import SweepRows, grid, summary, sweep

ROOT = Path(__file__).resolve().parents[1]
TWO_LINK = ROOT / "problems" / "two_link_elastic.toml"
UR5 = ROOT / "problems" / "ur5.toml"
UR5_URDF = "ur_description/urdf/ur5_robot.urdf"
UR_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)


def ur5_file() -> Path:
    try:
        return robot_data_dir("tests") / UR5_URDF
    except ProblemError:
        pytest.skip("example-robot-data is not installed (pip install '.[robots]')")


def urdf_efforts(path: Path) -> dict:
    """``<limit effort>`` of every joint, read from the file with the standard library."""
    root = ET.parse(path).getroot()
    return {
        joint.get("name"): float(joint.find("limit").get("effort"))
        for joint in root.iter("joint")
        if joint.find("limit") is not None
    }


def ur5_problem(tmp_path: Path, drives: dict, trajectory: dict | None = None, name: str = "ur5_new_user.toml") -> Path:
    """A UR5 problem file (rigid joints, pointwise, slow motion) with these drive tables."""
    ur5_file()
    data = {
        "problem": {"name": "ur5-new-user", "gravity": [0.0, 0.0, -9.81]},
        "robot": {"urdf": f"example-robot-data:{UR5_URDF}", "tip": "tool0", "drives": drives},
        "payload": {"tool": [0.0, 0.0, 0.05], "experimental_mass": 5.0},
        "trajectory": trajectory
        or {
            "duration": 2.0,
            "space": "joint",
            "start": [0.0, -1.0, 1.0, -1.5708, -1.5708, 0.0],
            "goal": [0.2, -1.1, 1.1, -1.5708, -1.5708, 0.0],
        },
        "solver": {"method": "pointwise", "nodes": 41},
    }
    path = tmp_path / name
    path.write_text(tomli_w.dumps(data))
    return path


STRONG = {"torque_limit": 1000.0}
ELBOW_ABOVE_EFFORT = {
    "shoulder_pan_joint": STRONG,
    "shoulder_lift_joint": STRONG,
    "elbow_joint": {"stall_torque": 300.0, "no_load_speed": 40.0},
    "wrist_1_joint": STRONG,
    "wrist_2_joint": STRONG,
    "wrist_3_joint": STRONG,
}


def load_warnings(path) -> tuple:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        problem = load_problem(path)
    # the free-tool warning (constraints.orientation, issue 35) is not about the drives
    return problem, [
        str(w.message)
        for w in caught
        if issubclass(w.category, ProblemWarning) and ": constraints.orientation: " not in str(w.message)
    ]


# ------------------------------------------------------------------ 1. defaulted torque caps
def test_a_defaulted_cap_below_the_stall_torque_warns_once_by_key(tmp_path):
    """The elbow's table gives stall_torque = 300 N m and no torque_limit: the cap is the
    URDF's <limit effort> (150 N m, read here from the file), one warning names the key
    and both values; a cap the table sets, or one above the stall torque, does not warn."""
    effort = urdf_efforts(ur5_file())["elbow_joint"]
    assert effort == 150.0
    problem, messages = load_warnings(ur5_problem(tmp_path, ELBOW_ABOVE_EFFORT))
    assert problem.robot.joints[2].drive.torque_limit == effort
    assert problem.robot.joints[2].drive.torque_limit_source == "URDF <limit effort>"
    assert len(messages) == 1
    assert "robot.drives.elbow_joint.torque_limit:" in messages[0]
    assert "<limit effort> = 150 N m" in messages[0] and "stall_torque = 300 N m" in messages[0]

    stated = copy.deepcopy(ELBOW_ABOVE_EFFORT)
    stated["elbow_joint"]["torque_limit"] = effort
    stated["wrist_1_joint"] = {"stall_torque": 20.0, "no_load_speed": 3.0}  # below its 28 N m
    problem, messages = load_warnings(ur5_problem(tmp_path, stated, name="stated.toml"))
    assert messages == []
    assert problem.robot.joints[2].drive.torque_limit_source is None
    assert problem.robot.joints[3].drive.torque_limit == urdf_efforts(ur5_file())["wrist_1_joint"]


def test_the_binding_line_says_where_the_cap_came_from(tmp_path, capsys):
    """The elbow's defaulted cap binds the rigid pointwise payload: the summary's bound-by
    line and the JSON binding name its origin. The same cap written in the table gives
    the same payload with its key path as the source; 10 % more cap carries more."""
    default = ur5_problem(tmp_path, ELBOW_ABOVE_EFFORT)
    result = dlcc.solve(load_warnings(default)[0])
    assert result.success
    assert result.binding["kind"] == "torque-limit" and result.binding["joint"] == 2
    assert result.binding["source"] == "URDF <limit effort>"
    assert "bound by  torque limit (URDF <limit effort>) of joints[2] (elbow_joint) at t =" in result.summary()
    code, out = cli.main(["solve", str(default), "--json", "-", "--sensitivities", "none"]), capsys.readouterr().out
    assert code == 0
    assert json.loads(out)["binding"]["source"] == "URDF <limit effort>"

    stated = copy.deepcopy(ELBOW_ABOVE_EFFORT)
    stated["elbow_joint"]["torque_limit"] = 150.0
    same = dlcc.solve(load_warnings(ur5_problem(tmp_path, stated, name="stated.toml"))[0])
    assert same.payload == pytest.approx(result.payload, rel=1e-12)
    assert same.binding["source"] == "robot.drives.elbow_joint.torque_limit"
    assert "bound by  torque limit of joints[2] (elbow_joint)" in same.summary()
    stated["elbow_joint"]["torque_limit"] = 165.0
    more = dlcc.solve(load_warnings(ur5_problem(tmp_path, stated, name="more.toml"))[0])
    assert more.payload > result.payload * 1.01


# ------------------------------------------------------------------ 2. "exact none" named
def rigid_two_link(no_load_speed: float) -> dict:
    rod = {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 1 / 12, 1 / 12, 0.0, 0.0, 0.0]}
    return {
        "problem": {"name": "too-fast", "gravity": [0.0, -9.81, 0.0]},
        "robot": {
            "joints": [
                {
                    "type": "revolute",
                    "a": 1.0,
                    "link": dict(rod),
                    "drive": {"stall_torque": 1.0e5, "no_load_speed": no_load_speed},
                },
                {"type": "revolute", "a": 1.0, "link": dict(rod), "drive": {"torque_limit": 1000.0}},
            ]
        },
        "trajectory": {"duration": 1.0, "start": [-1.5, 0.0], "goal": [0.0, 1.5]},
        "solver": {"method": "pointwise", "nodes": 51},
    }


def test_pointwise_infeasible_names_the_joint_the_limit_and_the_instant():
    """The quintic's speed peaks at 1.875 (1.5 rad) / 1 s = 2.8125 rad/s at t = T/2; joint 0's
    no-load speed is 1 rad/s and its stall torque so large that the torque term hardly
    counts: the worst violation is its line at t = 0.5 s, at the peak speed."""
    result = dlcc.solve(problem_from_dict(rigid_two_link(1.0)))
    assert result.status == "infeasible_without_payload" and not result.success
    violation = result.to_dict()["violation_without_payload"]
    assert (violation["kind"], violation["joint"]) == ("torque-speed", 0)
    assert violation["time_s"] == pytest.approx(0.5, abs=1e-12)
    assert violation["speed"] == pytest.approx(1.875 * 1.5, rel=1e-9)
    assert violation["no_load_speed"] == 1.0
    assert result.binding == {"kind": "torque-speed", "joint": 0, "time_s": violation["time_s"]}
    text = "torque-speed envelope of joints[0] at t = 0.5 s: motor speed 2.812 rad/s beyond its no-load speed 1 rad/s"
    assert text in violation["text"]
    assert any(text in line for line in result.summary().splitlines() if line.startswith("warning"))


def flatness_oracle(problem, pinocchio_model, t):
    """Exact tracking with no payload, from Pinocchio: ``theta = q + tau / k`` and
    ``u = J_r theta'' + tau`` (no friction, no damping), the time derivatives of the
    link torque by central differences. Returns (u, w) at the times ``t``, (K, n)."""
    trajectory = problem.trajectory
    q0, q1 = np.asarray(trajectory.start), np.asarray(trajectory.goal)
    duration = trajectory.duration
    model, data, _ = pinocchio_model(problem.robot, problem.gravity)
    pin = pytest.importorskip("pinocchio")

    def path(time_s):
        s = time_s / duration
        return (
            q0 + (q1 - q0) * (10 * s**3 - 15 * s**4 + 6 * s**5),
            (q1 - q0) * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration,
            (q1 - q0) * (60 * s - 180 * s**2 + 120 * s**3) / duration**2,
        )

    def tau(time_s):
        return np.array(pin.rnea(model, data, *path(time_s)))

    k = np.array([j.drive.stiffness for j in problem.robot.joints])
    jr = np.array([j.drive.rotor_inertia for j in problem.robot.joints])
    h = 1e-4
    u, w = [], []
    for time_s in np.atleast_1d(t):
        q, qd, qdd = path(time_s)
        tau_0, tau_p, tau_m = tau(time_s), tau(time_s + h), tau(time_s - h)
        w.append(qd + (tau_p - tau_m) / (2 * h) / k)
        u.append(jr * (qdd + (tau_p - 2 * tau_0 + tau_m) / h**2 / k) + tau_0)
    return np.array(u), np.array(w)


@pytest.mark.pinocchio
def test_exact_none_names_the_joint_the_limit_and_the_instant(tmp_path, capsys, pinocchio_model):
    """Joint 0 of the reference arm with tau_s = 200 N m and w_0 = 2.95 rad/s: exactly on the
    path its motor leaves the DC line with no payload (Pinocchio's flatness inverse says
    so), the 1 cm cube lets the arm carry a payload anyway. The summary's ``exact`` line
    and the JSON name the joint, the limit and the instant; the torque and motor speed
    they give are Pinocchio's at that instant, and it is where the line is left furthest."""
    data = tomllib.loads(TWO_LINK.read_text())
    data["robot"]["joints"][0]["drive"].update(stall_torque=200.0, no_load_speed=2.95)
    path = tmp_path / "slow_base.toml"
    path.write_text(tomli_w.dumps(data))
    problem = load_problem(path)
    code = cli.main(["solve", str(path), "--json", str(tmp_path / "r.json"), "--sensitivities", "none"])
    out = capsys.readouterr().out
    assert code == 0
    violation = json.loads((tmp_path / "r.json").read_text())["violation_without_payload"]
    assert (violation["kind"], violation["joint"]) == ("torque-speed", 0)
    exact = next(line for line in out.splitlines() if line.startswith("exact"))
    assert exact.startswith("exact     none: ")
    assert f"torque-speed envelope of joints[0] at t = {violation['time_s']:.4g} s: torque " in exact

    u, w = flatness_oracle(problem, pinocchio_model, [violation["time_s"]])
    assert violation["torque"] == pytest.approx(u[0, 0], rel=1e-5)
    assert violation["speed"] == pytest.approx(w[0, 0], rel=1e-6)
    line = u[:, 0] / 200.0 + w[:, 0] / 2.95 - 1.0
    assert line[0] > 0 and violation["excess"] == pytest.approx(line[0], rel=1e-4)
    t = np.linspace(0.0, problem.trajectory.duration, 1001)
    u, w = flatness_oracle(problem, pinocchio_model, t)
    excess = u[:, 0] / 200.0 + w[:, 0] / 2.95 - 1.0
    assert violation["excess"] >= 0.98 * excess.max()
    assert abs(violation["time_s"] - t[np.argmax(excess)]) < 0.02


# ------------------------------------------------------------------ 5. names and degrees
@pytest.mark.parametrize(
    "alias, meant",
    [
        ("base_joint", "shoulder_pan_joint"),
        ("base", "shoulder_pan_joint"),
        ("shoulder_joint", "shoulder_lift_joint"),
        ("elbow", "elbow_joint"),
        ("wrist1", "wrist_1_joint"),
        ("wrist_2", "wrist_2_joint"),
        ("Wrist 3", "wrist_3_joint"),
        ("shouldr_pan_joint", "shoulder_pan_joint"),
    ],
)
def test_a_drive_name_suggests_by_meaning_and_lists_the_chain(tmp_path, alias, meant):
    """UR names its axes base, shoulder, elbow, wrist 1-3 (the UR5 chain in this order, from
    its URDF): an alias suggests the joint meant, a misspelling the closest name, and
    the message lists the chain's joints."""
    drives = {alias: {"torque_limit": 100.0}}
    with pytest.raises(ProblemError) as error:
        load_problem(ur5_problem(tmp_path, drives))
    message = str(error.value)
    assert re.search(rf"robot\.drives\.\"?{re.escape(alias)}\"?: no joint of that name in ur5_robot\.urdf", message)
    assert f"did you mean '{meant}'" in message
    assert f"(chain joints: {', '.join(UR_JOINTS)})" in message


def test_a_three_joint_chain_suggests_by_position(tmp_path):
    """No joint of the test URDF (j1, j2, j3) is named for the base or the wrist: the base is
    the first joint, the wrist of a short chain its last."""
    fold = Path(__file__).resolve().parent / "data" / "fold_lump.urdf"
    (tmp_path / "fold_lump.urdf").write_bytes(fold.read_bytes())
    for alias, meant in (("base_joint", "j1"), ("wrist", "j3")):
        data = {
            "problem": {"name": "fold", "gravity": [0.0, 0.0, -9.81]},
            "robot": {"urdf": "fold_lump.urdf", "tip": "tcp", "drives": {alias: STRONG}},
            "trajectory": {"duration": 1.0, "start": [0.0, 0.0, 0.0], "goal": [0.1, 0.0, 0.1]},
        }
        with pytest.raises(ProblemError, match=rf"did you mean '{meant}' .*\(chain joints: j1, j2, j3\)"):
            problem_from_dict(data, source=str(tmp_path / "fold.toml"))


@pytest.mark.parametrize("goal, hint", [(90.0, True), (-90.0, True), (1000.0, False)])
def test_a_goal_outside_its_urdf_limit_asks_whether_degrees_were_meant(tmp_path, goal, hint):
    """The elbow's URDF limit is [-pi, pi]: 90 (as degrees, 1.571 rad) would fit, 1000
    (17.45 rad) would not."""
    trajectory = {
        "duration": 2.0,
        "space": "joint",
        "start": [0.0, -1.0, 1.0, -1.5708, -1.5708, 0.0],
        "goal": [0.0, -1.0, goal, -1.5708, -1.5708, 0.0],
    }
    with pytest.raises(ProblemError) as error:
        load_problem(ur5_problem(tmp_path, ELBOW_ABOVE_EFFORT, trajectory))
    message = str(error.value)
    assert "trajectory.goal[2]: outside the URDF <limit> of elbow_joint" in message
    assert ("(degrees meant?)" in message) is hint


# ------------------------------------------------------------------ 4. sweep wording, keys, budget
def test_grid_values_are_written_as_the_grid_states_them():
    """numpy.linspace(0.6, 1.8, 7) holds 1.2000000000000002; the grid holds the decimals the
    end points are written with, or as many as a step that does not terminate needs."""
    assert any(
        repr(float(v)) not in ("0.6", "0.8", "1.0", "1.2", "1.4", "1.6", "1.8") for v in np.linspace(0.6, 1.8, 7)
    )
    assert grid("0.6", "1.8", 7) == [0.6, 0.8, 1.0, 1.2, 1.4, 1.6, 1.8]
    assert grid("0.005", "0.02", 16)[4] == 0.009
    assert grid("1e4", "5e4", 5) == [1e4, 2e4, 3e4, 4e4, 5e4]
    assert grid("0", "1", 4) == [0.0, 0.333333333333, 0.666666666667, 1.0]
    assert grid("2.50", "2.50", 1) == [2.5]
    with pytest.raises(ValueError):
        grid("a", "1", 3)


def rigid_sweep_problem(tmp_path) -> Path:
    data = rigid_two_link(8.0)
    data["robot"]["joints"][0]["drive"] = {"torque_limit": 1000.0}
    data["robot"]["joints"][1]["drive"] = {"torque_limit": 20.0}
    data["solver"]["nodes"] = 21
    path = tmp_path / "rigid.toml"
    path.write_text(tomli_w.dumps(data))
    return path


def test_a_cli_sweep_writes_and_resumes_the_grid_values(tmp_path, capsys):
    """``--vary trajectory.duration=0.8:2.0:7``: the CSV cells read 1.4, not
    1.4000000000000001, that is the duration solved, and the run again keeps every row."""
    path, out = rigid_sweep_problem(tmp_path), tmp_path / "T.csv"
    args = ["sweep", str(path), "--vary", "trajectory.duration=0.8:2.0:7", "--out", str(out)]
    assert cli.main(args) == 0
    cells = [line.split(",")[0] for line in out.read_text().splitlines()[1:]]
    assert sorted(cells, key=float) == ["0.8", "1.0", "1.2", "1.4", "1.6", "1.8", "2.0"]
    assert capsys.readouterr().out.strip() == f"sweep: 7 points: 7 solved, 0 failed; rows in {out}"
    assert cli.main(args) == 0
    assert capsys.readouterr().out.strip() == (
        f"sweep: 7 points: 0 solved, 0 failed in this run, 7 kept from {out} (7 solved, 0 failed)"
    )


def test_the_summary_counts_points_by_status():
    """Stopped by the time limit, or not started within it: "not solved (time limit)",
    apart from the failures, which are counted per status."""

    def row(success, status):
        return {"success": success, "status": status}

    rows = SweepRows(
        [
            row(True, "Solve_Succeeded"),
            row(True, "exact_tracking"),
            row(False, "verification_failed"),
            row(False, "Infeasible_Problem_Detected"),
            row(False, "Infeasible_Problem_Detected"),
            row(False, "time_limit"),
        ],
        total=8,
    )
    assert summary(rows) == (
        "sweep: 8 points: 2 solved, 3 failed (Infeasible_Problem_Detected: 2, "
        "verification_failed), 3 not solved (time limit); run again to resume"
    )
    kept = SweepRows([row(True, "ok"), row(False, "time_limit"), row(False, "unbounded")], kept=[0])
    assert summary(kept, "rp.csv") == (
        "sweep: 3 points: 0 solved, 1 failed (unbounded), 1 not solved "
        "(time limit) in this run, 1 kept from rp.csv (1 solved, 0 failed); "
        "run again to resume"
    )


CALLS: list = []


def sleepy_solve(problem, method=None, initial_guess=None, max_time=None, **options):
    """Takes 0.4 s; records when it was called and the budget it was given."""
    CALLS.append((time.monotonic(), max_time))
    time.sleep(0.4)
    return {
        "payload": 1.0,
        "success": True,
        "status": "Solve_Succeeded",
        "binding": {"kind": None, "joint": None, "time_s": None},
        "iterations": 1,
    }


def test_the_sweep_budget_holds(tmp_path):
    """max_time = 2 s over ten points of 0.4 s: the sweep ends within its budget, starts no
    point it cannot finish, gives each what is left less a stopped solve's grace, and
    counts the rest as not solved (time limit)."""
    problem = load_problem(rigid_sweep_problem(tmp_path))
    CALLS.clear()
    start = time.monotonic()
    rows = sweep(problem, {"trajectory.duration": grid("1.0", "1.9", 10)}, solve_fn=sleepy_solve, max_time=2.0)
    elapsed = time.monotonic() - start
    assert elapsed <= 2.0
    assert 2 <= len(rows) < 10 and rows.total == 10
    deadline = CALLS[0][0] + 2.0  # the sweep's deadline is no later than its first call's + 2 s
    for called, budget in CALLS:
        assert budget is not None and called + 1.1 * budget + 0.5 <= deadline + 0.01
    assert summary(rows).endswith(
        f"{len(rows)} solved, 0 failed, {10 - len(rows)} not solved (time limit); run again to resume"
    )


def test_a_real_sweep_keeps_its_budget(tmp_path):
    """Verified collocation solves of the reference problem against a 3 s budget."""
    start = time.monotonic()
    rows = sweep(load_problem(TWO_LINK), {"constraints.deflection": grid("0.005", "0.02", 6)}, max_time=3.0)
    elapsed = time.monotonic() - start
    assert elapsed <= 3.0 * 1.03
    assert all(row["status"] != "time_limit" or not row["success"] for row in rows)


def test_ctrl_c_ends_a_parallel_sweep_with_one_line(tmp_path):
    """The terminal's Ctrl-C reaches the whole process group: the workers ignore it, the
    parent ends them, and stderr holds ``error: interrupted`` and nothing else."""
    out = tmp_path / "rp.csv"
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    proc = subprocess.Popen(
        [
            sys.executable,
            "-m",
            "dlcc",
            "sweep",
            str(TWO_LINK),
            "--vary",
            "constraints.deflection=0.005:0.02:8",
            "--workers",
            "2",
            "--out",
            str(out),
        ],
        cwd=ROOT,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        start_new_session=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    waited = time.monotonic()
    while not out.exists() and time.monotonic() - waited < 60:  # the header: workers start now
        time.sleep(0.05)
    time.sleep(1.5)
    os.killpg(proc.pid, signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.decode().splitlines() == ["error: interrupted"]


# ------------------------------------------------------------------ 3. warm starts
def cold_record(result, iterations: int):
    """``result`` as a warm start whose chain's cold start took ``iterations`` IPOPT iterations."""
    guess = dlcc.DLCCResult(result)
    guess["_collocation"] = {**result["_collocation"], "cold_iterations": iterations}
    return guess


def small_problem(scheme: str):
    """The reference problem; for Hermite-Simpson with rigid joints (its elastic NLP refines
    to some 450 intervals), on 40 intervals."""
    problem = load_problem(TWO_LINK)
    if scheme == "flat":
        return problem
    return problem.with_values(
        {
            "solver.scheme": scheme,
            "solver.nodes": 40,
            "robot.joints[0].drive.stiffness": None,
            "robot.joints[1].drive.stiffness": None,
        }
    )


@pytest.mark.parametrize("scheme", ["flat", "hermite-simpson"])
def test_a_warm_start_that_goes_badly_falls_back_to_the_cold_start(scheme):
    """A warm start allowed 2 IPOPT iterations (the record says the cold start took 2) is
    abandoned: the result is the cold solve's, said so in its warnings, and its
    iteration count includes the abandoned attempt."""
    problem = small_problem(scheme)
    first = dlcc.solve(problem, sensitivities=False)
    variant = problem.with_values({"constraints.deflection": 0.02})
    cold = dlcc.solve(variant, sensitivities=False)
    warm = dlcc.solve(variant, initial_guess=cold_record(first, 2), sensitivities=False)
    assert cold.success and warm.success
    assert warm.payload == pytest.approx(cold.payload, rel=1e-9)
    record = warm.extra["warm_start"]
    assert record["allowance"] == 2 and record["iterations"] == 3
    assert "passed the 2 IPOPT iterations of a cold solve" in record["abandoned"]
    assert warm.iterations == cold.iterations + 3
    assert warm.warnings[0].startswith("initial_guess: the warm start was abandoned after 3 IPOPT iterations")


def test_a_warm_start_whose_nlp_fails_falls_back_to_the_cold_start():
    """A guess that is not a number: IPOPT stops at once, the cold start solves."""
    problem = small_problem("hermite-simpson")
    first = dlcc.solve(problem, sensitivities=False)
    broken = dlcc.DLCCResult(first)
    broken["_collocation"] = {**first["_collocation"], "z": np.full_like(first["_collocation"]["z"], np.nan)}
    result = dlcc.solve(problem, initial_guess=broken, sensitivities=False)
    assert result.success and result.payload == pytest.approx(first.payload, rel=1e-9)
    assert "IPOPT stopped with" in result.extra["warm_start"]["abandoned"]


def abandoning_solve(problem, method=None, initial_guess=None, **options):
    """Records whether it got a warm start; a warm start is always abandoned."""
    CALLS.append(initial_guess is not None)
    return {
        "payload": 1.0,
        "success": True,
        "status": "Solve_Succeeded",
        "iterations": 1,
        "binding": {},
        "extra": {"warm_start": {"abandoned": "test"} if initial_guess else {}},
    }


def slow_warm_solve(problem, method=None, initial_guess=None, **options):
    """Records whether it got a warm start; a warm start takes 0.3 s, a cold one no time."""
    CALLS.append(initial_guess is not None)
    if initial_guess is not None:
        time.sleep(0.3)
    return {"payload": 1.0, "success": True, "status": "Solve_Succeeded", "iterations": 1, "binding": {}, "extra": {}}


@pytest.mark.parametrize("solve_fn", [abandoning_solve, slow_warm_solve])
def test_a_sweep_stops_warm_starting_after_two_bad_warm_starts(tmp_path, solve_fn):
    """Abandoned by the solver, or slower than the cold start: after two, a worker solves cold."""
    CALLS.clear()
    sweep(
        load_problem(rigid_sweep_problem(tmp_path)), {"trajectory.duration": grid("1.0", "1.5", 6)}, solve_fn=solve_fn
    )
    assert CALLS == [False, True, True, False, False, False]


@pytest.mark.slow
def test_a_warm_start_on_the_ur5_is_no_slower_than_a_cold_solve():
    """dlcc.solve(problem at T = 1.2 s, initial_guess = the solve at 1.0 s) on the shipped
    UR5 problem (issue 36: 958.6 s warm against 72.7 s cold on a UR10): the re-timed
    warm start takes no more IPOPT iterations and no more time (10 % and 1 s of margin
    for a loaded machine) than the cold solve, and finds the same payload."""
    ur5_file()
    problem = load_problem(UR5)
    first = dlcc.solve(problem.with_values({"trajectory.duration": 1.0}), sensitivities=False)
    variant = problem.with_values({"trajectory.duration": 1.2})
    dlcc.solve(variant, sensitivities=False)  # both timed with the NLP built
    start = time.perf_counter()
    cold = dlcc.solve(variant, sensitivities=False)
    cold_s = time.perf_counter() - start
    start = time.perf_counter()
    warm = dlcc.solve(variant, initial_guess=first, sensitivities=False)
    warm_s = time.perf_counter() - start
    assert cold.success and warm.success
    assert warm.payload == pytest.approx(cold.payload, rel=1e-4)
    assert warm.extra["warm_start"]["abandoned"] is None
    assert warm.iterations <= cold.iterations
    assert warm_s <= 1.1 * cold_s + 1.0


# ------------------------------------------------------------------ 3. study progress
def test_a_study_reports_each_evaluation():
    events = []
    result = dlcc.fastest(load_problem(TWO_LINK), 0.3, method="pointwise", progress=events.append)
    shown = [e for e in events if e["stage"] == "evaluation"]
    assert [(e["value"], e["payload_kg"], e["carries"]) for e in shown] == [
        (row["duration_s"], row["payload_kg"], row["carries"]) for row in result.evaluations
    ]
    assert all(e["label"] == "T" and e["time_s"] >= 0 for e in shown)


class Terminal:
    """A stderr that says it is a terminal (the progress goes to a copy of file descriptor 2)."""

    def isatty(self):
        return True

    def write(self, text):
        sys.__stderr__.write(text)

    def flush(self):
        pass


def test_a_study_shows_its_progress_on_a_terminal(tmp_path, capfd, monkeypatch):
    """``dlcc fastest`` on a terminal: one line per evaluated duration with its payload and
    time (shown at once here: no 2 s delay), as many as the JSON's evaluations."""
    monkeypatch.setattr(cli, "PROGRESS_DELAY_S", 0.0)
    monkeypatch.setattr(sys, "stderr", Terminal())
    out = tmp_path / "fastest.json"
    code = cli.main(["fastest", str(TWO_LINK), "--payload", "0.3", "--method", "pointwise", "--json", str(out)])
    assert code == 0
    shown = re.findall(
        r"T = ([0-9.]+) s: payload ([0-9.]+) kg, (carries|does not carry) 0\.3 kg "
        r"\([0-9.]+ s\)",
        capfd.readouterr().err,
    )
    evaluations = json.loads(out.read_text())["evaluations"]
    assert len(shown) == len(evaluations) > 0
    for (duration, payload, carries), row in zip(shown, evaluations):
        assert float(duration) == pytest.approx(row["duration_s"], rel=1e-5)
        assert float(payload) == pytest.approx(row["payload_kg"], rel=1e-5)
        assert (carries == "carries") is row["carries"]


# ------------------------------------------------------------------ 6. docs and figures
def test_problem_from_dict_documents_its_dict_with_an_example_that_runs():
    import doctest

    from dlcc.problem import core

    doc = core.problem_from_dict.__doc__
    for key in (
        '"problem"',
        '"robot"',
        '"trajectory"',
        '"payload"',
        '"constraints"',
        '"solver"',
        "stall_torque",
        "no_load_speed",
        "m/s^2",
        "kg m^2",
        "Examples",
    ):
        assert key in doc, key
    finder = doctest.DocTestFinder()
    runner = doctest.DocTestRunner(optionflags=doctest.ELLIPSIS)
    for test in finder.find(
        core.problem_from_dict, "problem_from_dict", globs={"problem_from_dict": problem_from_dict}
    ):
        runner.run(test)
    outcome = runner.summarize(verbose=False)
    assert outcome.attempted >= 3 and outcome.failed == 0


README = ROOT / "README.md"
BLOCK_MARKER = re.compile(
    r"<!-- real output: (?P<command>.+?) -->\s*```[a-z]*\n(?P<block>.*?)```\s*"
    r"<!-- /real output -->",
    re.S,
)


def readme_output_blocks() -> list:
    """``(command, block)`` of the README's outputs said to be real.

    Between ``<!-- real output: dlcc ... -->`` and ``<!-- /real output -->`` markers; without
    markers, the first code block after the line that says "real output", with the command
    in the last backquotes before it.
    """
    text = README.read_text()
    found = [(m.group("command"), m.group("block")) for m in BLOCK_MARKER.finditer(text)]
    if found:
        return found
    start = text.index("real output")
    line_start = text.rfind("\n", 0, start) + 1
    commands = re.findall(r"`(dlcc [^`]+)`", " ".join(text[:start].split("\n")[-8:]))
    block = re.search(r"```[a-z]*\n(.*?)```", text[line_start:], re.S).group(1)
    return [(" ".join(commands[-1].split()), block)]


def test_the_readme_output_is_what_the_command_prints(capsys, monkeypatch):
    """The README's real-output block shows the payload the command it names prints."""
    monkeypatch.chdir(ROOT)
    blocks = readme_output_blocks()
    assert blocks
    for command, block in blocks:
        argv = command.split()
        assert argv[0] == "dlcc", command
        code = cli.main(argv[1:])
        printed = capsys.readouterr().out.splitlines()
        assert code == 0, command
        payload = [line for line in block.splitlines() if line.startswith("payload")]
        assert payload, block
        assert payload[0] in printed, (
            f"{command}: the README says {payload[0]!r}, the run "
            f"{next((line for line in printed if line.startswith('payload')), None)!r}"
        )


def synthetic_result(n: int, binding: dict) -> dlcc.DLCCResult:
    t = np.linspace(0.0, 1.0, 51)
    wave = np.outer(np.sin(np.pi * t), np.arange(1, n + 1))
    return dlcc.DLCCResult(
        payload=18.4054,
        success=True,
        status="Solve_Succeeded",
        method="collocation",
        binding=binding,
        joint_labels=None,
        trajectory={
            "t": t,
            "q": wave,
            "theta": wave,
            "u": 100 * wave,
            "upper": 150 + 0 * wave,
            "lower": -150 + 0 * wave,
            "tool": np.zeros((t.size, 3)),
            "tool_desired": np.zeros((t.size, 3)),
        },
    )


def extent(artist, renderer):
    return artist.get_window_extent(renderer)


def test_a_long_title_and_long_joint_names_fit_the_result_figure(tmp_path):
    """The UR5's joint names and a torque cap from the URDF: the title stays on the figure
    and no torque panel's axis label runs into its neighbour's."""
    problem = load_warnings(ur5_problem(tmp_path, ELBOW_ABOVE_EFFORT))[0]
    binding = {"kind": "torque-limit", "joint": 2, "time_s": 0.1, "source": "URDF <limit effort>"}
    fig = plots.plot_result(synthetic_result(problem.n, binding), problem)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    title = extent(fig._suptitle, renderer)
    assert "(URDF <limit effort>)" in " ".join(fig._suptitle.get_text().split())
    assert title.x0 >= 0 and title.x1 <= fig.bbox.x1 and title.y1 <= fig.bbox.y1
    labels = [extent(ax.yaxis.label, renderer) for ax in fig.axes[1 : 1 + problem.n]]
    for upper, lower in zip(labels[:-1], labels[1:]):
        assert lower.y1 <= upper.y0, (upper, lower)  # the label below ends before the next
    for ax, box in zip(fig.axes[1 : 1 + problem.n], labels):
        frame = extent(ax, renderer)
        assert frame.y0 - 2 <= box.y0 and box.y1 <= frame.y1 + 2


def test_the_tornado_chart_keeps_its_title_and_note_on_the_figure():
    """Key paths of a URDF robot push the axes right; the title is wrapped to the axes and
    the note on undefined elasticities goes on its own line, inside the figure."""
    keys = [f"robot.drives.{name}.{field}" for name in UR_JOINTS for field in ("stall_torque", "no_load_speed")]
    result = {
        "problem": "ur10-pick-and-place-with-a-long-name",
        "method": "collocation",
        "payload_kg": 17.15,
        "success": True,
        "binding": {"kind": "torque-limit", "joint": 2, "time_s": 0.0, "source": "URDF <limit effort>"},
        "joint_labels": [f"joints[{i}] ({name})" for i, name in enumerate(UR_JOINTS)],
        "elasticities": {
            **{key: 1.0 / (i + 1) for i, key in enumerate(keys)},
            "payload.tool[0]": None,
            "payload.tool[1]": None,
        },
    }
    result["sensitivities"] = dict(result["elasticities"])
    fig = plots.plot_sensitivities(result)
    fig.canvas.draw()
    renderer = fig.canvas.get_renderer()
    ax = fig.axes[0]
    assert ax.get_xlabel().endswith("\n2 undefined (null) not drawn")
    for artist in (ax.title, ax.xaxis.label):
        box = extent(artist, renderer)
        assert box.x0 >= 0 and box.x1 <= fig.bbox.x1 and box.y0 >= 0 and box.y1 <= fig.bbox.y1, artist.get_text()
    assert "torque limit (URDF <limit effort>) of joints[2] (elbow_joint)" in " ".join(ax.get_title().split())


def test_the_command_lines_tornado_chart_draws_the_largest_and_counts_the_rest(tmp_path):
    """85 defined elasticities (a data-sheet UR5 has as many): dlcc plot draws the 30 largest
    |elasticity|, in order, and its x label says how many it left out; the figure keeps its
    height of 30 bars."""
    elasticities = {f"robot.drives.j{i}.gear.ratio": (-1) ** i * 2.0**-i for i in range(85)}
    entry = {
        "problem": "many",
        "method": "collocation",
        "payload_kg": 1.0,
        "success": True,
        "binding": {"kind": "cube", "joint": None, "time_s": 0.1},
        "elasticities": elasticities,
        "sensitivities": dict(elasticities),
    }
    path = tmp_path / "r.json"
    path.write_text(json.dumps(entry))
    fig = plots.plot_file(path, kind="sensitivities")
    ax = fig.axes[0]
    drawn = [t.get_text() for t in ax.get_yticklabels()]
    assert drawn == [f"robot.drives.j{i}.gear.ratio" for i in range(plots.TORNADO_TOP)]
    assert "the 30 largest of 85 drawn" in ax.get_xlabel()
    assert fig.get_figheight() < 0.32 * 40
