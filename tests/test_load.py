"""Load data (DESIGN section 11): the ``[tool]`` section and the payload as a rigid body.

The oracle is numeric Pinocchio: the same arm built by Pinocchio itself (its URDF
parser for the UR5 of example-robot-data, ``conftest.make_pinocchio_model`` for a DH
arm), the tool and the payload added as bodies of their own with Pinocchio's
shapes (``pin.Inertia.FromBox``, ``FromCylinder``, ``FromSphere``), rotations
(``pin.rpy.rpyToMatrix``) and frame transforms (``SE3.act``). The pointwise payload on
a prescribed path is exact (the motor torque is affine in the payload mass), so it is
recomputed from Pinocchio's RNEA alone: ``m* = min`` over the samples, joints and
envelope rows of ``(b - a . (u_0, w)) / (a_u (u_1 - u_0))``.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import make_pinocchio_model

import dlcc
from dlcc.model import build_model, model_from_robot
from dlcc.model.load import shape_inertia_per_kg
from dlcc.model.urdf import robot_data_dir
from dlcc.problem import Payload, ProblemError, ProblemWarning

pin = pytest.importorskip("pinocchio")

PROBLEMS = Path(__file__).resolve().parent.parent / "problems"
UR5_URDF = "example-robot-data:ur_description/urdf/ur5_robot.urdf"
UR5_JOINTS = (
    "shoulder_pan_joint",
    "shoulder_lift_joint",
    "elbow_joint",
    "wrist_1_joint",
    "wrist_2_joint",
    "wrist_3_joint",
)
# stall torque N m, no-load speed rad/s, rotor inertia kg m^2, friction N m s/rad
UR5_DRIVES = (
    (150.0, 3.15, 0.6, 0.0),
    (150.0, 3.15, 0.6, 1.0),
    (150.0, 3.15, 0.6, 0.0),
    (28.0, 3.2, 0.2, 0.0),
    (28.0, 3.2, 0.2, 0.0),
    (6.0, 6.0, 0.05, 0.1),
)
GRIPPER = {
    "tcp": [0.0, 0.0, 0.15],
    "mass": 1.2,
    "cog": [0.005, -0.01, 0.06],
    "inertia": [0.004, 0.0045, 0.002, 0.0002, 0.0, -0.0001],
}
ROD = [0.01, 0.6]  # cylinder radius, length, m
ACROSS = [math.pi / 2, 0.0, 0.0]  # rpy that lays the rod's z axis along -y


def ur5_data(tool=None, payload=None, nodes=161, duration=0.8, **changes):
    """A UR5 problem: a quick turn of the wrist (wrist_3 by 1.5 rad) while the arm lifts a little."""
    data = {
        "problem": {"name": "ur5-load", "gravity": [0.0, 0.0, -9.81]},
        "robot": {
            "urdf": UR5_URDF,
            "tip": "tool0",
            "drives": {
                name: {"stall_torque": s, "no_load_speed": w, "rotor_inertia": j, "friction": b}
                for name, (s, w, j, b) in zip(UR5_JOINTS, UR5_DRIVES)
            },
        },
        "payload": {"experimental_mass": 1.0, **(payload or {})},
        "trajectory": {
            "duration": duration,
            "space": "joint",
            "start": [0.3, -1.4, 1.3, -1.4, -1.5708, -0.75],
            "goal": [0.1, -1.5, 1.4, -1.5, -1.5708, 0.75],
        },
        "constraints": {"deflection": 0.0},
        "solver": {"method": "pointwise", "nodes": nodes, "inverse_model": "rigid"},
    }
    if tool is not None:
        data["tool"] = tool
    for key, value in changes.items():
        data[key] = value
    return data


def quintic(problem, t):
    """q, q', q'' of the quintic rest-to-rest joint path at times t (s), written out here."""
    q0 = np.asarray(problem.trajectory.start, dtype=float)
    q1 = np.asarray(problem.trajectory.goal, dtype=float)
    duration = float(problem.trajectory.duration)
    tau = (np.asarray(t, dtype=float) / duration)[:, None]
    s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
    s1 = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / duration
    s2 = (60 * tau - 180 * tau**2 + 120 * tau**3) / duration**2
    return q0 + (q1 - q0) * s, (q1 - q0) * s1, (q1 - q0) * s2


