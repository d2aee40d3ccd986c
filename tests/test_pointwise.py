"""Tests of the pointwise load-coefficient algorithm (:mod:`dlcc.solvers.pointwise`).

Every expected payload is computed here without dlcc's model: closed forms (a
vertical prismatic lift, a static planar pose), numeric Pinocchio inverse
dynamics (``pin.rnea`` on a model built from the DH table in this file, not by
``conftest``) with the affine load-coefficient solve done in the test, and the
elastic arm simulated under Pinocchio feed-forward torques for the accuracy
coefficient. The quintic rest-to-rest law is written out here as well.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from dlcc.problem import ProblemError, problem_from_dict
from dlcc.simulate import simulate
from dlcc.solvers import solve
from dlcc.solvers.pointwise import solve_pointwise

G = 9.81
HALF_PI = math.pi / 2


# --------------------------------------------------------------------- helpers
def joint(a, mass, *, alpha=0.0, d=0.0, com=None, inertia=None, kind="revolute", **drive):
    """One ``[[robot.joints]]`` table; default link: a uniform rod along x of frame i."""
    rod = mass * a**2 / 12.0
    link = {
        "mass": mass,
        "com": list(com) if com is not None else [-a / 2.0, 0.0, 0.0],
        "inertia": list(inertia) if inertia is not None else [0.0, rod, rod, 0.0, 0.0, 0.0],
    }
    drive = {key: value for key, value in drive.items() if value is not None}
    return {"type": kind, "a": a, "alpha": alpha, "d": d, "link": link, "drive": drive}


def make_problem(
    joints,
    start,
    goal,
    *,
    duration=1.0,
    gravity=(0.0, -G, 0.0),
    deflection=0.0,
    nodes=41,
    experimental_mass=1.0,
    tool=(0.0, 0.0, 0.0),
    radius_of_gyration=0.0,
    controller=None,
    **solver,
):
    """A validated pointwise problem on a joint-space quintic."""
    data = {
        "problem": {"name": "pointwise-test", "gravity": list(gravity)},
        "robot": {"joints": joints},
        "payload": {
            "tool": list(tool),
            "experimental_mass": experimental_mass,
            "radius_of_gyration": radius_of_gyration,
        },
        "trajectory": {"duration": duration, "space": "joint", "start": list(start), "goal": list(goal)},
        "constraints": {"deflection": deflection},
        "solver": {"method": "pointwise", "nodes": nodes, **solver},
    }
    if controller is not None:
        data["controller"] = controller
    return problem_from_dict(data)


def quintic(start, goal, duration, t):
    """``q = q_s + (q_g - q_s) (10 s^3 - 15 s^4 + 6 s^5)``, ``s = t / T``, and two derivatives."""
    s = np.asarray(t, dtype=float).reshape(-1, 1) / duration
    step = np.asarray(goal, dtype=float) - np.asarray(start, dtype=float)
    q = np.asarray(start, dtype=float) + (10 * s**3 - 15 * s**4 + 6 * s**5) * step
    qd = 30 * s**2 * (1 - s) ** 2 / duration * step
    qdd = 60 * s * (1 - s) * (1 - 2 * s) / duration**2 * step
    return q, qd, qdd


def drive_table(joints, key):
    """Per-joint drive value, ``nan`` where absent."""
    return np.array([j["drive"].get(key, np.nan) for j in joints], dtype=float)


def dc_envelope(joints, w):
    """``max(-tau_s (1 + w / w_0), -cap) <= u <= min(tau_s (1 - w / w_0), cap)``."""
    stall = drive_table(joints, "stall_torque")
    speed = drive_table(joints, "no_load_speed")
    cap = np.nan_to_num(drive_table(joints, "torque_limit"), nan=np.inf)
    upper = np.where(np.isnan(stall), np.inf, stall * (1 - w / speed))
    lower = np.where(np.isnan(stall), -np.inf, -stall * (1 + w / speed))
    return np.maximum(lower, -cap), np.minimum(upper, cap)


def largest_payload(u_n, u_e, m_e, lower, upper):
    """Largest m with ``lower <= u_n + (m / m_e)(u_e - u_n) <= upper`` everywhere (speed fixed).

    Returns the payload (kg) and the (sample, joint) where it binds.
    """
    slope = (u_e - u_n) / m_e
    with np.errstate(divide="ignore", invalid="ignore"):
        room = np.where(slope > 0, (upper - u_n) / slope, np.where(slope < 0, (lower - u_n) / slope, np.inf))
    where = np.unravel_index(np.argmin(room), room.shape)
    return float(room[where]), where


def rot_x(angle):
    """Rotation about x by ``angle`` rad."""
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def pin_model(joints, gravity, payload=0.0, tool=(0.0, 0.0, 0.0), radius_of_gyration=0.0):
    """Numeric Pinocchio model of an all-revolute standard-DH arm.

    Joint i turns about z of DH frame i-1; DH frame i sits at
    ``Tz(d) Tx(a) Rx(alpha)`` in the joint frame and holds link i's data; the
    payload is a point mass (plus ``m rg^2 I``) at ``tool`` in frame n.
    """
    pin = pytest.importorskip("pinocchio")
    model = pin.Model()
    model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
    placement = pin.SE3.Identity()
    parent = 0
    for i, spec in enumerate(joints):
        assert spec["type"] == "revolute"
        jid = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i}")
        rot = rot_x(spec["alpha"])
        frame = pin.SE3(rot, np.array([spec["a"], 0.0, spec["d"]]))
        ixx, iyy, izz, ixy, ixz, iyz = spec["link"]["inertia"]
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
        com = rot @ np.asarray(spec["link"]["com"], dtype=float) + frame.translation
        model.appendBodyToJoint(jid, pin.Inertia(spec["link"]["mass"], com, rot @ inertia @ rot.T), pin.SE3.Identity())
        placement, parent = frame, jid
    if payload:
        point = placement.rotation @ np.asarray(tool, dtype=float) + placement.translation
        model.appendBodyToJoint(
            parent, pin.Inertia(payload, point, payload * radius_of_gyration**2 * np.eye(3)), pin.SE3.Identity()
        )
    return model, model.createData()


def pin_motor_torque(joints, gravity, payload, q, qd, qdd, **payload_point):
    """Rigid-model motor torque ``u = rnea(q, q', q'') + J_r q'' + B q'`` per sample, N m."""
    pin = pytest.importorskip("pinocchio")
    model, data = pin_model(joints, gravity, payload, **payload_point)
    rotor = drive_table(joints, "rotor_inertia")
    friction = np.nan_to_num(drive_table(joints, "friction"))
    tau = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd)])
    return tau + rotor * qdd + friction * qd


# ---------------------------------------------------------------- closed forms
@pytest.mark.parametrize("cap, kind", [(None, "torque-speed"), (150.0, "torque-limit")])
def test_vertical_prismatic_lift_matches_closed_form(cap, kind):
    mass, rotor, friction, stall, speed = 2.0, 0.5, 3.0, 400.0, 2.0
    joints = [
        joint(
            0.0,
            mass,
            kind="prismatic",
            com=[0.0, 0.0, 0.1],
            inertia=[0.01] * 3 + [0.0] * 3,
            rotor_inertia=rotor,
            friction=friction,
            stall_torque=stall,
            no_load_speed=speed,
            torque_limit=cap,
        )
    ]
    problem = make_problem(joints, [0.0], [0.6], duration=1.0, gravity=(0.0, 0.0, -G), nodes=201, experimental_mass=3.0)
    result = solve_pointwise(problem)

    t = np.linspace(0.0, 1.0, 201)
    _, qd, qdd = (v[:, 0] for v in quintic([0.0], [0.6], 1.0, t))
    upper = stall * (1 - qd / speed)
    if cap is not None:
        upper = np.minimum(upper, cap)
    # (m_link + m)(q'' + g) + J_r q'' + B q' <= upper, with q'' + g > 0 on this stroke
    assert np.all(qdd + G > 0)
    lifted = (upper - rotor * qdd - friction * qd) / (qdd + G) - mass
    expected = float(np.min(lifted))

    assert result.success and result.status == "solved"
    assert result.payload == pytest.approx(expected, rel=1e-10)
    assert result.binding == {"kind": kind, "joint": 0, "time_s": pytest.approx(t[np.argmin(lifted)])}
    assert result.coefficients["actuator"] * 3.0 == pytest.approx(lifted, rel=1e-10)
    assert np.all(np.isinf(result.coefficients["accuracy"]))


@pytest.mark.parametrize("inverse_model, stiffness", [("rigid", None), ("elastic", 500.0)])
def test_static_pose_gives_static_capacity(inverse_model, stiffness):
    stall = (50.0, 20.0)
    joints = [
        joint(
            1.0, 3.0, stiffness=stiffness, rotor_inertia=0.05, friction=0.2, stall_torque=stall[0], no_load_speed=5.0
        ),
        joint(
            0.8, 2.0, stiffness=stiffness, rotor_inertia=0.05, friction=0.2, stall_torque=stall[1], no_load_speed=5.0
        ),
    ]
    pose = [0.4, -1.1]
    problem = make_problem(joints, pose, pose, nodes=11, inverse_model=inverse_model)
    result = solve_pointwise(problem)

    c1, c12 = math.cos(pose[0]), math.cos(pose[0] + pose[1])
    elbow, com1, com2, tip = c1, 0.5 * c1, c1 + 0.4 * c12, c1 + 0.8 * c12
    holding = np.array([G * (3.0 * com1 + 2.0 * com2), G * 2.0 * (com2 - elbow)])
    arm = np.array([tip, tip - elbow])  # horizontal lever of the payload about each joint
    capacity = (np.array(stall) - np.sign(arm) * holding) / (G * np.abs(arm))

    assert result.success
    assert result.payload == pytest.approx(float(np.min(capacity)), rel=1e-10)
    assert result.binding["kind"] == "torque-speed"
    assert result.binding["joint"] == int(np.argmin(capacity))
    assert np.allclose(result.trajectory["qd"], 0.0) and np.allclose(result.trajectory["thetad"], 0.0)
    assert any("accuracy constraint is not applied" in w for w in result.warnings)


# ------------------------------------------------------------ Pinocchio oracle
PLANAR_2R = [
    joint(1.0, 3.0, rotor_inertia=0.05, friction=0.1, stall_torque=250.0, no_load_speed=8.0),
    joint(0.8, 2.0, rotor_inertia=0.05, friction=0.1, stall_torque=80.0, no_load_speed=10.0),
]
SPATIAL_3R = [
    joint(
        0.0,
        4.0,
        alpha=HALF_PI,
        d=0.4,
        com=[0.0, -0.1, 0.02],
        inertia=[0.05, 0.04, 0.05, 0.001, 0.0, 0.002],
        rotor_inertia=0.02,
        friction=0.5,
        stall_torque=80.0,
        no_load_speed=6.0,
    ),
    joint(0.6, 3.0, rotor_inertia=0.05, friction=0.3, stall_torque=160.0, no_load_speed=6.0, torque_limit=90.0),
    joint(0.5, 2.0, rotor_inertia=0.03, friction=0.2, stall_torque=40.0, no_load_speed=8.0),
]
CASES = {
    "planar-2R": dict(
        joints=PLANAR_2R,
        start=[-1.2, 0.3],
        goal=[0.6, 1.4],
        duration=1.0,
        gravity=(0.0, -G, 0.0),
        tool=(0.0, 0.0, 0.0),
        radius_of_gyration=0.0,
    ),
    "spatial-3R": dict(
        joints=SPATIAL_3R,
        start=[0.0, -0.3, 0.5],
        goal=[1.2, 0.8, -0.4],
        duration=1.2,
        gravity=(0.0, 0.0, -G),
        tool=(0.05, 0.02, 0.01),
        radius_of_gyration=0.05,
    ),
}


def case_problem(name, nodes=61, **options):
    case = CASES[name]
    return make_problem(
        case["joints"],
        case["start"],
        case["goal"],
        duration=case["duration"],
        gravity=case["gravity"],
        tool=case["tool"],
        radius_of_gyration=case["radius_of_gyration"],
        nodes=nodes,
        experimental_mass=1.5,
        **options,
    ), case


def case_motion(case, nodes, payload):
    """Samples, motor torques (Pinocchio) and envelope of a case at ``payload`` kg."""
    t = np.linspace(0.0, case["duration"], nodes)
    q, qd, qdd = quintic(case["start"], case["goal"], case["duration"], t)
    u = pin_motor_torque(
        case["joints"],
        case["gravity"],
        payload,
        q,
        qd,
        qdd,
        tool=case["tool"],
        radius_of_gyration=case["radius_of_gyration"],
    )
    lower, upper = dc_envelope(case["joints"], qd)
    return t, q, qd, u, lower, upper


@pytest.mark.pinocchio
@pytest.mark.parametrize("name", sorted(CASES))
def test_payload_matches_pinocchio_rnea(name):
    problem, case = case_problem(name)
    result = solve_pointwise(problem)

    t, q, qd, u_n, lower, upper = case_motion(case, 61, 0.0)
    _, _, _, u_e, _, _ = case_motion(case, 61, 1.5)
    expected, (j, i) = largest_payload(u_n, u_e, 1.5, lower, upper)

    assert result.success and result.status == "solved"
    assert 0 < expected < np.inf
    assert result.payload == pytest.approx(expected, rel=1e-9)
    assert result.binding["joint"] == i
    assert result.binding["time_s"] == pytest.approx(t[j])
    assert result.experimental_mass_kg == 1.5
    assert result.nodes == 61 and result.method == "pointwise" and result.mode == "tracking"
    assert np.allclose(result.trajectory["q"], q, rtol=0, atol=1e-12)


@pytest.mark.pinocchio
def test_binding_constraint_is_active_and_others_hold():
    problem, case = case_problem("spatial-3R")
    result = solve_pointwise(problem)
    t, _, _, u, lower, upper = case_motion(case, 61, result.payload)

    j = int(np.argmin(np.abs(t - result.binding["time_s"])))
    i = result.binding["joint"]
    scale = 1e-9 * max(np.max(np.abs(u)), 1.0)
    assert min(abs(u[j, i] - upper[j, i]), abs(u[j, i] - lower[j, i])) <= scale
    assert np.all(u <= upper + scale) and np.all(u >= lower - scale)
    assert np.allclose(result.trajectory["u"], u, rtol=0, atol=scale)
    assert np.allclose(result.trajectory["upper"], upper, rtol=0, atol=scale)
    assert np.allclose(result.trajectory["lower"], lower, rtol=0, atol=scale)
    assert result.verification["max_envelope_violation_nm"] <= scale
    assert np.allclose(result.control(t), u, rtol=0, atol=scale)
    assert result.control(float(t[j])) == pytest.approx(u[j], abs=scale)
    assert result.control_breakpoints.size == 0


# ------------------------------------------------------------ elastic inverse
def elastic_2r(stiffness, **drive):
    return [
        joint(
            1.0,
            3.0,
            stiffness=stiffness,
            rotor_inertia=0.05,
            friction=0.1,
            stall_torque=250.0,
            no_load_speed=8.0,
            **drive,
        ),
        joint(
            0.8,
            2.0,
            stiffness=stiffness,
            rotor_inertia=0.05,
            friction=0.1,
            stall_torque=80.0,
            no_load_speed=10.0,
            **drive,
        ),
    ]


def test_elastic_inverse_tends_to_rigid_as_stiffness_grows():
    payloads = {}
    for k in (300.0, 1e7):
        for inverse_model in ("rigid", "elastic"):
            problem = make_problem(elastic_2r(k), [-1.2, 0.3], [0.6, 1.4], inverse_model=inverse_model)
            result = solve_pointwise(problem)
            assert result.success
            assert result.extra["inverse_model"] == inverse_model
            payloads[k, inverse_model] = result.payload
    assert payloads[1e7, "elastic"] == pytest.approx(payloads[1e7, "rigid"], rel=1e-5)
    assert abs(payloads[300.0, "elastic"] / payloads[300.0, "rigid"] - 1) > 1e-3


def test_elastic_inverse_motor_speed_enters_the_envelope():
    problem = make_problem(elastic_2r(300.0), [-1.2, 0.3], [0.6, 1.4], inverse_model="elastic")
    result = solve_pointwise(problem)
    traj = result.trajectory
    lower, upper = dc_envelope(elastic_2r(300.0), traj["thetad"])
    assert not np.allclose(traj["thetad"], traj["qd"])
    assert np.allclose(traj["upper"], upper) and np.allclose(traj["lower"], lower)
    assert np.max(traj["u"] - traj["upper"]) <= 1e-9 and np.min(traj["u"] - traj["lower"]) >= -1e-9


# -------------------------------------------------------- accuracy coefficient
ACCURACY_START, ACCURACY_GOAL = [-HALF_PI, 0.0], [0.0, HALF_PI]


def accuracy_joints():
    """Elastic planar 2R (unit rods) with motors strong enough that the cube binds."""
    return [
        joint(1.0, 1.0, stiffness=2000.0, rotor_inertia=0.05, friction=0.1, stall_torque=3000.0, no_load_speed=20.0),
        joint(1.0, 1.0, stiffness=2000.0, rotor_inertia=0.05, friction=0.1, stall_torque=1500.0, no_load_speed=20.0),
    ]


def independent_deviation(problem, payload, t, controller=None):
    """Tool deviation (inf-norm) of the elastic 2R under Pinocchio feed-forward torques."""
    pin = pytest.importorskip("pinocchio")
    joints = accuracy_joints()
    model, data = pin_model(joints, (0.0, -G, 0.0), payload)
    rotor = drive_table(joints, "rotor_inertia")
    friction = drive_table(joints, "friction")
    stiffness = drive_table(joints, "stiffness")
    kp = np.asarray(controller["kp"]) if controller else np.zeros(2)
    kd = np.asarray(controller["kd"]) if controller else np.zeros(2)

    def control(time, x):
        q, qd, qdd = (v[0] for v in quintic(ACCURACY_START, ACCURACY_GOAL, 1.0, [time]))
        theta, thetad = x[2:4], x[6:8]
        u = pin.rnea(model, data, q, qd, qdd) + rotor * qdd + friction * qd
        return u + kp * (q - theta) + kd * (qd - thetad)

    q0 = np.array(ACCURACY_START)
    holding = pin.computeGeneralizedGravity(model, data, q0)
    x0 = np.concatenate([q0, q0 + holding / stiffness, np.zeros(4)])
    sim = simulate(problem, payload=payload, control=control, x0=x0, samples=t.size)
    assert sim.success

    def tip(q):
        return np.stack(
            [np.cos(q[:, 0]) + np.cos(q[:, 0] + q[:, 1]), np.sin(q[:, 0]) + np.sin(q[:, 0] + q[:, 1])], axis=1
        )

    desired = tip(quintic(ACCURACY_START, ACCURACY_GOAL, 1.0, t)[0])
    return np.max(np.abs(tip(sim.q) - desired), axis=1), sim


@pytest.mark.pinocchio
@pytest.mark.parametrize(
    "deflection, controller, interpolation",
    [
        (0.0012, None, 0.15),
        (0.01, {"kp": [2.0, 2.0], "kd": [1.0, 1.0]}, None),
    ],
)
def test_accuracy_coefficient_is_consistent(deflection, controller, interpolation):
    problem = make_problem(
        accuracy_joints(), ACCURACY_START, ACCURACY_GOAL, deflection=deflection, nodes=51, controller=controller
    )
    result = solve_pointwise(problem)
    t = result.trajectory["t"]

    delta_n, _ = independent_deviation(problem, 0.0, t, controller)
    delta_e, _ = independent_deviation(problem, 1.0, t, controller)
    grows = delta_e > delta_n
    c_p = np.where(grows, (deflection - delta_n) / np.where(grows, delta_e - delta_n, 1.0), np.inf)
    assert np.all(delta_n <= deflection)

    assert np.allclose(result.deviations["no_load"], delta_n, rtol=0, atol=1e-9)
    assert np.allclose(result.deviations["experimental"], delta_e, rtol=0, atol=1e-9)
    coefficients = result.coefficients["accuracy"]
    assert np.all(np.isfinite(coefficients) == np.isfinite(c_p))
    resolved = delta_e - delta_n > 1e-5  # c_p well above the integration noise
    assert np.allclose(coefficients[resolved], c_p[resolved], rtol=1e-5)

    j = int(np.argmin(c_p))
    assert result.success and result.binding["kind"] == "cube" and result.binding["joint"] is None
    assert result.binding["time_s"] == pytest.approx(t[j])
    assert np.min(coefficients) < np.min(result.coefficients["actuator"])
    assert result.payload == pytest.approx(np.min(c_p) * 1.0, rel=1e-6)
    assert result.extra["accuracy_time_s"] > 0
    assert result.verification["tool"] == "simulated"
    if interpolation is not None:
        simulated = np.max(np.abs(result.trajectory["tool"] - result.trajectory["tool_desired"]), axis=1)
        assert simulated[j] == pytest.approx(deflection, rel=interpolation)


@pytest.mark.slow
def test_iterated_experimental_mass_reaches_the_cube():
    deflection = 0.0012
    problem = make_problem(
        accuracy_joints(), ACCURACY_START, ACCURACY_GOAL, deflection=deflection, nodes=51, iterate=True
    )
    result = solve_pointwise(problem)
    assert result.success and result.binding["kind"] == "cube"
    assert 1 < result.iterations <= 20
    assert result.experimental_mass_kg == pytest.approx(result.payload, rel=1e-6)
    assert np.min(result.coefficients["accuracy"]) == pytest.approx(1.0, rel=1e-6)
    deviation = np.max(np.abs(result.trajectory["tool"] - result.trajectory["tool_desired"]), axis=1)
    j = int(np.argmin(np.abs(result.trajectory["t"] - result.binding["time_s"])))
    assert deviation[j] == pytest.approx(deflection, rel=1e-5)
    assert np.all(deviation <= deflection * (1 + 1e-5))


# ------------------------------------------------------------ errors, statuses
def test_point_to_point_mode_is_rejected():
    problem = make_problem(PLANAR_2R, [-1.2, 0.3], [0.6, 1.4], mode="point-to-point")
    with pytest.raises(
        ProblemError,
        match=r"solver.mode: pointwise needs a prescribed path "
        r"\(got 'point-to-point'\)",
    ):
        solve_pointwise(problem)


def test_elastic_inverse_rejects_spring_damping():
    problem = make_problem(elastic_2r(500.0, damping=0.3), [-1.2, 0.3], [0.6, 1.4], inverse_model="elastic")
    with pytest.raises(ProblemError, match=r"robot\.joints\[0\]\.drive\.damping"):
        solve_pointwise(problem)
    assert solve_pointwise(problem.with_values({"solver.inverse_model": "rigid"})).success


def test_zero_deflection_skips_the_accuracy_coefficient():
    problem = make_problem(elastic_2r(500.0), [-1.2, 0.3], [0.6, 1.4], deflection=0.0)
    result = solve_pointwise(problem)
    assert result.success
    assert np.all(np.isinf(result.coefficients["accuracy"]))
    assert result.extra["accuracy_time_s"] == 0.0
    assert any("accuracy constraint is not applied" in w for w in result.warnings)


def test_rigid_arm_on_a_rest_to_rest_path_is_not_limited_by_accuracy():
    """A rigid arm driven by its own inverse dynamics from rest follows a rest-to-rest
    path up to the integrator's tolerance, so the accuracy coefficients are huge."""
    problem = make_problem(PLANAR_2R, [-1.2, 0.3], [0.6, 1.4], deflection=0.01)
    result = solve_pointwise(problem)
    assert result.success and not result.warnings
    assert result.binding["kind"] != "cube"
    assert np.min(result.coefficients["accuracy"]) > 1e3 * np.min(result.coefficients["actuator"])
    assert np.max(np.abs(result.trajectory["tool"] - result.trajectory["tool_desired"])) < 1e-7
    settled = solve_pointwise(problem.with_values({"constraints.settle": True}))
    assert settled.payload == result.payload
    assert any("constraints.settle" in w for w in settled.warnings)


def test_infeasible_without_payload():
    weak = [
        joint(1.0, 3.0, stall_torque=10.0, no_load_speed=8.0),
        joint(0.8, 2.0, stall_torque=40.0, no_load_speed=10.0),
    ]
    result = solve_pointwise(make_problem(weak, [-1.2, 0.3], [0.6, 1.4]))
    assert not result.success and result.status == "infeasible_without_payload"
    assert math.isnan(result.payload)
    assert np.min(result.coefficients["actuator"]) == 0.0
    assert result.binding["joint"] == 0
    assert result.to_dict()["payload_kg"] is None


def test_unbounded_when_the_load_costs_no_torque():
    # horizontal plane, at rest: the payload needs no torque at any sample
    problem = make_problem(PLANAR_2R, [0.3, 0.5], [0.3, 0.5], gravity=(0.0, 0.0, -G), nodes=5)
    result = solve_pointwise(problem)
    assert not result.success and result.status == "unbounded"
    assert math.isnan(result.payload)
    assert np.all(np.isinf(result.coefficients["actuator"]))
    assert result.binding["kind"] is None


def test_dispatch_and_json():
    problem = make_problem(PLANAR_2R, [-1.2, 0.3], [0.6, 1.4], nodes=21)
    result = solve(problem, method="pointwise", nodes=31)
    assert result.nodes == 31 and result.success
    record = json.loads(json.dumps(result.to_dict()))
    assert record["method"] == "pointwise"
    assert record["payload_kg"] == pytest.approx(result.payload)
    assert len(record["coefficients"]["actuator"]) == 31
    assert record["experimental_mass_kg"] == 1.0
    assert set(record) >= {"actuator_time_s", "accuracy_time_s", "inverse_model"}
    assert "payload" in result.summary()
