"""How joints, constraints and key paths are named and which unit they carry.

One naming everywhere (summaries, figures, warnings, CLI output): a joint is
``joints[i]``, zero-based as in the key paths (``robot.joints[i].drive...``),
followed by its name when the joint has one (URDF robots). The units of key
paths live in one table, :data:`KEY_UNITS`.
"""

from __future__ import annotations

import re

REVOLUTE_UNITS = {
    "position": "rad",
    "speed": "rad/s",
    "force": "N m",
    "stiffness": "N m/rad",
    "damping": "N m s/rad",
    "inertia": "kg m^2",
}
"""Units of a revolute joint's quantities."""
PRISMATIC_UNITS = {
    "position": "m",
    "speed": "m/s",
    "force": "N",
    "stiffness": "N/m",
    "damping": "N s/m",
    "inertia": "kg",
}
"""Units of a prismatic joint's quantities."""

KEY_UNITS = {
    "problem.gravity": "m/s^2",
    "robot.base.xyz": "m",
    "robot.base.rpy": "rad",
    "a": "m",
    "alpha": "rad",
    "d": "m",
    "theta": "rad",
    "offset": "position",
    "limits": "position",
    "link.mass": "kg",
    "link.com": "m",
    "link.inertia": "kg m^2",
    "drive.stiffness": "stiffness",
    "drive.rotor_inertia": "inertia",
    "drive.damping": "damping",
    "drive.friction": "damping",
    "drive.stall_torque": "force",
    "drive.no_load_speed": "speed",
    "drive.torque_limit": "force",
    "drive.rated_torque": "force",
    "drive.motor.stall_torque": "N m",
    "drive.motor.no_load_speed": "rad/s",
    "drive.motor.rotor_inertia": "kg m^2",
    "drive.motor.rated_torque": "N m",
    "drive.motor.friction": "N m s/rad",
    "drive.gear.ratio": "-",
    "drive.gear.efficiency": "-",
    "drive.gear.rotor_inertia": "kg m^2",
    "drive.gear.stiffness": "stiffness",
    "drive.gear.rated_torque": "force",
    "drive.gear.peak_torque": "force",
    "drive.gear.max_input_speed": "rad/s",
    "payload.tool": "m",
    "payload.experimental_mass": "kg",
    "payload.radius_of_gyration": "m",
    "payload.cog": "m",
    "payload.inertia_per_kg": "m^2",
    "payload.rpy": "rad",
    "payload.shape.box": "m",
    "payload.shape.cylinder": "m",
    "payload.shape.sphere": "m",
    "tool.tcp": "m",
    "tool.mass": "kg",
    "tool.cog": "m",
    "tool.inertia": "kg m^2",
    "trajectory.duration": "s",
    "trajectory.cycle_time": "s",
    "trajectory.start": "pose",
    "trajectory.goal": "pose",
    "trajectory.ik_seed": "position",
    "trajectory.from": "m",
    "trajectory.from_": "m",
    "trajectory.to": "m",
    "trajectory.center": "m",
    "trajectory.radius": "m",
    "trajectory.normal": "-",
    "trajectory.turns": "-",
    "trajectory.start_angle": "rad",
    "constraints.deflection": "m",
    "constraints.orientation": "rad",
    "trajectory.orientation.rpy": "rad",
    "controller.kp": "stiffness",
    "controller.kd": "damping",
    "solver.nodes": "-",
    "solver.degree": "-",
    "solver.max_iter": "-",
    "solver.tolerance": "-",
    "solver.regularization": "-",
    "solver.cube_tolerance": "-",
    "solver.envelope_tolerance": "-",
    "solver.goal_tolerance": "rad or m",
    "solver.limit_tolerance": "-",
    "solver.max_refinements": "-",
}
"""Key path (joint fields without their ``robot.joints[i].`` prefix) -> unit.

A unit is a plain string, or one of the joint-type-dependent quantities of
:data:`REVOLUTE_UNITS` / :data:`PRISMATIC_UNITS` (``"force"``: N m or N, ...),
or ``"pose"`` (a joint value in joint space, a tool point in m otherwise)."""

_JOINT_KEY = re.compile(r"^robot\.joints\[(\d+)\]\.(.+)$")
_DRIVE_KEY = re.compile(r"^robot\.drives\.([^.]+)\.(.+)$")
_PER_JOINT = ("trajectory.start", "trajectory.goal", "trajectory.ik_seed", "controller.kp", "controller.kd")
_INDEXED = re.compile(r"^(.*?)\[(\d+)\]$")


def joint_label(problem, i: int) -> str:
    """Name of joint ``i`` (zero-based): ``"joints[i]"``, plus its name if it has one.

    Parameters
    ----------
    problem : dlcc.Problem or None
        ``None`` (a sweep file, a JSON result) gives the bare ``joints[i]``.
    i : int
        Joint index, 0-based as in the key paths.

    Returns
    -------
    str
        ``"joints[2]"``, or ``"joints[2] (elbow_joint)"`` when the joint has
        a ``name`` attribute.
    """
    i = int(i)
    label = f"joints[{i}]"
    joints = problem.robot.joints if problem is not None else ()
    name = getattr(joints[i], "name", None) if 0 <= i < len(joints) else None
    return f"{label} ({name})" if name else label