def pin_inertia(mass: float, cog, inertia_about_cog) -> pin.Inertia:
    return pin.Inertia(float(mass), np.asarray(cog, dtype=float), np.asarray(inertia_about_cog, dtype=float))


def pin_payload_inertia(payload: dict) -> np.ndarray:
    """Inertia per kg about the cog in the tip axes, from Pinocchio's own shapes and rpy."""
    rotation = pin.rpy.rpyToMatrix(*[float(v) for v in payload.get("rpy", (0.0, 0.0, 0.0))])
    shape = payload.get("shape")
    if shape is None:
        values = payload.get("inertia_per_kg")
        if values is None:
            return payload.get("radius_of_gyration", 0.0) ** 2 * np.eye(3)
        ixx, iyy, izz, ixy, ixz, iyz = values
        own = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    elif "box" in shape:
        own = pin.Inertia.FromBox(1.0, *shape["box"]).inertia
    elif "cylinder" in shape:
        own = pin.Inertia.FromCylinder(1.0, *shape["cylinder"]).inertia
    else:
        own = pin.Inertia.FromSphere(1.0, shape["sphere"]).inertia
    return rotation @ own @ rotation.T


def add_load(model, parent: int, tip: pin.SE3, tool: dict | None, payload: dict, mass: float):
    """Append the tool and ``mass`` kg of payload, given in the tip frame, to joint ``parent``."""
    if tool is not None and tool.get("mass", 0.0):
        ixx, iyy, izz, ixy, ixz, iyz = tool.get("inertia", [0.0] * 6)
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        model.inertias[parent] = model.inertias[parent] + tip.act(
            pin_inertia(tool["mass"], tool.get("cog", [0.0] * 3), inertia)
        )
    if mass:
        tcp = (tool or {}).get("tcp", payload.get("tool", [0.0] * 3))
        cog = payload.get("cog", tcp)
        model.inertias[parent] = model.inertias[parent] + tip.act(
            pin_inertia(mass, cog, mass * pin_payload_inertia(payload))
        )


def ur5_pinocchio(tool, payload, mass):
    """Pinocchio's UR5 (its own URDF parser), tool and payload on tool0's parent joint."""
    path = robot_data_dir("tests") / "ur_description/urdf/ur5_robot.urdf"
    model = pin.buildModelFromUrdf(str(path))
    assert tuple(model.names[1:]) == UR5_JOINTS
    model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
    frame = model.frames[model.getFrameId("tool0")]
    add_load(model, frame.parentJoint, frame.placement, tool, payload, mass)
    return model, model.createData()


def pinocchio_pointwise(problem, build, drives) -> float:
    """The exact rigid pointwise payload from Pinocchio's RNEA: ``u = rnea + J_r q'' + B q'``,
    affine in the payload, against ``u + (tau_s / w_0) q' <= tau_s``, ``-u - (tau_s / w_0) q' <=
    tau_s`` (and ``|u| <= cap`` where given) at the solver's samples."""
    t = np.linspace(0.0, float(problem.trajectory.duration), int(problem.solver.nodes))
    q, qd, qdd = quintic(problem, t)
    torques = []
    for mass in (0.0, 1.0):
        model, data = build(mass)
        torques.append(np.array([pin.rnea(model, data, *state) for state in zip(q, qd, qdd)]))
    stall, speed, rotor, friction = (np.array(column, dtype=float) for column in zip(*drives))
    u0 = torques[0] + rotor * qdd + friction * qd
    u1 = torques[1] - torques[0]
    best = math.inf
    for sign in (1.0, -1.0):
        numer = stall - sign * u0 - sign * stall / speed * qd
        denom = sign * u1
        grows = denom > 1e-12 * stall
        best = min(best, float(np.min(numer[grows] / denom[grows])))
    return best


