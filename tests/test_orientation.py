"""Tests of the tool-orientation bound (DESIGN section 13, ``constraints.orientation``).

Oracles: numeric Pinocchio built by its own URDF parser (the tool frame's rotation,
and the tool's angle along solved motions of the UR5 and the Panda against the
desired frames of the planned joints, both from Pinocchio's forward kinematics);
closed forms (a rotation's angle, the planar arm's tool angle ``q1 + q2 + q3``);
finite differences of solved payloads (dm*/dtheta_p from the multipliers); the
limits of the bound (exact tracking as theta_p and R_p go to 0, the free payload
as it grows, monotonicity in between).
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest

import dlcc
from dlcc.model import build_model
from dlcc.model.chain import rpy_rotation
from dlcc.model.orientation import angles, frame_jacobian, mobility, tool_angles, tool_rotations
from dlcc.model.urdf import robot_data_dir
from dlcc.problem import ProblemError, ProblemWarning, load_problem, problem_from_dict
from dlcc.trajectory import build_path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"


def axis_angle(axis, angle):
    """Rodrigues' rotation, written out here."""
    k = np.asarray(axis, dtype=float) / np.linalg.norm(axis)
    kx = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + math.sin(angle) * kx + (1 - math.cos(angle)) * kx @ kx


def link(a, mass=1.0):
    return {"mass": mass, "com": [-a / 2, 0.0, 0.0], "inertia": [0.0, mass * a * a / 12, mass * a * a / 12, 0, 0, 0]}


def three_link(orientation=None, deflection=0.01, scheme="flat", nodes=40, elastic=True, **solver):
    """A planar 3R arm in a vertical plane on a joint-space path; the tool's angle to its
    desired frame is ``|q1 + q2 + q3 - (q1 + q2 + q3)_planned|`` (closed form)."""
    drives = [(60.0, 8.0), (30.0, 10.0), (10.0, 10.0)]
    joints = []
    for a, (ts, w0), mass in zip((0.6, 0.5, 0.2), drives, (1.0, 1.0, 0.5)):
        drive = {"rotor_inertia": 0.05, "stall_torque": ts, "no_load_speed": w0}
        if elastic:
            drive["stiffness"] = 2000.0
        joints.append(
            {
                "type": "revolute",
                "a": a,
                "alpha": 0.0,
                "d": 0.0,
                "limits": [-3.1416, 3.1416],
                "link": link(a, mass),
                "drive": drive,
            }
        )
    data = {
        "problem": {"name": "three-link", "gravity": [0.0, -9.81, 0.0]},
        "robot": {"joints": joints},
        "trajectory": {"duration": 1.0, "space": "joint", "start": [-1.5708, 0.0, 0.0], "goal": [0.0, 1.5708, -1.0]},
        "constraints": {"deflection": deflection, "settle": True},
        "solver": {"method": "collocation", "mode": "tracking", "nodes": nodes, "scheme": scheme, **solver},
    }
    if orientation is not None:
        data["constraints"]["orientation"] = orientation
    return problem_from_dict(data)


def orientation_warnings(problem_or_path) -> list:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        if isinstance(problem_or_path, dict):
            problem_from_dict(problem_or_path)
        else:
            load_problem(problem_or_path)
    return [
        str(w.message)
        for w in caught
        if issubclass(w.category, ProblemWarning) and "constraints.orientation" in str(w.message)
    ]


# ------------------------------------------------------------------ closed forms
def test_angle_of_a_rotation():
    rng = np.random.default_rng(3)
    for angle in (0.0, 1e-9, 1e-4, 0.3, 2.0, math.pi - 1e-6):
        base = axis_angle(rng.normal(size=3), rng.uniform(0, math.pi))
        turned = base @ axis_angle(rng.normal(size=3), angle)
        assert angles(base[None], turned[None])[0] == pytest.approx(angle, abs=1e-12)


def test_planar_tool_angle_is_the_joint_sum():
    problem = three_link(0.05)
    model = build_model(problem)
    q = np.random.default_rng(0).uniform(-2, 2, (20, 3))
    reference = np.zeros(3)
    desired = tool_rotations(model, np.tile(reference, (20, 1)))
    turn = np.abs(np.angle(np.exp(1j * q.sum(axis=1))))
    assert tool_angles(model, q, desired) == pytest.approx(turn, abs=1e-12)


