"""The sensitivity report's parameters: which key paths it reports, their values and units.

:func:`parameters` lists every parameter of the report (key path of
:meth:`dlcc.Problem.with_values` -> value and unit), :func:`load_keys` those of
the load at the tip; :func:`catalogue_fields` and :func:`catalogue_form` turn a
drive from data sheets' joint-side derivatives into its motor and gear fields'
(the chain rule). :func:`sensitivity_unit` is the unit of dm*/dp.
"""

from __future__ import annotations

from collections import OrderedDict

import numpy as np

from dlcc.labels import key_unit
from dlcc.model.drives import EQUIVALENT_FIELDS


def field_of(key: str) -> str:
    """The parameter's field name: ``"stall_torque"``, ``"mass"``, ``"tool"``, ..."""
    last = key.rsplit(".", 1)[-1]
    return last.split("[", 1)[0]


def sensitivity_unit(unit: str) -> str:
    """Unit of dm*/dp for a parameter in ``unit``: ``"kg/(N m)"``, ``"kg/m"``, ``"-"`` (kg/kg)."""
    if unit == "kg":
        return "kg/kg"
    return f"kg/({unit})" if " " in unit or "/" in unit else f"kg/{unit}"


def parameters(problem, model, report: bool = True) -> "OrderedDict[str, tuple]":
    """Every parameter of the report: key path -> (value, unit).

    Parameters
    ----------
    problem : dlcc.Problem
    model : dlcc.model.Model
    report : bool
        True: the report's keys, a drive from data sheets by its motor and gear fields
        (:func:`catalogue_fields`). False: the solvers' keys, every drive by its
        joint-side fields (which the solvers differentiate; :func:`catalogue_form`
        turns their derivatives into the data sheets' by the chain rule).

    Returns
    -------
    OrderedDict
        ``constraints.deflection`` (tracking), ``constraints.orientation``
        (where set), per joint the drive fields that apply (under
        ``model.drive_keys``) with its ratings, the DH link masses, the three
        tool components, the duration and the cycle time (when given, with a
        cycle rating), each with its value in SI
        units and the unit's name (:func:`dlcc.labels.key_unit`, the one
        unit table: N m or N, rad/s or m/s, ... by the joint's type).
    """
    values: OrderedDict = OrderedDict()
    if problem.solver.mode == "tracking":
        values["constraints.deflection"] = float(problem.constraints.deflection)
    if problem.constraints.orientation is not None:
        values["constraints.orientation"] = float(problem.constraints.orientation)
    elastic = {int(i): e for e, i in enumerate(model.elastic_index)}
    ratings = model.ratings
    for j in range(model.n):
        key = model.drive_keys[j]
        drive = problem.robot.joints[j].drive
        if report and drive.motor is not None:
            for name, value in catalogue_fields(drive).items():
                values[f"{key}.{name}"] = float(value)
            continue
        fields = []
        if np.isfinite(model.stall_torque[j]) and np.isfinite(model.no_load_speed[j]):
            fields += [("stall_torque", model.stall_torque[j]), ("no_load_speed", model.no_load_speed[j])]
        if np.isfinite(model.torque_limit[j]):
            fields.append(("torque_limit", model.torque_limit[j]))
        if j in elastic:
            fields += [("stiffness", model.stiffness[elastic[j]]), ("damping", model.damping[elastic[j]])]
        fields += [("rotor_inertia", model.rotor_inertia[j]), ("friction", model.friction[j])]
        fields += [
            (name, value[j])
            for name, value in (
                ("rated_torque", ratings.thermal),
                ("gear.rated_torque", ratings.average),
                ("gear.peak_torque", ratings.peak),
                ("gear.max_input_speed", ratings.max_input_speed),
            )
            if np.isfinite(value[j])
        ]
        for name, value in fields:
            values[f"{key}.{name}"] = float(value)
    if problem.robot.urdf is None:
        for i, joint in enumerate(problem.robot.joints):
            values[f"robot.joints[{i}].link.mass"] = float(joint.link.mass)
    values.update(load_keys(problem))
    values["trajectory.duration"] = float(problem.trajectory.duration)
    if problem.trajectory.cycle_time is not None and ratings.cycle:
        values["trajectory.cycle_time"] = float(problem.trajectory.cycle_time)
    return OrderedDict((key, (value, key_unit(key, problem))) for key, value in values.items())


def catalogue_fields(drive) -> OrderedDict:
    """The report's fields of a drive from data sheets (below its key): value per
    ``motor.FIELD`` / ``gear.FIELD`` that enters the model, and ``torque_limit``,
    ``damping`` where they apply."""
    motor, gear = drive.motor, drive.gear
    fields = OrderedDict([("motor.stall_torque", motor.stall_torque), ("motor.no_load_speed", motor.no_load_speed)])
    if drive.torque_limit is not None:
        fields["torque_limit"] = drive.torque_limit
    if motor.rated_torque is not None:
        fields["motor.rated_torque"] = motor.rated_torque
    fields["motor.rotor_inertia"] = motor.rotor_inertia
    fields["motor.friction"] = motor.friction
    if gear is not None:
        fields["gear.ratio"] = gear.ratio
        fields["gear.efficiency"] = gear.efficiency
        fields["gear.rotor_inertia"] = gear.rotor_inertia
        if gear.stiffness is not None:
            fields["gear.stiffness"] = gear.stiffness
            fields["damping"] = drive.damping
        for name in ("rated_torque", "peak_torque", "max_input_speed"):
            if getattr(gear, name) is not None:
                fields[f"gear.{name}"] = getattr(gear, name)
    return fields