def joint_labels(problem) -> list[str]:
    """:func:`joint_label` of every joint of ``problem``, base to tip."""
    return [joint_label(problem, i) for i in range(problem.n)]


def joint_unit(joint_type: str | None, quantity: str) -> str:
    """Unit of a joint quantity (``"position"``, ``"speed"``, ``"force"``, ...).

    Parameters
    ----------
    joint_type : {"revolute", "prismatic"} or None
        ``None`` (type unknown) gives both, ``"N m or N"``.
    quantity : str
        A key of :data:`REVOLUTE_UNITS`.
    """
    if joint_type == "revolute":
        return REVOLUTE_UNITS[quantity]
    if joint_type == "prismatic":
        return PRISMATIC_UNITS[quantity]
    return f"{REVOLUTE_UNITS[quantity]} or {PRISMATIC_UNITS[quantity]}"


def force_unit(problem, i: int) -> str:
    """``"N m"`` for a revolute joint ``i``, ``"N"`` for a prismatic one."""
    return joint_unit(_joint_type(problem, i), "force")


def key_unit(key_path: str, problem=None) -> str:
    """Unit of the value at a key path, from :data:`KEY_UNITS`.

    Parameters
    ----------
    key_path : str
        As :meth:`dlcc.Problem.with_values` takes it, e.g.
        ``"robot.joints[1].drive.stiffness"`` or ``"trajectory.start[0]"``.
    problem : dlcc.Problem, optional
        Resolves joint-type-dependent units (N m or N, ...); without it both
        are given.

    Returns
    -------
    str
        The unit (``"-"`` for a dimensionless value), ``""`` when unknown.
    """
    joint = None
    field = key_path
    match = _JOINT_KEY.match(key_path)
    if match:
        joint, field = int(match.group(1)), match.group(2)
    else:
        match = _DRIVE_KEY.match(key_path)
        if match:
            joint, field = _joint_named(problem, match.group(1)), "drive." + match.group(2)
    indexed = _INDEXED.match(field)
    index = None
    if indexed:
        field, index = indexed.group(1), int(indexed.group(2))
    unit = KEY_UNITS.get(field, "")
    if joint is None and field in _PER_JOINT:
        joint = index
    if unit == "pose":
        if problem is not None and problem.trajectory.space == "task":
            return "m"
        unit = "position"
    if unit in REVOLUTE_UNITS:
        return joint_unit(_joint_type(problem, joint), unit)
    return unit


def axis_label(key_path: str, problem=None) -> str:
    """``"key.path (unit)"`` for a figure axis (the bare key when the unit is unknown)."""
    unit = key_unit(key_path, problem)
    return f"{key_path} ({unit})" if unit else key_path


def binding_text(kind: str | None, joint, labels=None, source: str | None = None) -> str:
    """What bound the payload, e.g. ``"torque-speed envelope of joints[1]"``.

    Parameters
    ----------
    kind : str or None
        ``"torque-speed"``, ``"torque-limit"``, ``"joint-limit"`` (flat scheme), ``"cube"``,
        ``"orientation"`` (the tool's angle to its desired frame), ...
    joint : int or None
        0-based joint index (``None``: the tool).
    labels : sequence of str, optional
        Joint labels (:func:`joint_labels`); default ``joints[i]``.
    source : str, optional
        Where a torque cap came from (``binding["source"]``): a default such as
        ``"URDF <limit effort>"`` is named, ``"torque limit (URDF <limit effort>)
        of joints[2] (elbow_joint)"``; a key path of the problem is not repeated.
    """
    if not kind:
        return "unknown"
    what = {
        "torque-speed": "torque-speed envelope",
        "torque-limit": "torque limit",
        "joint-limit": "joint limit",
        "cube": "accuracy cube",
        "thermal": "thermal (RMS torque) rating",
        "gear-peak": "gear peak torque",
        "gear-average": "gear rated (average) torque",
        "gear-input-speed": "gear input speed limit",
    }.get(kind, kind)
    if source and not source.startswith("robot."):
        what += f" ({source})"
    if joint is None:
        return f"{what} (tool)" if kind in ("cube", "orientation") else what
    return f"{what} of {label_from(labels, joint)}"


