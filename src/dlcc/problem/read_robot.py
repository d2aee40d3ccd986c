"""Reading and validating the robot: DH joints and links, URDF chains, and drives (joint-side
values, or motor and gear data sheets); every failure is one line."""

from __future__ import annotations

import dataclasses
import difflib
import re
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from dlcc.labels import joint_unit
from dlcc.model.chain import homogeneous, rpy_rotation
from dlcc.model.drives import EQUIVALENT_FIELDS, joint_side
from dlcc.model.urdf import read_urdf, resolve_urdf_path
from dlcc.problem.keypaths import _key_text, _show
from dlcc.problem.keys import (
    _BASE_KEYS,
    _DRIVE_KEYS,
    _GEAR_KEYS,
    _JOINT_KEYS,
    _LINK_KEYS,
    _MOTOR_KEYS,
    _ROBOT_KEYS,
    _URDF_ONLY_KEYS,
)
from dlcc.problem.schema import Drive, Gear, Joint, Link, Motor, Robot, plain, trusted_sections
from dlcc.problem.tables import _Reader

URDF_EFFORT = "URDF <limit effort>"  # Drive.torque_limit_source of a cap the drive table did not set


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
