"""Reading and validating the sections of a problem (every failure is one line)."""

from __future__ import annotations

import dataclasses
import difflib
import math
import re
import warnings
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import casadi as ca
import numpy as np

from dlcc.labels import joint_unit
from dlcc.model.chain import chain_from_dh, homogeneous, rpy_rotation
from dlcc.model.drives import EQUIVALENT_FIELDS, joint_side
from dlcc.model.load import SHAPES
from dlcc.model.orientation import orientation_free
from dlcc.model.urdf import read_urdf, resolve_urdf_path
from dlcc.problem.keypaths import _format_path, _join, _key_text, _parse_path, _show
from dlcc.problem.schema import (
    _BASE_KEYS,
    _CONSTRAINT_KEYS,
    _CONTROLLER_KEYS,
    _DRIVE_KEYS,
    _GEAR_KEYS,
    _JOINT_KEYS,
    _LINK_KEYS,
    _MOTOR_KEYS,
    _ORIENTATION_KEYS,
    _PAYLOAD_KEYS,
    _ROBOT_KEYS,
    _SCENARIO_FIXED,
    _SHAPE_KEYS,
    _SOLVER_BOOLEANS,
    _SOLVER_CHOICES,
    _SOLVER_INTEGERS,
    _SOLVER_KEYS,
    _SOLVER_LIMITS,
    _TOOL_KEYS,
    _TRAJECTORY_KEYS,
    _URDF_ONLY_KEYS,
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
    plain,
    trusted_sections,
)

_REQUIRED = object()
URDF_EFFORT = "URDF <limit effort>"  # Drive.torque_limit_source of a cap the drive table did not set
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


def _read_robot(reader: "_Reader", value: Any, folder: Path | None = None) -> Robot:
    table = reader.table(value, "robot", _ROBOT_KEYS)
    base_xyz = (0.0, 0.0, 0.0)
    base_rpy = (0.0, 0.0, 0.0)
    if table.get("base") is not None:
        base = reader.table(table["base"], "robot.base", _BASE_KEYS)
        base_xyz = reader.vector(base, "robot.base", "xyz", 3, base_xyz)
        base_rpy = reader.vector(base, "robot.base", "rpy", 3, base_rpy)
    joints = table.get("joints")
    if table.get("urdf") is not None:
        if joints is not None:
            raise reader.error(
                "robot.urdf", "a robot is either [[robot.joints]] (DH) or robot.urdf, not both", table["urdf"]
            )
        return _read_urdf_robot(reader, table, base_xyz, base_rpy, folder)
    if joints is None:
        raise reader.error("robot.joints", "missing required key ([[robot.joints]] or robot.urdf)")
    for key in _URDF_ONLY_KEYS:
        if table.get(key) is not None:
            raise reader.error(f"robot.{key}", "only used with robot.urdf", table[key])
    if not isinstance(joints, (list, tuple)):
        raise reader.error("robot.joints", "expected an array of tables [[robot.joints]]", joints)
    if not joints:
        raise reader.error("robot.joints", "at least one joint is required", joints)
    parsed = tuple(_read_joint(reader, item, f"robot.joints[{i}]") for i, item in enumerate(joints))
    return Robot(joints=parsed, base_xyz=base_xyz, base_rpy=base_rpy)


