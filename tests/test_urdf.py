"""Tests of the URDF front end (:mod:`dlcc.model.urdf`, ``robot.urdf`` problems).

The oracle is numeric Pinocchio built by its own URDF parser from the same file
(``pin.buildModelFromUrdf``), with the joints off the chain locked at their held
positions (``pin.buildReducedModel``, positions written out here, mimic joints
included) and the payload added as a body on the tip frame. The rigid pointwise
payload is checked against a value computed from Pinocchio's inverse dynamics
alone: torque is affine in the payload, so each sample and joint gives the largest
admissible mass in closed form.
"""

from __future__ import annotations

import importlib.metadata
import math
import sys
from pathlib import Path

import numpy as np
import pytest

import dlcc
from dlcc import cli, plots
from dlcc.model import Model, build_model, urdf
from dlcc.model.urdf import read_urdf, robot_data_dir
from dlcc.problem import Drive, ProblemError, load_problem

pin = pytest.importorskip("pinocchio")
pytest.importorskip("yourdfpy")

ROOT = Path(__file__).resolve().parents[1]
FOLD = Path(__file__).resolve().parent / "data" / "fold_lump.urdf"
RTOL_PIN = 1e-9
GRAVITY = (0.4, -0.7, -9.81)

# name: (file, tip, hold given to dlcc, chain joints, every held joint for the oracle)
ROBOTS = {
    "ur5": (
        "ur_description/urdf/ur5_robot.urdf",
        "tool0",
        {},
        ("shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"),
        {},
    ),
    "panda": (
        "panda_description/urdf/panda.urdf",
        "panda_hand_tcp",
        {"panda_finger_joint1": 0.03},
        tuple(f"panda_joint{i}" for i in range(1, 8)),
        {"panda_finger_joint1": 0.03, "panda_finger_joint2": 0.03},
    ),
    "fold_lump": (FOLD, "tcp", {"finger": 0.4}, ("j1", "j2", "j3"), {"finger": 0.4, "finger_twin": -0.4}),
}


def robot_file(name: str) -> Path:
    """The URDF of a test robot; skip when the robot data are not installed."""
    path = ROBOTS[name][0]
    if isinstance(path, Path):  # the hand-written test file
        return path
    try:
        return robot_data_dir("tests") / path
    except ProblemError:
        pytest.skip("example-robot-data is not installed (pip install '.[robots]')")


def pinocchio_oracle(
    path: Path, tip: str, chain: tuple, held: dict, mass: float, tool=(0.0, 0.0, 0.0), radius_of_gyration: float = 0.0
):
    """Reduced Pinocchio model of the chain, payload on the tip frame's parent joint."""
    full = pin.buildModelFromUrdf(str(path))
    reference = pin.neutral(full)
    lock = []
    for jid in range(1, full.njoints):
        name = full.names[jid]
        if name in chain:
            continue
        if name in held:
            reference[full.joints[jid].idx_q] = held[name]
        lock.append(jid)
    model = pin.buildReducedModel(full, lock, reference) if lock else full
    assert tuple(model.names[1:]) == chain
    model.gravity = pin.Motion(np.asarray(GRAVITY), np.zeros(3))
    fid = model.getFrameId(tip)
    frame = model.frames[fid]
    lever = frame.placement.act(np.asarray(tool, dtype=float))
    inertia = mass * radius_of_gyration**2 * np.eye(3)
    model.inertias[frame.parentJoint] = model.inertias[frame.parentJoint] + pin.Inertia(mass, lever, inertia)
    return model, model.createData(), fid


def pin_configuration(model, q) -> np.ndarray:
    """Pinocchio's q for chain angles q (continuous joints are (cos, sin))."""
    out = np.zeros(model.nq)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        value = q[joint.idx_v]
        if joint.nq == 2:
            out[joint.idx_q : joint.idx_q + 2] = (math.cos(value), math.sin(value))
        else:
            out[joint.idx_q] = value
    return out