def catalogue_form(problem, values: dict, notes: dict) -> tuple:
    """The solvers' sensitivities (joint-side keys) with those of every drive from data sheets
    turned into its motor and gear fields' (:func:`catalogue_fields`), by the chain rule.

    With ``tau_s = N eta tau_s,m``, ``w_0 = w_0,m / N``, ``J_r = N^2 (J_m + J_g)``,
    ``B = N^2 B_m``, ``rated = N eta tau_rated,m`` and the input-speed rule ``|w| <=
    max_input_speed / N``: ``dm*/dtau_s,m = N eta dm*/dtau_s``, ``dm*/dw_0,m = (1/N)
    dm*/dw_0``, ``dm*/dJ_m = dm*/dJ_g = N^2 dm*/dJ_r``, ``dm*/dB_m = N^2 dm*/dB``,
    ``dm*/dN = eta tau_s,m dm*/dtau_s - (w_0,m / N^2) dm*/dw_0 + 2 N (J_m + J_g) dm*/dJ_r
    + 2 N B_m dm*/dB + eta tau_rated,m dm*/drated - (max_input_speed / N) dm*/dmax_input_speed``,
    ``dm*/deta = N tau_s,m dm*/dtau_s + N tau_rated,m dm*/drated``. A derivative that
    needs an undefined one is undefined, with its note; one that needs a derivative the
    solver did not compute is left out.

    Returns
    -------
    values, notes : dict
        New dicts; the other keys as given.
    """
    values, notes = dict(values), dict(notes)
    for i, joint in enumerate(problem.robot.joints):
        drive = joint.drive
        key = problem.robot.drive_key(i)
        if drive.motor is None or not any(f"{key}.{name}" in values for name in EQUIVALENT_FIELDS):
            continue
        motor, gear = drive.motor, drive.gear
        ratio = 1.0 if gear is None else float(gear.ratio)
        eta = 1.0 if gear is None else float(gear.efficiency)
        inner = {
            name: values.pop(f"{key}.{name}")
            for name in ("stall_torque", "no_load_speed", "rotor_inertia", "friction", "stiffness", "rated_torque")
            if f"{key}.{name}" in values
        }
        why = {name: notes.pop(f"{key}.{name}", None) for name in inner}
        speed_key = f"{key}.gear.max_input_speed"
        terms = {
            "motor.stall_torque": [(ratio * eta, "stall_torque")],
            "motor.no_load_speed": [(1.0 / ratio, "no_load_speed")],
            "motor.rated_torque": [(ratio * eta, "rated_torque")],
            "motor.rotor_inertia": [(ratio * ratio, "rotor_inertia")],
            "motor.friction": [(ratio * ratio, "friction")],
        }
        if gear is not None:
            rated_m = motor.rated_torque or 0.0
            terms["gear.ratio"] = [
                (eta * motor.stall_torque, "stall_torque"),
                (-motor.no_load_speed / ratio**2, "no_load_speed"),
                (2.0 * ratio * (motor.rotor_inertia + gear.rotor_inertia), "rotor_inertia"),
                (2.0 * ratio * motor.friction, "friction"),
                (eta * rated_m, "rated_torque"),
            ]
            if speed_key in values:
                terms["gear.ratio"].append((-float(gear.max_input_speed) / ratio, speed_key))
            terms["gear.efficiency"] = [(ratio * motor.stall_torque, "stall_torque"), (ratio * rated_m, "rated_torque")]
            terms["gear.rotor_inertia"] = [(ratio * ratio, "rotor_inertia")]
            terms["gear.stiffness"] = [(1.0, "stiffness")]
        for name in catalogue_fields(drive):
            needed = [(c, source) for c, source in terms.get(name, ()) if c != 0.0]
            if not needed or any(source not in inner and source != speed_key for _, source in needed):
                continue  # not computed (a solve without the full report)
            total, note = 0.0, None
            for coefficient, source in needed:
                value = values.get(source) if source == speed_key else inner[source]
                if value is None:
                    note = why.get(source) or notes.get(source) or "not defined"
                    break
                total += coefficient * value
            values[f"{key}.{name}"] = None if note else total
            if note:
                notes[f"{key}.{name}"] = note
    return values, notes


def load_keys(problem) -> OrderedDict[str, float]:
    """The report's parameters of the load at the tip: key path -> value (m or kg).

    A problem in the old form (no tool body, the payload's centre of mass at
    the tool point) has ``payload.tool[0..2]``: moving it moves the path's
    point and the payload together, as the old files mean. Otherwise the tool
    point ``tool.tcp[0..2]`` (the path's point alone), ``tool.mass``,
    ``tool.cog[0..2]`` when the tool has a mass, and ``payload.cog[0..2]``.
    """
    tool, payload = problem.tool, problem.payload
    tcp = tuple(float(v) for v in tool.tcp)
    cog = tcp if payload.cog is None else tuple(float(v) for v in payload.cog)
    values: OrderedDict = OrderedDict()
    if tool == type(tool)(tcp=tool.tcp) and cog == tcp:
        for k in range(3):
            values[f"payload.tool[{k}]"] = tcp[k]
        return values
    for k in range(3):
        values[f"tool.tcp[{k}]"] = tcp[k]
    values["tool.mass"] = float(tool.mass)
    if tool.mass > 0:
        for k in range(3):
            values[f"tool.cog[{k}]"] = float(tool.cog[k])
    for k in range(3):
        values[f"payload.cog[{k}]"] = cog[k]
    return values
