"""Drives from data sheets (DESIGN section 12): motor and gear tables, the thermal rule, gear ratings.

The oracle is numeric Pinocchio: the rigid arm built by Pinocchio itself (its URDF parser
for the UR5 of example-robot-data, ``conftest.make_pinocchio_model`` for the PUMA 560's DH
table), the point payload a body of its own. The tests turn the data sheets into
joint-side values themselves (``tau_s = N eta tau_s,m``, ``w_0 = w_0,m / N``,
``J_r = N^2 (J_m + J_g)``, ``B = N^2 B_m``, ``rated = N eta tau_rated,m``) and build the
motor torque of a rigid joint on the prescribed path from Pinocchio's RNEA,
``u = rnea(q, q', q''; m) + J_r q'' + B q'``, the gear output torque ``rnea`` and the
holding torque at the goal from Pinocchio's generalized gravity. Each rule's payload limit
is then computed here with code of its own: the integrals by a 400-point Gauss-Legendre
rule (the solver integrates its samples by Simpson's rule), the thermal limit as the
largest root of the quadratic fitted through three payloads, the gear average limit by
bisection, the peak limit as the smallest affine limit over the samples.
"""

from __future__ import annotations

import math
import warnings
from pathlib import Path

import numpy as np
import pytest
from conftest import make_pinocchio_model

import dlcc
from dlcc import cli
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
# motor: stall torque N m, no-load speed rad/s, rotor inertia kg m^2, friction N m s/rad
UR5_MOTORS = (
    (4.0, 600.0, 3.0e-5, 2.0e-6),
    (4.0, 600.0, 3.0e-5, 0.0),
    (4.0, 600.0, 3.0e-5, 1.0e-6),
    (1.0, 700.0, 8.0e-6, 0.0),
    (1.0, 700.0, 8.0e-6, 0.0),
    (1.0, 700.0, 8.0e-6, 5.0e-7),
)
# gear: ratio -, efficiency -, input inertia kg m^2
UR5_GEARS = (
    (101.0, 0.8, 4.0e-6),
    (121.0, 0.75, 4.0e-6),
    (101.0, 0.8, 4.0e-6),
    (81.0, 0.85, 1.0e-6),
    (81.0, 0.85, 1.0e-6),
    (51.0, 0.9, 1.0e-6),
)
PUMA_G = (62.6111, 107.815, 53.7063, 76.0364, 71.923, 76.686)  # Corke's |G|
PUMA_JM = (200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6)  # kg m^2
PUMA_B = (1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6)  # N m s/rad, motor side
GAUSS = 400


# --------------------------------------------------------------------- problems
def ur5_data(ratings=None, cycle_time=None, nodes=161):
    """A UR5 (rigid joints) with motor and gear tables on every joint; ``ratings`` maps a joint
    index to ``{"motor": {...}, "gear": {...}}`` entries added to its tables."""
    drives = {}
    for i, (name, motor, gear) in enumerate(zip(UR5_JOINTS, UR5_MOTORS, UR5_GEARS)):
        extra = (ratings or {}).get(i, {})
        drives[name] = {
            "motor": {
                "stall_torque": motor[0],
                "no_load_speed": motor[1],
                "rotor_inertia": motor[2],
                "friction": motor[3],
                **extra.get("motor", {}),
            },
            "gear": {"ratio": gear[0], "efficiency": gear[1], "rotor_inertia": gear[2], **extra.get("gear", {})},
            "torque_limit": 1.0e4,
        }
    data = {
        "problem": {"name": "ur5-drives", "gravity": [0.0, 0.0, -9.81]},
        "robot": {"urdf": UR5_URDF, "tip": "tool0", "drives": drives},
        "payload": {"tool": [0.0, 0.0, 0.05], "experimental_mass": 1.0},
        "trajectory": {
            "duration": 0.8,
            "space": "joint",
            "start": [0.3, -1.4, 1.3, -1.4, -1.5708, -0.75],
            "goal": [0.1, -1.2, 1.0, -1.5, -1.5708, 0.75],
        },
        "constraints": {"deflection": 0.0},
        "solver": {"method": "pointwise", "nodes": nodes, "inverse_model": "rigid"},
    }
    if cycle_time is not None:
        data["trajectory"]["cycle_time"] = cycle_time
    return data


def puma_data(ratings=None, cycle_time=None, nodes=151):
    """The PUMA 560 (DH) of problems/puma560.toml with rigid joints and Corke's motors and gears
    (motor stall torques 1.6 N m / 500 rad/s and 0.3 N m / 600 rad/s as that file assumes)."""
    data = dlcc.load_problem(PROBLEMS / "puma560.toml").to_dict()
    for i, joint in enumerate(data["robot"]["joints"]):
        extra = (ratings or {}).get(i, {})
        stall, speed = (1.6, 500.0) if i < 3 else (0.3, 600.0)
        joint["drive"] = {
            "motor": {
                "stall_torque": stall,
                "no_load_speed": speed,
                "rotor_inertia": PUMA_JM[i],
                "friction": PUMA_B[i],
                **extra.get("motor", {}),
            },
            "gear": {"ratio": PUMA_G[i], "efficiency": 0.9, **extra.get("gear", {})},
        }
    data["constraints"] = {"deflection": 0.0}
    data["solver"] = {"method": "pointwise", "nodes": nodes, "inverse_model": "rigid"}
    if cycle_time is not None:
        data["trajectory"]["cycle_time"] = cycle_time
    return data


