"""Tests of the problem loader, validation and ``Problem.with_values``."""

import copy
import dataclasses
import math
import warnings

import numpy as np
import pytest
import tomli_w
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from dlcc.problem import (
    Problem,
    ProblemError,
    ProblemWarning,
    load_problem,
    problem_from_dict,
)


def two_link() -> dict:
    """A minimal valid 2-joint problem (first joint elastic, second rigid)."""
    return {
        "problem": {"name": "two-link", "gravity": [0.0, -9.81, 0.0]},
        "robot": {
            "joints": [
                {
                    "type": "revolute",
                    "a": 1.0,
                    "limits": [-3.2, 3.2],
                    "link": {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 0.0833, 0.0833, 0.0, 0.0, 0.0]},
                    "drive": {"stiffness": 2000.0, "rotor_inertia": 0.05, "stall_torque": 60.0, "no_load_speed": 8.0},
                },
                {
                    "type": "revolute",
                    "a": 1.0,
                    "link": {"mass": 1.0, "com": [-0.5, 0.0, 0.0], "inertia": [0.0, 0.0833, 0.0833, 0.0, 0.0, 0.0]},
                    "drive": {"torque_limit": 10.0},
                },
            ]
        },
        "trajectory": {"duration": 1.0, "start": [-1.5708, 0.0], "goal": [0.0, 1.5708]},
    }


def full_problem() -> dict:
    """The 2-joint problem with every optional table present."""
    data = two_link()
    data["robot"]["base"] = {"xyz": [0.0, 0.0, 0.5], "rpy": [0.0, 0.0, 0.1]}
    data["payload"] = {"tool": [0.1, 0.0, 0.0], "experimental_mass": 2.0, "radius_of_gyration": 0.05}
    data["constraints"] = {"deflection": 0.01, "settle": True}
    data["controller"] = {"kp": [100.0, 50.0], "kd": [5.0, 2.0]}
    data["solver"] = {
        "method": "pointwise",
        "mode": "tracking",
        "nodes": 40,
        "inverse_model": "elastic",
        "scheme": "radau",
        "degree": 3,
        "iterate": True,
        "refine": False,
        "nlp_solver": "ipopt",
        "max_iter": 200,
        "tolerance": 1e-6,
        "regularization": 0.0,
    }
    return data


def task(shape: str) -> dict:
    data = two_link()
    trajectory = {"duration": 2.0, "space": "task", "shape": shape, "ik_seed": [0.1, 0.2]}
    if shape == "polynomial":
        trajectory.update(x=[1.0, 0.1], y=[0.5], z=[0.0, 0.0, 0.01])
    elif shape == "line":
        trajectory.update({"from": [1.0, 0.5, 0.0], "to": [1.2, 0.8, 0.0], "timing": "linear"})
    else:
        trajectory.update(center=[1.0, 0.5, 0.0], radius=0.2, normal=[0.0, 0.0, 1.0], turns=0.5, start_angle=0.3)
    data["trajectory"] = trajectory
    return data


@pytest.fixture
def data() -> dict:
    return two_link()


def write(tmp_path, data, name="arm.toml"):
    path = tmp_path / name
    path.write_text(tomli_w.dumps(data))
    return path


def joint(data, i=0):
    return data["robot"]["joints"][i]


# --------------------------------------------------------------------------
# valid input
# --------------------------------------------------------------------------


def test_minimal_file_loads_with_defaults(tmp_path, data):
    del data["problem"]["name"]
    path = write(tmp_path, data)
    problem = load_problem(path)
    assert isinstance(problem, Problem)
    assert problem.name == "arm"
    assert problem.source == str(path)
    assert problem.n == 2
    assert problem.gravity == (0.0, -9.81, 0.0)
    first, second = problem.robot.joints
    assert first.drive.elastic and first.drive.stiffness == 2000.0
    assert not second.drive.elastic and second.drive.torque_limit == 10.0
    assert second.drive.stall_torque is None
    assert first.limits == (-3.2, 3.2) and second.limits is None
    assert problem.payload == dataclasses.replace(problem.payload)  # defaults
    assert problem.payload.experimental_mass == 1.0
    assert problem.constraints.deflection == 0.0
    assert problem.solver.method == "collocation" and problem.solver.nodes == 100
    assert problem.controller is None
    assert problem.trajectory.start == (-1.5708, 0.0)
    assert problem.robot.base_xyz == (0.0, 0.0, 0.0)