def rel_err(actual, expected, floor: float = 1.0) -> float:
    actual = np.asarray(actual, dtype=float)
    expected = np.asarray(expected, dtype=float)
    return float(np.linalg.norm(actual - expected) / max(np.linalg.norm(expected), floor))


def dlcc_model(name: str, payload_tool=(0.0, 0.0, 0.0), radius_of_gyration: float = 0.0):
    """dlcc's Model of a test robot, every joint rigid and capped at 1 N m."""
    _, tip, hold, chain, _ = ROBOTS[name]
    robot = read_urdf(robot_file(name), tip, hold)
    assert robot.names == chain
    return Model(robot.chain, [Drive(torque_limit=1.0)] * len(chain), payload_tool, GRAVITY, radius_of_gyration)


def random_states(n: int, count: int, seed: int, prismatic=()):
    rng = np.random.default_rng(seed)
    for _ in range(count):
        q = rng.uniform(-2.5, 2.5, n)
        for i in prismatic:
            q[i] = rng.uniform(-0.2, 0.3)
        yield q, rng.normal(size=n) * 2.0, rng.normal(size=n) * 5.0


# ------------------------------------------------------------ vs Pinocchio
@pytest.mark.pinocchio
@pytest.mark.parametrize("name", list(ROBOTS))
@pytest.mark.parametrize(
    "mass,tool,rg", [(0.0, (0.0, 0.0, 0.0), 0.0), (2.5, (0.03, -0.02, 0.1), 0.05)], ids=["no-load", "load"]
)
def test_dynamics_match_pinocchio(name, mass, tool, rg):
    """Inverse dynamics, mass matrix, gravity and the tool point vs Pinocchio (1e-9)."""
    path = robot_file(name)
    _, tip, _, chain, held = ROBOTS[name]
    model = dlcc_model(name, tool, rg)
    pm, pd, fid = pinocchio_oracle(path, tip, chain, held, mass, tool, rg)
    prismatic = [i for i, j in enumerate(model.chain.joints) if j.kind == "prismatic"]
    worst = 0.0
    for q, qd, qdd in random_states(model.n, 10, seed=4, prismatic=prismatic):
        qp = pin_configuration(pm, q)
        worst = max(
            worst, rel_err(np.asarray(model.inverse_dynamics(q, qd, qdd, mass)).ravel(), pin.rnea(pm, pd, qp, qd, qdd))
        )
        crba = pin.crba(pm, pd, qp)
        crba = np.triu(crba) + np.triu(crba, 1).T
        worst = max(worst, rel_err(np.asarray(model.mass_matrix(q, mass)), crba))
        worst = max(
            worst, rel_err(np.asarray(model.gravity_torque(q, mass)).ravel(), pin.computeGeneralizedGravity(pm, pd, qp))
        )
        pin.framesForwardKinematics(pm, pd, qp)
        worst = max(
            worst, rel_err(np.asarray(model.tool_position(q)).ravel(), pd.oMf[fid].act(np.asarray(tool, dtype=float)))
        )
    assert worst <= RTOL_PIN


def test_joint_data_from_the_urdf():
    """Names, kinds, limits and efforts as written in the test file."""
    robot = read_urdf(FOLD, "tcp", {"finger": 0.4})
    assert robot.root == "world" and robot.tip == "tcp"
    assert [(j.name, j.urdf_type, j.kind) for j in robot.joints] == [
        ("j1", "revolute", "revolute"),
        ("j2", "prismatic", "prismatic"),
        ("j3", "continuous", "revolute"),
    ]
    assert [j.limits for j in robot.joints] == [(-2.5, 2.5), (-0.2, 0.3), None]
    assert [j.effort for j in robot.joints] == [60.0, 200.0, 20.0]
    assert np.allclose(robot.chain.joints[1].axis, np.array([0.0, 1.0, 1.0]) / math.sqrt(2.0))
    # the mimic twin follows the finger: multiplier -1
    assert dict(robot.hold) == {"finger": 0.4, "finger_twin": -0.4}