def _read_urdf_robot(reader: "_Reader", table: Mapping, base_xyz: tuple, base_rpy: tuple, folder: Path | None) -> Robot:
    """``robot.urdf`` + ``robot.tip`` (+ ``robot.hold``, ``[robot.drives.NAME]``)."""
    urdf = reader.string(table, "robot", "urdf", None)
    if table.get("tip") is None:
        raise reader.error("robot.tip", "missing required key (the link where the chain ends)")
    tip = reader.string(table, "robot", "tip", None)
    hold = {}
    if table.get("hold") is not None:
        raw_hold = reader.mapping(table["hold"], "robot.hold")
        hold = {str(name): reader.as_number(v, f"robot.hold.{_key_text(name)}") for name, v in raw_hold.items()}
    drives = {}
    if table.get("drives") is not None:
        drives = dict(reader.mapping(table["drives"], "robot.drives"))
    path = resolve_urdf_path(urdf, folder, reader.label)
    base = homogeneous(rpy_rotation(base_rpy), base_xyz)
    description = read_urdf(path, tip, hold, base, label=reader.label)
    names = description.names
    types = dict(description.joint_types)
    for name, value in drives.items():
        if name in names:
            continue
        where = f"robot.drives.{_key_text(name)}"
        chain = f"the chain from {description.root!r} to {tip!r} (chain joints: {', '.join(names)})"
        if name not in types:
            raise reader.error(where, f"no joint of that name in {path.name}{_joint_hint(str(name), names)}", value)
        what = "a fixed joint has no drive" if types[name] == "fixed" else "held (robot.hold), not driven"
        raise reader.error(where, f"not a joint of {chain}: {what}", value)
    joints = []
    for urdf_joint in description.joints:
        where = f"robot.drives.{_key_text(urdf_joint.name)}"
        effort = urdf_joint.effort if urdf_joint.effort else None
        value = drives.get(urdf_joint.name)
        if value is None:
            if effort is None:
                raise reader.error(
                    where,
                    f"missing required key: joint {urdf_joint.name} has no "
                    "<limit effort> in the URDF, so it needs a drive table "
                    "(torque_limit, or stall_torque and no_load_speed)",
                )
            drive = Drive(torque_limit=effort, torque_limit_source=URDF_EFFORT)
        else:
            drive = _read_drive(reader, value, where, default_torque_limit=effort)
            if effort is not None and value.get("torque_limit") is None:
                drive = dataclasses.replace(drive, torque_limit_source=URDF_EFFORT)
                if drive.stall_torque is not None and effort < drive.stall_torque:
                    unit = joint_unit(urdf_joint.kind, "force")
                    reader.warn(
                        f"{where}.torque_limit",
                        f"not set, so it is the URDF's <limit effort> = {effort:g} {unit}, "
                        f"below stall_torque = {drive.stall_torque:g} {unit}: this cap binds "
                        "before the torque-speed line does (set torque_limit to keep or "
                        "change it)",
                        effort,
                    )
        joints.append(Joint(type=urdf_joint.kind, limits=urdf_joint.limits, drive=drive, name=urdf_joint.name))
    return Robot(
        joints=tuple(joints),
        base_xyz=base_xyz,
        base_rpy=base_rpy,
        urdf=urdf,
        urdf_path=str(path),
        urdf_sha256=description.sha256,
        tip=tip,
        hold=description.hold,
        description=description,
    )


_ALIAS_POSITIONS = {"base": 0, "shoulder": 1, "elbow": 2}  # where the alias sits on a 6-joint arm


def _joint_hint(name: str, names: tuple) -> str:
    """``", did you mean 'X' (why)? (chain joints: ...)"`` for a drive name that is not a joint.

    A common alias (base, shoulder, elbow, wrist 1/2/3, as vendors such as UR name
    their axes) suggests by meaning: the one chain joint whose name contains the
    alias word (and the wrist's number), or among several the one at the alias'
    place on the arm; when no name contains it, the joint at that place (base: the
    first joint, shoulder: the second, elbow: the third, wrist k: the k-th of the
    last three). Other names are matched by spelling.
    """
    words = re.findall(r"[a-z]+|[0-9]+", name.lower())
    alias = next((word for word in words if word in (*_ALIAS_POSITIONS, "wrist")), None)
    suggestion, why = None, ""
    if alias is not None:
        number = next((int(word) for word in words if word.isdigit()), None)
        n = len(names)
        if alias == "wrist":
            k = number if number in (1, 2, 3) else 1
            place = min(n - 1, max(3, n - 4 + k))
        else:
            place = min(n - 1, _ALIAS_POSITIONS[alias])
        numbered = alias == "wrist" and number is not None
        meaning = f"{alias} {number}" if numbered else alias
        wanted = {alias} | ({str(number)} if numbered else set())
        named = [joint for joint in names if wanted <= set(re.findall(r"[a-z]+|[0-9]+", joint.lower()))]
        ordinal = ("first", "second", "third", "fourth", "fifth", "sixth", "seventh")
        where = ordinal[place] if place < len(ordinal) else f"{place + 1}th"
        if len(named) == 1:
            suggestion, why = named[0], f"the chain joint named for the {meaning}"
        elif named:
            suggestion = names[place] if names[place] in named else named[0]
            why = f"of the joints named for the {meaning}, the chain's {where}"
        else:
            suggestion, why = names[place], f"{meaning}: the chain's {where} joint"
    else:
        close = difflib.get_close_matches(name, names, n=1, cutoff=0.6)
        suggestion = close[0] if close else None
    hint = f", did you mean '{suggestion}'" + (f" ({why})" if why else "") + "?" if suggestion else ""
    return f"{hint} (chain joints: {', '.join(names)})"