def test_frame_jacobian_matches_the_model():
    """The numeric geometric Jacobian (the free-tool check) against CasADi's derivatives."""
    problem = load_problem(PROBLEMS / "puma560.toml")
    model = build_model(problem)
    q = np.random.default_rng(1).uniform(-1, 1, 6)
    jac = frame_jacobian(model.chain, model.tool, q)
    assert jac[:3] == pytest.approx(np.asarray(model.tool_jacobian(q)), abs=1e-12)
    h = 1e-6
    for i in range(6):
        step = np.zeros(6)
        step[i] = h
        rate = (tool_rotations(model, [q + step])[0] - tool_rotations(model, [q - step])[0]) / (2 * h)
        omega = rate @ tool_rotations(model, [q])[0].T
        assert jac[3:, i] == pytest.approx([omega[2, 1], omega[0, 2], omega[1, 0]], abs=1e-8)


# ------------------------------------------------------------------ reading the keys
def test_reading_the_keys():
    problem = three_link(0.02)
    assert problem.constraints.orientation == 0.02
    assert three_link().constraints.orientation is None
    assert problem.with_values({"constraints.orientation": 0.0}).constraints.orientation == 0.0
    for value, words in ((-0.1, "must be >= 0"), (5.0, "at most pi"), ("0.1", "expected a number")):
        with pytest.raises(ProblemError) as info:
            problem.with_values({"constraints.orientation": value})
        text = str(info.value)
        assert "constraints.orientation" in text and words in text and "\n" not in text
    with pytest.raises(ProblemError) as info:
        problem.with_values({"trajectory.orientation": "start"})
    assert "trajectory.orientation" in str(info.value) and 'space = "task"' in str(info.value)


def task_problem(orientation=None, frame=None):
    """The shipped UR5 on a 10 cm line in task space."""
    problem = load_problem(PROBLEMS / "ur5.toml")
    start = build_path(problem).tool_desired(0.0)
    values = {
        "trajectory.start": None,
        "trajectory.goal": None,
        "trajectory.space": "task",
        "trajectory.shape": "line",
        "trajectory.from": list(start),
        "trajectory.to": list(start + [0.0, 0.1, 0.0]),
        "trajectory.ik_seed": [0.6, -1.2, 1.2, -1.5708, -1.5708, 0.0],
        "constraints.orientation": orientation,
        "trajectory.orientation": frame,
    }
    return problem.with_values(values)


def test_task_path_frames():
    """A task path holds its frame: the start pose's, or rpy in the world frame; bad values
    are one line."""
    robot_data_dir("tests")
    held = task_problem(0.01)
    path = build_path(held)
    model = build_model(held)
    t = np.linspace(0.0, held.trajectory.duration, 41)
    q = path.evaluate(t)[0]
    start = tool_rotations(model, q[:1])[0]
    assert path.rotation_desired(t) == pytest.approx(np.tile(start, (41, 1, 1)), abs=1e-15)
    assert tool_angles(model, q, path.rotation_desired(t)).max() < 1e-9
    free = build_path(task_problem())
    assert tool_angles(model, free.evaluate(t)[0], free.rotation_desired(t)).max() > 1e-3
    rpy = (math.pi, 0.0, 0.3)
    turned = task_problem(0.01, {"rpy": list(rpy)})
    q = build_path(turned).evaluate(t)[0]
    frames = np.tile(rpy_rotation(rpy), (41, 1, 1))
    assert tool_angles(model, q, frames).max() < 1e-9
    for frame, words in (
        ({"rpy": [0.0, 1.0]}, "expected 3 numbers"),
        ({"xyz": [0, 0, 0]}, "unknown key"),
        ("end", 'must be "start"'),
    ):
        with pytest.raises(ProblemError) as info:
            task_problem(0.01, frame)
        assert "trajectory.orientation" in str(info.value) and words in str(info.value)
        assert "\n" not in str(info.value)