def equivalents(drive: dict) -> dict:
    """The joint-side drive of a data-sheet drive table, computed here."""
    motor, gear = drive["motor"], drive.get("gear", {})
    ratio, eta = gear.get("ratio", 1.0), gear.get("efficiency", 1.0)
    out = {
        "stall_torque": ratio * eta * motor["stall_torque"],
        "no_load_speed": motor["no_load_speed"] / ratio,
        "rotor_inertia": ratio * ratio * (motor.get("rotor_inertia", 0.0) + gear.get("rotor_inertia", 0.0)),
        "friction": ratio * ratio * motor.get("friction", 0.0),
    }
    if "rated_torque" in motor:
        out["rated_torque"] = ratio * eta * motor["rated_torque"]
    if "stiffness" in gear:
        out["stiffness"] = gear["stiffness"]
    if "torque_limit" in drive:
        out["torque_limit"] = drive["torque_limit"]
    return out


def drive_tables(data) -> list:
    robot = data["robot"]
    return (
        [robot["drives"][name] for name in UR5_JOINTS]
        if "drives" in robot
        else [joint["drive"] for joint in robot["joints"]]
    )


# --------------------------------------------------------------------- the oracle
class Oracle:
    """Each rule's payload limit of a rigid arm on its quintic joint path, from Pinocchio."""

    def __init__(self, data):
        self.data = data
        problem = dlcc.problem_from_dict(data)
        self.problem = problem
        self.duration = float(problem.trajectory.duration)
        self.cycle = float(problem.trajectory.cycle_time or self.duration)
        self.drives = [equivalents(d) for d in drive_tables(data)]
        self.gears = [d.get("gear", {}) for d in drive_tables(data)]
        nodes, weights = np.polynomial.legendre.leggauss(GAUSS)
        self.t_gauss = 0.5 * self.duration * (nodes + 1.0)
        self.w_gauss = 0.5 * self.duration * weights
        self.t_samples = np.linspace(0.0, self.duration, int(problem.solver.nodes))
        self.q_goal = np.asarray(problem.trajectory.goal, dtype=float)
        self.field = {
            name: np.array([d.get(name, 0.0) for d in self.drives])
            for name in ("stall_torque", "no_load_speed", "rotor_inertia", "friction")
        }

    def pinocchio(self, mass: float):
        if "drives" in self.data["robot"]:
            path = robot_data_dir("tests") / "ur_description/urdf/ur5_robot.urdf"
            model = pin.buildModelFromUrdf(str(path))
            model.gravity = pin.Motion(np.array([0.0, 0.0, -9.81]), np.zeros(3))
            frame = model.frames[model.getFrameId("tool0")]
            if mass:
                tool = pin.SE3(np.eye(3), np.asarray(self.data["payload"]["tool"], dtype=float))
                model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + (frame.placement * tool).act(
                    pin.Inertia(mass, np.zeros(3), np.zeros((3, 3)))
                )
            return model, model.createData()
        model, data, _ = make_pinocchio_model(
            self.problem.robot, self.problem.gravity, mass, Payload(tool=self.problem.payload.tool)
        )
        return model, data

    def path(self, t):
        start = np.asarray(self.problem.trajectory.start, dtype=float)
        tau = (np.asarray(t, dtype=float) / self.duration)[:, None]
        s = 10 * tau**3 - 15 * tau**4 + 6 * tau**5
        s1 = (30 * tau**2 - 60 * tau**3 + 30 * tau**4) / self.duration
        s2 = (60 * tau - 180 * tau**2 + 120 * tau**3) / self.duration**2
        delta = self.q_goal - start
        return start + delta * s, delta * s1, delta * s2

    def torques(self, t, mass: float):
        """Link torque (gear output) and motor torque at times t, and the goal's holding torque."""
        model, data = self.pinocchio(mass)
        q, qd, qdd = self.path(t)
        link = np.array([pin.rnea(model, data, a, b, c) for a, b, c in zip(q, qd, qdd)])
        motor = link + self.field["rotor_inertia"] * qdd + self.field["friction"] * qd
        hold = np.array(pin.computeGeneralizedGravity(model, data, self.q_goal))
        return link, motor, hold

    def mean(self, mass, joint, power, motor_side):
        link, motor, hold = self.torques(self.t_gauss, mass)
        series = (motor if motor_side else link)[:, joint]
        total = self.w_gauss @ np.abs(series) ** power + (self.cycle - self.duration) * abs(hold[joint]) ** power
        return total / self.cycle

    def thermal(self, joint, rated):
        values = [self.mean(m, joint, 2, True) for m in (0.0, 1.0, 2.0)]
        if values[0] > rated**2:
            return 0.0
        coefficients = np.polyfit([0.0, 1.0, 2.0], values, 2)
        coefficients[-1] -= rated**2
        roots = [r.real for r in np.roots(coefficients) if abs(r.imag) < 1e-12 and r.real >= 0]
        return max(roots)

    def average(self, joint, rated):
        if self.mean(0.0, joint, 3, False) > rated**3:
            return 0.0
        low, high = 0.0, 1.0
        while self.mean(high, joint, 3, False) < rated**3:
            low, high = high, 2 * high
        for _ in range(60):
            middle = 0.5 * (low + high)
            low, high = (middle, high) if self.mean(middle, joint, 3, False) < rated**3 else (low, middle)
        return 0.5 * (low + high)

    def peak(self, joint, limit):
        link0, _, _ = self.torques(self.t_samples, 0.0)
        link1, _, _ = self.torques(self.t_samples, 1.0)
        per_kg = link1[:, joint] - link0[:, joint]
        best = math.inf
        for sign in (1.0, -1.0):
            grows = sign * per_kg > 1e-12
            if grows.any():
                best = min(best, float(np.min((limit - sign * link0[grows, joint]) / (sign * per_kg[grows]))))
        return best

    def envelope(self):
        _, u0, _ = self.torques(self.t_samples, 0.0)
        _, u1, _ = self.torques(self.t_samples, 1.0)
        _, qd, _ = self.path(self.t_samples)
        stall, speed = self.field["stall_torque"], self.field["no_load_speed"]
        best = math.inf
        for sign in (1.0, -1.0):
            numer = stall - sign * u0 - sign * stall / speed * qd
            denom = sign * (u1 - u0)
            grows = denom > 1e-12
            if grows.any():
                best = min(best, float(np.min(numer[grows] / denom[grows])))
        return best

    def no_load(self):
        """Per joint the RMS motor torque, the cube mean and the peak of the link torque, and
        the peak joint speed, with no payload (N m, rad/s)."""
        n = self.problem.n
        rms = np.array([math.sqrt(self.mean(0.0, j, 2, True)) for j in range(n)])
        cube = np.array([np.cbrt(self.mean(0.0, j, 3, False)) for j in range(n)])
        link, _, _ = self.torques(self.t_samples, 0.0)
        _, qd, _ = self.path(self.t_samples)
        return rms, cube, np.abs(link).max(axis=0), np.abs(qd).max(axis=0)


