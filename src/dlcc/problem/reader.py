"""Reading and validating the sections of a problem (every failure is one line).

The robot's tables (joints, links, URDF chains, drives, motor and gear data sheets) are
read in :mod:`dlcc.problem.read_robot`, with the typed table access of
:mod:`dlcc.problem.tables`; this module reads the other sections and validates a section
built in Python (:func:`validated`).
"""

from __future__ import annotations

import math
import re
import warnings
from collections.abc import Mapping
from typing import Any

import casadi as ca

from dlcc.labels import joint_unit
from dlcc.model.chain import chain_from_dh
from dlcc.model.load import SHAPES
from dlcc.model.orientation import orientation_free
from dlcc.problem.keypaths import _format_path, _parse_path, _show
from dlcc.problem.keys import (
    _CONSTRAINT_KEYS,
    _CONTROLLER_KEYS,
    _ORIENTATION_KEYS,
    _PAYLOAD_KEYS,
    _SCENARIO_FIXED,
    _SHAPE_KEYS,
    _SOLVER_BOOLEANS,
    _SOLVER_CHOICES,
    _SOLVER_INTEGERS,
    _SOLVER_KEYS,
    _SOLVER_LIMITS,
    _TOOL_KEYS,
    _TRAJECTORY_KEYS,
)
from dlcc.problem.read_robot import (
    JOINT_SPEED_SLIP,
    MOTOR_SPEED_SLIP,
    ROTOR_INERTIA_SLIP,
    URDF_EFFORT,
    _check_inertia,
    _read_drive,
    _read_gear,
    _read_link,
    _read_motor,
    _validated_joint,
    _validated_robot,
    read_robot_table,
    require_motors,
)
from dlcc.problem.schema import (
    Constraints,
    Controller,
    Drive,
    Gear,
    Joint,
    Link,
    Motor,
    Payload,
    ProblemError,
    ProblemWarning,
    Robot,
    Scenario,
    Solver,
    Tool,
    Trajectory,
    trusted_sections,
)
from dlcc.problem.tables import _Reader

__all__ = [
    "JOINT_SPEED_SLIP",
    "MOTOR_SPEED_SLIP",
    "ROTOR_INERTIA_SLIP",
    "URDF_EFFORT",
    "check_orientation",
    "parse_memory",
    "read_robot_table",
    "require_motors",
    "validated",
]

_MEMORY_UNITS = {
    "": 1,
    "b": 1,
    "kb": 10**3,
    "mb": 10**6,
    "gb": 10**9,
    "tb": 10**12,
    "kib": 2**10,
    "mib": 2**20,
    "gib": 2**30,
    "tib": 2**40,
}


def parse_memory(value) -> int:
    """Bytes from a number (bytes) or a string such as ``"2 GiB"``, ``"500 MB"``.

    Units: B, kB, MB, GB, TB (powers of 1000) and KiB, MiB, GiB, TiB
    (powers of 1024), case-insensitive.

    Raises
    ------
    ValueError
        Not a positive size.
    """
    if isinstance(value, bool):
        raise ValueError('expected a size in bytes or a string such as "2 GiB"')
    if isinstance(value, (int, float)):
        number, unit = float(value), ""
    elif isinstance(value, str):
        match = re.fullmatch(r"\s*([0-9]*\.?[0-9]+(?:[eE][-+]?[0-9]+)?)\s*([A-Za-z]*)\s*", value)
        if match is None or match.group(2).lower() not in _MEMORY_UNITS:
            raise ValueError('expected a size such as "2 GiB", "500 MB" or a number of bytes')
        number, unit = float(match.group(1)), match.group(2).lower()
    else:
        raise ValueError('expected a size in bytes or a string such as "2 GiB"')
    size = number * _MEMORY_UNITS[unit]
    if not math.isfinite(size) or size < 1:
        raise ValueError("must be a positive size")
    return int(size)