# ------------------------------------------------------------------ the free-tool warning
def test_free_tool_warning():
    robot_data_dir("tests")
    problem = load_problem(PROBLEMS / "ur5.toml")
    data = {**problem.data, "constraints": {"deflection": 0.002}}
    data["robot"] = {**data["robot"], "urdf": str(Path(problem.robot.urdf_path))}
    found = orientation_warnings(data)
    assert len(found) == 1 and "constraints.orientation" in found[0] and "\n" not in found[0]
    assert not orientation_warnings({**data, "constraints": {"deflection": 0.002, "orientation": 0.01}})
    # the tool's orientation follows from its position: a planar arm, a spatial 3R arm
    assert not orientation_warnings(PROBLEMS / "two_link_elastic.toml")
    puma = load_problem(PROBLEMS / "puma560.toml")
    spatial = {
        **puma.data,
        "robot": {"joints": puma.data["robot"]["joints"][:3]},
        "trajectory": {"duration": 1.0, "space": "joint", "start": [0.0] * 3, "goal": [0.1] * 3},
        "constraints": {"deflection": 0.005},
    }
    assert mobility(build_model(problem_from_dict(spatial)).chain, (0, 0, 0), [None] * 3) == (3, 3)
    assert not orientation_warnings(spatial)
    for name in ("ur5", "panda", "puma560"):
        assert not orientation_warnings(PROBLEMS / f"{name}.toml"), name
        assert load_problem(PROBLEMS / f"{name}.toml").constraints.orientation > 0


# ------------------------------------------------------------------ solves on the planar arm
def test_free_orientation_builds_no_rows():
    """Without constraints.orientation the NLP is today's: no orientation row, no sensitivity."""
    result = dlcc.solve(three_link(nodes=20))
    assert result.success
    assert "constraints.orientation" not in result.sensitivities
    assert "orientation_bound_rad" not in result.verification
    assert "tool_angle" not in result.trajectory


def test_bound_holds_and_sensitivity_matches_differences():
    """theta_p = 0.05 rad: the re-integrated tool angle keeps the bound, the planned one in
    closed form (q1 + q2 + q3 against the planned sum) too, and dm*/dtheta_p from the
    multipliers matches central differences of solved payloads."""
    theta, h = 0.05, 0.004
    problem = three_link(theta, nodes=24)
    result = dlcc.solve(problem)
    assert result.success, result.status
    ver = result.verification
    assert ver["max_orientation_angle_rad"] <= theta * (1 + problem.solver.cube_tolerance)
    assert ver["max_orientation_violation_rad"] == pytest.approx(
        max(0.0, ver["max_orientation_angle_rad"] - theta), abs=1e-15
    )
    traj = result.trajectory
    planned = np.asarray(build_path(problem).evaluate(traj["t"])[0]).sum(axis=1)
    closed = np.abs(traj["q"].sum(axis=1) - planned)
    assert closed.max() <= theta * (1 + problem.solver.cube_tolerance)
    assert traj["tool_angle"] == pytest.approx(closed, abs=1e-10)
    slope = result.sensitivities["constraints.orientation"]
    up = dlcc.solve(three_link(theta + h, nodes=24)).payload
    down = dlcc.solve(three_link(theta - h, nodes=24)).payload
    assert slope > 0
    assert slope == pytest.approx((up - down) / (2 * h), rel=0.05)
    assert "tool angle" in result.summary()


@pytest.mark.slow
def test_limits_of_the_bound():
    """theta_p -> 0 with R_p -> 0 gives the exact-tracking payload (R_p -> 0 alone does not on
    this redundant arm: the tool may turn); a tight bound lies between exact tracking and the
    free orientation; m* is non-decreasing in theta_p."""
    exact = dlcc.solve(three_link(None, deflection=0.0))
    assert exact.status == "exact_tracking"
    excess = []
    for small in (1e-3, 1e-4, 1e-5):
        tiny = dlcc.solve(three_link(small, deflection=small), sensitivities=False)
        assert tiny.success, tiny.status
        excess.append(tiny.payload / exact.payload - 1)
    assert excess[0] > excess[1] > excess[2] > -1e-4, excess
    assert excess[2] < 0.01
    turning = dlcc.solve(three_link(None, deflection=1e-5), sensitivities=False)
    assert turning.payload > 1.2 * exact.payload
    payloads = []
    for theta in (0.0, 0.01, 0.05, 0.2, None):
        result = dlcc.solve(three_link(theta))
        assert result.success, (theta, result.status)
        payloads.append(result.payload)
    assert np.all(np.diff(payloads) >= -1e-4 * payloads[-1]), payloads
    assert exact.payload < payloads[1] < payloads[-1]
    assert payloads[-1] - payloads[1] > 0.1 * (payloads[-1] - exact.payload)