def relative(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


# --------------------------------------------------------------------- shapes
@pytest.mark.parametrize(
    "kind,dimensions,oracle",
    [
        ("box", (0.3, 0.1, 0.05), lambda: pin.Inertia.FromBox(1.0, 0.3, 0.1, 0.05)),
        ("cylinder", (0.02, 0.6), lambda: pin.Inertia.FromCylinder(1.0, 0.02, 0.6)),
        ("sphere", (0.07,), lambda: pin.Inertia.FromSphere(1.0, 0.07)),
    ],
)
def test_shape_inertia_per_kg_equals_pinocchios_solid(kind, dimensions, oracle):
    """A uniform box, cylinder (axis z) and sphere of 1 kg: Pinocchio's inertia about the centre."""
    assert np.allclose(shape_inertia_per_kg(kind, dimensions), oracle().inertia, rtol=1e-14, atol=0)


# ---------------------------------------------------------- the model vs Pinocchio
@pytest.mark.pinocchio
@pytest.mark.parametrize(
    "payload",
    [
        {"cog": [0.02, -0.03, 0.2], "shape": {"cylinder": ROD}, "rpy": [0.3, -0.4, 1.1]},
        {"cog": [0.0, 0.05, 0.12], "shape": {"box": [0.2, 0.1, 0.04]}, "rpy": [0.0, 0.0, 0.7]},
        {"shape": {"sphere": 0.05}},
        {
            "cog": [0.01, 0.0, 0.1],
            "inertia_per_kg": [0.01, 0.02, 0.025, 0.001, -0.002, 0.0005],
            "rpy": [0.2, 0.1, -0.3],
        },
    ],
    ids=["cylinder", "box", "sphere", "inertia_per_kg"],
)
def test_ur5_dynamics_with_tool_and_rigid_payload_match_pinocchio(payload):
    """Inverse dynamics and the tool point of the UR5 carrying a gripper and a shaped payload
    (cog off the tool point, axes turned by rpy) vs Pinocchio's own URDF model (1e-9)."""
    problem = dlcc.problem_from_dict(ur5_data(GRIPPER, payload))
    model = build_model(problem)
    rng = np.random.default_rng(3)
    for mass in (0.0, 2.7):
        pm, pd = ur5_pinocchio(GRIPPER, payload, mass)
        for _ in range(8):
            q, qd, qdd = rng.uniform(-2.5, 2.5, 6), rng.normal(size=6) * 2, rng.normal(size=6) * 5
            expected = pin.rnea(pm, pd, q, qd, qdd)
            actual = np.asarray(model.inverse_dynamics(q, qd, qdd, mass)).ravel()
            assert np.linalg.norm(actual - expected) <= 1e-9 * max(np.linalg.norm(expected), 1.0)
            pin.framesForwardKinematics(pm, pd, q)
            tcp = pd.oMf[pm.getFrameId("tool0")].act(np.array(GRIPPER["tcp"]))
            assert np.allclose(np.asarray(model.tool_position(q)).ravel(), tcp, rtol=0, atol=1e-9)


@pytest.mark.pinocchio
def test_dh_arm_dynamics_with_tool_and_rigid_payload_match_pinocchio(puma560_robot, pinocchio_model):
    """The PUMA 560 (DH) with a tool and a box payload vs Pinocchio built from the DH table (1e-9)."""
    tool = {
        "tcp": [0.0, 0.02, 0.12],
        "mass": 0.8,
        "cog": [0.0, 0.01, 0.05],
        "inertia": [0.002, 0.0025, 0.001, 0.0, 0.0001, 0.0],
    }
    payload = {"cog": [0.03, 0.0, 0.15], "shape": {"box": [0.25, 0.08, 0.05]}, "rpy": [0.1, 0.5, -0.2]}
    problem = dlcc.load_problem(PROBLEMS / "puma560.toml").with_values({"tool": tool, "payload": payload})
    model = build_model(problem)
    robot = problem.robot
    rng = np.random.default_rng(5)
    for mass in (0.0, 1.9):
        pm, pd, frames = pinocchio_model(robot, problem.gravity, 0.0, Payload())
        frame = pm.frames[frames["dh"][-1]]
        add_load(pm, frame.parentJoint, frame.placement, tool, payload, mass)
        pd = pm.createData()
        for _ in range(8):
            q, qd, qdd = rng.uniform(-2.5, 2.5, 6), rng.normal(size=6) * 2, rng.normal(size=6) * 5
            expected = pin.rnea(pm, pd, q, qd, qdd)
            actual = np.asarray(model.inverse_dynamics(q, qd, qdd, mass)).ravel()
            assert np.linalg.norm(actual - expected) <= 1e-9 * max(np.linalg.norm(expected), 1.0)


# ------------------------------------------------------------ pointwise vs Pinocchio
def ur5_pointwise_oracle(data) -> float:
    problem = dlcc.problem_from_dict(data)
    payload = {k: v for k, v in data["payload"].items() if k != "experimental_mass"}
    return pinocchio_pointwise(problem, lambda mass: ur5_pinocchio(data.get("tool"), payload, mass), UR5_DRIVES)


@pytest.mark.pinocchio
def test_rod_across_the_wrist_axis_carries_less_than_along_it_as_pinocchio_says():
    """A 0.6 m rod held on the wrist axis: along the axis (its small r^2 / 2 about it) the UR5
    carries more than with the rod across it ((3 r^2 + L^2) / 12 about the axis, the wrist
    binds). Both pointwise payloads equal Pinocchio's (0.1 %, found 1e-9)."""
    along = ur5_data(GRIPPER, {"cog": [0.0, 0.0, 0.2], "shape": {"cylinder": ROD}})
    across = ur5_data(GRIPPER, {"cog": [0.0, 0.0, 0.2], "shape": {"cylinder": ROD}, "rpy": ACROSS})
    results = {}
    for name, data in (("along", along), ("across", across)):
        result = dlcc.solve(dlcc.problem_from_dict(data), sensitivities=False)
        assert result.success, result.status
        expected = ur5_pointwise_oracle(data)
        assert relative(result.payload, expected) < 1e-3
        assert relative(result.payload, expected) < 1e-8  # what it is: exact
        results[name] = result
    assert results["across"].payload < 0.8 * results["along"].payload
    assert results["across"].binding["joint"] == 5  # wrist_3 turns the rod
    assert results["along"].binding["joint"] != 5


@pytest.mark.pinocchio
def test_rpy_turns_the_rod_along_into_the_rod_across():
    """The rod turned by rpy = (pi/2, 0, 0) is the rod across, written out as an inertia per kg in
    the tip axes (the cylinder's axis along -y): the same model and payload."""
    r, length = ROD
    side = (3 * r * r + length * length) / 12
    turned = ur5_data(GRIPPER, {"cog": [0.0, 0.0, 0.2], "shape": {"cylinder": ROD}, "rpy": ACROSS})
    written = ur5_data(GRIPPER, {"cog": [0.0, 0.0, 0.2], "inertia_per_kg": [side, 0.5 * r * r, side, 0.0, 0.0, 0.0]})
    box = ur5_data(GRIPPER, {"cog": [0.0, 0.0, 0.2], "shape": {"box": [0.1, 0.1, 0.5]}, "rpy": ACROSS})
    box_turned = ur5_data(GRIPPER, {"cog": [0.0, 0.0, 0.2], "shape": {"box": [0.1, 0.5, 0.1]}})
    payloads = [
        dlcc.solve(dlcc.problem_from_dict(d), sensitivities=False).payload for d in (turned, written, box, box_turned)
    ]
    assert payloads[0] == pytest.approx(payloads[1], rel=1e-12)
    assert payloads[2] == pytest.approx(payloads[3], rel=1e-12)
    assert payloads[0] == pytest.approx(ur5_pointwise_oracle(turned), rel=1e-8)


@pytest.mark.pinocchio
def test_dh_arm_pointwise_payload_with_tool_and_cylinder_equals_pinocchios():
    """PUMA 560 (DH), its motion, a tool and a cylinder across tip x, rigid pointwise with
    R_p = 0 vs the payload from Pinocchio's RNEA (0.1 %, found 1e-9)."""
    tool = {
        "tcp": [0.0, 0.0, 0.1],
        "mass": 1.5,
        "cog": [0.0, 0.0, 0.04],
        "inertia": [0.003, 0.003, 0.0015, 0.0, 0.0, 0.0],
    }
    payload = {
        "experimental_mass": 1.0,
        "cog": [0.0, 0.02, 0.18],
        "shape": {"cylinder": [0.02, 0.5]},
        "rpy": [0.0, math.pi / 2, 0.0],
    }
    problem = dlcc.load_problem(PROBLEMS / "puma560.toml").with_values(
        {
            "tool": tool,
            "payload": payload,
            "constraints.deflection": 0.0,
            "solver.method": "pointwise",
            "solver.inverse_model": "rigid",
            "solver.nodes": 121,
        }
    )
    result = dlcc.solve(problem, sensitivities=False)
    assert result.success, result.status
    drives = [
        (j.drive.stall_torque, j.drive.no_load_speed, j.drive.rotor_inertia, j.drive.friction)
        for j in problem.robot.joints
    ]
    shape = {k: v for k, v in payload.items() if k != "experimental_mass"}

    def build(mass):
        pm, _, frames = make_pinocchio_model(problem.robot, problem.gravity, 0.0, Payload())
        frame = pm.frames[frames["dh"][-1]]
        add_load(pm, frame.parentJoint, frame.placement, tool, shape, mass)
        return pm, pm.createData()

    expected = pinocchio_pointwise(problem, build, drives)
    assert relative(result.payload, expected) < 1e-3
    assert relative(result.payload, expected) < 1e-8


# ----------------------------------------------------------------- old files
def test_old_payload_tool_means_tool_tcp_and_payload_cog_bit_for_bit():
    """payload.tool alone = tool.tcp = payload.cog: the same functions, instruction for instruction."""
    old = dlcc.problem_from_dict(ur5_data(None, {"tool": [0.01, -0.02, 0.05], "radius_of_gyration": 0.04}))
    new = dlcc.problem_from_dict(
        ur5_data({"tcp": [0.01, -0.02, 0.05]}, {"cog": [0.01, -0.02, 0.05], "radius_of_gyration": 0.04})
    )
    implicit = dlcc.problem_from_dict(ur5_data({"tcp": [0.01, -0.02, 0.05]}, {"radius_of_gyration": 0.04}))
    assert old.tool == new.tool == implicit.tool
    assert old.payload == new.payload == implicit.payload
    a, b = build_model(old), model_from_robot(new.robot, new.gravity, new.payload, None, new.tool)
    for name in ("inverse_dynamics", "tool_position", "energy", "elastic_inverse"):
        assert getattr(a, name).serialize() == getattr(b, name).serialize(), name


# ------------------------------------------------------------------ bad input
def load_error(tool=None, payload=None) -> str:
    with pytest.raises(ProblemError) as caught:
        dlcc.problem_from_dict(ur5_data(tool, payload))
    text = str(caught.value)
    assert "\n" not in text
    return text


@pytest.mark.parametrize(
    "tool,payload,key,value",
    [
        (None, {"shape": {"box": [0.1, 0.1, 0.1], "sphere": 0.05}}, "payload.shape", "box = [0.1, 0.1, 0.1]"),
        (None, {"shape": {"box": [0.1, 0.0, 0.1]}}, "payload.shape.box[1]", "0.0"),
        (None, {"shape": {"cylinder": [-0.01, 0.5]}}, "payload.shape.cylinder[0]", "-0.01"),
        (None, {"shape": {"sphere": 0}}, "payload.shape.sphere", "0"),
        (None, {"shape": {"cube": [0.1]}}, "payload.shape.cube", "[0.1]"),
        (None, {"shape": {}}, "payload.shape", "{}"),
        (None, {"shape": "box"}, "payload.shape", '"box"'),
        (None, {"shape": {"box": [0.1, 0.1]}}, "payload.shape.box", "[0.1, 0.1]"),
        (None, {"inertia_per_kg": [0.01, 0.01, 0.01, 0.02, 0.0, 0.0]}, "payload.inertia_per_kg", "0.02"),
        (
            None,
            {"shape": {"sphere": 0.05}, "inertia_per_kg": [0.01, 0.01, 0.01, 0.0, 0.0, 0.0]},
            "payload.inertia_per_kg",
            "[0.01, 0.01, 0.01, 0.0, 0.0, 0.0]",
        ),
        (None, {"shape": {"sphere": 0.05}, "radius_of_gyration": 0.05}, "payload.radius_of_gyration", "0.05"),
        (None, {"cog": [0.0, 0.1]}, "payload.cog", "[0.0, 0.1]"),
        (None, {"rpy": [0.0, 0.1, 0.2, 0.3]}, "payload.rpy", "[0.0, 0.1, 0.2, 0.3]"),
        (None, {"inertia_per_kg": [0.01, 0.01]}, "payload.inertia_per_kg", "[0.01, 0.01]"),
        ({"tcp": [0.0, 0.0]}, None, "tool.tcp", "[0.0, 0.0]"),
        ({"cog": [0.0, 0.0, 0.1, 0.0]}, None, "tool.cog", "[0.0, 0.0, 0.1, 0.0]"),
        ({"mass": -1.0}, None, "tool.mass", "-1.0"),
        ({"mass": 1.0, "inertia": [0.01, 0.01, 0.01, 0.0, 0.0, 0.02]}, None, "tool.inertia", "0.02"),
        ({"mass": 1.0, "inertia": [0.01, 0.01, 0.01]}, None, "tool.inertia", "[0.01, 0.01, 0.01]"),
        ({"mas": 1.0}, None, "tool.mas", "1.0"),
        ({"tcp": [0.0, 0.0, 0.1]}, {"tool": [0.0, 0.0, 0.1]}, "payload.tool", "[0.0, 0.0, 0.1]"),
    ],
)
def test_bad_load_data_is_one_line_naming_the_key_and_the_value(tool, payload, key, value):
    text = load_error(tool, payload)
    assert f": {key}: " in text, text
    assert value in text, text


def test_a_wrong_length_vector_says_how_many_numbers():
    assert "expected 3 numbers, found 2" in load_error(None, {"cog": [0.0, 0.1]})
    assert "expected 6 numbers, found 3" in load_error({"mass": 1.0, "inertia": [0.01, 0.01, 0.01]})


def test_two_shapes_at_once_are_named():
    text = load_error(None, {"shape": {"box": [0.1, 0.1, 0.1], "cylinder": [0.02, 0.3]}})
    assert "two shapes at once (box and cylinder)" in text


def caught_warnings(tool=None, payload=None) -> list[str]:
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dlcc.problem_from_dict(ur5_data(tool, payload))
    # the free-tool warning (constraints.orientation, issue 35) is not about the load data
    return [
        str(w.message)
        for w in caught
        if issubclass(w.category, ProblemWarning) and ": constraints.orientation: " not in str(w.message)
    ]


def test_unit_slips_in_the_load_data_warn_one_line_each():
    """A cog of 80 (mm meant), a tool inertia in g cm^2 and in kgf cm s^2, an inertia per kg in cm^2,
    an inertia per kg that breaks the triangle inequality: one warning each, naming the key; the
    gripper in SI units raises none."""
    assert caught_warnings(GRIPPER, {"cog": [0.0, 0.0, 0.1], "shape": {"cylinder": ROD}}) == []
    (text,) = caught_warnings(None, {"cog": [0.0, 0.0, 80.0]})
    assert ": payload.cog: " in text and "millimetres meant?" in text and "[0.0, 0.0, 80.0]" in text
    (text,) = caught_warnings({**GRIPPER, "tcp": [0.0, 0.0, 150.0]})
    assert ": tool.tcp: " in text and "millimetres meant?" in text
    (text,) = caught_warnings({**GRIPPER, "cog": [0.0, 0.0, 60.0]})
    assert ": tool.cog: " in text
    in_g_cm2 = [v * 1e7 for v in GRIPPER["inertia"]]
    in_kgf_cm_s2 = [v / 0.0980665 for v in GRIPPER["inertia"]]
    for inertia in (in_g_cm2, in_kgf_cm_s2):
        (text,) = caught_warnings({**GRIPPER, "inertia": inertia})
        assert ": tool.inertia: " in text and "g cm^2 or kgf cm s^2 meant?" in text
    (text,) = caught_warnings(None, {"inertia_per_kg": [300.0, 300.0, 300.0, 0.0, 0.0, 0.0]})
    assert ": payload.inertia_per_kg: " in text and "cm^2" in text
    (text,) = caught_warnings(None, {"inertia_per_kg": [0.01, 0.001, 0.001, 0.0, 0.0, 0.0]})
    assert ": payload.inertia_per_kg: " in text and "triangle inequality" in text
    (text,) = caught_warnings(None, {"shape": {"box": [300.0, 100.0, 50.0]}})
    assert ": payload.shape.box: " in text and "millimetres meant?" in text
    (text,) = caught_warnings(None, {"rpy": [0.0, 0.0, 0.5]})
    assert ": payload.rpy: turns nothing" in text


# ------------------------------------------------------------------- key paths
def test_load_key_paths_work_in_with_values():
    """tool.mass, tool.cog[k], payload.cog[k] on a file that does not set them; payload.tool[k] on an
    old file; payload.tool and tool.tcp name the same point."""
    new = dlcc.problem_from_dict(ur5_data(GRIPPER, {"shape": {"cylinder": ROD}}))
    assert new.payload.cog == tuple(GRIPPER["tcp"])
    moved = new.with_values({"payload.cog[2]": 0.3, "tool.mass": 2.0, "tool.cog[1]": 0.02})
    assert moved.payload.cog == (0.0, 0.0, 0.3) and moved.tool.mass == 2.0
    assert moved.tool.cog == (0.005, 0.02, 0.06) and moved.tool.tcp == tuple(GRIPPER["tcp"])
    assert new.with_values({"payload.tool[2]": 0.2}).tool.tcp == (0.0, 0.0, 0.2)
    old = dlcc.problem_from_dict(ur5_data(None, {"tool": [0.0, 0.0, 0.05]}))
    shifted = old.with_values({"payload.tool[0]": 0.1})
    assert shifted.tool.tcp == shifted.payload.cog == shifted.payload.tool == (0.1, 0.0, 0.05)
    assert old.with_values({"tool.tcp[2]": 0.1}).payload.tool == (0.0, 0.0, 0.1)
    cog_only = old.with_values({"payload.cog[2]": 0.2})
    assert cog_only.tool.tcp == (0.0, 0.0, 0.05) and cog_only.payload.cog == (0.0, 0.0, 0.2)
    bare = dlcc.problem_from_dict({k: v for k, v in ur5_data().items() if k != "payload"})
    assert bare.with_values({"tool.cog[0]": 0.1, "tool.mass": 1.0}).tool.cog == (0.1, 0.0, 0.0)


# --------------------------------------------------------------- sensitivities
@pytest.mark.pinocchio
def test_load_sensitivities_equal_differences_of_pinocchios_payload():
    """dm*/dp of the rigid pointwise payload for tool.mass, tool.cog[k] and payload.cog[k] vs central
    differences of the payload recomputed from Pinocchio's RNEA; on a joint-space path the tool point
    alone (tool.tcp[k], the payload's cog pinned) moves nothing."""
    tool = {**GRIPPER, "cog": [0.03, -0.02, 0.06]}
    payload = {"cog": [0.02, 0.0, 0.2], "shape": {"cylinder": ROD}, "rpy": ACROSS}
    result = dlcc.solve(dlcc.problem_from_dict(ur5_data(tool, payload)))
    assert result.success, result.status
    sens = result.sensitivities
    assert [k for k in sens if k.startswith(("tool.", "payload."))] == [
        "tool.tcp[0]",
        "tool.tcp[1]",
        "tool.tcp[2]",
        "tool.mass",
        "tool.cog[0]",
        "tool.cog[1]",
        "tool.cog[2]",
        "payload.cog[0]",
        "payload.cog[1]",
        "payload.cog[2]",
    ]
    for k in range(3):
        assert sens[f"tool.tcp[{k}]"] == 0.0
    checked = {
        "tool.mass": ("tool", "mass", None, 1e-2),
        "tool.cog[0]": ("tool", "cog", 0, 1e-4),
        "tool.cog[1]": ("tool", "cog", 1, 1e-4),
        "payload.cog[0]": ("payload", "cog", 0, 1e-4),
        "payload.cog[1]": ("payload", "cog", 1, 1e-4),
        "payload.cog[2]": ("payload", "cog", 2, 1e-4),
    }
    for key, (section, field, index, h) in checked.items():
        ends = []
        for sign in (1.0, -1.0):
            moved = {"tool": dict(tool), "payload": dict(payload)}
            if index is None:
                moved[section][field] = moved[section][field] + sign * h
            else:
                vector = list(moved[section][field])
                vector[index] += sign * h
                moved[section][field] = vector
            ends.append(ur5_pointwise_oracle(ur5_data(moved["tool"], moved["payload"])))
        expected = (ends[0] - ends[1]) / (2 * h)
        assert sens[key] == pytest.approx(expected, rel=1e-4, abs=1e-6), key


def test_an_old_file_keeps_its_payload_tool_sensitivities():
    """A point payload at the tool point, no tool: the report's load keys are payload.tool[0..2]."""
    result = dlcc.solve(dlcc.problem_from_dict(ur5_data(None, {"tool": [0.0, 0.0, 0.05]})))
    assert [k for k in result.sensitivities if k.startswith(("tool.", "payload."))] == [
        "payload.tool[0]",
        "payload.tool[1]",
        "payload.tool[2]",
    ]


def two_link_with_load(**solver):
    """problems/two_link_elastic.toml with a 50 g tool and a box payload off the tool point."""
    return dlcc.load_problem(PROBLEMS / "two_link_elastic.toml").with_values(
        {
            "payload.tool": None,
            "tool": {
                "tcp": [0.05, 0.0, 0.0],
                "mass": 0.05,
                "cog": [0.03, 0.0, 0.0],
                "inertia": [2e-5, 4e-5, 4e-5, 0.0, 0.0, 0.0],
            },
            "payload.cog": [0.08, 0.02, 0.0],
            "payload.shape": {"box": [0.1, 0.04, 0.02]},
            "payload.rpy": [0.0, 0.0, 0.4],
            **{f"solver.{k}": v for k, v in solver.items()},
        }
    )


@pytest.mark.slow
@pytest.mark.parametrize("scheme", ["hermite-simpson", "flat"])
def test_collocation_load_sensitivities_match_resolves(scheme, monkeypatch):
    """The elastic two-link arm with a tool and a box, N = 40: dm*/d(tool.mass, tool.cog, payload.cog,
    tool.tcp) from the NLP multipliers within 2 % of central differences of re-solved NLPs."""
    from test_sensitivities import check_against_resolves

    from dlcc.solvers.collocation.flat import points

    monkeypatch.setattr(points, "JIT", False)
    keys = ["tool.mass", "tool.cog[0]", "payload.cog[0]", "payload.cog[1]", "tool.tcp[0]"]
    result = check_against_resolves(two_link_with_load(), keys, nodes=40, refine=False, scheme=scheme)
    assert result.extra["scheme"] == scheme


@pytest.mark.slow
def test_flat_and_hermite_simpson_agree_with_a_tool_and_a_shaped_payload():
    """The verified flat payload and the verified, refined Hermite-Simpson payload within 0.5 %."""
    problem = two_link_with_load()
    flat = dlcc.solve(problem, scheme="flat", nodes=40, sensitivities=False)
    hs = dlcc.solve(problem, scheme="hermite-simpson", sensitivities=False)
    assert flat.success, flat.status
    assert hs.success, hs.status
    assert abs(flat.payload - hs.payload) <= 0.005 * hs.payload, (flat.payload, hs.payload)


def test_collocation_with_zero_deflection_equals_pointwise_with_a_tool_and_a_shaped_payload():
    """R_p = 0: the collocation payload (exact tracking, flat motion) equals the elastic pointwise
    payload on the same points (Hermite-Simpson's 100 intervals: 201 uniform points), with the tool
    and the turned box on the elastic two-link arm."""
    problem = two_link_with_load(nodes=201).with_values({"constraints.deflection": 0.0})
    collocation = dlcc.solve(
        problem, method="collocation", nodes=100, refine=False, scheme="hermite-simpson", sensitivities=False
    )
    pointwise = dlcc.solve(problem, method="pointwise", inverse_model="elastic", sensitivities=False)
    assert collocation.success and pointwise.success
    assert collocation.payload == pytest.approx(pointwise.payload, rel=1e-9)