def _read_tool(reader: "_Reader", value: Any, payload: Any) -> Tool:
    """``[tool]``; without ``tool.tcp`` the tool point is the old ``payload.tool``."""
    old = None
    if isinstance(payload, Mapping) and payload.get("tool") is not None:
        old = reader.vector(payload, "payload", "tool", 3)
    if value is None:
        return Tool(tcp=old if old is not None else (0.0, 0.0, 0.0))
    path = "tool"
    table = reader.table(value, path, _TOOL_KEYS)
    if old is not None and table.get("tcp") is not None:
        raise reader.error(
            "payload.tool",
            "the old name of tool.tcp, and tool.tcp is given too: "
            "keep tool.tcp (the point the path refers to) and payload.cog",
            payload["tool"],
        )
    tcp = reader.vector(table, path, "tcp", 3, old if old is not None else (0.0, 0.0, 0.0))
    inertia = reader.vector(table, path, "inertia", 6, (0.0,) * 6)
    _check_inertia(reader, "tool.inertia", inertia, table.get("inertia"))
    return Tool(
        tcp=tcp,
        mass=reader.number(table, path, "mass", 0.0, bound=">=0"),
        cog=reader.vector(table, path, "cog", 3, (0.0, 0.0, 0.0)),
        inertia=inertia,
    )


def _read_payload(reader: "_Reader", value: Any, tool: Tool | None = None) -> Payload:
    """``[payload]``: the part's centre of mass (default ``tool.tcp``) and its inertia per kg."""
    tool = Tool() if tool is None else tool
    if value is None:
        return Payload(tool=tool.tcp, cog=tool.tcp)
    path = "payload"
    table = reader.table(value, path, _PAYLOAD_KEYS)
    shape = _read_shape(reader, table.get("shape"))
    per_kg = reader.vector(table, path, "inertia_per_kg", 6, None)
    given = [
        key
        for key, v in (
            ("shape", shape),
            ("inertia_per_kg", per_kg),
            ("radius_of_gyration", table.get("radius_of_gyration")),
        )
        if v is not None and v != 0
    ]
    if len(given) > 1:
        raise reader.error(
            f"{path}.{given[1]}",
            f"given with payload.{given[0]}: the payload's inertia "
            "is a shape's, inertia_per_kg or a radius_of_gyration, one of them",
            table[given[1]],
        )
    if per_kg is not None:
        _check_inertia(reader, f"{path}.inertia_per_kg", per_kg, table["inertia_per_kg"])
    rpy = reader.vector(table, path, "rpy", 3, (0.0, 0.0, 0.0))
    if shape is None and per_kg is None and any(rpy):
        reader.warn(
            f"{path}.rpy",
            "turns nothing: the payload has no shape or inertia_per_kg "
            "(a point or a radius of gyration is the same in every axes)",
            list(rpy),
        )
    return Payload(
        tool=tool.tcp,
        experimental_mass=reader.number(table, path, "experimental_mass", 1.0, bound=">0"),
        radius_of_gyration=reader.number(table, path, "radius_of_gyration", 0.0, bound=">=0"),
        cog=reader.vector(table, path, "cog", 3, tool.tcp),
        shape=shape,
        inertia_per_kg=per_kg,
        rpy=rpy,
    )


def _read_shape(reader: "_Reader", value: Any) -> tuple | None:
    """``payload.shape``: one uniform solid, ``(kind, dimensions)`` in m."""
    if value is None:
        return None
    path = "payload.shape"
    forms = "{ box = [a, b, c] }, { cylinder = [radius, length] } or { sphere = radius }"
    if not isinstance(value, Mapping):
        raise reader.error(path, f"expected a table such as {forms}, m", value)
    table = reader.table(value, path, tuple(SHAPES))
    kinds = [kind for kind in SHAPES if table.get(kind) is not None]
    if not kinds:
        raise reader.error(path, f"give one shape: {forms}", value)
    if len(kinds) > 1:
        raise reader.error(path, f"two shapes at once ({' and '.join(kinds)}): give one", value)
    kind = kinds[0]
    if kind == "sphere":
        return kind, (reader.number(table, path, "sphere", bound=">0"),)
    return kind, reader.vector(table, path, kind, SHAPES[kind], bound=">0")