def relative(a, b):
    return abs(a - b) / abs(b)


ARMS = {"ur5": (ur5_data, 1), "puma560": (puma_data, 1)}  # builder, the joint that gets the rating


def rated_case(arm, rule, cycle_time):
    """A problem in which ``rule`` binds on one joint, its rating set from the no-load values
    the oracle finds (a quarter above them, so that a payload of some kg reaches it)."""
    build, joint = ARMS[arm]
    base = build(cycle_time=cycle_time)
    rms, cube, peak, _ = Oracle(base).no_load()
    gear = drive_tables(base)[joint]["gear"]
    factor = gear["ratio"] * gear["efficiency"]
    if rule == "thermal":
        extra = {"motor": {"rated_torque": 1.25 * rms[joint] / factor}}
    elif rule == "gear-peak":
        extra = {"gear": {"peak_torque": 1.25 * peak[joint]}}
    else:
        extra = {"gear": {"rated_torque": 1.25 * cube[joint]}}
    return build(ratings={joint: extra}, cycle_time=cycle_time), joint


# --------------------------------------------------------------------- pointwise against Pinocchio
@pytest.mark.pinocchio
@pytest.mark.parametrize("arm", sorted(ARMS))
@pytest.mark.parametrize("rule", ["thermal", "gear-peak", "gear-average"])
@pytest.mark.parametrize("cycle_time", [None, 2.5], ids=["no-dwell", "dwell"])
def test_each_rating_binds_at_pinocchios_limit(arm, rule, cycle_time):
    """The pointwise payload is the oracle's limit of the rating that binds, within 0.1 %, and
    the binding names it; the envelope's own limit is higher."""
    data, joint = rated_case(arm, rule, cycle_time)
    oracle = Oracle(data)
    tables = drive_tables(data)[joint]
    if rule == "thermal":
        expected = oracle.thermal(joint, oracle.drives[joint]["rated_torque"])
    elif rule == "gear-peak":
        expected = oracle.peak(joint, tables["gear"]["peak_torque"])
    else:
        expected = oracle.average(joint, tables["gear"]["rated_torque"])
    assert expected < oracle.envelope()
    result = dlcc.solve(dlcc.problem_from_dict(data), sensitivities=False)
    assert result.success, result.status
    assert relative(result.payload, expected) < 1e-3, (result.payload, expected)
    assert result.binding["kind"] == rule and result.binding["joint"] == joint
    column = {"thermal": "thermal", "gear-peak": "gear_peak", "gear-average": "gear_average"}[rule]
    table = result.utilization
    share = table.shares[joint, [c.key for c in table.columns].index(column)]
    assert abs(share - 1.0) < 1e-6


@pytest.mark.pinocchio
@pytest.mark.parametrize("arm", sorted(ARMS))
def test_data_sheet_drives_give_the_joint_side_files_payload_bit_for_bit(arm):
    """Motor and gear tables (a thermal rating on one joint) against the joint-side file whose
    fields the test computed from them: the same pointwise payload, to the bit."""
    data, joint = rated_case(arm, "thermal", 2.0)
    catalogue = dlcc.problem_from_dict(data)
    joint_side = catalogue.to_dict()
    if "drives" in joint_side["robot"]:
        for name in UR5_JOINTS:
            joint_side["robot"]["drives"][name] = equivalents(joint_side["robot"]["drives"][name])
    else:
        for table in joint_side["robot"]["joints"]:
            table["drive"] = equivalents(table["drive"])
    equivalent = dlcc.problem_from_dict(joint_side)
    assert equivalent.robot.joints[joint].drive.motor is None
    a = dlcc.solve(catalogue, sensitivities=False)
    b = dlcc.solve(equivalent, sensitivities=False)
    assert a.success and b.success
    assert a.payload == b.payload
    assert a.binding == b.binding