def test_lumped_masses():
    """Moving mass: every link that hangs from link1 or beyond; the root's pedestal and
    base_link do not move."""
    robot = read_urdf(FOLD, "tcp")
    moving = 2.0 + 0.5 + 1.5 + 0.1 + 0.05 + 1.0 + 0.2 + 0.3 + 0.3
    assert robot.moving_mass == pytest.approx(moving, rel=1e-15)
    assert robot.total_mass == pytest.approx(moving + 5.0 + 20.0, rel=1e-15)
    bodies = [j.body.mass for j in robot.chain.joints]
    assert bodies == pytest.approx([2.5, 1.65, 1.8], rel=1e-15)


# ------------------------------------------------------- problem files
def urdf_problem(
    tmp_path: Path, robot: str, extra: str = "", trajectory: str | None = None, name: str = "arm.toml"
) -> Path:
    """A problem file next to a copy of the test URDF (relative path)."""
    (tmp_path / "fold_lump.urdf").write_bytes(FOLD.read_bytes())
    trajectory = trajectory or "start = [0.0, 0.0, 0.0]\ngoal = [0.8, 0.1, 1.0]"
    text = f"""
[problem]
name = "fold-lump"
gravity = [0.0, 0.0, -9.81]

[robot]
{robot}

{extra}

[payload]
tool = [0.0, 0.0, 0.02]
experimental_mass = 1.0

[trajectory]
duration = 1.0
{trajectory}

[solver]
method = "pointwise"
nodes = 21
"""
    path = tmp_path / name
    path.write_text(text)
    return path


ROBOT_OK = 'urdf = "fold_lump.urdf"\ntip = "tcp"\nhold = { finger = 0.4 }'
DRIVES_OK = """[robot.drives.j2]
stiffness = 5000.0
rotor_inertia = 0.5
stall_torque = 250.0
no_load_speed = 2.0
"""


def test_problem_file_fills_the_joints(tmp_path):
    """robot.joints of a URDF robot: names, types, URDF limits, drives by name, effort caps."""
    problem = load_problem(urdf_problem(tmp_path, ROBOT_OK, DRIVES_OK))
    robot = problem.robot
    assert robot.names == ("j1", "j2", "j3") and problem.n == 3
    assert [j.type for j in robot.joints] == ["revolute", "prismatic", "revolute"]
    assert robot.joints[0].limits == (-2.5, 2.5) and robot.joints[2].limits is None
    assert robot.joints[0].drive.torque_limit == 60.0 and not robot.joints[0].drive.elastic
    drive = robot.joints[1].drive
    assert (drive.stiffness, drive.rotor_inertia, drive.stall_torque, drive.no_load_speed, drive.torque_limit) == (
        5000.0,
        0.5,
        250.0,
        2.0,
        200.0,
    )
    model = build_model(problem)
    assert model.drive_keys == ["robot.drives.j1", "robot.drives.j2", "robot.drives.j3"]
    assert list(model.elastic) == [False, True, False]


def test_drive_key_paths(tmp_path):
    """with_values / get_value on robot.drives.NAME.FIELD (a new table included)."""
    problem = load_problem(urdf_problem(tmp_path, ROBOT_OK, DRIVES_OK))
    assert problem.get_value("robot.drives.j2.stiffness") == 5000.0
    assert problem.get_value("robot.drives.j3.stiffness") is None
    variant = problem.with_values(
        {"robot.drives.j2.stiffness": 8000.0, "robot.drives.j3.torque_limit": 7.5, "robot.hold.finger": -0.2}
    )
    assert variant.robot.joints[1].drive.stiffness == 8000.0
    assert variant.robot.joints[2].drive.torque_limit == 7.5
    assert dict(variant.robot.hold)["finger_twin"] == pytest.approx(0.2)
    assert problem.robot.joints[1].drive.stiffness == 5000.0
    with pytest.raises(ProblemError, match=r"robot\.drives\.j2\.stiffness.*> 0"):
        problem.with_values({"robot.drives.j2.stiffness": -1.0})
    with pytest.raises(
        ProblemError,
        match=r"robot\.joints\[1\]\.drive\.stiffness: a URDF robot "
        r".*robot\.drives\.NAME \(chain joints: j1, j2, j3\)",
    ):
        problem.with_values({"robot.joints[1].drive.stiffness": 1.0})