def test_default_gravity_and_name_for_dict(data):
    data["problem"] = {}
    problem = problem_from_dict(data)
    assert problem.gravity == (0.0, 0.0, -9.81)
    assert problem.name == "problem"
    assert problem.source is None


def test_full_file_round_trips(tmp_path):
    path = write(tmp_path, full_problem())
    problem = load_problem(path)
    assert problem.controller.kp == (100.0, 50.0)
    assert problem.solver.scheme == "radau" and problem.solver.iterate is True
    assert problem.constraints.settle is True
    assert problem.robot.base_rpy == (0.0, 0.0, 0.1)
    assert problem.payload.radius_of_gyration == 0.05
    again = load_problem(write(tmp_path, problem.data, "again.toml"))
    assert again == dataclasses.replace(problem, source=again.source, name=again.name)
    assert again.data == problem.data


def test_values_are_frozen_tuples_of_floats(data):
    joint(data)["link"]["com"] = [0, 0, 1]
    problem = problem_from_dict(data)
    com = problem.robot.joints[0].link.com
    assert com == (0.0, 0.0, 1.0) and all(type(v) is float for v in com)
    with pytest.raises(dataclasses.FrozenInstanceError):
        problem.name = "other"


def test_data_is_a_deep_copy(data):
    problem = problem_from_dict(data)
    joint(data)["link"]["mass"] = 99.0
    assert problem.data["robot"]["joints"][0]["link"]["mass"] == 1.0


@pytest.mark.parametrize("shape", ["polynomial", "line", "circle"])
def test_task_space_shapes(shape):
    problem = problem_from_dict(task(shape))
    trajectory = problem.trajectory
    assert trajectory.space == "task" and trajectory.shape == shape
    assert trajectory.ik_seed == (0.1, 0.2)
    if shape == "line":
        assert trajectory.from_ == (1.0, 0.5, 0.0) and trajectory.timing == "linear"
    if shape == "circle":
        assert trajectory.radius == 0.2 and trajectory.turns == 0.5
    if shape == "polynomial":
        assert trajectory.z == (0.0, 0.0, 0.01)


def test_task_point_to_point_without_shape(data):
    data["trajectory"] = {"duration": 1.0, "space": "task", "start": [1.0, 0.5, 0.0], "goal": [0.5, 1.0, 0.0]}
    data["solver"] = {"mode": "point-to-point"}
    problem = problem_from_dict(data)
    assert problem.trajectory.shape is None and problem.trajectory.goal == (0.5, 1.0, 0.0)


def test_prismatic_joint_with_theta_and_d(data):
    joint(data, 1).update(type="prismatic", theta=0.5, d=0.2)
    problem = problem_from_dict(data)
    assert problem.robot.joints[1].theta == 0.5 and problem.robot.joints[1].d == 0.2


def test_massless_link_and_all_three_drive_limits(data):
    joint(data, 1)["link"] = {"mass": 0}
    joint(data, 1)["drive"] = {"stall_torque": 5.0, "no_load_speed": 3, "torque_limit": 4}
    problem = problem_from_dict(data)
    assert problem.robot.joints[1].link.mass == 0.0
    assert problem.robot.joints[1].drive.no_load_speed == 3.0


def test_psd_inertia_violating_triangle_warns(tmp_path, data):
    joint(data)["link"] = {"mass": 0.0, "inertia": [0.0, 0.0, 0.35, 0.0, 0.0, 0.0]}
    path = write(tmp_path, data)
    with pytest.warns(ProblemWarning, match=r"robot\.joints\[0\]\.link\.inertia.*triangle"):
        problem = load_problem(path)
    assert problem.robot.joints[0].link.inertia[2] == 0.35