@pytest.mark.pinocchio
def test_a_path_faster_than_the_gears_input_speed_is_infeasible_naming_the_joint():
    """The elbow's gear allows 0.9 times the input speed the path needs: no payload, status
    ``infeasible_without_payload``, the binding and a warning name the joint and the key."""
    oracle = Oracle(ur5_data())
    _, _, _, speed = oracle.no_load()
    needed = UR5_GEARS[2][0] * speed[2]  # rad/s at the gear input
    data = ur5_data(ratings={2: {"gear": {"max_input_speed": 0.9 * needed}}})
    result = dlcc.solve(dlcc.problem_from_dict(data), sensitivities=False)
    assert not result.success and result.status == "infeasible_without_payload"
    assert math.isnan(result.payload)
    assert result.binding["kind"] == "gear-input-speed" and result.binding["joint"] == 2
    assert any(
        "joints[2] (elbow_joint)" in w and "robot.drives.elbow_joint.gear.max_input_speed" in w for w in result.warnings
    )
    # exact tracking by collocation (R_p = 0) says the same
    exact = dlcc.solve(dlcc.problem_from_dict(data), method="collocation", sensitivities=False)
    assert not exact.success and exact.status == "infeasible_without_payload"
    assert exact.binding["kind"] == "gear-input-speed" and exact.binding["joint"] == 2
    assert any(
        "joints[2] (elbow_joint)" in w and "robot.drives.elbow_joint.gear.max_input_speed" in w for w in exact.warnings
    )
    # with room to spare the speed rule does not bind, and its utilization is N |w| / max_input_speed
    data = ur5_data(ratings={2: {"gear": {"max_input_speed": 2.0 * needed}}})
    result = dlcc.solve(dlcc.problem_from_dict(data), sensitivities=False)
    assert result.success and result.binding["kind"] != "gear-input-speed"
    table = dlcc.utilization(dlcc.problem_from_dict(data), 0.0, samples=int(data["solver"]["nodes"]))
    share = table.shares[2, [c.key for c in table.columns].index("input_speed")]
    assert abs(share - 0.5) < 1e-9


@pytest.mark.pinocchio
def test_thermal_sensitivities_are_the_oracles_derivatives():
    """dm*/d(motor.rated_torque), dm*/d(gear.ratio) and dm*/d(trajectory.cycle_time) of a thermal
    binding against central differences of the oracle's own thermal limit."""
    data, joint = rated_case("ur5", "thermal", 2.0)
    result = dlcc.solve(dlcc.problem_from_dict(data))
    key = f"robot.drives.{UR5_JOINTS[joint]}"
    tables = drive_tables(data)[joint]

    def limit(changes):
        moved = dlcc.problem_from_dict(data).with_values(changes).to_dict()
        oracle = Oracle(moved)
        return oracle.thermal(joint, oracle.drives[joint]["rated_torque"])

    for name, value in (
        (f"{key}.motor.rated_torque", tables["motor"]["rated_torque"]),
        (f"{key}.gear.ratio", tables["gear"]["ratio"]),
        ("trajectory.cycle_time", 2.0),
    ):
        h = 1e-4 * value
        expected = (limit({name: value + h}) - limit({name: value - h})) / (2 * h)
        assert relative(result.sensitivities[name], expected) < 1e-4, (name, result.sensitivities[name], expected)


@pytest.mark.pinocchio
def test_exact_tracking_collocation_equals_the_oracle_with_a_gear_average_rating():
    """Collocation with R_p = 0 (exact tracking, no NLP) on the UR5 with a dwell: the gear-average
    limit of the oracle within 0.1 %."""
    data, joint = rated_case("ur5", "gear-average", 2.5)
    data["solver"] = {"method": "collocation", "nodes": 60}
    oracle = Oracle({**data, "solver": {"method": "pointwise", "nodes": 161}})
    expected = oracle.average(joint, drive_tables(data)[joint]["gear"]["rated_torque"])
    result = dlcc.solve(dlcc.problem_from_dict(data), sensitivities=False)
    assert result.success and result.status == "exact_tracking"
    assert result.binding["kind"] == "gear-average"
    assert relative(result.payload, expected) < 1e-3


# --------------------------------------------------------------------- collocation on an elastic arm
def elastic_two_link(rated=(24.0, 12.0), cycle_time=1.5):
    """problems/two_link_elastic.toml with its drives as motor and gear tables (ratio 100) and a
    thermal rating per joint (joint side, N m)."""
    data = dlcc.load_problem(PROBLEMS / "two_link_elastic.toml").to_dict()
    for joint, rating in zip(data["robot"]["joints"], rated):
        drive = joint["drive"]
        joint["drive"] = {
            "motor": {
                "stall_torque": drive["stall_torque"] / 80.0,
                "no_load_speed": 100.0 * drive["no_load_speed"],
                "rotor_inertia": drive["rotor_inertia"] / 1e4 - 1e-6,
                "rated_torque": rating / 80.0,
            },
            "gear": {"ratio": 100.0, "efficiency": 0.8, "rotor_inertia": 1e-6, "stiffness": drive["stiffness"]},
        }
    data["trajectory"]["cycle_time"] = cycle_time
    return data