def test_sweep_over_a_drive_key_path(tmp_path):
    """A sweep varies robot.drives.NAME.FIELD; a larger cap never lowers the rigid payload."""
    problem = load_problem(urdf_problem(tmp_path, ROBOT_OK))
    rows = dlcc.sweep(problem, vary={"robot.drives.j1.torque_limit": [30.0, 60.0, 120.0]}, method="pointwise", nodes=21)
    assert [row["success"] for row in rows] == [True, True, True]
    payloads = [row["payload_kg"] for row in rows]
    assert payloads[0] <= payloads[1] <= payloads[2]


def test_downstream_on_a_urdf_robot(tmp_path):
    """Elastic pointwise, exact tracking, simulate and the plots run unchanged.

    With R_p = 0 the collocation solver tracks the path exactly, so its payload is
    the elastic flat-output envelope limit (DESIGN.md section 3: collocation with
    R_p -> 0 -> the pointwise elastic value).
    """
    problem = load_problem(urdf_problem(tmp_path, ROBOT_OK, DRIVES_OK))
    elastic = dlcc.solve(problem, method="pointwise", inverse_model="elastic", nodes=201)
    assert elastic.success, elastic.status
    exact = dlcc.solve(problem, method="collocation", nodes=40)
    assert exact.success, exact.status
    assert exact.payload == pytest.approx(elastic.payload, rel=1e-3)
    sim = dlcc.simulate(problem, payload=0.5, t_final=0.2)
    energy = np.asarray(sim.energy)
    assert np.all(np.isfinite(sim.q)) and np.ptp(energy) <= 1e-6 * np.max(np.abs(energy))
    plots.plot_result(exact, problem, str(tmp_path / "result.png"))
    assert (tmp_path / "result.png").stat().st_size > 0


@pytest.mark.slow
def test_shipped_ur5_collocation():
    """The shipped UR5 problem solves verified; sensitivities name drives by joint, each a
    key path with_values takes; m* at R_p = 2 mm >= m* on the exact path (R_p = 0)."""
    robot_file("ur5")
    problem = load_problem(ROOT / "problems" / "ur5.toml")
    result = dlcc.solve(problem)
    assert result.success, result.status
    exact = dlcc.solve(problem.with_values({"constraints.deflection": 0.0}))
    assert exact.success, exact.status
    assert result.payload >= exact.payload
    drives = {key.rsplit(".", 1)[0] for key in result.sensitivities if key.startswith("robot.")}
    assert drives and drives <= {f"robot.drives.{name}" for name in problem.robot.names}
    for key in result.sensitivities:
        value = problem.get_value(key)
        if value is not None:
            problem.with_values({key: value})


# --------------------------------------------- rigid payload vs Pinocchio
def quintic(q0, q1, duration, t):
    """Rest-to-rest quintic q, q', q'' at times t (closed form)."""
    s = t[:, None] / duration
    dq = (np.asarray(q1) - np.asarray(q0))[None, :]
    q = q0 + dq * (10 * s**3 - 15 * s**4 + 6 * s**5)
    qd = dq * (30 * s**2 - 60 * s**3 + 30 * s**4) / duration
    qdd = dq * (60 * s - 180 * s**2 + 120 * s**3) / duration**2
    return q, qd, qdd


