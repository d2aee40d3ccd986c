"""The problem API: the typed sections are the one truth, built in Python or read from files.

Each check compares against something the code under test does not produce: the file a
change corresponds to (written by the test with ``tomli_w``, read by ``tomllib``), the
shipped problems, or a problem built from the numbers of the reference file.
"""

from __future__ import annotations

import ast
import dataclasses
import tomllib
import warnings
from pathlib import Path

import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import dlcc
from dlcc.problem.keypaths import _set_path

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems").glob("*.toml"))
TWO_LINK = ROOT / "problems" / "two_link_elastic.toml"
ONE_FLAT_NLP = {"method": "collocation", "scheme": "flat", "nodes": 40, "refine": False}


def load(path) -> dlcc.Problem:
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", dlcc.ProblemWarning)
        return dlcc.load_problem(path)


def write_toml(data: dict, path: Path) -> Path:
    path.write_text(tomli_w.dumps(data))
    return path


def rod(mass: float, length: float) -> dlcc.Link:
    moment = round(mass * length**2 / 12.0, 4)
    return dlcc.Link(mass=mass, com=(-length / 2, 0.0, 0.0), inertia=(0.0, moment, moment, 0, 0, 0))


def two_link_in_python() -> dlcc.Problem:
    """problems/two_link_elastic.toml, written from its numbers."""
    joints = tuple(
        dlcc.Joint(
            type="revolute",
            a=1.0,
            limits=(-3.1416, 3.1416),
            link=rod(1.0, 1.0),
            drive=dlcc.Drive(stiffness=2000.0, rotor_inertia=0.05, stall_torque=stall, no_load_speed=speed),
        )
        for stall, speed in ((60.0, 8.0), (30.0, 10.0))
    )
    return dlcc.Problem(
        name="two-link-elastic",
        gravity=(0.0, -9.81, 0.0),
        robot=dlcc.Robot(joints=joints),
        payload=dlcc.Payload(tool=(0.0, 0.0, 0.0), experimental_mass=1.0),
        trajectory=dlcc.Trajectory(duration=1.0, start=(-1.5707963267948966, 0.0), goal=(0.0, 1.5707963267948966)),
        constraints=dlcc.Constraints(deflection=0.01, settle=True),
    )


# ------------------------------------------------------------------ the example
def test_replace_survives_with_values_and_solves_as_the_file(tmp_path):
    """``replace`` with R_p = 2 cm keeps it through ``with_values`` and solves to the payload
    of the file that states R_p = 2 cm (one flat NLP, bit for bit)."""
    problem = load(TWO_LINK)
    replaced = problem.replace(constraints=dataclasses.replace(problem.constraints, deflection=0.02))
    assert replaced.with_values({"trajectory.duration": 1.1}).constraints.deflection == 0.02
    data = tomllib.loads(TWO_LINK.read_text())
    data["constraints"]["deflection"] = 0.02
    from_file = load(write_toml(data, tmp_path / "rp2cm.toml"))
    assert replaced == from_file
    ours = dlcc.solve(replaced, **ONE_FLAT_NLP)
    theirs = dlcc.solve(from_file, **ONE_FLAT_NLP)
    assert ours.success and theirs.success
    assert ours.payload == theirs.payload
    assert ours.payload == pytest.approx(0.4688, abs=5e-4)


def test_built_in_python_equals_the_file_and_solves_bit_for_bit():
    built = two_link_in_python()
    from_file = load(TWO_LINK)
    assert built == from_file
    for options in ({"method": "pointwise", "nodes": 200}, ONE_FLAT_NLP):
        ours, theirs = dlcc.solve(built, **options), dlcc.solve(from_file, **options)
        assert ours.success and theirs.success
        assert ours.payload == theirs.payload, options