def test_flat_and_hermite_simpson_agree_with_a_thermal_rating_and_verify_it():
    """The two-link elastic arm with data-sheet drives and a thermal rating that binds: the flat
    and Hermite-Simpson payloads agree within 1 %, and each re-integrated RMS torque is within
    ``envelope_tolerance`` of its rating."""
    problem = dlcc.problem_from_dict(elastic_two_link())
    rated = [joint.drive.rated_torque for joint in problem.robot.joints]
    payloads = {}
    for scheme in ("flat", "hermite-simpson"):
        result = dlcc.solve(problem, scheme=scheme, sensitivities=False)
        assert result.success, (scheme, result.status)
        assert result.binding["kind"] == "thermal" and result.binding["joint"] == 0
        rms = result.verification["ratings"]["thermal"]
        tolerance = problem.solver.envelope_tolerance
        assert all(value <= limit * (1 + tolerance) for value, limit in zip(rms, rated)), rms
        assert rms[0] >= rated[0] * (1 - tolerance)
        payloads[scheme] = result.payload
    assert relative(payloads["flat"], payloads["hermite-simpson"]) < 0.01, payloads


def test_collocation_data_sheet_drives_give_the_joint_side_payload_bit_for_bit():
    """The flat solve of the elastic two-link arm from data sheets and from the joint-side values
    the test computes from them: the same payload to the bit."""
    data = elastic_two_link()
    equivalent = {
        **data,
        "robot": {"joints": [{**joint, "drive": equivalents(joint["drive"])} for joint in data["robot"]["joints"]]},
    }
    a = dlcc.solve(dlcc.problem_from_dict(data), scheme="flat", sensitivities=False)
    b = dlcc.solve(dlcc.problem_from_dict(equivalent), scheme="flat", sensitivities=False)
    assert a.success and b.success and a.payload == b.payload


# --------------------------------------------------------------------- the problem layer
def catalogue_problem(**drive_changes):
    data = elastic_two_link()
    data["robot"]["joints"][0]["drive"].update(drive_changes)
    return data


def test_a_data_sheet_drive_stores_its_tables_and_its_equivalents():
    problem = dlcc.problem_from_dict(elastic_two_link())
    drive = problem.robot.joints[0].drive
    expected = equivalents(elastic_two_link()["robot"]["joints"][0]["drive"])
    for name, value in expected.items():
        assert getattr(drive, name) == value, name
    table = problem.to_dict()["robot"]["joints"][0]["drive"]
    assert set(table) == {"motor", "gear"}
    assert dlcc.problem_from_dict(problem.to_dict()) == problem
    built = dlcc.Drive(motor=drive.motor, gear=drive.gear)
    assert built == drive


def test_a_data_sheet_problem_saves_and_loads_back_equal(tmp_path):
    problem = dlcc.problem_from_dict(elastic_two_link())
    path = tmp_path / "drives.toml"
    dlcc.save_problem(problem, path)
    assert dlcc.load_problem(path) == problem


@pytest.mark.parametrize(
    "change, key, value",
    [
        ({"gear": {"ratio": 0.0}}, "robot.joints[0].drive.gear.ratio", "0.0"),
        ({"gear": {"ratio": -100.0}}, "robot.joints[0].drive.gear.ratio", "-100.0"),
        ({"gear": {"ratio": 100.0, "efficiency": 0.0}}, "robot.joints[0].drive.gear.efficiency", "0.0"),
        ({"gear": {"ratio": 100.0, "efficiency": 1.2}}, "robot.joints[0].drive.gear.efficiency", "1.2"),
        ({"gear": {"ratio": 100.0, "peak_torque": -5.0}}, "robot.joints[0].drive.gear.peak_torque", "-5.0"),
        ({"gear": {"ratio": 100.0, "rated_torque": -1.0}}, "robot.joints[0].drive.gear.rated_torque", "-1.0"),
        (
            {"motor": {"stall_torque": 0.7, "no_load_speed": 800.0, "rated_torque": -0.2}},
            "robot.joints[0].drive.motor.rated_torque",
            "-0.2",
        ),
        ({"stall_torque": 60.0}, "robot.joints[0].drive.stall_torque", "60.0"),
    ],
)
def test_bad_drive_tables_are_one_line_errors_naming_key_and_value(change, key, value):
    data = catalogue_problem()
    drive = data["robot"]["joints"][0]["drive"]
    for table, fields in change.items():
        if isinstance(fields, dict):
            drive[table] = {**drive[table], **fields}
        else:
            drive[table] = fields
    with pytest.raises(ProblemError) as info:
        dlcc.problem_from_dict(data)
    message = str(info.value)
    assert "\n" not in message and key in message and f"(got {value})" in message
    if "stall_torque" in change:
        assert "robot.joints[0].drive.motor" in message  # both forms named


def test_a_negative_joint_side_rating_and_a_short_cycle_are_errors():
    data = dlcc.load_problem(PROBLEMS / "two_link_elastic.toml").to_dict()
    data["robot"]["joints"][1]["drive"]["rated_torque"] = -3.0
    with pytest.raises(ProblemError, match=r"robot\.joints\[1\]\.drive\.rated_torque: must be > 0 \(got -3\.0\)"):
        dlcc.problem_from_dict(data)
    data = dlcc.load_problem(PROBLEMS / "two_link_elastic.toml").to_dict()
    data["trajectory"]["cycle_time"] = 0.5
    with pytest.raises(ProblemError) as info:
        dlcc.problem_from_dict(data)
    assert "trajectory.cycle_time: shorter than the motion" in str(info.value) and "(got 0.5)" in str(info.value)
    data = catalogue_problem()
    del data["robot"]["joints"][0]["drive"]["motor"]
    with pytest.raises(ProblemError, match=r"robot\.joints\[0\]\.drive\.gear: a gear needs its motor"):
        dlcc.problem_from_dict(data)