@pytest.mark.pinocchio
@pytest.mark.parametrize("name", ["ur5", "panda"])
def test_rigid_pointwise_payload_matches_pinocchio(name):
    """Rigid pointwise payload on the shipped motion = the exact value from Pinocchio.

    Every joint is made rigid; the envelope rows are the DC line
    ``|u + (tau_s / w_0) q'| <= tau_s`` and the cap ``|u| <= torque_limit``, with
    ``u = tau + J_r q''`` (rotor inertia as Pinocchio's armature). ``u`` is affine in
    the payload, so each row at each sample bounds m in closed form.
    """
    robot_file(name)
    problem = load_problem(ROOT / "problems" / f"{name}.toml")
    rigid = {f"robot.drives.{j.name}.stiffness": None for j in problem.robot.joints}
    problem = problem.with_values({**rigid, "constraints.deflection": 0.0})
    count = 41
    result = dlcc.solve(problem, method="pointwise", inverse_model="rigid", nodes=count)
    assert result.success, result.status

    _, tip, _, chain, _ = ROBOTS[name]
    path = robot_file(name)
    held = {}
    if name == "panda":  # the shipped fingers, the second by its <mimic> (multiplier 1)
        assert problem.get_value("robot.hold") == {"panda_finger_joint1": 0.02}
        held = {"panda_finger_joint1": 0.02, "panda_finger_joint2": 0.02}
    drives = [j.drive for j in problem.robot.joints]
    tau_s = np.array([d.stall_torque for d in drives])
    w_0 = np.array([d.no_load_speed for d in drives])
    cap = np.array([d.torque_limit for d in drives])
    armature = np.array([d.rotor_inertia for d in drives])
    tool = problem.payload.tool
    trajectory = problem.trajectory
    t = np.linspace(0.0, trajectory.duration, count)
    q, qd, qdd = quintic(np.array(trajectory.start), np.array(trajectory.goal), trajectory.duration, t)
    torques = []
    for mass in (0.0, 1.0):
        pm, pd, _ = pinocchio_oracle(path, tip, chain, held, mass, tool)
        pm.gravity = pin.Motion(np.asarray(problem.gravity, dtype=float), np.zeros(3))
        pm.armature = armature
        pd = pm.createData()
        torques.append(np.array([pin.rnea(pm, pd, q[k], qd[k], qdd[k]) for k in range(count)]))
    u_0, u_1 = torques
    slope = u_1 - u_0
    bounds = []
    line = tau_s / w_0 * qd
    for shift, limit in ((line, tau_s), (0.0 * line, cap)):
        for sign in (1.0, -1.0):
            g0 = sign * (u_0 + shift) - limit
            g1 = sign * slope
            assert np.all(g0 <= 1e-9)
            bounds.append(np.where(g1 > 0, -g0 / np.where(g1 > 0, g1, 1.0), np.inf))
    exact = float(np.min(bounds))
    assert result.payload == pytest.approx(exact, rel=1e-6)


# ------------------------------------------------------------ bad input
def run_cli(capsys, *args):
    code = cli.main([str(a) for a in args])
    captured = capsys.readouterr()
    return code, captured.err.splitlines()


def assert_bad_input(capsys, path, *fragments):
    code, err = run_cli(capsys, "check", path)
    assert code == 2, err
    assert len(err) == 1 and err[0].startswith("error: "), err
    assert "Traceback" not in err[0]
    for fragment in (path.name, *fragments):
        assert fragment in err[0], err[0]