def test_schemes_agree():
    """Flat, Hermite-Simpson and Radau give the same bounded payload (the rigid arm, each on a
    mesh that resolves it)."""
    payloads = {}
    for scheme, nodes in (("flat", 30), ("hermite-simpson", 120), ("radau", 60)):
        result = dlcc.solve(three_link(0.05, scheme=scheme, nodes=nodes, elastic=False))
        assert result.success, (scheme, result.status)
        assert result.verification["max_orientation_angle_rad"] <= 0.05 * 1.02
        payloads[scheme] = result.payload
    assert payloads["hermite-simpson"] == pytest.approx(payloads["flat"], rel=2e-3)
    assert payloads["radau"] == pytest.approx(payloads["flat"], rel=2e-3)


def test_point_to_point_keeps_the_bound():
    """Point-to-point with the bound: the tool's frame stays within theta_p of the planned
    frames (closed form) and the payload is at least the tracking one's."""
    theta = 0.05
    coarse = {"solver.refine": False}
    result = dlcc.solve(three_link(theta, nodes=16, mode="point-to-point", elastic=False).with_values(coarse))
    tracking = dlcc.solve(three_link(theta, nodes=16, elastic=False).with_values(coarse))
    assert result.success, result.status
    traj = result.trajectory
    planned = np.asarray(build_path(three_link(theta)).evaluate(traj["t"])[0]).sum(axis=1)
    assert np.abs(traj["q"].sum(axis=1) - planned).max() <= theta * 1.02
    assert result.verification["max_orientation_angle_rad"] <= theta * 1.02
    assert result.payload >= tracking.payload * (1 - 1e-3)


def test_summary_json_and_plot_show_the_angle(tmp_path):
    """The summary's verified line, the JSON keys and the plot's angle panel with the bound."""
    from dlcc.plots import plot_result
    from dlcc.result import DLCCResult

    problem = three_link(0.05)
    t = np.linspace(0.0, 1.0, 11)
    angle = 0.05 * np.sin(np.pi * t)
    zeros = np.zeros((11, 3))
    result = DLCCResult(
        payload=1.0,
        success=True,
        status="Solve_Succeeded",
        method="collocation",
        mode="tracking",
        problem="three-link",
        binding={"kind": "orientation", "joint": None, "time_s": 0.5},
        sensitivities={},
        iterations=3,
        solve_time_s=1.0,
        nodes=10,
        warnings=[],
        trajectory={
            "t": t,
            "q": zeros,
            "theta": zeros,
            "qd": zeros,
            "thetad": zeros,
            "u": zeros,
            "upper": zeros + 1,
            "lower": zeros - 1,
            "tool": zeros,
            "tool_desired": zeros,
            "tool_angle": angle,
        },
        verification={
            "max_cube_violation_m": 0.0,
            "max_envelope_violation_nm": 0.0,
            "max_orientation_angle_rad": 0.0499,
            "max_orientation_violation_rad": 0.0,
            "orientation_bound_rad": 0.05,
        },
    )
    summary = result.summary()
    assert "bound by  orientation (tool) at t = 0.5 s" in summary
    assert "cube violation 0 m, tool angle 0.0499 rad (bound 0.05 rad)" in summary
    data = result.to_dict()
    assert data["verification"]["max_orientation_violation_rad"] == 0.0
    assert data["verification"]["orientation_bound_rad"] == 0.05
    fig = plot_result(result, problem, tmp_path / "r.png")
    assert len(fig.axes) == problem.n + 3
    lines = {line.get_label(): line for line in fig.axes[-1].get_lines()}
    np.testing.assert_array_equal(lines["angle to R_d"].get_ydata(), angle)
    assert list(lines["theta_p"].get_ydata()) == [0.05, 0.05]
    assert "binding: orientation" in lines
    assert (tmp_path / "r.png").stat().st_size > 0


def test_exact_tracking_reports_the_angle():
    result = dlcc.solve(three_link(0.01, deflection=0.0))
    assert result.success and result.status == "exact_tracking"
    assert result.verification["max_orientation_angle_rad"] < 1e-8
    assert result.sensitivities["constraints.orientation"] == 0.0