def _read_joint(reader: "_Reader", value: Any, path: str) -> Joint:
    table = reader.table(value, path, _JOINT_KEYS, required=("type", "link", "drive"))
    kind = reader.choice(table, path, "type", ("revolute", "prismatic"))
    if kind == "revolute" and table.get("theta") is not None:
        raise reader.error(
            f"{path}.theta",
            "theta is the variable of a revolute joint; use offset for a constant shift",
            table["theta"],
        )
    limits = None
    if table.get("limits") is not None:
        limits = reader.vector(table, path, "limits", 2)
        if not limits[0] < limits[1]:
            raise reader.error(f"{path}.limits", "needs [lower, upper] with lower < upper", table["limits"])
    return Joint(
        type=kind,
        a=reader.number(table, path, "a", 0.0),
        alpha=reader.number(table, path, "alpha", 0.0),
        d=reader.number(table, path, "d", 0.0),
        theta=reader.number(table, path, "theta", 0.0),
        offset=reader.number(table, path, "offset", 0.0),
        limits=limits,
        link=_read_link(reader, table["link"], f"{path}.link"),
        drive=_read_drive(reader, table["drive"], f"{path}.drive"),
    )


def _read_link(reader: "_Reader", value: Any, path: str) -> Link:
    table = reader.table(value, path, _LINK_KEYS, required=("mass",))
    mass = reader.number(table, path, "mass", bound=">=0")
    com = reader.vector(table, path, "com", 3, (0.0, 0.0, 0.0))
    inertia = reader.vector(table, path, "inertia", 6, (0.0,) * 6)
    _check_inertia(reader, f"{path}.inertia", inertia, table.get("inertia"))
    return Link(mass=mass, com=com, inertia=inertia)


def _check_inertia(reader: "_Reader", path: str, inertia: tuple, raw: Any) -> None:
    scale = max(abs(v) for v in inertia)
    if scale == 0.0:
        return
    ixx, iyy, izz, ixy, ixz, iyz = (v / scale for v in inertia)
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    moments = np.linalg.eigvalsh(tensor)
    tol = 1e-9
    if moments[0] < -tol:
        raise reader.error(
            path, f"inertia is not positive semidefinite (smallest principal moment {moments[0] * scale:.6g})", raw
        )
    half_trace = 0.5 * float(np.sum(moments))
    if moments[-1] > half_trace + tol:
        reader.warn(
            path,
            "inertia violates the triangle inequality (a principal moment exceeds the sum of the other two); accepted",
            raw,
        )


def require_motors(reader: "_Reader", robot: Robot, table: Mapping) -> None:
    """Every joint of a problem needs a torque-speed line, a torque cap, or both (a joint
    or robot alone may leave them out: the model needs neither)."""
    for i, joint in enumerate(robot.joints):
        drive = joint.drive
        if drive.stall_torque is None and drive.torque_limit is None:
            if robot.urdf is None:
                raw = table["joints"][i]["drive"]
            else:
                raw = (table.get("drives") or {}).get(joint.name)
            raise reader.error(
                robot.drive_key(i), "a drive needs stall_torque and no_load_speed, or torque_limit, or all three", raw
            )


def _read_drive(reader: "_Reader", value: Any, path: str, default_torque_limit: float | None = None) -> Drive:
    table = reader.table(value, path, _DRIVE_KEYS)
    if table.get("motor") is not None or table.get("gear") is not None:
        return _read_catalogue_drive(reader, table, path, default_torque_limit)
    stall = reader.number(table, path, "stall_torque", None, bound=">0")
    speed = reader.number(table, path, "no_load_speed", None, bound=">0")
    limit = reader.number(table, path, "torque_limit", default_torque_limit, bound=">0")
    if stall is not None and speed is None:
        raise reader.error(f"{path}.no_load_speed", "missing required key (stall_torque is given)")
    if speed is not None and stall is None:
        raise reader.error(f"{path}.stall_torque", "missing required key (no_load_speed is given)")
    if speed is not None and speed > JOINT_SPEED_SLIP:
        reader.warn(
            f"{path}.no_load_speed",
            f"above {JOINT_SPEED_SLIP:g} rad/s on the joint side: is it "
            "in rpm, or the motor's speed? (1 rpm = 0.10472 rad/s; a motor-side speed belongs "
            "in drive.motor)",
            speed,
        )
    return Drive(
        stiffness=reader.number(table, path, "stiffness", None, bound=">0"),
        rotor_inertia=reader.number(table, path, "rotor_inertia", 0.0, bound=">=0"),
        damping=reader.number(table, path, "damping", 0.0, bound=">=0"),
        friction=reader.number(table, path, "friction", 0.0, bound=">=0"),
        stall_torque=stall,
        no_load_speed=speed,
        torque_limit=limit,
        rated_torque=reader.number(table, path, "rated_torque", None, bound=">0"),
    )