def test_physical_inertia_does_not_warn(data):
    joint(data)["link"]["inertia"] = [0.02, 0.03, 0.04, 0.001, -0.002, 0.0]
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        problem_from_dict(data)


def test_none_means_absent_in_dicts(data):
    joint(data)["drive"]["stiffness"] = None
    data["payload"] = None
    problem = problem_from_dict(data)
    assert not problem.robot.joints[0].drive.elastic
    assert "stiffness" not in problem.data["robot"]["joints"][0]["drive"]


# --------------------------------------------------------------------------
# file-level errors
# --------------------------------------------------------------------------


def test_missing_file(tmp_path):
    path = tmp_path / "nope.toml"
    with pytest.raises(ProblemError, match=r"nope\.toml: file not found"):
        load_problem(path)


def test_folder_is_not_a_file(tmp_path):
    with pytest.raises(ProblemError, match="folder"):
        load_problem(tmp_path)


@pytest.mark.parametrize(
    "content, match",
    [
        (b"", "empty"),
        (b"   \n\n", "empty"),
        (b"# only a comment\n", "no tables"),
        (b"[robot\nx = 1", "not a valid TOML file.*line"),
        (b"a = = 1", "not a valid TOML file"),
        (b"\xff\xfe\x00binary", "UTF-8"),
    ],
)
def test_unreadable_files(tmp_path, content, match):
    path = tmp_path / "broken.toml"
    path.write_bytes(content)
    with pytest.raises(ProblemError, match=match) as info:
        load_problem(path)
    message = str(info.value)
    assert message.startswith(str(path) + ": ") and "\n" not in message


def test_not_a_path():
    with pytest.raises(ProblemError):
        load_problem(42)


# --------------------------------------------------------------------------
# key-level errors: every one names the file, the key path and the value
# --------------------------------------------------------------------------