def test_a_bad_drive_file_is_exit_code_2_with_one_line(tmp_path, capsys):
    problem = dlcc.problem_from_dict(elastic_two_link())
    path = tmp_path / "bad.toml"
    dlcc.save_problem(problem, path)
    text = path.read_text().replace("efficiency = 0.8", "efficiency = 1.5", 1)
    path.write_text(text)
    code = cli.main(["check", str(path)])
    err = capsys.readouterr().err
    assert code == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "gear.efficiency: must be in (0, 1] (got 1.5)" in lines[0], lines


@pytest.mark.parametrize(
    "change, key",
    [
        ({"motor": {"no_load_speed": 8000.0}}, "robot.joints[0].drive.motor.no_load_speed"),
        ({"motor": {"rotor_inertia": 12.0}}, "robot.joints[0].drive.motor.rotor_inertia"),
        ({"gear": {"rotor_inertia": 3.0}}, "robot.joints[0].drive.gear.rotor_inertia"),
        ({"gear": {"max_input_speed": 6000.0}}, "robot.joints[0].drive.gear.max_input_speed"),
    ],
)
def test_unit_slips_in_data_sheets_warn_naming_the_key(change, key):
    data = catalogue_problem()
    drive = data["robot"]["joints"][0]["drive"]
    for table, fields in change.items():
        drive[table] = {**drive[table], **fields}
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        dlcc.problem_from_dict(data)
    messages = [str(w.message) for w in caught if issubclass(w.category, ProblemWarning)]
    assert any(key in m for m in messages), messages


def test_a_joint_side_no_load_speed_that_looks_like_rpm_warns():
    data = dlcc.load_problem(PROBLEMS / "two_link_elastic.toml").to_dict()
    data["robot"]["joints"][0]["drive"]["no_load_speed"] = 3000.0
    with pytest.warns(ProblemWarning, match=r"robot\.joints\[0\]\.drive\.no_load_speed: above 50 rad/s"):
        dlcc.problem_from_dict(data)


# --------------------------------------------------------------------- sizing
@pytest.mark.pinocchio
def test_size_scales_the_rated_torque_with_the_stall_torque():
    """``size_motors`` on a thermal binding: the exact pointwise factor s makes the oracle's
    thermal limit, with the rated torque scaled by s too, the payload asked for."""
    data, joint = rated_case("ur5", "thermal", 2.0)
    problem = dlcc.problem_from_dict(data)
    key = f"robot.drives.{UR5_JOINTS[joint]}.motor.stall_torque"
    result = dlcc.size_motors(problem, payload=2.0, scale=[key])
    assert result.success, result.status
    assert f"robot.drives.{UR5_JOINTS[joint]}.motor.rated_torque" in result.scaled_keys
    moved = problem.with_values({k: result.scale * problem.get_value(k) for k in result.scaled_keys})
    oracle = Oracle(moved.to_dict())
    assert relative(oracle.thermal(joint, oracle.drives[joint]["rated_torque"]), 2.0) < 1e-5
    assert result.binding["kind"] == "thermal"


CATALOGUE = {
    "joints": [1, 2],
    "motors": [
        {
            "name": "small",
            "mass": 0.6,
            "stall_torque": 1.2,
            "no_load_speed": 500.0,
            "rotor_inertia": 1.5e-4,
            "rated_torque": 0.35,
            "friction": 1.0e-3,
        },
        {
            "name": "large",
            "mass": 1.4,
            "stall_torque": 2.4,
            "no_load_speed": 500.0,
            "rotor_inertia": 3.0e-4,
            "rated_torque": 0.9,
            "friction": 1.0e-3,
        },
    ],
    "gears": [
        {
            "name": "G80",
            "mass": 0.3,
            "ratio": 80.0,
            "efficiency": 0.8,
            "rotor_inertia": 2e-5,
            "rated_torque": 45.0,
            "peak_torque": 120.0,
        },
        {
            "name": "G110",
            "mass": 0.5,
            "ratio": 110.0,
            "efficiency": 0.8,
            "rotor_inertia": 2e-5,
            "rated_torque": 60.0,
            "peak_torque": 160.0,
        },
    ],
}


def oracle_joint_limit(data, joint) -> float:
    """A joint's own payload limit from the oracle: its envelope rows and its ratings."""
    oracle = Oracle(data)
    _, u0, _ = oracle.torques(oracle.t_samples, 0.0)
    _, u1, _ = oracle.torques(oracle.t_samples, 1.0)
    _, qd, _ = oracle.path(oracle.t_samples)
    stall, speed = oracle.field["stall_torque"][joint], oracle.field["no_load_speed"][joint]
    best = math.inf
    for sign in (1.0, -1.0):
        numer = stall - sign * u0[:, joint] - sign * stall / speed * qd[:, joint]
        denom = sign * (u1[:, joint] - u0[:, joint])
        grows = denom > 1e-12
        if grows.any():
            best = min(best, float(np.min(numer[grows] / denom[grows])))
    drive, gear = oracle.drives[joint], oracle.gears[joint]
    if "rated_torque" in drive:
        best = min(best, oracle.thermal(joint, drive["rated_torque"]))
    if "rated_torque" in gear:
        best = min(best, oracle.average(joint, gear["rated_torque"]))
    if "peak_torque" in gear:
        best = min(best, oracle.peak(joint, gear["peak_torque"]))
    return best