def _read_catalogue_drive(reader: "_Reader", table: Mapping, path: str, default_torque_limit: float | None) -> Drive:
    """A drive from its ``motor`` (and ``gear``) data sheets; its joint-side fields are their
    equivalents (:func:`dlcc.model.drives.joint_side`)."""
    if table.get("motor") is None:
        raise reader.error(
            f"{path}.gear",
            f"a gear needs its motor: give {path}.motor too (or the joint-side fields without a gear table)",
            table["gear"],
        )
    for key in EQUIVALENT_FIELDS:
        if table.get(key) is not None:
            raise reader.error(
                f"{path}.{key}",
                f"given with {path}.motor: a drive is joint-side values or motor and gear tables, not both",
                table[key],
            )
    motor = _read_motor(reader, table["motor"], f"{path}.motor")
    gear = None if table.get("gear") is None else _read_gear(reader, table["gear"], f"{path}.gear")
    if gear is not None and gear.max_input_speed is not None and gear.max_input_speed > MOTOR_SPEED_SLIP:
        reader.warn(
            f"{path}.gear.max_input_speed",
            f"above {MOTOR_SPEED_SLIP:g} rad/s: is it in rpm? (1 rpm = 0.10472 rad/s)",
            gear.max_input_speed,
        )
    return Drive(
        **joint_side(motor, gear),
        damping=reader.number(table, path, "damping", 0.0, bound=">=0"),
        torque_limit=reader.number(table, path, "torque_limit", default_torque_limit, bound=">0"),
        motor=motor,
        gear=gear,
    )


MOTOR_SPEED_SLIP = 2000.0
"""A motor-side speed above this (rad/s, 19 100 rpm) gets a unit-slip warning (rpm suspected)."""
JOINT_SPEED_SLIP = 50.0
"""A joint-side no-load speed above this (rad/s or m/s; 477 rpm at a revolute joint) gets a
unit-slip warning (rpm, or a motor-side speed, suspected)."""
ROTOR_INERTIA_SLIP = 0.01
"""A motor or gear-input inertia above this (kg m^2, 100 000 g cm^2) gets a unit-slip
warning (g cm^2 suspected)."""


def _read_motor(reader: "_Reader", value: Any, path: str) -> Motor:
    """``drive.motor``: the motor side, N m, rad/s, kg m^2, N m s/rad."""
    table = reader.table(value, path, _MOTOR_KEYS, required=("stall_torque", "no_load_speed"))
    motor = Motor(
        stall_torque=reader.number(table, path, "stall_torque", bound=">0"),
        no_load_speed=reader.number(table, path, "no_load_speed", bound=">0"),
        rotor_inertia=reader.number(table, path, "rotor_inertia", 0.0, bound=">=0"),
        rated_torque=reader.number(table, path, "rated_torque", None, bound=">0"),
        friction=reader.number(table, path, "friction", 0.0, bound=">=0"),
    )
    if motor.no_load_speed > MOTOR_SPEED_SLIP:
        reader.warn(
            f"{path}.no_load_speed",
            f"above {MOTOR_SPEED_SLIP:g} rad/s: is it in rpm? (1 rpm = 0.10472 rad/s)",
            motor.no_load_speed,
        )
    _check_rotor_inertia(reader, f"{path}.rotor_inertia", motor.rotor_inertia)
    return motor