BROKEN = '<?xml version="1.0"?>\n<robot name="broken">\n  <link name="a">\n</robot>\n'
NO_INERTIA_ATTRIBUTE = """<robot name="x"><link name="a"/>
<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
<link name="b"><inertial><mass value="1"/><inertia ixx="1" iyy="1" izz="1" ixy="0" ixz="0"/>
</inertial></link></robot>"""
FLOATING_ON_CHAIN = """<robot name="x"><link name="a"/>
<joint name="free" type="floating"><parent link="a"/><child link="b"/></joint>
<link name="b"/>
<joint name="j" type="revolute"><parent link="b"/><child link="c"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
<link name="c"/></robot>"""
TWO_ROOTS = """<robot name="x"><link name="a"/>
<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
<link name="b"/><link name="island"/>
<joint name="k" type="revolute"><parent link="island"/><child link="c"/><axis xyz="0 0 1"/>
<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
<link name="c"/></robot>"""
ZERO_AXIS = """<robot name="x"><link name="a"/>
<joint name="j" type="revolute"><parent link="a"/><child link="b"/><axis xyz="0 0 0"/>
<limit lower="-1" upper="1" effort="10" velocity="1"/></joint>
<link name="b"/></robot>"""

BAD_CASES = {
    "missing-file": ('urdf = "nowhere.urdf"\ntip = "tcp"', "", None, ("robot.urdf", "not found", "nowhere.urdf")),
    "not-xml": ('urdf = "broken.urdf"\ntip = "tcp"', "", None, ("robot.urdf", "broken.urdf", "well-formed")),
    "inertia-attribute": (
        'urdf = "noinertia.urdf"\ntip = "b"',
        "",
        "start = [0.0]\ngoal = [0.5]",
        ("robot.urdf", "noinertia.urdf", '<link name="b">', "iyz"),
    ),
    "zero-axis": (
        'urdf = "zeroaxis.urdf"\ntip = "b"',
        "",
        "start = [0.0]\ngoal = [0.5]",
        ("robot.urdf", '<joint name="j">', "<axis xyz>", "[0.0, 0.0, 0.0]"),
    ),
    "unknown-tip": (
        'urdf = "fold_lump.urdf"\ntip = "tcpp"',
        "",
        None,
        ("robot.tip", "no link", "tcpp", "did you mean 'tcp'"),
    ),
    "no-movable-joint": (
        'urdf = "fold_lump.urdf"\ntip = "base_link"',
        "",
        None,
        ("robot.tip", "no chain", "world", "base_link"),
    ),
    "two-roots": (
        'urdf = "tworoots.urdf"\ntip = "c"',
        "",
        "start = [0.0]\ngoal = [0.5]",
        ("robot.tip", "no chain", "island"),
    ),
    "floating-on-chain": (
        'urdf = "floating.urdf"\ntip = "c"',
        "",
        "start = [0.0]\ngoal = [0.5]",
        ('<joint name="free">', "floating"),
    ),
    "drive-off-chain": (
        ROBOT_OK,
        "[robot.drives.finger]\ntorque_limit = 3.0",
        None,
        ("robot.drives.finger", "not a joint of the chain", "j1, j2, j3", "held"),
    ),
    "drive-fixed": (
        ROBOT_OK,
        "[robot.drives.flange]\ntorque_limit = 3.0",
        None,
        ("robot.drives.flange", "not a joint of the chain", "fixed joint"),
    ),
    "drive-unknown": (
        ROBOT_OK,
        "[robot.drives.j4]\ntorque_limit = 3.0",
        None,
        ("robot.drives.j4", "no joint of that name", "chain joints: j1, j2, j3", "3.0"),
    ),
    "start-length": (
        ROBOT_OK,
        "",
        "start = [0.0, 0.0]\ngoal = [0.8, 0.1, 1.0]",
        ("trajectory.start", "expected 3 numbers, found 2"),
    ),
    "goal-outside-urdf-limit": (
        ROBOT_OK,
        "",
        "start = [0.0, 0.0, 0.0]\ngoal = [3.0, 0.1, 1.0]",
        ("trajectory.goal[0]", "<limit> of j1", "3.0"),
    ),
    "dh-and-urdf": (
        ROBOT_OK + '\njoints = [{ type = "revolute", link = { mass = 1.0 }, drive = { torque_limit = 1.0 } }]',
        "",
        None,
        ("robot.urdf", "not both", "fold_lump.urdf"),
    ),
    "tip-without-urdf": (
        'tip = "tcp"\njoints = [{ type = "revolute", link = { mass = 1.0 }, drive = { torque_limit = 1.0 } }]',
        "",
        "start = [0.0]\ngoal = [0.5]",
        ("robot.tip", "only used with robot.urdf"),
    ),
    "hold-unknown": (
        'urdf = "fold_lump.urdf"\ntip = "tcp"\nhold = { fingr = 0.1 }',
        "",
        None,
        ("robot.hold.fingr", "no joint", "did you mean 'finger'"),
    ),
    "hold-on-chain": (
        'urdf = "fold_lump.urdf"\ntip = "tcp"\nhold = { j2 = 0.1 }',
        "",
        None,
        ("robot.hold.j2", "on the chain"),
    ),
    "hold-outside-limit": (
        'urdf = "fold_lump.urdf"\ntip = "tcp"\nhold = { finger = 2.0 }',
        "",
        None,
        ("robot.hold.finger", "outside", "2.0"),
    ),
    "robot-data-file": (
        'urdf = "example-robot-data:ur_description/urdf/ur55_robot.urdf"\ntip = "tool0"',
        "",
        None,
        ("robot.urdf", "no such file", "ur55_robot.urdf"),
    ),
}