def test_pointwise_orientation_coefficient():
    """Rigid arm: the rigid torques follow the path exactly, so the angle stays 0 and the bound
    changes nothing. Elastic arm: the angle grows with the deflection, and a bound below the
    unloaded angle leaves no payload, named as the orientation."""
    pointwise = {"solver.method": "pointwise", "solver.nodes": 51}
    free = dlcc.solve(three_link(None, elastic=False).with_values(pointwise))
    bound = dlcc.solve(three_link(1e-3, elastic=False).with_values(pointwise))
    assert free.success and bound.success
    assert bound.payload == free.payload
    assert bound.verification["max_orientation_angle_rad"] < 1e-6
    elastic = dlcc.solve(three_link(1e-4).with_values(pointwise))
    assert elastic.status == "infeasible_without_payload"
    assert elastic.binding["kind"] == "orientation"
    assert elastic.verification["max_orientation_angle_rad"] > 1e-4


def test_robust_single_scenario_is_the_nominal():
    problem = three_link(0.05, elastic=False, nodes=20, scheme="hermite-simpson")
    nominal = dlcc.solve(problem)
    robust = dlcc.solve(problem.with_values({"scenarios": [{}]}))
    assert nominal.success and robust.success, (nominal.status, robust.status)
    assert robust.payload == pytest.approx(nominal.payload, rel=1e-2)
    assert robust.verification["max_orientation_angle_rad"] <= 0.05 * 1.02
    assert "constraints.orientation" in robust.sensitivities


# ------------------------------------------------------------------ URDF arms against Pinocchio
pin = pytest.importorskip("pinocchio")


def pinocchio_frames(problem, q):
    """The tool frame's rotation (of ``robot.tip``) from Pinocchio's own URDF parser and forward
    kinematics: joints of the chain set to ``q`` (K, n), the rest at their held values (fingers)."""
    model = pin.buildModelFromUrdf(problem.robot.urdf_path)
    data = model.createData()
    fid = model.getFrameId(problem.robot.tip)
    names = list(problem.robot.names)
    held = dict(problem.robot.hold or {})
    held.setdefault("panda_finger_joint2", held.get("panda_finger_joint1", 0.0))
    out = []
    for row in np.atleast_2d(q):
        config = pin.neutral(model)
        for jid in range(1, model.njoints):
            name = model.names[jid]
            value = row[names.index(name)] if name in names else held.get(name, 0.0)
            config[model.joints[jid].idx_q] = value
        pin.framesForwardKinematics(model, data, config)
        out.append(np.array(data.oMf[fid].rotation))
    return np.array(out)


def quintic_positions(problem, t):
    start = np.asarray(problem.trajectory.start)
    goal = np.asarray(problem.trajectory.goal)
    s = np.asarray(t)[:, None] / problem.trajectory.duration
    return start + (goal - start) * (10 * s**3 - 15 * s**4 + 6 * s**5)


@pytest.mark.pinocchio
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_tool_rotation_matches_pinocchio(name):
    robot_data_dir("tests")
    problem = load_problem(PROBLEMS / f"{name}.toml")
    model = build_model(problem)
    q = np.random.default_rng(7).uniform(-2.0, 2.0, (10, problem.n))
    assert tool_rotations(model, q) == pytest.approx(pinocchio_frames(problem, q), abs=1e-9)


@pytest.mark.slow
@pytest.mark.pinocchio
@pytest.mark.parametrize(
    "name,scheme", [("ur5", "flat"), ("ur5", "hermite-simpson"), ("panda", "flat"), ("panda", "hermite-simpson")]
)
def test_solved_motion_keeps_the_bound_by_pinocchio(name, scheme):
    """The shipped problem (its bound) solved: Pinocchio's tool frames of the solved joints
    against Pinocchio's frames of the planned quintic joints stay within theta_p to the
    verification tolerance, to the end (the goal's frame). The flat scheme starts from 40
    knot intervals (it refines), Hermite-Simpson from the problem's mesh."""
    robot_data_dir("tests")
    problem = load_problem(PROBLEMS / f"{name}.toml").with_values({"solver.scheme": scheme})
    if scheme == "flat":
        problem = problem.with_values({"solver.nodes": 40})
    theta = problem.constraints.orientation
    result = dlcc.solve(problem, sensitivities=False)
    assert result.success, result.status
    t, q = result.trajectory["t"], result.trajectory["q"]
    angle = angles(pinocchio_frames(problem, quintic_positions(problem, t)), pinocchio_frames(problem, q))
    assert angle.max() <= theta * (1 + problem.solver.cube_tolerance)
    assert result.verification["max_orientation_angle_rad"] <= theta * (1 + problem.solver.cube_tolerance)
    end = angles(pinocchio_frames(problem, [problem.trajectory.goal]), pinocchio_frames(problem, q[-1:]))
    assert end[0] <= theta * (1 + problem.solver.cube_tolerance)