def _set(path, value):
    def mutate(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        node[path[-1]] = value

    return mutate


def _delete(path):
    def mutate(data):
        node = data
        for key in path[:-1]:
            node = node[key]
        del node[path[-1]]

    return mutate


J0 = ("robot", "joints", 0)
J1 = ("robot", "joints", 1)

BAD = [
    # unknown keys, with a suggestion
    ("unknown-top", _set(("solvr",), {"nodes": 3}), "solvr", "did you mean 'solver'"),
    ("unknown-link", _set(J0 + ("link", "mas"), 1.0), "robot.joints[0].link.mas", "did you mean 'mass'"),
    (
        "unknown-drive",
        _set(J1 + ("drive", "stifness"), 1.0),
        "robot.joints[1].drive.stifness",
        "did you mean 'stiffness'",
    ),
    ("unknown-trajectory", _set(("trajectory", "durration"), 1.0), "trajectory.durration", "did you mean 'duration'"),
    ("unknown-far", _set(("problem", "zzzzzz"), 1), "problem.zzzzzz", "valid keys"),
    # missing required keys
    ("missing-robot", _delete(("robot",)), "robot", "missing required key"),
    ("missing-problem", _delete(("problem",)), "problem", "missing required key"),
    ("missing-trajectory", _delete(("trajectory",)), "trajectory", "missing required key"),
    ("missing-joints", _delete(("robot", "joints")), "robot.joints", "missing required key"),
    ("missing-type", _delete(J0 + ("type",)), "robot.joints[0].type", "missing required key"),
    ("missing-link", _delete(J1 + ("link",)), "robot.joints[1].link", "missing required key"),
    ("missing-mass", _delete(J0 + ("link", "mass")), "robot.joints[0].link.mass", "missing required key"),
    ("missing-drive", _delete(J1 + ("drive",)), "robot.joints[1].drive", "missing required key"),
    ("missing-duration", _delete(("trajectory", "duration")), "trajectory.duration", "missing required key"),
    ("missing-goal", _delete(("trajectory", "goal")), "trajectory.goal", "missing required key"),
    # wrong types
    ("string-mass", _set(J0 + ("link", "mass"), "heavy"), "robot.joints[0].link.mass", "expected a number"),
    ("bool-number", _set(J0 + ("a",), True), "robot.joints[0].a", "expected a number"),
    ("table-as-number", _set(("trajectory", "duration"), {"s": 1}), "trajectory.duration", "expected a number"),
    ("number-as-table", _set(J0 + ("link",), 3.0), "robot.joints[0].link", "expected a table"),
    ("joints-table", _set(("robot", "joints"), {"type": "revolute"}), "robot.joints", "array of tables"),
    ("joint-not-table", _set(("robot", "joints", 1), 5), "robot.joints[1]", "expected a table"),
    ("string-vector", _set(("problem", "gravity"), "down"), "problem.gravity", "list of 3"),
    ("int-name", _set(("problem", "name"), 5), "problem.name", "string"),
    ("float-nodes", _set(("solver",), {"nodes": 2.5}), "solver.nodes", "expected an integer"),
    ("bool-nodes", _set(("solver",), {"nodes": True}), "solver.nodes", "expected an integer"),
    ("string-settle", _set(("constraints",), {"settle": "yes"}), "constraints.settle", "true or false"),
    # NaN and infinities
    ("nan-com", _set(J0 + ("link", "com"), [0.0, math.nan, 0.0]), "robot.joints[0].link.com[1]", "finite"),
    ("inf-gravity", _set(("problem", "gravity"), [0.0, 0.0, -math.inf]), "problem.gravity[2]", "finite"),
    ("inf-stiffness", _set(J0 + ("drive", "stiffness"), math.inf), "robot.joints[0].drive.stiffness", "finite"),
    ("huge-int", _set(J0 + ("a",), 10**400), "robot.joints[0].a", "out of range"),
    # non-physical values
    ("negative-mass", _set(J0 + ("link", "mass"), -1.0), "robot.joints[0].link.mass", ">= 0"),
    ("zero-duration", _set(("trajectory", "duration"), 0), "trajectory.duration", "> 0"),
    ("negative-duration", _set(("trajectory", "duration"), -1.0), "trajectory.duration", "> 0"),
    ("zero-speed", _set(J0 + ("drive", "no_load_speed"), 0.0), "robot.joints[0].drive.no_load_speed", "> 0"),
    ("negative-stall", _set(J0 + ("drive", "stall_torque"), -5.0), "robot.joints[0].drive.stall_torque", "> 0"),
    ("zero-limit", _set(J1 + ("drive", "torque_limit"), 0.0), "robot.joints[1].drive.torque_limit", "> 0"),
    ("negative-rotor", _set(J0 + ("drive", "rotor_inertia"), -0.1), "robot.joints[0].drive.rotor_inertia", ">= 0"),
    ("zero-stiffness", _set(J0 + ("drive", "stiffness"), 0.0), "robot.joints[0].drive.stiffness", "> 0"),
    ("negative-damping", _set(J0 + ("drive", "damping"), -1.0), "robot.joints[0].drive.damping", ">= 0"),
    ("negative-friction", _set(J0 + ("drive", "friction"), -1.0), "robot.joints[0].drive.friction", ">= 0"),
    (
        "not-psd",
        _set(J0 + ("link", "inertia"), [1.0, 1.0, 1.0, 2.0, 0.0, 0.0]),
        "robot.joints[0].link.inertia",
        "positive semidefinite",
    ),
    (
        "negative-moment",
        _set(J0 + ("link", "inertia"), [-0.1, 0.1, 0.1, 0.0, 0.0, 0.0]),
        "robot.joints[0].link.inertia",
        "positive semidefinite",
    ),
    ("negative-deflection", _set(("constraints",), {"deflection": -0.01}), "constraints.deflection", ">= 0"),
    ("zero-experimental-mass", _set(("payload",), {"experimental_mass": 0.0}), "payload.experimental_mass", "> 0"),
    ("negative-gyration", _set(("payload",), {"radius_of_gyration": -1}), "payload.radius_of_gyration", ">= 0"),
    ("nodes-one", _set(("solver",), {"nodes": 1}), "solver.nodes", ">= 2"),
    ("negative-gain", _set(("controller",), {"kp": [1.0, -1.0]}), "controller.kp[1]", ">= 0"),
    # list lengths
    ("short-com", _set(J0 + ("link", "com"), [0.0, 0.0]), "robot.joints[0].link.com", "expected 3 numbers, found 2"),
    ("short-inertia", _set(J0 + ("link", "inertia"), [0.1] * 5), "robot.joints[0].link.inertia", "expected 6 numbers"),
    ("long-gravity", _set(("problem", "gravity"), [0.0] * 4), "problem.gravity", "expected 3 numbers"),
    ("long-start", _set(("trajectory", "start"), [0.0] * 3), "trajectory.start", "expected 2 numbers"),
    ("short-seed", _set(("trajectory", "ik_seed"), [0.0]), "trajectory.ik_seed", "expected 2 numbers"),
    ("long-limits", _set(J0 + ("limits",), [-1.0, 0.0, 1.0]), "robot.joints[0].limits", "expected 2 numbers"),
    ("reversed-limits", _set(J0 + ("limits",), [1.0, -1.0]), "robot.joints[0].limits", "lower < upper"),
    ("short-kd", _set(("controller",), {"kd": [1.0]}), "controller.kd", "expected 2 numbers"),
    ("short-base", _set(("robot", "base"), {"xyz": [0.0]}), "robot.base.xyz", "expected 3 numbers"),
    (
        "start-outside-limits",
        _set(("trajectory", "start"), [-4.0, 0.0]),
        "trajectory.start[0]",
        "outside robot.joints[0].limits",
    ),
    # enumerations
    ("bad-type", _set(J0 + ("type",), "spherical"), "robot.joints[0].type", '"revolute" or "prismatic"'),
    ("bad-space", _set(("trajectory", "space"), "cartesian"), "trajectory.space", '"joint"'),
    ("bad-timing", _set(("trajectory", "timing"), "cubic"), "trajectory.timing", '"quintic"'),
    ("bad-method", _set(("solver",), {"method": "magic"}), "solver.method", '"collocation"'),
    ("bad-mode", _set(("solver",), {"mode": "p2p"}), "solver.mode", '"point-to-point"'),
    ("bad-inverse", _set(("solver",), {"inverse_model": "flex"}), "solver.inverse_model", '"rigid"'),
    ("bad-scheme", _set(("solver",), {"scheme": "euler"}), "solver.scheme", '"radau"'),
    ("bad-nlp", _set(("solver",), {"nlp_solver": "snopt"}), "solver.nlp_solver", '"ipopt"'),
    # drives
    (
        "drive-without-limits",
        _set(J0 + ("drive",), {"stiffness": 100.0}),
        "robot.joints[0].drive",
        "stall_torque and no_load_speed",
    ),
    (
        "drive-stall-only",
        _set(J1 + ("drive",), {"stall_torque": 5.0}),
        "robot.joints[1].drive.no_load_speed",
        "missing required key",
    ),
    (
        "drive-speed-only",
        _set(J1 + ("drive",), {"no_load_speed": 5.0, "torque_limit": 3.0}),
        "robot.joints[1].drive.stall_torque",
        "missing required key",
    ),
    # joints
    ("no-joints", _set(("robot", "joints"), []), "robot.joints", "at least one joint"),
    ("theta-on-revolute", _set(J0 + ("theta",), 0.3), "robot.joints[0].theta", "offset"),
    ("shape-in-joint-space", _set(("trajectory", "shape"), "line"), "trajectory.shape", 'space = "task"'),
]


@pytest.mark.parametrize("mutate, key_path, what", [case[1:] for case in BAD], ids=[case[0] for case in BAD])
def test_bad_input_names_file_key_and_value(tmp_path, data, mutate, key_path, what):
    mutate(data)
    path = write(tmp_path, data, "bad.toml") if _toml_safe(data) else None
    with pytest.raises(ProblemError) as info:
        if path is None:
            problem_from_dict(data, source="bad.toml")
        else:
            load_problem(path)
    message = str(info.value)
    label = str(path) if path else "bad.toml"
    assert message.startswith(f"{label}: {key_path}: "), message
    assert what in message
    assert "(got " in message and message.endswith(")")
    assert "\n" not in message


def _toml_safe(data) -> bool:
    try:
        tomli_w.dumps(data)
    except (TypeError, ValueError, OverflowError):
        return False
    return True


def test_value_appears_in_message(data):
    joint(data)["link"]["mass"] = -2.5
    with pytest.raises(ProblemError, match=r"\(got -2\.5\)$"):
        problem_from_dict(data)


def test_dict_label_is_problem_name_or_dict(data):
    joint(data)["a"] = "x"
    with pytest.raises(ProblemError, match=r"^two-link: robot\.joints\[0\]\.a: "):
        problem_from_dict(data)
    del data["problem"]["name"]
    with pytest.raises(ProblemError, match=r"^<dict>: robot\.joints\[0\]\.a: "):
        problem_from_dict(data)


def test_top_level_not_a_table():
    with pytest.raises(ProblemError, match="expected a table"):
        problem_from_dict([1, 2])


TASK_BAD = [
    ("polynomial", _delete(("trajectory", "z")), "trajectory.z", "missing required key"),
    ("polynomial", _set(("trajectory", "x"), []), "trajectory.x", "non-empty list"),
    ("polynomial", _set(("trajectory", "radius"), 1.0), "trajectory.radius", 'not used by shape = "polynomial"'),
    ("line", _delete(("trajectory", "to")), "trajectory.to", "missing required key"),
    ("line", _set(("trajectory", "from"), [0.0, 1.0]), "trajectory.from", "expected 3 numbers"),
    ("circle", _set(("trajectory", "radius"), 0.0), "trajectory.radius", "> 0"),
    ("circle", _delete(("trajectory", "center")), "trajectory.center", "missing required key"),
    ("circle", _set(("trajectory", "normal"), [0.0, 0.0, 0.0]), "trajectory.normal", "non-zero"),
    ("circle", _set(("trajectory", "turns"), 0.0), "trajectory.turns", "> 0"),
    ("circle", _set(("trajectory", "shape"), "spiral"), "trajectory.shape", '"circle"'),
    ("circle", _delete(("trajectory", "shape")), "trajectory.shape", "missing required key"),
    ("line", _set(("trajectory", "start"), [0.0, 1.0]), "trajectory.start", "expected 3"),
]


@pytest.mark.parametrize("shape, mutate, key_path, what", TASK_BAD)
def test_bad_task_space(shape, mutate, key_path, what):
    data = task(shape)
    mutate(data)
    with pytest.raises(ProblemError) as info:
        problem_from_dict(data, source="task.toml")
    message = str(info.value)
    assert message.startswith(f"task.toml: {key_path}: "), message
    assert what in message


# --------------------------------------------------------------------------
# with_values
# --------------------------------------------------------------------------


def test_with_values_returns_new_validated_problem(data):
    problem = problem_from_dict(data, source="arm.toml")
    variant = problem.with_values(
        {
            "constraints.deflection": 0.02,
            "robot.joints[1].drive.stiffness": 5e3,
            "trajectory.start[0]": 0.1,
            "payload.experimental_mass": 3,
            "solver.nodes": 20,
        }
    )
    assert isinstance(variant, Problem) and variant is not problem
    assert variant.constraints.deflection == 0.02
    assert variant.robot.joints[1].drive.elastic
    assert variant.trajectory.start == (0.1, 0.0)
    assert variant.payload.experimental_mass == 3.0
    assert variant.solver.nodes == 20
    assert variant.source == "arm.toml" and variant.name == problem.name
    assert problem.constraints.deflection == 0.0
    assert "constraints" not in problem.data
    assert problem.trajectory.start == (-1.5708, 0.0)


def test_with_values_accepts_numpy_and_integral_float_nodes(data):
    problem = problem_from_dict(data)
    variant = problem.with_values(
        {
            "solver.nodes": np.float64(30.0),
            "robot.joints[0].drive.stiffness": np.float64(1e4),
            "problem.gravity": np.array([0.0, 0.0, -9.81]),
        }
    )
    assert variant.solver.nodes == 30 and type(variant.solver.nodes) is int
    assert variant.robot.joints[0].drive.stiffness == 1e4
    assert variant.gravity == (0.0, 0.0, -9.81)
    tomli_w.dumps(variant.data)


def test_with_values_none_removes_key(data):
    problem = problem_from_dict(data)
    variant = problem.with_values({"robot.joints[0].drive.stiffness": None})
    assert not variant.robot.joints[0].drive.elastic


def test_with_values_from_alias():
    problem = problem_from_dict(task("line"))
    variant = problem.with_values({"trajectory.from_": [1.1, 0.5, 0.0]})
    assert variant.trajectory.from_ == (1.1, 0.5, 0.0)
    assert variant.with_values({"trajectory.from[2]": 0.1}).trajectory.from_ == (1.1, 0.5, 0.1)


@pytest.mark.parametrize(
    "values, match",
    [
        ({"constraints.deflection": -1.0}, r"constraints\.deflection: must be >= 0 \(got -1\.0\)"),
        ({"robot.joints[0].link.mass": float("nan")}, r"robot\.joints\[0\]\.link\.mass: must be"),
        ({"solver.nodes": 2.5}, r"solver\.nodes: expected an integer"),
        ({"robot.joints[1].drive.stifness": 1.0}, "did you mean 'stiffness'"),
        ({"robot.joints[2].drive.stiffness": 1.0}, r"index out of range, robot\.joints has 2 items"),
        ({"trajectory.start[5]": 1.0}, "index out of range"),
        ({"solvr.nodes": 3}, "unknown key path, did you mean 'solver'"),
        ({"trajectory.duration[0]": 1.0}, "not a list"),
        ({"trajectory.ik_seed[0]": 1.0}, "not set"),
        ({"robot..joints": 1.0}, "malformed key path"),
        ({"robot.joints[x]": 1.0}, "malformed key path"),
        ({"": 1.0}, "non-empty string"),
        ({"trajectory.space": "task"}, r"trajectory\.start: expected 3 numbers"),
        (
            {"trajectory.space": "task", "trajectory.start": None, "trajectory.goal": None},
            r"trajectory\.shape: missing required key",
        ),
    ],
)
def test_with_values_rejects_bad_values_and_paths(data, values, match):
    problem = problem_from_dict(data, source="arm.toml")
    with pytest.raises(ProblemError, match=match) as info:
        problem.with_values(values)
    assert str(info.value).startswith("arm.toml: ")


def test_get_value(data):
    problem = problem_from_dict(data)
    assert problem.get_value("robot.joints[0].drive.stiffness") == 2000.0
    assert problem.get_value("trajectory.start[1]") == 0.0
    assert problem.get_value("constraints.deflection") is None
    with pytest.raises(ProblemError):
        problem.get_value("robot.joints[9].a")


# --------------------------------------------------------------------------
# property: the loader returns a valid Problem or raises ProblemError
# --------------------------------------------------------------------------


def _slots(node, prefix=()):
    """Every (path) to a dict key or list item in a nested structure."""
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, value in items:
        yield prefix + (key,)
        if isinstance(value, (dict, list)):
            yield from _slots(value, prefix + (key,))


def _tables(node, prefix=()):
    if isinstance(node, dict):
        yield prefix
    items = node.items() if isinstance(node, dict) else enumerate(node) if isinstance(node, list) else ()
    for key, value in items:
        if isinstance(value, (dict, list)):
            yield from _tables(value, prefix + (key,))


def _get(node, path):
    for key in path:
        node = node[key]
    return node


ANY_VALUE = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(min_value=-(10**500), max_value=10**500),
    st.floats(allow_nan=True, allow_infinity=True),
    st.text(max_size=6),
    st.sampled_from(
        [
            "revolute",
            "prismatic",
            "task",
            "joint",
            "line",
            "circle",
            "polynomial",
            "point-to-point",
            "pointwise",
            "linear",
        ]
    ),
    st.lists(st.floats(allow_nan=True, allow_infinity=True), max_size=7),
    st.lists(st.integers(-3, 3), max_size=7),
    st.dictionaries(st.text(max_size=4), st.integers(-2, 2), max_size=3),
    st.lists(
        st.dictionaries(st.sampled_from(["type", "link", "drive", "mass"]), st.integers(0, 2), max_size=3), max_size=2
    ),
)
BASES = [two_link, full_problem, lambda: task("polynomial"), lambda: task("line"), lambda: task("circle")]