def _read_gear(reader: "_Reader", value: Any, path: str) -> Gear:
    """``drive.gear``: ratio and efficiency (-), input inertia (kg m^2), output stiffness
    (N m/rad) and torques (N m), input speed (rad/s)."""
    table = reader.table(value, path, _GEAR_KEYS, required=("ratio",))
    efficiency = reader.number(table, path, "efficiency", 1.0)
    if not 0.0 < efficiency <= 1.0:
        raise reader.error(f"{path}.efficiency", "must be in (0, 1]", table["efficiency"])
    gear = Gear(
        ratio=reader.number(table, path, "ratio", bound=">0"),
        efficiency=efficiency,
        rotor_inertia=reader.number(table, path, "rotor_inertia", 0.0, bound=">=0"),
        stiffness=reader.number(table, path, "stiffness", None, bound=">0"),
        rated_torque=reader.number(table, path, "rated_torque", None, bound=">0"),
        peak_torque=reader.number(table, path, "peak_torque", None, bound=">0"),
        max_input_speed=reader.number(table, path, "max_input_speed", None, bound=">0"),
    )
    _check_rotor_inertia(reader, f"{path}.rotor_inertia", gear.rotor_inertia)
    return gear


def _check_rotor_inertia(reader: "_Reader", path: str, inertia: float) -> None:
    if inertia > ROTOR_INERTIA_SLIP:
        reader.warn(
            path,
            f"above {ROTOR_INERTIA_SLIP:g} kg m^2 for a motor rotor: is it in g cm^2? (1 g cm^2 = 1e-7 kg m^2)",
            inertia,
        )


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


def read_robot_table(table: Mapping, label: str = "") -> Robot:
    """The :class:`Robot` of a ``[robot]`` table (relative URDF paths from the working
    directory).

    Raises
    ------
    ProblemError
        One line naming the key path (``robot.tip``, ...).
    """
    with trusted_sections():
        return _read_robot(_Reader(label), table, None)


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


def _validated_joint(reader: "_Reader", joint: Joint, table: Mapping) -> Joint:
    if joint.name is None:
        return _read_joint(reader, table, "joint")
    # a URDF joint (Robot.from_urdf builds them): its geometry is the file's
    kind = reader.choice(table, "joint", "type", ("revolute", "prismatic"))
    limits = reader.vector(table, "joint", "limits", 2, None)
    drive = _read_drive(reader, table.get("drive") or {}, "joint.drive")
    if not isinstance(joint.name, str) or not joint.name.strip():
        raise reader.error("joint.name", "expected a non-empty string", joint.name)
    return Joint(type=kind, limits=limits, drive=drive, name=joint.name)


def _validated_robot(reader: "_Reader", robot: Robot, table: Mapping) -> Robot:
    checked = _read_robot(reader, table, None)
    for i, joint in enumerate(robot.joints):
        where = f"robot.joints[{i}]"
        if robot.urdf is None:
            if joint.name is not None:
                raise reader.error(
                    f"{where}.name",
                    "a DH joint has no name (a URDF robot's joints take theirs from the file)",
                    joint.name,
                )
            continue
        if i >= checked.n or joint.name != checked.joints[i].name:
            raise reader.error(
                where,
                f"not the chain of {Path(str(checked.urdf_path)).name} (chain joints: {', '.join(checked.names)})",
                joint.name,
            )
        for key in ("type", "limits"):
            if getattr(joint, key) != getattr(checked.joints[i], key):
                raise reader.error(
                    f"{where}.{key}",
                    "a URDF joint's type and limits come from "
                    f"its file ({_show(plain(getattr(checked.joints[i], key)))})",
                    plain(getattr(joint, key)),
                )
    if robot.urdf is not None and robot.joints and len(robot.joints) != checked.n:
        raise reader.error(
            "robot.joints",
            f"the chain of {Path(str(checked.urdf_path)).name} has {checked.n} joints ({', '.join(checked.names)})",
            len(robot.joints),
        )
    return checked


