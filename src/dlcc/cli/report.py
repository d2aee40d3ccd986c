"""The text ``dlcc`` prints about problems and results.

``dlcc check``'s summary of a problem (:func:`describe`, with :func:`rating_fields` for a
drive's ratings), the line per evaluation of a design study (:func:`evaluation_line`) and
whether a solved result has a sensitivity report to print (:func:`has_report`).
"""

from __future__ import annotations

import math

from dlcc.labels import joint_label, joint_unit
from dlcc.model.load import describe_load
from dlcc.problem import Problem
from dlcc.problem.plausibility import arm_reach, reach_terms


def describe(problem: Problem) -> str:
    """Readable multi-line summary of a problem (for ``dlcc check``).

    Parameters
    ----------
    problem : Problem
        The validated problem.

    Returns
    -------
    str
        The lines ``dlcc check`` prints before it builds the model: the robot and its
        masses (kg), one line per joint with its limits, stiffness, drive and ratings in
        the joint's units, the load, the reach (m), the duration (s), R_p (m) and the method.
    """
    lines = [f"problem: {problem.name}" + (f" ({problem.source})" if problem.source else "")]
    robot = problem.robot
    description = robot.description
    if description is not None:
        lines.append(
            f"robot: {description.robot_name} from {robot.urdf_path}, chain {description.root} -> {description.tip}"
        )
        lines.append(
            f"mass: {description.moving_mass:.6g} kg moving (held links included), "
            f"{description.total_mass:.6g} kg in the file"
        )
        if description.hold:
            kinds = dict(description.joint_types)
            lines.append(
                "held: "
                + ", ".join(
                    f"{name} = {value:g} {'m' if kinds[name] == 'prismatic' else 'rad'}"
                    for name, value in description.hold
                )
            )
        types = [j.urdf_type for j in description.joints]
    else:
        mass = sum(joint.link.mass for joint in robot.joints)
        lines.append(f"robot: DH table, mass {mass:.6g} kg (links)")
        types = [joint.type for joint in robot.joints]
    lines.append(f"joints: {problem.n}")
    labels = [joint_label(problem, i) for i in range(problem.n)]
    width = max(len(label) for label in labels)
    for i, joint in enumerate(robot.joints):
        drive = joint.drive
        units = {
            quantity: joint_unit(joint.type, quantity)
            for quantity in ("position", "speed", "force", "stiffness", "damping", "inertia")
        }
        text = f"  {labels[i]:{width}s} {types[i]:10s}"
        if joint.limits is not None:
            text += f" [{joint.limits[0]:.4g}, {joint.limits[1]:.4g}] {units['position']}"
        else:
            text += " unlimited"
        if drive.elastic:
            text += f", elastic k = {drive.stiffness:g} {units['stiffness']}"
            if drive.rotor_inertia > 0:
                omega = math.sqrt(drive.stiffness / drive.rotor_inertia)
                text += f", sqrt(k/J_r) = {omega:.4g} rad/s ({omega / (2 * math.pi):.4g} Hz)"
        else:
            text += ", rigid"
        fields = []
        if drive.rotor_inertia:
            fields.append(f"J_r = {drive.rotor_inertia:g} {units['inertia']}")
        if drive.damping:
            fields.append(f"D = {drive.damping:g} {units['damping']}")
        if drive.friction:
            fields.append(f"B = {drive.friction:g} {units['damping']}")
        if drive.stall_torque is not None:
            fields.append(
                f"tau_s = {drive.stall_torque:g} {units['force']}, w_0 = {drive.no_load_speed:g} {units['speed']}"
            )
        if drive.torque_limit is not None:
            source = f" ({drive.torque_limit_source})" if drive.torque_limit_source else ""
            fields.append(f"|u| <= {drive.torque_limit:g} {units['force']}{source}")
        fields += rating_fields(drive, units)
        if fields:
            text += "; " + ", ".join(fields)
        lines.append(text)
    lines.append("load: " + describe_load(problem.tool, problem.payload))
    reach, unknown = arm_reach(problem.robot, problem.payload, problem.trajectory)
    lines.append(f"reach: {'at least ' if unknown else ''}{reach:.4g} m ({reach_terms(robot)})")
    trajectory = problem.trajectory
    path = trajectory.space if trajectory.shape is None else f"{trajectory.space}, {trajectory.shape}"
    lines.append(
        f"duration: {trajectory.duration:g} s ({path})"
        + (f", cycle {trajectory.cycle_time:g} s" if trajectory.cycle_time is not None else "")
    )
    lines.append(f"R_p: {problem.constraints.deflection:g} m")
    if problem.constraints.orientation is not None:
        lines.append(f"tool orientation: within {problem.constraints.orientation:g} rad of the desired frame")
    solver = problem.solver
    lines.append(f"method: {solver.method} ({solver.mode}, {solver.nodes} nodes)")
    return "\n".join(lines)


def rating_fields(drive, units) -> list[str]:
    """``dlcc check``'s words for a drive's ratings (joint side) and its data sheets.

    Parameters
    ----------
    drive : Drive
        A joint's drive.
    units : dict
        The joint's units by quantity (``"force"``: N m or N, ...).

    Returns
    -------
    list of str
        For example ``"rated 12 N m"``, ``"input <= 314 rad/s"``, ``"from motor data sheets"``.
    """
    out = []
    if drive.rated_torque is not None:
        out.append(f"rated {drive.rated_torque:g} {units['force']}")
    gear = drive.gear
    if gear is not None:
        for name, label, unit in (
            ("rated_torque", "gear rated", units["force"]),
            ("peak_torque", "gear peak", units["force"]),
            ("max_input_speed", "input <=", "rad/s"),
        ):
            if getattr(gear, name) is not None:
                out.append(f"{label} {getattr(gear, name):g} {unit}")
    if drive.motor is not None:
        out.append(
            "from motor"
            + (f" and gear (N = {gear.ratio:g}, eta = {gear.efficiency:g})" if gear else "")
            + " data sheets"
        )
    return out


def evaluation_line(event: dict) -> str:
    """One line per evaluation of a design study: the value tried, the payload there, the time.

    For example ``"T = 0.8 s: payload 3.21 kg, carries 3 kg (12.4 s)"`` or
    ``"s = 0.5: not solved (Infeasible_Problem_Detected), does not carry 3 kg (2.1 s)"``.
    """
    value = f"{event['label']} = {event['value']:.6g}{event['unit']}"
    payload = (
        f"payload {event['payload_kg']:.6g} kg"
        if event.get("payload_kg") is not None
        else f"not solved ({event.get('status')})"
    )
    carries = "carries" if event.get("carries") else "does not carry"
    return f"{value}: {payload}, {carries} {event['requested_kg']:.6g} kg ({event['time_s']:.3g} s)"


def has_report(result) -> bool:
    """True for a solved result with a sensitivity report (table and tornado chart).

    Parameters
    ----------
    result : Result
        A result of :func:`dlcc.solve` (any object; without the attributes: False).
    """
    return bool(getattr(result, "success", False) and getattr(result, "sensitivities", None))