def _mutate(data, draw):
    for _ in range(draw(st.integers(1, 3))):
        slots = list(_slots(data))
        operation = draw(st.sampled_from(["delete", "replace", "unknown", "truncate", "negate"]))
        if not slots:
            return
        path = draw(st.sampled_from(slots))
        parent, key = _get(data, path[:-1]), path[-1]
        if operation == "delete":
            del parent[key]
        elif operation == "replace":
            parent[key] = draw(ANY_VALUE)
        elif operation == "unknown":
            table = _get(data, draw(st.sampled_from(list(_tables(data)))))
            table[draw(st.text(min_size=1, max_size=8))] = draw(ANY_VALUE)
        elif operation == "truncate" and isinstance(parent[key], list):
            parent[key] = parent[key][: draw(st.integers(0, max(0, len(parent[key]) - 1)))]
        elif operation == "negate" and isinstance(parent[key], (int, float)) and not isinstance(parent[key], bool):
            parent[key] = -parent[key]


def _check_outcome(build):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        warnings.simplefilter("ignore", ProblemWarning)
        try:
            problem = build()
        except ProblemError as exc:
            message = str(exc)
            assert message.startswith("mutant.toml: ") and "\n" not in message
            return None
    assert isinstance(problem, Problem)
    assert problem.n >= 1
    assert problem.trajectory.duration > 0
    for item in problem.robot.joints:
        assert item.link.mass >= 0
        assert item.drive.torque_limit is not None or item.drive.stall_torque is not None
    return problem