def violation_text(violation: dict, labels=None, types=None) -> str:
    """Which limit a motion leaves, where and when, with the numbers.

    Parameters
    ----------
    violation : dict
        :func:`dlcc.model.envelope.worst_violation` (``kind``, ``joint``,
        ``time_s``, ``torque``, ``speed``, ``allowed``, ``no_load_speed``,
        ``torque_limit``), or a cube row: ``kind = "cube"``, ``time_s``,
        ``deviation`` and ``allowed`` (R_p), m; or an orientation row: ``kind =
        "orientation"``, ``deviation`` (the tool's angle) and ``allowed`` (theta_p), rad.
    labels : sequence of str, optional
        Joint labels (:func:`joint_labels`).
    types : sequence of str, optional
        Joint types, for the units (default: both, ``N m or N``).

    Returns
    -------
    str
        For example ``"torque-speed envelope of joints[0] (shoulder_pan_joint) at
        t = 0.5 s: motor speed 2.25 rad/s beyond its no-load speed 2.1 rad/s
        (torque 40 N m, the line allows -3.6 N m there)"``.
    """
    kind, joint = violation.get("kind"), violation.get("joint")
    at = f" at t = {float(violation['time_s']):.4g} s" if violation.get("time_s") is not None else ""
    head = binding_text(kind, joint, labels, violation.get("source")) + at
    if kind == "cube":
        return head + f": tool deviation {violation['deviation']:.4g} m beyond R_p = {violation['allowed']:.4g} m"
    if kind == "orientation":
        return head + f": tool angle {violation['deviation']:.4g} rad beyond theta_p = {violation['allowed']:.4g} rad"
    kind_of = types[int(joint)] if types is not None and joint is not None and 0 <= int(joint) < len(types) else None
    force, speed = joint_unit(kind_of, "force"), joint_unit(kind_of, "speed")
    u, w, allowed = violation["torque"], violation["speed"], violation["allowed"]
    w0 = violation.get("no_load_speed")
    if kind == "torque-limit":
        return head + f": torque {u:.4g} {force} beyond its torque limit {abs(allowed):.4g} {force}"
    if w0 is not None and abs(w) > w0:
        return (
            head + f": motor speed {abs(w):.4g} {speed} beyond its no-load speed {w0:.4g} {speed} "
            f"(torque {u:.4g} {force}, the line allows {allowed:.4g} {force} there)"
        )
    return (
        head + f": torque {u:.4g} {force} beyond the {allowed:.4g} {force} the torque-speed line "
        f"allows at motor speed {w:.4g} {speed}"
    )


def violation_entry(violation: dict | None, problem) -> dict | None:
    """``violation`` with the joint's cap ``source`` and its ``text`` (:func:`violation_text`)
    in the names and units of ``problem``; ``None`` stays ``None``."""
    if violation is None:
        return None
    entry = dict(violation)
    joint = entry.get("joint")
    if entry.get("kind") == "torque-limit" and joint is not None:
        entry["source"] = problem.robot.joints[int(joint)].drive.torque_limit_source
    entry["text"] = violation_text(entry, joint_labels(problem), [j.type for j in problem.robot.joints])
    return entry


RATING_FIELDS = {
    "thermal": "rated_torque",
    "gear-peak": "gear.peak_torque",
    "gear-average": "gear.rated_torque",
    "gear-input-speed": "gear.max_input_speed",
}
"""The drive field (below the drive's key) that each rating rule of DESIGN section 12 reads;
the thermal rating of a drive from data sheets is ``motor.rated_torque``."""


def rating_key(problem, i: int, kind: str) -> str:
    """Key path of the rating behind a rule of joint ``i``: ``robot.drives.NAME.gear.peak_torque``,
    ``robot.joints[1].drive.motor.rated_torque``, ... (``kind`` from
    :data:`dlcc.model.drives.RATING_KINDS`)."""
    field = RATING_FIELDS[kind]
    if kind == "thermal" and problem.robot.joints[i].drive.motor is not None:
        field = "motor.rated_torque"
    return f"{problem.robot.drive_key(i)}.{field}"


def rating_of_key(key: str) -> str | None:
    """The rating rule a solver's key path names (``...drive.rated_torque``: ``"thermal"``,
    ``...drive.gear.peak_torque``: ``"gear-peak"``, ...), or None."""
    for kind in ("gear-peak", "gear-average", "gear-input-speed", "thermal"):
        field = RATING_FIELDS[kind]
        if key.endswith("." + field) and (
            kind != "thermal" or not key.endswith((".gear.rated_torque", ".motor.rated_torque"))
        ):
            return kind
    return None


def label_from(labels, joint: int) -> str:
    """``labels[joint]`` when given (:func:`joint_labels`), else ``"joints[joint]"``."""
    joint = int(joint)
    return labels[joint] if labels is not None and 0 <= joint < len(labels) else f"joints[{joint}]"


def _joint_type(problem, i) -> str | None:
    """Joint ``i``'s type; for ``i = None`` (a whole per-joint vector) the type every joint
    shares, else ``None``."""
    if problem is None:
        return None
    if i is None:
        kinds = {joint.type for joint in problem.robot.joints}
        return kinds.pop() if len(kinds) == 1 else None
    if not 0 <= int(i) < problem.n:
        return None
    return problem.robot.joints[int(i)].type


def _joint_named(problem, name: str) -> int | None:
    if problem is None:
        return None
    for i, joint in enumerate(problem.robot.joints):
        if getattr(joint, "name", None) == name:
            return i
    return None