# ------------------------------------------------------------------ round trips
@pytest.mark.filterwarnings("ignore::dlcc.ProblemWarning")
@pytest.mark.parametrize("path", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_shipped_problems_round_trip(path, tmp_path):
    """file -> Problem -> to_dict / save_problem -> Problem, equal; the saved text is read
    by tomllib (not by dlcc's own reader) into the same tables."""
    problem = load(path)
    assert dlcc.problem_from_dict(problem.to_dict()) == problem
    saved = dlcc.save_problem(problem, tmp_path / path.name)
    assert load(saved) == problem
    assert tomllib.loads(saved.read_text()) == problem.to_dict()
    assert [p.name for p in tmp_path.iterdir()] == [path.name]  # no temporary file left


def test_to_dict_is_a_copy():
    problem = load(TWO_LINK)
    tables = problem.to_dict()
    tables["constraints"]["deflection"] = 0.5
    assert problem.constraints.deflection == 0.01
    assert problem.to_dict()["constraints"]["deflection"] == 0.01


def test_urdf_problem_round_trips_from_another_folder(tmp_path, monkeypatch):
    """A URDF given relative to its problem file (with a held mimic finger): the dict
    stands on its own (absolute path), and a copy saved in another folder finds the file."""
    folder = tmp_path / "cell"
    folder.mkdir()
    (folder / "fold_lump.urdf").write_bytes((ROOT / "tests" / "data" / "fold_lump.urdf").read_bytes())
    data = {
        "problem": {"name": "fold-lump"},
        "robot": {
            "urdf": "fold_lump.urdf",
            "tip": "tcp",
            "hold": {"finger": 0.4},
            "drives": {"j2": {"stiffness": 5000.0, "rotor_inertia": 0.5, "stall_torque": 250.0, "no_load_speed": 2.0}},
        },
        "trajectory": {"duration": 1.0, "start": [0.0, 0.0, 0.0], "goal": [0.8, 0.1, 1.0]},
    }
    problem = load(write_toml(data, folder / "arm.toml"))
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    monkeypatch.chdir(elsewhere)
    assert dlcc.problem_from_dict(problem.to_dict()) == problem
    assert problem.to_dict()["robot"]["hold"] == {"finger": 0.4}  # the twin follows it
    assert load(dlcc.save_problem(problem, elsewhere / "copy.toml")) == problem
    assert load(dlcc.save_problem(problem, folder / "copy.toml")) == problem
    assert tomllib.loads((folder / "copy.toml").read_text())["robot"]["urdf"] == "fold_lump.urdf"
    held = problem.with_values({"robot.hold.finger": -0.2})
    assert dict(held.robot.hold)["finger_twin"] == pytest.approx(0.2)


# ------------------------------------------------------------------ property: edits = files
EDITS = [
    ("constraints.deflection", st.floats(0.001, 0.05)),
    ("trajectory.duration", st.floats(0.5, 2.0)),
    ("robot.joints[0].drive.stiffness", st.floats(500.0, 5000.0)),
    ("robot.joints[1].drive.stall_torque", st.floats(10.0, 80.0)),
    ("robot.joints[1].link.mass", st.floats(0.1, 3.0)),
    ("payload.experimental_mass", st.floats(0.1, 5.0)),
    ("trajectory.goal[1]", st.floats(0.5, 2.0)),
    ("constraints.settle", st.booleans()),
]


def _by_replace(problem: dlcc.Problem, key: str, value) -> dlcc.Problem:
    """The same edit through the sections and ``dataclasses.replace`` only."""
    r = dataclasses.replace
    if key == "constraints.deflection":
        return problem.replace(constraints=r(problem.constraints, deflection=value))
    if key == "constraints.settle":
        return problem.replace(constraints=r(problem.constraints, settle=value))
    if key == "trajectory.duration":
        return problem.replace(trajectory=r(problem.trajectory, duration=value))
    if key == "trajectory.goal[1]":
        goal = list(problem.trajectory.goal)
        goal[1] = value
        return problem.replace(trajectory=r(problem.trajectory, goal=tuple(goal)))
    if key == "payload.experimental_mass":
        return problem.replace(payload=r(problem.payload, experimental_mass=value))
    index = int(key[len("robot.joints[")])
    joints = list(problem.robot.joints)
    joint = joints[index]
    if key.endswith("link.mass"):
        joints[index] = r(joint, link=r(joint.link, mass=value))
    else:
        field = key.rsplit(".", 1)[1]
        joints[index] = r(joint, drive=r(joint.drive, **{field: value}))
    return problem.replace(robot=r(problem.robot, joints=tuple(joints)))


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(st.data())
def test_any_sequence_of_replace_and_with_values_ends_where_the_file_does(tmp_path, data):
    problem = load(TWO_LINK)
    expected = tomllib.loads(TWO_LINK.read_text())
    for _ in range(data.draw(st.integers(1, 6))):
        key, values = data.draw(st.sampled_from(EDITS))
        value = data.draw(values)
        if data.draw(st.booleans()):
            problem = problem.with_values({key: value})
        else:
            problem = _by_replace(problem, key, value)
        _set_path(expected, key, value, "expected")
    assert problem == load(write_toml(expected, tmp_path / "expected.toml"))


# ------------------------------------------------------------------ sections validate
@pytest.mark.parametrize(
    "build, message",
    [
        (lambda: dlcc.Link(mass=-1.0), "link.mass: must be >= 0 (got -1.0)"),
        (lambda: dlcc.Link(mass=1.0, com=(0.0, 0.0)), "link.com: expected 3 numbers, found 2"),
        (
            lambda: dlcc.Link(mass=1.0, inertia=(1.0, 1.0, 1.0, 5.0, 0.0, 0.0)),
            "link.inertia: inertia is not positive semidefinite",
        ),
        (lambda: dlcc.Drive(stall_torque=10.0), "drive.no_load_speed: missing required key"),
        (lambda: dlcc.Drive(stiffness=-5.0), "drive.stiffness: must be > 0 (got -5.0)"),
        (lambda: dlcc.Drive(rotor_inertia=float("nan")), "drive.rotor_inertia: must be a finite number"),
        (lambda: dlcc.Motor(stall_torque=-1.0, no_load_speed=300.0), "motor.stall_torque: must be > 0 (got -1.0)"),
        (lambda: dlcc.Gear(ratio=0.0), "gear.ratio: must be > 0 (got 0.0)"),
        (lambda: dlcc.Gear(ratio=50.0, efficiency=1.5), "gear.efficiency: must be in (0, 1] (got 1.5)"),
        (
            lambda: dlcc.Trajectory(duration=2.0, start=(0.0,), goal=(1.0,), cycle_time=1.0),
            "trajectory.cycle_time: ",
        ),
        (
            lambda: dlcc.Joint(type="spherical", link=dlcc.Link(mass=1.0), drive=dlcc.Drive(torque_limit=1.0)),
            'joint.type: must be "revolute" or "prismatic"',
        ),
        (lambda: dlcc.Trajectory(duration=0.0, start=(0.0,), goal=(1.0,)), "trajectory.duration: must be > 0"),
        (
            lambda: dlcc.Trajectory(duration=1.0, start=(0.0, 1.0), goal=(1.0,)),
            "trajectory.goal: expected 2 numbers, found 1",
        ),
        (lambda: dlcc.Constraints(deflection=-0.1), "constraints.deflection: must be >= 0"),
        (lambda: dlcc.Solver(nodes=1), "solver.nodes: must be >= 2 (got 1)"),
        (lambda: dlcc.Solver(scheme="euler"), "solver.scheme: must be"),
        (lambda: dlcc.Payload(experimental_mass=0.0), "payload.experimental_mass: must be > 0"),
        (lambda: dlcc.Robot(joints=()), "robot.joints: at least one joint is required"),
    ],
)
def test_sections_validate_on_construction_with_the_readers_line(build, message):
    with pytest.raises(dlcc.ProblemError) as caught:
        build()
    assert str(caught.value).startswith(message)
    assert "\n" not in str(caught.value)


def test_dataclasses_replace_on_a_section_validates():
    drive = dlcc.Drive(stall_torque=10.0, no_load_speed=5.0)
    with pytest.raises(dlcc.ProblemError, match=r"^drive.no_load_speed: must be > 0"):
        dataclasses.replace(drive, no_load_speed=0.0)


def test_sections_store_normalised_values():
    link = dlcc.Link(mass=2, com=[0, 0, 1])
    assert link.com == (0.0, 0.0, 1.0) and isinstance(link.mass, float)
    assert link == dlcc.Link(mass=2.0, com=(0.0, 0.0, 1.0))
    import numpy as np

    assert dlcc.Link(mass=np.float64(2.0), com=np.array([0.0, 0.0, 1.0])) == link


def test_problem_level_rules_name_the_key_in_the_problem():
    problem = two_link_in_python()
    three = dataclasses.replace(problem.trajectory, start=(0.0, 0.0, 0.0), goal=(0.0, 0.0, 1.0))
    with pytest.raises(dlcc.ProblemError, match=r"^two-link-elastic: trajectory.start: expected 2 numbers, found 3"):
        problem.replace(trajectory=three)
    with pytest.raises(dlcc.ProblemError, match=r"trajectory.goal\[1\]: outside robot.joints\[1\].limits"):
        problem.with_values({"trajectory.goal[1]": 4.0})
    bare = dataclasses.replace(problem.robot.joints[0], drive=dlcc.Drive(rotor_inertia=0.1))
    with pytest.raises(dlcc.ProblemError, match=r"robot.joints\[0\].drive: a drive needs stall_torque"):
        problem.replace(robot=dlcc.Robot(joints=(bare, problem.robot.joints[1])))


def test_a_problem_needs_a_robot_and_a_trajectory():
    with pytest.raises(TypeError):
        dlcc.Problem(robot=two_link_in_python().robot)


def test_warnings_come_once_from_the_problem():
    """A section alone does not warn; the problem warns once, naming the key in it."""
    problem = two_link_in_python()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        link = dlcc.Link(mass=1.0, inertia=(1.0, 0.1, 0.1, 0.0, 0.0, 0.0))
        joint = dataclasses.replace(problem.robot.joints[0], link=link)
        robot = dlcc.Robot(joints=(joint, problem.robot.joints[1]))
        assert not [w for w in caught if issubclass(w.category, dlcc.ProblemWarning)]
        problem.replace(robot=robot)
    texts = [str(w.message) for w in caught if issubclass(w.category, dlcc.ProblemWarning)]
    assert len(texts) == 1
    assert texts[0].startswith(
        "two-link-elastic: robot.joints[0].link.inertia: inertia violates the triangle inequality"
    )


def test_tool_point_is_written_once_and_a_conflict_is_named():
    """payload.tool is the old name of tool.tcp: either may be given in Python, a problem
    with both different is refused in one line; the payload's cog follows the point when it
    sits on it."""
    problem = two_link_in_python()
    old = problem.replace(payload=dlcc.Payload(tool=(0.0, 0.0, 0.1)))
    new = problem.replace(tool=dlcc.Tool(tcp=(0.0, 0.0, 0.1)))
    assert old == new and old.tool.tcp == old.payload.tool == old.payload.cog == (0.0, 0.0, 0.1)
    assert old.to_dict()["payload"] == {"tool": [0.0, 0.0, 0.1]} and "tool" not in old.to_dict()
    gripper = problem.replace(tool=dlcc.Tool(tcp=(0.0, 0.0, 0.1), mass=0.5))
    assert gripper.to_dict()["tool"] == {"tcp": [0.0, 0.0, 0.1], "mass": 0.5}
    moved = gripper.with_values({"tool.tcp[2]": 0.2})
    assert moved.payload.cog == (0.0, 0.0, 0.2)
    with pytest.raises(
        dlcc.ProblemError,
        match=r"^two-link-elastic: payload.tool: the old name of "
        r"tool.tcp, and the two differ",
    ):
        old.replace(tool=dlcc.Tool(tcp=(0.0, 0.0, 0.3)))
    with pytest.raises(dlcc.ProblemError, match=r"^payload.shape.box\[1\]: must be > 0"):
        dlcc.Payload(shape=("box", (0.1, 0.0, 0.1)))
    assert dlcc.Payload(shape=("sphere", (0.05,))).to_dict()["shape"] == {"sphere": 0.05}


# ------------------------------------------------------------------ URDF front end
@pytest.mark.filterwarnings("ignore::dlcc.ProblemWarning")
def test_robot_from_urdf_equals_the_shipped_file():
    from_file = load(ROOT / "problems" / "ur5.toml")
    tables = tomllib.loads((ROOT / "problems" / "ur5.toml").read_text())["robot"]
    drives = {name: dlcc.Drive(**table) for name, table in tables["drives"].items()}
    robot = dlcc.Robot.from_urdf(tables["urdf"], tip=tables["tip"], drives=drives)
    assert robot == from_file.robot
    built = dlcc.Problem(
        name=from_file.name,
        gravity=from_file.gravity,
        robot=robot,
        payload=from_file.payload,
        trajectory=from_file.trajectory,
        constraints=from_file.constraints,
        solver=from_file.solver,
    )
    assert built == from_file
    with pytest.raises(dlcc.ProblemError, match=r"^robot.drives.base_joint: no joint of that name"):
        dlcc.Robot.from_urdf(tables["urdf"], tip=tables["tip"], drives={"base_joint": {"stiffness": 1.0}})


@pytest.mark.filterwarnings("ignore::dlcc.ProblemWarning")
def test_urdf_joint_limits_come_from_the_file():
    problem = load(ROOT / "problems" / "ur5.toml")
    joints = list(problem.robot.joints)
    joints[0] = dataclasses.replace(joints[0], limits=(-1.0, 1.0))
    with pytest.raises(
        dlcc.ProblemError,
        match=r"robot.joints\[0\].limits: a URDF joint's type "
        r"and limits come from its file",
    ):
        problem.replace(robot=dataclasses.replace(problem.robot, joints=tuple(joints)))
    drive = dataclasses.replace(joints[1].drive, stiffness=7000.0)
    joints = list(problem.robot.joints)
    joints[1] = dataclasses.replace(joints[1], drive=drive)
    changed = problem.replace(robot=dataclasses.replace(problem.robot, joints=tuple(joints)))
    assert changed == problem.with_values({"robot.drives.shoulder_lift_joint.stiffness": 7000.0})


# ------------------------------------------------------------------ the rest downstream
def test_scenarios_built_in_python_are_the_files():
    problem = load(TWO_LINK)
    scenarios = (
        dlcc.Scenario(name="soft", values=(("robot.joints[0].drive.stiffness", 1600.0),)),
        dlcc.Scenario(values={"robot.joints[0].drive.stiffness": 2400.0}),
    )
    robust = problem.replace(scenarios=scenarios)
    expected = problem.with_values(
        {
            "scenarios": [
                {"name": "soft", "robot.joints[0].drive.stiffness": 1600.0},
                {"robot.joints[0].drive.stiffness": 2400.0},
            ]
        }
    )
    assert robust == expected
    stiffness = [v.robot.joints[0].drive.stiffness for v in robust.scenario_problems()]
    assert stiffness == [1600.0, 2400.0]


def test_sensitivity_variants_follow_replace():
    """The report's variants derive from the sections: a replaced R_p is the R_p they see."""
    from dlcc import sensitivity

    problem = load(TWO_LINK)
    replaced = problem.replace(constraints=dataclasses.replace(problem.constraints, deflection=0.02))
    other, _, _ = sensitivity.variant(replaced, "trajectory.duration", 1.01)
    assert other.constraints.deflection == 0.02
    assert other.trajectory.duration == 1.01


def test_get_value_reads_the_sections():
    problem = load(TWO_LINK).replace(constraints=dlcc.Constraints(deflection=0.03))
    assert problem.get_value("constraints.deflection") == 0.03
    assert problem.get_value("constraints.settle") is None  # at its default
    assert problem.get_value("robot.joints[1].drive.stall_torque") == 30.0


# ------------------------------------------------------------------ layering
def _imports(package: Path) -> set:
    names = set()
    for path in package.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module:
                names.add(node.module)
            elif isinstance(node, ast.Import):
                names.update(alias.name for alias in node.names)
    return names


def test_model_imports_nothing_from_problem():
    src = ROOT / "src" / "dlcc"
    assert not {name for name in _imports(src / "model") if name.startswith("dlcc.problem")}
    assert dlcc.ProblemError is dlcc.problem.ProblemError is dlcc.errors.ProblemError


# docs/design.md, section 3, top to bottom: a module imports only from its own layer or the ones above
LAYERS = (
    {"errors", "labels"},
    {"model"},
    {"problem"},
    {"trajectory"},
    {
        "budget",
        "result",
        "simulate",
        "sensitivity",
        "utilization",
        "catalogue",
    },
    {"solvers"},
    {"studies", "sweep", "load_diagram"},
    {"plots", "cli", "__init__", "__main__"},
)


def _layer_of(module: str) -> int:
    top = module.split(".")[1] if "." in module else "__init__"
    return next(i for i, layer in enumerate(LAYERS) if top in layer)


def test_layers_import_only_from_above_and_solvers_not_from_each_other():
    src = ROOT / "src"
    for path in (src / "dlcc").rglob("*.py"):
        module = ".".join(path.relative_to(src).with_suffix("").parts)
        for name in _imports_of(path):
            if name.startswith("dlcc."):
                assert _layer_of(name) <= _layer_of(module), f"{module} imports {name}"
        if module.startswith("dlcc.solvers.pointwise"):
            assert not any(name.startswith("dlcc.solvers.collocation") for name in _imports_of(path)), module
        if module.startswith("dlcc.solvers.collocation"):
            assert not any(name.startswith("dlcc.solvers.pointwise") for name in _imports_of(path)), module
        if module.startswith("dlcc.solvers.collocation.flat"):
            assert not any(name.startswith("dlcc.solvers.collocation.scenarios") for name in _imports_of(path)), module
        if module.startswith("dlcc.solvers.collocation.scenarios"):
            assert not any(name.startswith("dlcc.solvers.collocation.flat") for name in _imports_of(path)), module


def _imports_of(path: Path) -> set:
    names = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.ImportFrom) and node.module:
            names.add(node.module)
        elif isinstance(node, ast.Import):
            names.update(alias.name for alias in node.names)
    return names


def test_tutorial_example_runs(tmp_path):
    import subprocess
    import sys

    proc = subprocess.run(
        [sys.executable, str(ROOT / "examples" / "build_problem.py"), "--quick", "--out", str(tmp_path)],
        capture_output=True,
        text=True,
        timeout=300,
        cwd=ROOT,
    )
    assert proc.returncode == 0, proc.stderr
    assert "read back equal  True" in proc.stdout
    assert load(tmp_path / "two_link.toml") == two_link_in_python()
    exact = dlcc.solve(two_link_in_python(), method="pointwise", nodes=200).payload
    assert f"1 pointwise payload                    {exact:.6f} kg" in proc.stdout