def _read_solver(reader: "_Reader", value: Any) -> Solver:
    if value is None:
        return Solver()
    path = "solver"
    table = reader.table(value, path, _SOLVER_KEYS)
    defaults = Solver()
    values: dict[str, Any] = {}
    for key, options in _SOLVER_CHOICES.items():
        values[key] = reader.choice(table, path, key, options, getattr(defaults, key))
    for key in _SOLVER_INTEGERS:
        low, high = _SOLVER_LIMITS[key]
        values[key] = reader.integer(table, path, key, getattr(defaults, key), low, high)
    for key in _SOLVER_BOOLEANS:
        values[key] = reader.boolean(table, path, key, getattr(defaults, key))
    values["tolerance"] = reader.number(table, path, "tolerance", defaults.tolerance, bound=">0")
    values["regularization"] = reader.number(table, path, "regularization", defaults.regularization, bound=">=0")
    for key in ("cube_tolerance", "envelope_tolerance", "goal_tolerance", "limit_tolerance"):
        values[key] = reader.number(table, path, key, getattr(defaults, key), bound=">0")
    values["max_time"] = reader.number(table, path, "max_time", None, bound=">0")
    if table.get("max_memory") is not None:
        try:
            values["max_memory"] = parse_memory(table["max_memory"])
        except ValueError as exc:
            raise reader.error(f"{path}.max_memory", str(exc), table["max_memory"]) from None
    values["ipopt"] = _read_ipopt(reader, table.get("ipopt"), "solver.ipopt")
    return Solver(**values)


def _read_ipopt(reader: "_Reader", value: Any, path: str) -> tuple:
    """IPOPT options as sorted (name, value) pairs, each checked by IPOPT itself."""
    if value is None:
        return ()
    if not isinstance(value, Mapping):
        raise reader.error(path, "expected a table of IPOPT options", value)
    probe = ca.SX.sym("x")
    for name, option in value.items():
        if isinstance(option, bool) or not isinstance(option, (int, float, str)):
            raise reader.error(f"{path}.{name}", "an IPOPT option is a number or a string", option)
        try:
            ca.nlpsol(
                "check",
                "ipopt",
                {"x": probe, "f": probe**2},
                {"print_time": False, "ipopt": {"print_level": 0, "sb": "yes", name: option}},
            )
        except RuntimeError as exc:
            reason = str(exc).strip().splitlines()[-1]
            what = (
                "no such IPOPT option"
                if "No such IPOPT option" in reason
                else "IPOPT rejects this value (" + reason.split(":")[-1].strip() + ")"
            )
            raise reader.error(f"{path}.{name}", what, option) from None
    return tuple(sorted((str(k), v) for k, v in value.items()))


def _read_trajectory(reader: "_Reader", value: Any, robot: Robot | None, solver: Solver | None) -> Trajectory:
    """The ``[trajectory]`` table; without ``robot`` (a :class:`Trajectory` alone) the joint
    vectors may have any common length and no limits apply, without ``solver`` a task
    path may be start and goal alone (point-to-point)."""
    path = "trajectory"
    table = reader.table(value, path, _TRAJECTORY_KEYS, required=("duration",))
    if robot is not None:
        n = robot.n
    else:
        first = next(
            (table.get(key) for key in ("ik_seed", "start", "goal") if isinstance(table.get(key), (list, tuple))), ()
        )
        n = len(first)
    duration = reader.number(table, path, "duration", bound=">0")
    cycle_time = reader.number(table, path, "cycle_time", None, bound=">0")
    if cycle_time is not None and cycle_time < duration:
        raise reader.error(
            f"{path}.cycle_time",
            f"shorter than the motion (trajectory.duration = "
            f"{duration:g} s): the cycle holds the goal pose after the motion",
            cycle_time,
        )
    space = reader.choice(table, path, "space", ("joint", "task"), "joint")
    timing = reader.choice(table, path, "timing", ("quintic", "linear"), "quintic")
    ik_seed = reader.vector(table, path, "ik_seed", n, None)
    all_shape_keys = [key for keys in _SHAPE_KEYS.values() for key in keys]
    fields: dict[str, Any] = {}

    if space == "joint":
        for key in ("shape", "orientation", *all_shape_keys):
            if table.get(key) is not None:
                what = (
                    'only used with space = "task" (joint-space paths take the desired tool '
                    "frames from the planned joints)"
                    if key == "orientation"
                    else 'only used with space = "task"'
                )
                raise reader.error(f"{path}.{key}", what, table[key])
        start = reader.vector(table, path, "start", n)
        goal = reader.vector(table, path, "goal", n)
        for key, pose in (("start", start), ("goal", goal)):
            for i, joint in enumerate(robot.joints if robot is not None else ()):
                if joint.limits is not None and not joint.limits[0] <= pose[i] <= joint.limits[1]:
                    degrees = joint.type == "revolute" and joint.limits[0] <= math.radians(pose[i]) <= joint.limits[1]
                    raise reader.error(
                        f"{path}.{key}[{i}]",
                        f"outside {robot.limits_name(i)} "
                        f"{_show(list(joint.limits))} {joint_unit(joint.type, 'position')}"
                        + (" (degrees meant?)" if degrees else ""),
                        pose[i],
                    )
        return Trajectory(
            duration=duration,
            space=space,
            start=start,
            goal=goal,
            timing=timing,
            ik_seed=ik_seed,
            cycle_time=cycle_time,
        )

    start = reader.vector(table, path, "start", 3, None)
    goal = reader.vector(table, path, "goal", 3, None)
    shape = reader.choice(table, path, "shape", tuple(_SHAPE_KEYS), None)
    if shape is None:
        point_to_point = solver is None or solver.mode == "point-to-point"
        if not point_to_point or start is None or goal is None:
            raise reader.error(f"{path}.shape", 'missing required key for space = "task" (polynomial, line or circle)')
    else:
        for key in all_shape_keys:
            if key not in _SHAPE_KEYS[shape] and table.get(key) is not None:
                raise reader.error(f"{path}.{key}", f'not used by shape = "{shape}"', table[key])
    if shape == "polynomial":
        for key in ("x", "y", "z"):
            fields[key] = reader.coefficients(table, path, key)
    elif shape == "line":
        fields["from_"] = reader.vector(table, path, "from", 3)
        fields["to"] = reader.vector(table, path, "to", 3)
    elif shape == "circle":
        fields["center"] = reader.vector(table, path, "center", 3)
        fields["radius"] = reader.number(table, path, "radius", bound=">0")
        normal = reader.vector(table, path, "normal", 3)
        if max(abs(v) for v in normal) == 0.0:
            raise reader.error(f"{path}.normal", "must be a non-zero vector", table["normal"])
        fields["normal"] = normal
        fields["turns"] = reader.number(table, path, "turns", 1.0, bound=">0")
        fields["start_angle"] = reader.number(table, path, "start_angle", 0.0)
    fields["orientation"] = _read_orientation(reader, table.get("orientation"), f"{path}.orientation")
    return Trajectory(
        duration=duration,
        space=space,
        start=start,
        goal=goal,
        shape=shape,
        timing=timing,
        ik_seed=ik_seed,
        cycle_time=cycle_time,
        **fields,
    )


