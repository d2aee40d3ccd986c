"""The sensitivity report: dm*/dp for every design parameter, elasticities, ranking.

A solver reports ``result.sensitivities`` (key path of
:meth:`dlcc.Problem.with_values` -> dm*/dp, kg per unit of the parameter) for

* ``constraints.deflection`` (R_p, m; tracking) and ``constraints.orientation``
  (theta_p, rad; where set),
* every drive field of the model: ``stall_torque``, ``no_load_speed``,
  ``torque_limit`` (where given), ``stiffness`` and ``damping`` (elastic
  joints), ``rotor_inertia`` and ``friction``, under the key of
  ``model.drive_keys`` (``robot.joints[i].drive`` for DH robots),
* every link mass ``robot.joints[i].link.mass`` (DH robots),
* the load at the tip (:func:`load_keys`): the tool point ``payload.tool[0..2]``
  for a problem in the old form (a point payload at the tool point, no tool),
  else ``tool.tcp[0..2]``, ``tool.mass``, ``tool.cog[0..2]`` (a tool with a
  mass) and ``payload.cog[0..2]``,
* ``trajectory.duration``,

and ``result.elasticities`` (the same keys -> ``(p / m*) dm*/dp``,
dimensionless: per cent of payload per per cent of parameter). A value that is
not defined is ``None`` and ``result.extra["sensitivity_notes"]`` (key path ->
reason) says why; a parameter in no active constraint has a true 0.

This module holds what every method shares: the parameter list with values
and units, problem variants with one parameter moved (models cached apart from
:func:`dlcc.model.build_model`, so a report never evicts the solver's model),
the derivative of an affine binding constraint (pointwise algorithm and exact
tracking, where torque and motor speed are affine in the payload), the
elasticities and the ranked table.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections import OrderedDict

import numpy as np

from dlcc.labels import binding_text, key_unit
from dlcc.model import model_from_robot
from dlcc.model.drives import EQUIVALENT_FIELDS, RATING_KINDS, rating_limits, sample_weights
from dlcc.model.envelope import CONSTRAINT_KINDS, envelope_rows
from dlcc.model.flat import motor_motion
from dlcc.problem import ProblemError, ProblemWarning
from dlcc.problem.schema import trusted_sections
from dlcc.trajectory import build_path

TIE_TOLERANCE = 1e-6  # relative: two binding pieces closer than this are a kink
CENTRAL_STEP = 1e-5  # relative step of the central differences (smooth parameters)
AFFINE_STEP = 1e-3  # relative step (floor: 1e-3 units) for the affine parameters
# the dynamics (residual, inverse models, holding torques) are affine in these
AFFINE_FIELDS = ("rotor_inertia", "friction", "damping", "mass")
# these change only the envelope rows, not the motion
ENVELOPE_FIELDS = ("stall_torque", "no_load_speed", "torque_limit")
# these change the path (forward or inverse kinematics, timing), the others only the dynamics
KINEMATIC_PREFIXES = ("payload.tool", "tool.tcp", "trajectory.")

_MODEL_CACHE: OrderedDict = OrderedDict()
_VARIANT_CACHE: OrderedDict = OrderedDict()
_MODEL_CACHE_SIZE = 256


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


def step_of(key: str, value: float) -> tuple:
    """``(h, central)``: the difference step of a parameter and whether it is central.

    The dynamics are affine in the rotor inertias, frictions, dampings and link
    masses, so a forward difference is exact (and works at a value of 0);
    the others are smooth and take a central difference.
    """
    if field_of(key) in AFFINE_FIELDS:
        return AFFINE_STEP * max(abs(value), 1.0), False
    scale = abs(value) if value != 0 else 1.0
    return CENTRAL_STEP * scale, True


def variant(problem, key: str, value: float):
    """``(problem, model, path)`` with ``key`` set to ``value``; ``path`` is None when
    ``key`` changes only the dynamics (the path is then the original one).

    Models are cached here (not in :func:`dlcc.model.build_model`'s cache, so
    the solver's own model and its cached NLP stay), and so are the variants
    themselves, by the problem's ``repr`` (its sections and source):
    re-reading the problem cost 1-2 ms per variant, most of
    a two-link report (a URDF file edited within one process is not read
    again). Warnings of the problem reader (already shown for the
    original problem) are not repeated.
    """
    variant_key = (repr(problem), key, float(value))
    found = _VARIANT_CACHE.get(variant_key)
    if found is not None:
        _VARIANT_CACHE.move_to_end(variant_key)
        return found
    found = _VARIANT_CACHE[variant_key] = _new_variant(problem, key, value)
    while len(_VARIANT_CACHE) > _MODEL_CACHE_SIZE:
        _VARIANT_CACHE.popitem(last=False)
    return found


def _new_variant(problem, key: str, value: float):
    inner = _inner_drive_field(problem, key)
    if inner is not None:
        return problem, _inner_variant_model(problem, *inner, value), None
    changes = {key: value}
    if key.startswith("tool.tcp["):
        # the tool point alone: the payload's centre of mass stays (its default follows the tcp)
        changes["payload.cog"] = list(problem.payload.cog if problem.payload.cog is not None else problem.tool.tcp)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ProblemWarning)
        other = problem.with_values(changes)
    model_key = (repr(other.robot), tuple(other.gravity), repr(other.tool), repr(other.payload))
    model = _MODEL_CACHE.get(model_key)
    if model is None:
        model = model_from_robot(other.robot, other.gravity, other.payload, other.source, other.tool)
        _MODEL_CACHE[model_key] = model
        while len(_MODEL_CACHE) > _MODEL_CACHE_SIZE:
            _MODEL_CACHE.popitem(last=False)
    else:
        _MODEL_CACHE.move_to_end(model_key)
    path = build_path(other, model) if key.startswith(KINEMATIC_PREFIXES) else None
    return other, model, path


def _inner_drive_field(problem, key: str):
    """``(joint, field)`` when ``key`` is a joint-side field of a drive from data sheets (a
    solver's key, not the problem's: :func:`parameters` with ``report=False``), else None."""
    drive_key, _, name = key.rpartition(".")
    if name not in EQUIVALENT_FIELDS:
        return None
    for i, joint in enumerate(problem.robot.joints):
        if joint.drive.motor is not None and problem.robot.drive_key(i) == drive_key:
            return i, name
    return None


def _inner_variant_model(problem, joint: int, name: str, value: float):
    """The model with one joint-side field of a drive from data sheets moved (the data sheets
    stay as they are: a solver's variant, never a problem)."""
    with trusted_sections():
        joints = list(problem.robot.joints)
        drive = dataclasses.replace(joints[joint].drive, **{name: float(value)})
        joints[joint] = dataclasses.replace(joints[joint], drive=drive)
        robot = dataclasses.replace(problem.robot, joints=tuple(joints))
    model_key = (repr(robot), tuple(problem.gravity), repr(problem.tool), repr(problem.payload))
    model = _MODEL_CACHE.get(model_key)
    if model is None:
        model = _MODEL_CACHE[model_key] = model_from_robot(
            robot, problem.gravity, problem.payload, problem.source, problem.tool
        )
        while len(_MODEL_CACHE) > _MODEL_CACHE_SIZE:
            _MODEL_CACHE.popitem(last=False)
    return model


# --------------------------------------------------------------- affine binding
def envelope_pieces(model, u_n, u_1, w_n, w_1):
    """Every envelope row's payload limit ``m = N / D`` at every sample.

    With ``u(m) = u_n + m u_1`` and ``w(m) = w_n + m w_1`` (``u_1``, ``w_1``
    per kg), row ``a_u u + a_w w <= b`` holds up to ``m = N / D`` with
    ``N = b - a_u u_n - a_w w_n`` (N m) and ``D = a_u u_1 + a_w w_1`` (N m/kg).

    Returns
    -------
    numer, denom : numpy.ndarray (K, 4, n)
        ``N`` and ``D``; a row that does not tighten with the load
        (``D <= 1e-12 |b|``, as :func:`dlcc.model.flat.actuator_coefficients`)
        or does not exist has ``D = nan``.
    """
    a_u, a_w, b = model.envelope_rows
    numer = b - a_u * u_n[:, None, :] - a_w * w_n[:, None, :]
    denom = a_u * u_1[:, None, :] + a_w * w_1[:, None, :]
    denom = np.where((denom > 1e-12 * np.abs(b)) & ~np.isnan(b), denom, np.nan)
    return numer, denom


def _motion_per_kg(model, samples, inverse_model):
    motion = motor_motion(model, samples, (0.0, 1.0), inverse_model)
    u_n, w_n = motion["u"][0], motion["w"][0]
    return u_n, motion["u"][1] - u_n, w_n, motion["w"][1] - w_n


def affine_binding(model, path, times, inverse_model, extra=None, cycle_time=None, weights=None):
    """The binding pieces of an affine payload limit (pointwise actuator limit, exact tracking).

    With drive ratings (DESIGN section 12) their rules are pieces too
    (:func:`rating_pieces`): ``cycle_time`` (s, default the path's duration) and the
    quadrature ``weights`` of the samples (s, default
    :func:`dlcc.model.drives.sample_weights`) define the cycle means.

    Parameters
    ----------
    model : dlcc.model.Model
    path : the prescribed path
    times : numpy.ndarray (K,)
        Sample times, s.
    inverse_model : {"rigid", "elastic"}
    extra : numpy.ndarray (K,), optional
        Another limit per sample, kg (the pointwise accuracy limit
        ``c_p m_e``); ties with it are reported as kind ``"cube"``.

    Returns
    -------
    m : float
        The smallest limit, kg.
    pieces : list of dict
        The pieces within ``TIE_TOLERANCE`` of it, one per distinct
        constraint (a tie of the same row at neighbouring samples is one
        sampled minimum): ``sample``, ``row`` (index into
        ``CONSTRAINT_KINDS``, or None for ``extra``), ``joint``, ``kind``,
        ``time_s``.
    """
    samples = path.evaluate(times)
    u_n, u_1, w_n, w_1 = _motion_per_kg(model, samples, inverse_model)
    numer, denom = envelope_pieces(model, u_n, u_1, w_n, w_1)
    with np.errstate(invalid="ignore", divide="ignore"):
        limit = np.where(np.isnan(denom), np.inf, np.maximum(numer, 0.0) / denom)
    best = float(np.min(limit)) if limit.size else math.inf
    if extra is not None:
        best = min(best, float(np.min(extra)))
    rated = rating_pieces(model, path, times, inverse_model, cycle_time, weights) if model.ratings.any else []
    best = min([best] + [value for value, _ in rated])
    if not math.isfinite(best):
        return best, []
    tied = np.argwhere(limit <= best * (1 + TIE_TOLERANCE) + 1e-300)
    pieces = []
    for j, r, i in sorted(tied.tolist(), key=lambda c: limit[tuple(c)]):
        if any(p["row"] == r and p["joint"] == i and abs(p["sample"] - j) <= 1 for p in pieces):
            continue
        pieces.append(
            {"sample": int(j), "row": int(r), "joint": int(i), "kind": CONSTRAINT_KINDS[r], "time_s": float(times[j])}
        )
    if extra is not None:
        for j in np.flatnonzero(extra <= best * (1 + TIE_TOLERANCE) + 1e-300):
            if not any(p["row"] is None and abs(p["sample"] - j) <= 1 for p in pieces):
                pieces.append({"sample": int(j), "row": None, "joint": None, "kind": "cube", "time_s": float(times[j])})
    for value, piece in sorted(rated, key=lambda item: item[0]):
        if value > best * (1 + TIE_TOLERANCE) + 1e-300:
            continue
        if any(
            p["row"] == piece["row"]
            and p["joint"] == piece["joint"]
            and p.get("sign") == piece.get("sign")
            and (piece["sample"] is None or abs(p["sample"] - piece["sample"]) <= 1)
            for p in pieces
        ):
            continue
        pieces.append({**piece, "m": best})
    return best, pieces


def rating_pieces(model, path, times, inverse_model, cycle_time=None, weights=None) -> list:
    """The rating rules' payload limits as pieces: ``(limit kg, piece)`` per rule, joint (and
    sample and sign, for the instant rules).

    A piece has ``row`` = its rule (``"thermal"``, ``"gear-peak"``, ...), ``joint``,
    ``kind`` (the rule), ``sample`` and ``time_s`` (``None`` for the cycle rules) and
    ``sign`` (+1 or -1, which side of an instant rule), and the quadrature ``weights``
    (per second of the duration) and ``cycle_time`` (s) of the means.
    """
    samples = path.evaluate(times)
    duration = float(path.duration)
    cycle_time = duration if cycle_time is None else float(cycle_time)
    weights = sample_weights(times) if weights is None else np.asarray(weights, dtype=float)
    motion = motor_motion(model, samples, (0.0, 1.0), inverse_model)
    (c_i, kinds, joints, _), cycle = rating_limits(
        model, samples, weights, motion, (0.0, 1.0), path.evaluate(duration)[0], duration, cycle_time
    )
    common = {"weights": weights / duration, "cycle_time": cycle_time}  # weights per second of T
    out = []
    for j in np.flatnonzero(np.isfinite(c_i)):
        kind, joint = kinds[j], int(joints[j])
        values = (
            motion["w"]
            if kind == "gear-input-speed"
            else [model.map(model.inverse_dynamics, *samples[:3], m) for m in (0.0, 1.0)]
        )
        sign = 1.0 if values[1][j, joint] - values[0][j, joint] >= 0 else -1.0
        out.append(
            (
                float(c_i[j]),
                {
                    "sample": int(j),
                    "row": kind,
                    "joint": joint,
                    "kind": kind,
                    "time_s": float(times[j]),
                    "sign": sign,
                    **common,
                },
            )
        )
    for entry in cycle:
        if math.isfinite(entry["c"]):
            out.append(
                (
                    float(entry["c"]),
                    {
                        "sample": None,
                        "row": entry["kind"],
                        "joint": int(entry["joint"]),
                        "kind": entry["kind"],
                        "time_s": None,
                        **common,
                    },
                )
            )
    return out


def _rating_value(model, path, times, inverse_model, piece, cycle_time=None):
    """``(N, D)`` of a rating piece on a (perturbed) model and path: the rule's residual
    ``F(m)`` (``sign v - limit`` of an instant rule, the cycle mean minus the rating's
    square or cube) linearised at the piece's payload ``m``, ``N = F_m m - F`` and
    ``D = F_m`` (N m, N m/kg; for the cycle rules N^p m^p), so that ``dm/dp = (dN - m dD) / D
    = -(dF/dp) / F_m`` as for an envelope row."""
    kind, i = piece["kind"], piece["joint"]
    limit = float(model.ratings.limits(kind)[i])
    if piece["sample"] is not None:
        j = piece["sample"]
        local = path.evaluate(times[j : j + 1])
        if kind == "gear-input-speed":
            motion = motor_motion(model, local, (0.0, 1.0), inverse_model)
            v_n, v_1 = motion["w"][0][0, i], motion["w"][1][0, i] - motion["w"][0][0, i]
        else:
            tau = [model.map(model.inverse_dynamics, *local[:3], m) for m in (0.0, 1.0)]
            v_n, v_1 = tau[0][0, i], tau[1][0, i] - tau[0][0, i]
        return float(limit - piece["sign"] * v_n), float(piece["sign"] * v_1)
    m = float(piece["m"])
    cycle_time = float(piece["cycle_time"] if cycle_time is None else cycle_time)
    duration = float(path.duration)
    samples = path.evaluate(times)
    weights = np.asarray(piece["weights"]) * duration
    hold = [np.asarray(model.gravity_torque(path.evaluate(duration)[0], mass)).ravel()[i] for mass in (0.0, 1.0)]
    h0, h1 = hold[0], hold[1] - hold[0]
    dwell = cycle_time - duration
    if kind == "thermal":
        motion = motor_motion(model, samples, (0.0, 1.0), inverse_model)
        a, b = motion["u"][0][:, i], motion["u"][1][:, i] - motion["u"][0][:, i]
        value = a + m * b
        residual = (weights @ value**2 + dwell * (h0 + m * h1) ** 2) / cycle_time - limit**2
        slope = 2.0 * (weights @ (value * b) + dwell * (h0 + m * h1) * h1) / cycle_time
    else:
        tau = [model.map(model.inverse_dynamics, *samples[:3], mass) for mass in (0.0, 1.0)]
        a, b = tau[0][:, i], tau[1][:, i] - tau[0][:, i]
        value, held = a + m * b, h0 + m * h1
        residual = (weights @ np.abs(value) ** 3 + dwell * abs(held) ** 3) / cycle_time - limit**3
        slope = 3.0 * (weights @ (np.abs(value) * value * b) + dwell * abs(held) * held * h1) / cycle_time
    return float(slope * m - residual), float(slope)


def _piece_value(model, path, times, inverse_model, piece, rows=None, motion=None, cycle_time=None):
    """``(N, D)`` of one envelope piece (N m, N m/kg) on a (perturbed) model and path,
    or on other envelope ``rows`` with a known ``motion`` (u_n, u_1, w_n, w_1); of a rating
    piece, :func:`_rating_value` (``cycle_time``, s: the perturbed problem's)."""
    if piece["kind"] in RATING_KINDS:
        return _rating_value(model, path, times, inverse_model, piece, cycle_time)
    j = piece["sample"]
    if motion is None:
        motion = _motion_per_kg(model, path.evaluate(times[j : j + 1]), inverse_model)
    u_n, u_1, w_n, w_1 = motion
    a_u, a_w, b = model.envelope_rows if rows is None else rows
    r, i = piece["row"], piece["joint"]
    numer = b[r, i] - a_u[r, i] * u_n[0, i] - a_w[r, i] * w_n[0, i]
    denom = a_u[r, i] * u_1[0, i] + a_w[r, i] * w_1[0, i]
    return float(numer), float(denom)


def affine_sensitivities(problem, model, path, times, inverse_model, pieces, m, skip=()):
    """dm*/dp of an affine payload limit from its binding piece(s), kg per unit.

    ``m* = N / D`` on the binding piece, so ``dm*/dp = (dN/dp - m* dD/dp) / D``,
    with ``dN/dp`` and ``dD/dp`` from the inverse dynamics at the binding sample
    of a problem with ``p`` moved (:func:`variant`, :func:`step_of`): a
    derivative of that one sample, not a re-solve. Where several pieces tie
    (a kink) the derivative is defined only if all pieces agree.

    Parameters
    ----------
    problem, model, path
        The solved problem, its model and path.
    times : numpy.ndarray (K,)
        The sample times, s (they scale with the duration).
    inverse_model : {"rigid", "elastic"}
    pieces : list of dict
        From :func:`affine_binding` (envelope pieces only).
    m : float
        m*, kg.
    skip : sequence of str
        Keys the caller handles itself.

    Returns
    -------
    values : dict
        key -> dm*/dp or None.
    notes : dict
        key -> reason, for the None values.
    """
    values, notes = {}, {}
    duration = float(problem.trajectory.duration)
    fractions = np.asarray(times, dtype=float) / duration
    motions = [
        None
        if p["kind"] in RATING_KINDS
        else _motion_per_kg(model, path.evaluate(times[p["sample"] : p["sample"] + 1]), inverse_model)
        for p in pieces
    ]
    base = [_piece_value(model, path, times, inverse_model, p, motion=mo) for p, mo in zip(pieces, motions)]
    flat = inverse_model == "elastic"
    drive_of = {key: j for j, key in enumerate(model.drive_keys)}
    for key, (value, _) in parameters(problem, model, report=False).items():
        if key in skip:
            continue
        if flat and field_of(key) == "damping":
            values[key] = None
            notes[key] = "the flat (elastic) inverse assumes zero spring damping: not defined"
            continue
        h, central = step_of(key, value)
        if not central and value > h and any(p["kind"] in RATING_KINDS and p["sample"] is None for p in pieces):
            central = True  # a cycle mean is not affine in the dynamics' constants
        name = field_of(key)
        try:
            slopes = _piece_slopes(
                problem,
                model,
                path,
                times,
                fractions,
                inverse_model,
                pieces,
                motions,
                base,
                key,
                name,
                value,
                h,
                central,
                drive_of,
                m,
            )
        except ProblemError as exc:
            values[key], notes[key] = None, invalid_variant(key, exc)
            continue
        values[key], note = agree(slopes, pieces)
        if note:
            notes[key] = note
    return values, notes


def invalid_variant(key: str, exc: Exception) -> str:
    """The note of a parameter whose moved value makes the problem invalid (e.g. a tool
    offset that puts a task-space path out of reach)."""
    return f"{key} moved by a step is not a valid problem: {' '.join(str(exc).split())}"


def _piece_slopes(
    problem,
    model,
    path,
    times,
    fractions,
    inverse_model,
    pieces,
    motions,
    base,
    key,
    name,
    value,
    h,
    central,
    drive_of,
    m,
):
    """dm/dp of every tied piece for one parameter (differences of N and D)."""
    slopes = []
    for piece, motion, (numer, denom) in zip(pieces, motions, base):
        ends = []
        for point in (value + h, value - h) if central else (value + h,):
            if name in ENVELOPE_FIELDS and piece["kind"] in RATING_KINDS:
                ends.append((numer, denom))  # the envelope's fields are in no rating rule
                continue
            if name in ENVELOPE_FIELDS:
                drive = {f: getattr(model, f).copy() for f in ENVELOPE_FIELDS}
                drive[name][drive_of[key.rsplit(".", 1)[0]]] = point
                rows = envelope_rows(drive["stall_torque"], drive["no_load_speed"], drive["torque_limit"])
                ends.append(_piece_value(model, path, times, inverse_model, piece, rows, motion))
                continue
            other, other_model, other_path = variant(problem, key, point)
            other_times = fractions * float(other.trajectory.duration)
            ends.append(
                _piece_value(
                    other_model,
                    other_path or path,
                    other_times,
                    inverse_model,
                    piece,
                    cycle_time=other.trajectory.cycle,
                )
            )
        if central:
            d_numer = (ends[0][0] - ends[1][0]) / (2 * h)
            d_denom = (ends[0][1] - ends[1][1]) / (2 * h)
        else:
            d_numer = (ends[0][0] - numer) / h
            d_denom = (ends[0][1] - denom) / h
        slopes.append((d_numer - m * d_denom) / denom)
    return slopes


def agree(slopes, pieces):
    """One derivative from the tied pieces' derivatives: ``(value, None)`` when they
    agree (to 1e-6 relative, or all below 1e-12), else ``(None, reason)``."""
    if not slopes:
        return 0.0, None
    scale = max(abs(s) for s in slopes)
    if scale <= 1e-12 or (max(slopes) - min(slopes)) <= 1e-6 * scale:
        return float(np.mean(slopes)), None
    where = " and ".join(describe(p) for p in pieces)
    return None, f"kink: {where} bind together, with different derivatives"


def describe(piece, labels=None) -> str:
    """``"torque-speed envelope of joints[1] at t = 0.42 s"`` (:func:`dlcc.labels.binding_text`;
    ``labels``: joint labels, default ``joints[i]``)."""
    text = binding_text(piece["kind"], piece.get("joint"), labels)
    time_s = piece.get("time_s")
    if time_s is not None and math.isfinite(float(time_s)):
        text += f" at t = {float(time_s):.4g} s"
    return text


# ------------------------------------------------------------------ the report
def complete(problem, model, payload, sensitivities, notes):
    """Elasticities, values and units for a solver's sensitivities.

    Parameters
    ----------
    problem, model
    payload : float
        m*, kg (the candidate payload when the verification failed).
    sensitivities : dict
        key -> dm*/dp (kg per unit) or None.
    notes : dict
        key -> reason for the None values (completed here).

    Returns
    -------
    dict
        ``sensitivities`` and ``elasticities`` (key -> float or None, in the
        order of :func:`parameters`), ``notes`` (key -> reason),
        ``values`` (key -> value) and ``units`` (key -> unit of the value).
    """
    params = parameters(problem, model)
    sensitivities, notes = catalogue_form(problem, sensitivities, notes)
    ordered = OrderedDict()
    for key in list(params) + [k for k in sensitivities if k not in params]:
        if key in sensitivities:
            value = sensitivities[key]
            ordered[key] = None if value is None or not math.isfinite(value) else float(value)
    elasticities = OrderedDict()
    notes = dict(notes)
    for key, slope in ordered.items():
        value = params[key][0] if key in params else problem.get_value(key)
        if slope is None:
            elasticities[key] = None
            notes.setdefault(key, "not defined")
        elif not (payload > 0 and math.isfinite(payload)):
            elasticities[key] = None
            notes.setdefault(key, "elasticity (p / m*) dm*/dp: not defined for m* = 0")
        else:
            elasticities[key] = float(value) / payload * slope + 0.0
    return {
        "sensitivities": dict(ordered),
        "elasticities": dict(elasticities),
        "notes": {k: v for k, v in notes.items() if k in ordered},
        "values": {k: params[k][0] for k in ordered if k in params},
        "units": {k: params[k][1] for k in ordered if k in params},
    }


def undefined(problem, model, reason: str) -> tuple:
    """``(sensitivities, notes)``: every parameter None with the same reason."""
    keys = parameters(problem, model)
    return {k: None for k in keys}, {k: reason for k in keys}


def ranked(result, top: int | None = None) -> list:
    """Rows ``(key, value, unit, dm*/dp, elasticity, note)``, largest |elasticity| first.

    Undefined elasticities come last (with their reason); ``top`` keeps the
    first ``top`` rows.
    """
    sens = result.get("sensitivities") or {}
    elast = result.get("elasticities") or {}
    extra = result.get("extra") or result
    values = extra.get("parameter_values") or {}
    units = extra.get("parameter_units") or {}
    notes = extra.get("sensitivity_notes") or {}
    rows = [(key, values.get(key), units.get(key, ""), sens.get(key), elast.get(key), notes.get(key)) for key in sens]
    rows.sort(key=lambda r: (r[4] is None, -abs(r[4]) if r[4] is not None else 0.0))
    return rows[:top] if top is not None else rows


def table(result, top: int | None = 8) -> str:
    """The ranked sensitivity table of ``dlcc solve`` (``top=None``: every parameter).

    Columns: parameter (key path), value with unit, dm*/dp with unit
    (kg per unit of the parameter), elasticity ``(p / m*) dm*/dp``.
    """
    rows = ranked(result, top)
    if not rows:
        return "sensitivities: none"
    total = len(result.get("sensitivities") or {})
    head = (
        f"sensitivities ({'all ' + str(total) if top is None or top >= total else f'top {len(rows)} of {total}'}"
        ", largest |elasticity| first; elasticity = (p / m*) dm*/dp)"
    )

    def num(x):
        return "-" if x is None else f"{x:.4g}"

    cells = [("parameter", "value", "dm*/dp", "elasticity")]
    for key, value, unit, slope, elasticity, _note in rows:
        slope_text = "null" if slope is None else f"{slope:.4g} {sensitivity_unit(unit)}"
        elast_text = "null" if elasticity is None else f"{elasticity:+.4f}"
        cells.append((key, f"{num(value)} {unit}".strip(), slope_text, elast_text))
    widths = [max(len(c[k]) for c in cells) for k in range(4)]
    lines = [head]
    for c in cells:
        lines.append("  " + "  ".join(text.ljust(w) for text, w in zip(c, widths)).rstrip())
    reasons = sorted({note for *_, note in rows if note})
    lines += [f"  null: {reason}" for reason in reasons]
    return "\n".join(lines)


def result_fields(report=None) -> tuple:
    """``(sensitivities, elasticities, extra)`` of a result from a :func:`complete` report
    (empty without one); ``extra`` holds ``sensitivity_notes``, ``parameter_values``
    and ``parameter_units``."""
    if report is None:
        return {}, {}, {"sensitivity_notes": {}, "parameter_values": {}, "parameter_units": {}}
    return (
        report["sensitivities"],
        report["elasticities"],
        {
            "sensitivity_notes": report["notes"],
            "parameter_values": report["values"],
            "parameter_units": report["units"],
        },
    )