# ------------------------------------------------------------------ the UR10 pick-and-place of the issue
UR10_DRIVES = {
    "shoulder_pan_joint": {"stiffness": 2.0e4, "rotor_inertia": 1.0, "stall_torque": 330.0, "no_load_speed": 2.1},
    "shoulder_lift_joint": {"stiffness": 2.0e4, "rotor_inertia": 1.0, "stall_torque": 330.0, "no_load_speed": 2.16},
    "elbow_joint": {"stiffness": 1.0e4, "rotor_inertia": 0.6, "stall_torque": 150.0, "no_load_speed": 3.15},
    "wrist_1_joint": {"rotor_inertia": 0.2, "stall_torque": 54.0, "no_load_speed": 3.2},
    "wrist_2_joint": {"rotor_inertia": 0.2, "stall_torque": 54.0, "no_load_speed": 3.2},
    "wrist_3_joint": {"rotor_inertia": 0.2, "stall_torque": 54.0, "no_load_speed": 3.2},
}


def ur10(orientation=None, tool=0.1):
    """A UR10 pick-and-place in joint space as an integrator writes it: 1 s, R_p = 2 mm,
    settle, elastic base, shoulder and elbow, the base turning 1 rad; drives from the
    URDF's limits (base no-load speed 2.1 rad/s); 240 intervals, on which the bounded solve
    verifies without refinement."""
    data = {
        "problem": {"name": "ur10-pick-and-place", "gravity": [0.0, 0.0, -9.81]},
        "robot": {
            "urdf": "example-robot-data:ur_description/urdf/ur10_robot.urdf",
            "tip": "tool0",
            "drives": UR10_DRIVES,
        },
        "payload": {"tool": [0.0, 0.0, tool], "experimental_mass": 10.0},
        "trajectory": {
            "duration": 1.0,
            "space": "joint",
            "start": [0.0, -1.5708, 1.5708, -1.5708, -1.5708, 0.0],
            "goal": [1.0, -1.2, 1.3, -1.67, -1.5708, 0.8],
        },
        "constraints": {"deflection": 0.002, "settle": True},
        "solver": {"method": "collocation", "mode": "tracking", "nodes": 240},
    }
    if orientation is not None:
        data["constraints"]["orientation"] = orientation
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ProblemWarning)
        return problem_from_dict(data)


@pytest.mark.slow
@pytest.mark.pinocchio
def test_ur10_ends_at_the_goal_orientation():
    """Free, the verified motion ends with the tool turned far from the goal's frame (the
    wrist elsewhere); with orientation = 0.01 rad it ends at the goal's frame (Pinocchio's
    forward kinematics of the last solved joints against the goal's), carries less, and its
    tool-length sensitivity is the slope of the bounded payloads (central difference)."""
    robot_data_dir("tests")
    free = dlcc.solve(ur10())
    bounded = dlcc.solve(ur10(0.01))
    assert free.success and bounded.success, (free.status, bounded.status)
    problem = ur10(0.01)
    goal = pinocchio_frames(problem, [problem.trajectory.goal])
    free_end = angles(goal, pinocchio_frames(problem, free.trajectory["q"][-1:]))[0]
    bounded_end = angles(goal, pinocchio_frames(problem, bounded.trajectory["q"][-1:]))[0]
    assert free_end > 0.5
    assert bounded_end <= 0.01 * (1 + problem.solver.cube_tolerance)
    assert bounded.verification["max_orientation_angle_rad"] <= 0.01 * (1 + problem.solver.cube_tolerance)
    assert np.abs(bounded.trajectory["q"][-1] - np.asarray(problem.trajectory.goal)).max() < 0.05
    assert bounded.payload < free.payload
    h = 0.01
    up, down = (dlcc.solve(ur10(0.01, 0.1 + s), sensitivities=False, initial_guess=bounded) for s in (h, -h))
    assert up.success and down.success
    slope = bounded.sensitivities["payload.tool[2]"]
    assert slope == pytest.approx((up.payload - down.payload) / (2 * h), rel=0.05, abs=0.2)