def _read_orientation(reader: _Reader, value: Any, path: str) -> str | tuple | None:
    """``trajectory.orientation``: ``"start"`` or ``{ rpy = [r, p, y] }`` (rad, world frame)."""
    if value is None or value == "start":
        return value
    if not isinstance(value, Mapping):
        raise reader.error(path, 'must be "start" or a table { rpy = [roll, pitch, yaw] } (rad, world frame)', value)
    table = reader.table(value, path, _ORIENTATION_KEYS, required=("rpy",))
    return reader.vector(table, path, "rpy", 3)


def _read_constraints(reader: "_Reader", value: Any) -> Constraints:
    if value is None:
        return Constraints()
    path = "constraints"
    table = reader.table(value, path, _CONSTRAINT_KEYS)
    orientation = reader.number(table, path, "orientation", None, bound=">=0")
    if orientation is not None and orientation > math.pi:
        raise reader.error(
            f"{path}.orientation",
            "must be at most pi rad (no two frames are further apart; degrees?)",
            table["orientation"],
        )
    return Constraints(
        deflection=reader.number(table, path, "deflection", 0.0, bound=">=0"),
        settle=reader.boolean(table, path, "settle", False),
        orientation=orientation,
    )


def check_orientation(reader: _Reader, robot: Robot, payload: Payload, constraints: Constraints) -> None:
    """Warn (one line naming ``constraints.orientation``) when a spatial arm's tool may turn
    freely: no ``constraints.orientation`` and a tool orientation that its position does not
    fix (:func:`dlcc.model.orientation.orientation_free`: a wrist, or more than three joints)."""
    if constraints.orientation is not None:
        return
    chain = robot.description.chain if robot.urdf is not None else chain_from_dh(robot)
    if not orientation_free(chain, payload.tool, [joint.limits for joint in robot.joints]):
        return
    warnings.warn(
        f"{reader.label}: constraints.orientation: not set, so the solver may turn the tool "
        "(and the part in it) any way that helps the payload: this arm's tool orientation is "
        "not fixed by the tool point, which the cube alone bounds; set the largest angle to the "
        "desired tool frame, rad (got nothing)",
        ProblemWarning,
        stacklevel=4,
    )