@pytest.mark.parametrize("case", list(BAD_CASES))
def test_bad_input_is_one_line(tmp_path, capsys, case):
    robot, extra, trajectory, fragments = BAD_CASES[case]
    if case == "robot-data-file":
        robot_file("ur5")
    (tmp_path / "broken.urdf").write_text(BROKEN)
    (tmp_path / "noinertia.urdf").write_text(NO_INERTIA_ATTRIBUTE)
    (tmp_path / "floating.urdf").write_text(FLOATING_ON_CHAIN)
    (tmp_path / "tworoots.urdf").write_text(TWO_ROOTS)
    (tmp_path / "zeroaxis.urdf").write_text(ZERO_AXIS)
    path = urdf_problem(tmp_path, robot, extra, trajectory, name=f"{case}.toml")
    assert_bad_input(capsys, path, *fragments)


def test_robot_data_not_installed(tmp_path, capsys, monkeypatch):
    """Without example-robot-data the line names the robots extra."""

    def missing(name):
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(urdf, "_DATA_DIR", {})
    monkeypatch.setattr(importlib.metadata, "distribution", missing)
    monkeypatch.setitem(sys.modules, "example_robot_data", None)
    path = urdf_problem(tmp_path, 'urdf = "example-robot-data:ur_description/urdf/ur5_robot.urdf"\ntip = "tool0"')
    assert_bad_input(capsys, path, "robot.urdf", "not installed", "dlcc[robots]")


def test_check_prints_the_chain(capsys):
    """dlcc check: joint names, URDF types, limits, drive fields and the mass."""
    robot_file("panda")
    code = cli.main(["check", str(ROOT / "problems" / "panda.toml")])
    out = capsys.readouterr().out
    assert code == 0
    assert "panda_link0 -> panda_hand_tcp" in out
    assert ("joints[3] (panda_joint4) revolute   [-3.072, -0.0698] rad, elastic k = 10000 N m/rad") in out
    assert "reach: " in out
    assert "tau_s = 12 N m, w_0 = 2.61 rad/s" in out
    assert "held: panda_finger_joint1 = 0.02 m, panda_finger_joint2 = 0.02 m" in out
    # the URDF's link masses: 0.629769 (link0, static) + the moving ones
    moving = 4.970684 + 0.646926 + 3.228604 + 3.587895 + 1.225946 + 1.666555 + 0.735522 + 0.73 + 0.015 + 0.015
    assert f"mass: {moving:.6g} kg moving" in out