@pytest.mark.pinocchio
def test_catalogue_sizing_takes_the_lightest_pair_the_oracle_finds_carrying():
    """The PUMA 560 with a dwell, its shoulder and elbow sized from a catalogue of 2 motors and
    2 gears: per joint the lightest pair whose own limit (oracle: envelope, thermal, gear
    average and peak from Pinocchio) carries the payload, and the final solve carries it."""
    data = puma_data(cycle_time=3.0)
    problem = dlcc.problem_from_dict(data)
    payload = 2.0
    expected = {}
    for joint in CATALOGUE["joints"]:
        carrying = []
        for motor in CATALOGUE["motors"]:
            for gear in CATALOGUE["gears"]:
                moved = puma_data(cycle_time=3.0)
                table = moved["robot"]["joints"][joint]["drive"]
                table["motor"] = {k: v for k, v in motor.items() if k not in ("name", "mass")}
                table["gear"] = {k: v for k, v in gear.items() if k not in ("name", "mass")}
                if oracle_joint_limit(moved, joint) >= payload:
                    carrying.append((motor["mass"] + gear["mass"], motor["name"], gear["name"]))
        expected[joint] = min(carrying)
    result = dlcc.size_motors(problem, payload=payload, catalogue=CATALOGUE)
    assert result.success, (result.status, result.warnings)
    got = {c["joint"]: (c["mass_kg"], c["motor"], c["gear"]) for c in result.choice}
    assert got == expected
    assert result.capacity >= payload
    data = result.to_dict()
    assert data["study"] == "size_catalogue" and len(data["choice"]) == 2


def test_no_pair_that_carries_names_the_joint():
    data = puma_data(cycle_time=3.0)
    result = dlcc.size_motors(dlcc.problem_from_dict(data), payload=50.0, catalogue=CATALOGUE)
    assert not result.success and result.status == "no_pair_carries_payload"
    assert any(w.startswith("joints[1]: no pair of the catalogue carries 50 kg") for w in result.warnings)


@pytest.mark.parametrize(
    "change, message",
    [
        (lambda c: c["motors"][1].update(rated_torque=-0.2), "motors[1].rated_torque: must be > 0 (got -0.2)"),
        (lambda c: c["gears"][0].pop("mass"), "gears[0].mass: expected a mass >= 0, kg (got None)"),
        (lambda c: c["gears"][1].update(ratio=0.0), "gears[1].ratio: must be > 0 (got 0.0)"),
        (lambda c: c["motors"][0].update(power=100.0), "motors[0].power: unknown key"),
        (lambda c: c.update(joints=["knee"]), "joints: not a joint of the problem"),
    ],
)
def test_bad_catalogues_are_one_line_errors(change, message, tmp_path):
    import copy

    catalogue = copy.deepcopy(CATALOGUE)
    change(catalogue)
    with pytest.raises(ProblemError) as info:
        dlcc.size_motors(dlcc.problem_from_dict(puma_data()), payload=1.0, catalogue=catalogue)
    assert message in str(info.value) and "\n" not in str(info.value)


def test_cli_size_with_a_catalogue(tmp_path, capsys):
    import json

    problem_path = tmp_path / "puma.toml"
    dlcc.save_problem(dlcc.problem_from_dict(puma_data(cycle_time=3.0)), problem_path)
    lines = [f"joints = {json.dumps(CATALOGUE['joints'])}"]
    for kind in ("motors", "gears"):
        for entry in CATALOGUE[kind]:
            lines.append(f"[[{kind}]]")
            lines += [f"{k} = {json.dumps(v)}" for k, v in entry.items()]
    catalogue = tmp_path / "catalogue.toml"
    catalogue.write_text("\n".join(lines) + "\n")
    code = cli.main(
        [
            "size",
            str(problem_path),
            "--payload",
            "2",
            "--catalogue",
            str(catalogue),
            "--json",
            str(tmp_path / "out.json"),
        ]
    )
    out = capsys.readouterr().out
    assert code == 0 and "choice    joints[1]" in out
    assert json.loads((tmp_path / "out.json").read_text())["choice"][0]["joint"] == 1
    code = cli.main(
        [
            "size",
            str(problem_path),
            "--payload",
            "2",
            "--catalogue",
            str(catalogue),
            "--scale",
            "robot.joints[1].drive.motor.stall_torque",
        ]
    )
    assert code == 2 and "--catalogue: not allowed with --scale" in capsys.readouterr().err


# --------------------------------------------------------------------- collocation sensitivities, scenarios
def test_flat_sensitivity_of_a_thermal_rating_is_the_difference_of_re_solves():
    """dm*/d(motor.rated_torque) and dm*/d(trajectory.cycle_time) of the flat solve (from the
    cycle row's multiplier, through the chain rule of the data sheets) against central
    differences of verified re-solves."""
    problem = dlcc.problem_from_dict(elastic_two_link()).with_values({"solver.nodes": 30})
    result = dlcc.solve(problem, scheme="flat")
    assert result.success and result.binding["kind"] == "thermal"
    for key, h in (("robot.joints[0].drive.motor.rated_torque", 1e-3), ("trajectory.cycle_time", 1e-2)):
        value = problem.get_value(key)
        up = dlcc.solve(problem.with_values({key: value + h}), scheme="flat", sensitivities=False, initial_guess=result)
        down = dlcc.solve(
            problem.with_values({key: value - h}), scheme="flat", sensitivities=False, initial_guess=result
        )
        expected = (up.payload - down.payload) / (2 * h)
        assert relative(result.sensitivities[key], expected) < 2e-3, (key, result.sensitivities[key], expected)