def _read_controller(reader: "_Reader", value: Any, n: int) -> Controller | None:
    if value is None:
        return None
    path = "controller"
    table = reader.table(value, path, _CONTROLLER_KEYS)
    zeros = (0.0,) * n
    return Controller(
        kp=reader.vector(table, path, "kp", n, zeros, bound=">=0"),
        kd=reader.vector(table, path, "kd", n, zeros, bound=">=0"),
    )


def _read_scenarios(reader: "_Reader", value: Any) -> tuple:
    """The ``[[scenarios]]`` tables: key path = value, plus an optional ``name``.

    Only the form is checked here (tables, key paths, the paths a scenario may not
    change); the values are validated by building each scenario's problem.
    """
    if value is None:
        return ()
    if not isinstance(value, (list, tuple)):
        raise reader.error("scenarios", "expected an array of tables [[scenarios]]", value)
    scenarios = []
    names = set()
    for i, table in enumerate(value):
        path = f"scenarios[{i}]"
        if not isinstance(table, Mapping):
            raise reader.error(path, "expected a table of key path = value", table)
        name = path
        values = []
        for key, item in table.items():
            if key == "name":
                if not isinstance(item, str) or not item.strip():
                    raise reader.error(f"{path}.name", "expected a non-empty string", item)
                name = item
                continue
            try:
                tokens = _parse_path(key, f"{reader.label}: {path}")
            except ProblemError as exc:
                raise ProblemError(f"{exc} (got {_show(item)})") from None
            canonical = _format_path(tokens)
            for fixed, why in _SCENARIO_FIXED.items():
                if canonical == fixed or canonical.startswith(fixed + ".") or canonical.startswith(fixed + "["):
                    raise reader.error(f"{path}.{key}", f"a scenario cannot change {fixed}: {why}", item)
            if item is None:
                continue
            values.append((str(key), item))
        if name in names:
            raise reader.error(f"{path}.name", "another scenario has this name", name)
        names.add(name)
        scenarios.append(Scenario(name=name, values=tuple(values)))
    return tuple(scenarios)


def validated(section):
    """A section built in Python, validated and normalised as the file reader reads it.

    Parameters
    ----------
    section : Link, Drive, Motor, Gear, Joint, Robot, Tool, Payload, Trajectory,
        Constraints, Controller, Solver or Scenario

    Returns
    -------
    The same kind of section, its values normalised (tuples of floats).

    Raises
    ------
    ProblemError
        One line naming the field as its key path within the section
        (``link.mass: must be >= 0 (got -1.0)``). Rules that need the whole problem
        (a trajectory's length against the robot's joints, a joint's limits) are
        checked when the :class:`~dlcc.Problem` is built, and so are the
        :class:`~dlcc.errors.ProblemWarning` checks (they name the key in the problem).
    """
    reader = _Reader("")
    table = section.to_dict()
    # warnings (unit slips, the triangle inequality) name their key in the whole problem:
    # they come once, when the Problem is built
    with trusted_sections(), warnings.catch_warnings():
        warnings.simplefilter("ignore", ProblemWarning)
        if isinstance(section, Link):
            return _read_link(reader, table, "link")
        if isinstance(section, Drive):
            return _read_drive(reader, table, "drive")
        if isinstance(section, Motor):
            return _read_motor(reader, table, "motor")
        if isinstance(section, Gear):
            return _read_gear(reader, table, "gear")
        if isinstance(section, Joint):
            return _validated_joint(reader, section, table)
        if isinstance(section, Robot):
            return _validated_robot(reader, section, table)
        if isinstance(section, Tool):
            return _read_tool(reader, table, None)
        if isinstance(section, Payload):
            return _read_payload(reader, table, _read_tool(reader, None, table))
        if isinstance(section, Trajectory):
            return _read_trajectory(reader, table, None, None)
        if isinstance(section, Constraints):
            return _read_constraints(reader, table)
        if isinstance(section, Controller):
            n = max(len(table.get("kp") or ()), len(table.get("kd") or ()))
            return _read_controller(reader, table, n)
        if isinstance(section, Solver):
            return _read_solver(reader, table)
        if isinstance(section, Scenario):
            scenario = _read_scenarios(reader, [table])[0]
            return scenario if section.name else Scenario(name="", values=scenario.values)
    raise TypeError(f"not a problem section: {type(section).__name__}")