@settings(max_examples=200, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.data())
def test_mutated_dicts_give_problem_or_problem_error(data):
    base = data.draw(st.sampled_from(BASES))()
    _mutate(base, data.draw)
    mutant = copy.deepcopy(base)
    _check_outcome(lambda: problem_from_dict(mutant, source="mutant.toml"))


def test_absurd_link_sizes_do_not_overflow_the_plausibility_checks():
    """A centre of mass 1e102 m out (found by the property test below) makes the link's
    size cubed overflow a float: the problem is built, not an OverflowError raised."""
    problem = problem_from_dict(two_link(), source="mutant.toml")
    assert _check_outcome(lambda: problem.with_values({"robot.joints[0].link.com": [0.0, 0.0, 2.821901547061181e102]}))
    assert _check_outcome(lambda: problem.with_values({"robot.joints[0].link.com": [0.0, 0.0, 1e150]}))


@settings(max_examples=100, deadline=None)
@given(st.data())
def test_with_values_gives_problem_or_problem_error(data):
    base = data.draw(st.sampled_from(BASES))()
    problem = problem_from_dict(base, source="mutant.toml")
    slots = [".".join(str(k) for k in path).replace(".0", "[0]").replace(".1", "[1]") for path in _slots(base)]
    key_path = data.draw(st.one_of(st.sampled_from(slots), st.text(max_size=12)))
    value = data.draw(ANY_VALUE)
    _check_outcome(lambda: problem.with_values({key_path: value}))