def test_scenarios_with_ratings_are_refused_by_the_robust_collocation():
    data = elastic_two_link()
    data["scenarios"] = [
        {"robot.joints[0].drive.gear.stiffness": 1600.0},
        {"robot.joints[0].drive.gear.stiffness": 2400.0},
    ]
    problem = dlcc.problem_from_dict(data)
    with pytest.raises(ProblemError, match="the robust collocation does not carry drive ratings"):
        dlcc.solve(problem)


def test_the_static_hold_meets_the_thermal_rating():
    """A cube no motion can leave: the DLCC is the holding capacity at the start, and a thermal
    rating below the stall torque bounds the held torque ``g(q_0; m)``, in closed form."""
    data = elastic_two_link(rated=(30.0, 1e3))
    data["constraints"] = {"deflection": 100.0}
    data["trajectory"]["start"] = [0.0, 0.0]  # the arm straight out
    problem = dlcc.problem_from_dict(data)
    result = dlcc.solve(problem, sensitivities=False)
    assert result.status == "static_hold" and result.binding["kind"] == "thermal"
    # the shoulder holds 9.81 (0.5 + 1.5 + 2 m) N m (rods of 1 kg, 1 m; the payload at 2 m),
    # at most its rated 30 N m (its stall torque is 60 N m)
    assert relative(result.payload, (30.0 / 9.81 - 2.0) / 2.0) < 1e-9


def test_flat_binding_weighs_the_orientation_rows_against_a_cycle_rating_as_hermite_simpson_does():
    """A cycle rating's multiplier between the orientation row's and twice it: the orientation
    binds (its rows count ORIENTATION_WEIGHT = 2 times, as in the state transcriptions'
    binding); above twice it, the rating binds."""
    from types import SimpleNamespace

    from dlcc.model.orientation import ORIENTATION_WEIGHT
    from dlcc.solvers.collocation.flat.transcription import flat_binding

    cycle = SimpleNamespace(size=1, powers=np.array([1.0]), layout=[("thermal", 0)])
    tr = SimpleNamespace(
        n_point_rows=1, P=1, cycle_rows=cycle, cycle_offset=1, row_layout=[("orientation", None)], checks=[0.5]
    )
    between = {"lam_g": np.array([1.0, 0.75 * ORIENTATION_WEIGHT])}
    assert flat_binding(tr, between, 2.0) == {"kind": "orientation", "joint": None, "time_s": 1.0}
    above = {"lam_g": np.array([1.0, 1.25 * ORIENTATION_WEIGHT])}
    assert flat_binding(tr, above, 2.0) == {"kind": "thermal", "joint": 0, "time_s": None}


def test_catalogue_sizing_hands_its_verified_solve_the_iteration_progress(monkeypatch):
    """size_motors(..., catalogue=, progress=) passes the study's progress to the solve of the
    chosen drives, IPOPT's iteration events only (as a study's own solves get them)."""
    from dlcc.studies import core

    real_solve, events, seen = core.solve, [], []

    def solve(problem, *args, **options):
        hook = options.get("progress")
        seen.append(hook is not None)
        if hook is not None:
            hook({"stage": "iteration", "iteration": 1, "payload_kg": 1.0})
            hook({"stage": "verification"})
        return real_solve(problem, *args, **options)

    monkeypatch.setattr(core, "solve", solve)
    problem = dlcc.problem_from_dict(puma_data(cycle_time=3.0))
    result = dlcc.size_motors(problem, payload=2.0, catalogue=CATALOGUE, progress=events.append)
    assert result.success and seen == [True]
    assert [e["stage"] for e in events if e.get("stage") in ("iteration", "verification")] == ["iteration"]


def test_catalogue_sizing_keeps_its_time_limit(tmp_path, capsys):
    """max_time spent while the pairs are rated: status time_limit, no payload and no drives,
    within a second of the limit; from the command line exit code 1 with the status."""
    import time

    problem = dlcc.problem_from_dict(puma_data(cycle_time=3.0))
    start = time.perf_counter()
    result = dlcc.size_motors(problem, payload=2.0, catalogue=CATALOGUE, max_time=1e-3)
    assert time.perf_counter() - start < 1.0 + 1e-3
    assert not result.success and result.status == "time_limit"
    assert math.isnan(result.payload) and result.choice == [] and math.isnan(result.catalogue_mass_kg)
    assert any("solver.max_time = 0.001 s spent" in w for w in result.warnings)

    problem_path = tmp_path / "puma.toml"
    dlcc.save_problem(problem, problem_path)
    catalogue = tmp_path / "catalogue.toml"
    lines = [f"joints = {CATALOGUE['joints']}"]
    for kind in ("motors", "gears"):
        for entry in CATALOGUE[kind]:
            lines.append(f"[[{kind}]]")
            lines += [f"{k} = {v!r}".replace("'", '"') for k, v in entry.items()]
    catalogue.write_text("\n".join(lines) + "\n")
    args = ["size", str(problem_path), "--payload", "2", "--catalogue", str(catalogue), "--max-time", "0.001"]
    assert cli.main(args) == 1
    assert "time_limit" in capsys.readouterr().err