class _Reader:
    """Typed access to problem tables; every failure is a one-line ProblemError.

    Parameters
    ----------
    label : str
        File name (or problem name) that starts every message.
    """

    def __init__(self, label: str):
        self.label = label

    def error(self, path: str, what: str, value: Any = _REQUIRED) -> ProblemError:
        got = "nothing" if value is _REQUIRED else _show(value)
        where = f"{path}: " if path else ""
        return ProblemError(f"{self.prefix}{where}{what} (got {got})")

    @property
    def prefix(self) -> str:
        """``"<label>: "``, or nothing for a section built in Python (no label)."""
        return f"{self.label}: " if self.label else ""

    def warn(self, path: str, what: str, value: Any) -> None:
        warnings.warn(f"{self.prefix}{path}: {what} (got {_show(value)})", ProblemWarning, stacklevel=5)

    def mapping(self, value: Any, path: str) -> Mapping:
        """A table with names of the user's choosing as keys (``robot.hold``, ``robot.drives``)."""
        if not isinstance(value, Mapping):
            raise self.error(path, "expected a table", value)
        return value

    def table(self, value: Any, path: str, allowed: tuple, required: tuple = ()) -> Mapping:
        if not isinstance(value, Mapping):
            raise self.error(path, "expected a table", value)
        for key in value:
            if key not in allowed:
                hint = difflib.get_close_matches(str(key), allowed, n=1, cutoff=0.6)
                what = (
                    f"unknown key, did you mean '{hint[0]}'?"
                    if hint
                    else "unknown key, valid keys: " + ", ".join(allowed)
                )
                raise self.error(_join(path, _key_text(key)), what, value[key])
        for key in required:
            if value.get(key) is None:
                raise self.error(_join(path, key), "missing required key")
        return value

    def as_number(self, value: Any, path: str, bound: str | None = None) -> float:
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(path, "expected a number", value)
        try:
            number = float(value)
        except OverflowError:
            raise self.error(path, "number out of range", value) from None
        if not math.isfinite(number):
            raise self.error(path, "must be a finite number", value)
        if bound == ">0" and not number > 0.0:
            raise self.error(path, "must be > 0", value)
        if bound == ">=0" and number < 0.0:
            raise self.error(path, "must be >= 0", value)
        return number

    def number(
        self, table: Mapping, path: str, key: str, default: Any = _REQUIRED, bound: str | None = None
    ) -> float | None:
        value = table.get(key)
        if value is None:
            if default is _REQUIRED:
                raise self.error(_join(path, key), "missing required key")
            return default
        return self.as_number(value, _join(path, key), bound)

    def integer(
        self, table: Mapping, path: str, key: str, default: int, low: int | None = None, high: int | None = None
    ) -> int:
        value = table.get(key)
        if value is None:
            return default
        where = _join(path, key)
        if isinstance(value, bool) or not isinstance(value, int):
            raise self.error(where, "expected an integer", value)
        if low is not None and value < low:
            raise self.error(where, f"must be >= {low}", value)
        if high is not None and value > high:
            raise self.error(where, f"must be <= {high}", value)
        return int(value)

    def boolean(self, table: Mapping, path: str, key: str, default: bool) -> bool:
        value = table.get(key)
        if value is None:
            return default
        if not isinstance(value, bool):
            raise self.error(_join(path, key), "expected true or false", value)
        return value

    def string(self, table: Mapping, path: str, key: str, default: str) -> str:
        value = table.get(key)
        if value is None:
            return default
        if not isinstance(value, str) or not value.strip():
            raise self.error(_join(path, key), "expected a non-empty string", value)
        return value

    def choice(self, table: Mapping, path: str, key: str, options: tuple, default: Any = _REQUIRED) -> str | None:
        value = table.get(key)
        where = _join(path, key)
        if value is None:
            if default is _REQUIRED:
                raise self.error(where, "missing required key")
            return default
        if not isinstance(value, str) or value not in options:
            allowed = " or ".join(f'"{option}"' for option in options)
            raise self.error(where, f"must be {allowed}", value)
        return value

    def vector(
        self, table: Mapping, path: str, key: str, length: int, default: Any = _REQUIRED, bound: str | None = None
    ) -> tuple | None:
        value = table.get(key)
        where = _join(path, key)
        if value is None:
            if default is _REQUIRED:
                raise self.error(where, "missing required key")
            return default
        if not isinstance(value, (list, tuple)):
            raise self.error(where, f"expected a list of {length} numbers", value)
        if len(value) != length:
            raise self.error(where, f"expected {length} numbers, found {len(value)}", value)
        return tuple(self.as_number(v, f"{where}[{i}]", bound) for i, v in enumerate(value))

    def coefficients(self, table: Mapping, path: str, key: str) -> tuple:
        value = table.get(key)
        where = _join(path, key)
        if value is None:
            raise self.error(where, "missing required key")
        if not isinstance(value, (list, tuple)) or not value:
            raise self.error(where, "expected a non-empty list of numbers", value)
        return tuple(self.as_number(v, f"{where}[{i}]") for i, v in enumerate(value))
