"""Motor and gear catalogues (DESIGN section 12): the lightest pair per joint that carries a payload.

A catalogue is a small TOML file of candidate motors and gears, each with a ``name``
and a ``mass`` (kg, what "lightest" weighs: the motor's and the gear's masses added) and
the fields of a drive's ``motor`` or ``gear`` table (docs/problem-format.md)::

    joints = ["shoulder_lift_joint", "elbow_joint"]   # optional: the joints to size
                                                      # (URDF names or DH indices; default all)
    [[motors]]
    name = "M-90"
    mass = 0.45                # kg
    stall_torque = 0.9         # N m
    no_load_speed = 680.0      # rad/s
    rotor_inertia = 1.2e-5     # kg m^2
    rated_torque = 0.32        # N m

    [[gears]]
    name = "SW-20-100"
    mass = 0.28                # kg
    ratio = 100.0
    efficiency = 0.85
    ...

Without ``[[gears]]`` the motors drive their joints directly. :func:`choose` rates every
pair (every motor with every gear) on every joint to size, on the problem's prescribed
path tracked exactly. There each joint's rules (torque-speed envelope, torque cap,
thermal, gear ratings) depend on that joint's drive alone: its motor torque and speed
follow from the path's link torque and its own rotor, friction and spring. So a pair's
payload limit on a joint is exact and independent of the other joints' pairs, and the
lightest combination that carries the payload is the lightest carrying pair of each
joint, found by rating every pair once. The masses rank the pairs only: the arm's link
masses stay as the problem gives them.
"""

from __future__ import annotations

import dataclasses
import math
import os
import time
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dlcc.budget import TimeLimit, raise_if_interrupted
from dlcc.labels import joint_label
from dlcc.model import build_model
from dlcc.model.drives import joint_limits, sample_weights
from dlcc.model.flat import is_flat, motor_motion
from dlcc.problem import ProblemError, ProblemWarning, problem_from_dict
from dlcc.problem.schema import Gear, Motor, plain
from dlcc.trajectory import build_path

_PART_KEYS = {
    "motors": tuple(f.name for f in dataclasses.fields(Motor)),
    "gears": tuple(f.name for f in dataclasses.fields(Gear)),
}


@dataclass(frozen=True)
class Candidate:
    """One catalogue entry: a motor or a gear.

    Attributes
    ----------
    name : str
    mass : float
        kg.
    part : Motor or Gear
    """

    name: str
    mass: float
    part: object


@dataclass(frozen=True)
class Catalogue:
    """Candidate motors and gears.

    Attributes
    ----------
    motors : tuple of Candidate
    gears : tuple of Candidate
        Empty: direct drive.
    joints : tuple or None
        The joints to size (names or 0-based indices); None: every joint.
    source : str or None
        The file read.
    """

    motors: tuple
    gears: tuple = ()
    joints: tuple | None = None
    source: str | None = None

    def pairs(self) -> list:
        """Every ``(motor, gear)`` candidate pair (``gear`` None without gears), lightest first."""
        gears = self.gears or (None,)
        pairs = [(m, g) for m in self.motors for g in gears]
        return sorted(pairs, key=lambda p: p[0].mass + (p[1].mass if p[1] is not None else 0.0))


def load_catalogue(path: str | os.PathLike) -> Catalogue:
    """Read a catalogue file (format: this module's docstring).

    Raises
    ------
    ProblemError
        One line naming the file, the key (``motors[1].rated_torque``) and the value.
    """
    label = os.fspath(path)
    try:
        data = tomllib.loads(Path(path).read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ProblemError(f"{label}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemError(f"{label}: cannot read the file: {exc}") from None
    except tomllib.TOMLDecodeError as exc:
        raise ProblemError(f"{label}: not a valid TOML file: {' '.join(str(exc).split())}") from None
    return catalogue_from_dict(data, label)


def catalogue_from_dict(data: Mapping, label: str = "<catalogue>") -> Catalogue:
    """A :class:`Catalogue` from its TOML tables (``motors``, ``gears``, ``joints``)."""
    if not isinstance(data, Mapping):
        raise ProblemError(f"{label}: expected tables [[motors]] and [[gears]] (got {data!r})")
    for key in data:
        if key not in ("motors", "gears", "joints"):
            raise ProblemError(f"{label}: {key}: unknown key, valid keys: motors, gears, joints (got {data[key]!r})")
    motors = _candidates(data, "motors", Motor, label)
    if not motors:
        raise ProblemError(f"{label}: motors: missing required key (at least one [[motors]] table)")
    gears = _candidates(data, "gears", Gear, label) if data.get("gears") is not None else ()
    joints = data.get("joints")
    if joints is not None:
        if (
            not isinstance(joints, list)
            or not joints
            or not all(isinstance(j, (str, int)) and not isinstance(j, bool) for j in joints)
        ):
            raise ProblemError(f"{label}: joints: expected a list of joint names or indices (got {joints!r})")
        joints = tuple(joints)
    return Catalogue(motors=motors, gears=gears, joints=joints, source=label)


def _candidates(data: Mapping, key: str, section, label: str) -> tuple:
    tables = data.get(key)
    if tables is None:
        return ()
    if not isinstance(tables, list):
        raise ProblemError(f"{label}: {key}: expected an array of tables [[{key}]] (got {tables!r})")
    out, names = [], set()
    for i, table in enumerate(tables):
        where = f"{key}[{i}]"
        if not isinstance(table, Mapping):
            raise ProblemError(f"{label}: {where}: expected a table (got {table!r})")
        for name in table:
            if name not in ("name", "mass") + _PART_KEYS[key]:
                raise ProblemError(
                    f"{label}: {where}.{name}: unknown key, valid keys: name, mass, "
                    f"{', '.join(_PART_KEYS[key])} (got {table[name]!r})"
                )
        name = table.get("name")
        if not isinstance(name, str) or not name.strip():
            raise ProblemError(f"{label}: {where}.name: expected a non-empty string (got {name!r})")
        if name in names:
            raise ProblemError(f"{label}: {where}.name: another entry of {key} has this name (got {name!r})")
        names.add(name)
        mass = table.get("mass")
        if isinstance(mass, bool) or not isinstance(mass, (int, float)) or not math.isfinite(mass) or mass < 0:
            raise ProblemError(f"{label}: {where}.mass: expected a mass >= 0, kg (got {mass!r})")
        fields = {k: v for k, v in table.items() if k not in ("name", "mass")}
        try:
            part = section(**fields)
        except ProblemError as exc:
            text = str(exc)
            prefix = f"{section.__name__.lower()}."
            raise ProblemError(f"{label}: {where}.{text[len(prefix) :] if text.startswith(prefix) else text}") from None
        out.append(Candidate(name=name, mass=float(mass), part=part))
    return tuple(out)


def sized_joints(problem, catalogue: Catalogue) -> list:
    """The 0-based indices of the joints a catalogue sizes (one-line ProblemError for a name or
    index the robot does not have)."""
    if catalogue.joints is None:
        return list(range(problem.n))
    names = list(problem.robot.names)
    out = []
    for item in catalogue.joints:
        if isinstance(item, int) and 0 <= item < problem.n:
            out.append(item)
        elif isinstance(item, str) and item in names:
            out.append(names.index(item))
        else:
            known = ", ".join(n for n in names if n) or f"0 .. {problem.n - 1}"
            raise ProblemError(f"{catalogue.source}: joints: not a joint of the problem ({known}) (got {item!r})")
    return sorted(set(out))


def with_drives(problem, drives: Mapping):
    """The problem with the drives of some joints replaced: ``drives`` maps a joint index to
    ``(motor, gear)`` (the joint keeps its spring damping and torque cap)."""
    data = problem.to_dict()
    for i, (motor, gear) in drives.items():
        old = problem.robot.joints[i].drive
        table = {"motor": plain(motor)}
        if gear is not None:
            table["gear"] = plain(gear)
        if old.damping:
            table["damping"] = old.damping
        if old.torque_limit is not None:
            table["torque_limit"] = old.torque_limit
        if problem.robot.urdf is None:
            data["robot"]["joints"][i]["drive"] = table
        else:
            data["robot"].setdefault("drives", {})[problem.robot.joints[i].name] = table
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ProblemWarning)  # the problem warned of its own values already
        return problem_from_dict(data, source=problem.source)


def pair_limits(problem, catalogue: Catalogue, joints, deadline: float | None = None) -> list:
    """Every pair's payload limit on every joint to size, on the prescribed path tracked exactly.

    The path is sampled as the pointwise algorithm samples it (``solver.nodes`` uniform
    samples; for collocation the ``2 nodes + 1`` points of a Hermite-Simpson mesh) and
    its motors follow the problem's inverse model (pointwise) or the flatness inverse
    (collocation, as exact tracking; the rigid inverse where spring damping breaks it).

    Before each pair: ``KeyboardInterrupt`` after a Ctrl-C (:func:`dlcc.budget.catch_interrupt`)
    and :class:`dlcc.budget.TimeLimit` past ``deadline`` (``time.perf_counter()``, s).

    Returns
    -------
    list of dict
        One per pair and joint: ``joint``, ``motor``, ``gear`` (names, ``gear`` None),
        ``mass_kg`` and ``limit_kg`` (``inf``: the payload does not load that joint).
    """
    rows = []
    for motor, gear in catalogue.pairs():
        raise_if_interrupted()
        if deadline is not None and time.perf_counter() > deadline:
            raise TimeLimit("rating the catalogue's pairs")
        try:
            variant = with_drives(problem, {i: (motor.part, None if gear is None else gear.part) for i in joints})
        except ProblemError as exc:
            raise ProblemError(
                f"{catalogue.source}: motor {motor.name}{'' if gear is None else ' with gear ' + gear.name}: {exc}"
            ) from None
        model = build_model(variant)
        path = build_path(variant, model)
        duration = float(path.duration)
        count = int(problem.solver.nodes) if problem.solver.method == "pointwise" else 2 * int(problem.solver.nodes) + 1
        t = np.linspace(0.0, duration, count)
        samples = path.evaluate(t)
        if problem.solver.method == "pointwise":
            inverse = problem.solver.inverse_model
        else:
            inverse = "elastic" if model.ne and is_flat(model) else "rigid"
        motion = motor_motion(model, samples, (0.0, 1.0), inverse)
        limits = joint_limits(
            model,
            samples,
            sample_weights(t),
            motion,
            (0.0, 1.0),
            path.evaluate(duration)[0],
            duration,
            variant.trajectory.cycle,
        )
        mass = motor.mass + (gear.mass if gear is not None else 0.0)
        for i in joints:
            rows.append(
                {
                    "joint": int(i),
                    "motor": motor.name,
                    "gear": None if gear is None else gear.name,
                    "mass_kg": mass,
                    "limit_kg": float(limits[i]),
                }
            )
    return rows


def choose(problem, catalogue: Catalogue, payload: float, deadline: float | None = None) -> tuple:
    """The lightest pair per joint whose limit carries ``payload`` kg (:func:`pair_limits`,
    with its ``deadline``).

    Returns
    -------
    choice : dict
        Joint index -> its row of :func:`pair_limits` (the lightest carrying pair; of
        equal masses the one with the higher limit).
    rows : list of dict
        Every pair's row, each with ``carries``.
    missing : list of str
        One line per joint that no pair carries, naming the joint and its best pair.
    """
    joints = sized_joints(problem, catalogue)
    rows = pair_limits(problem, catalogue, joints, deadline)
    choice, missing = {}, []
    for row in rows:
        row["carries"] = row["limit_kg"] >= payload
    for i in joints:
        own = [r for r in rows if r["joint"] == i]
        carrying = sorted((r for r in own if r["carries"]), key=lambda r: (r["mass_kg"], -r["limit_kg"]))
        if carrying:
            choice[i] = carrying[0]
            continue
        best = max(own, key=lambda r: r["limit_kg"])
        gear = f" + gear {best['gear']}" if best["gear"] else ""
        missing.append(
            f"{joint_label(problem, i)}: no pair of the catalogue carries {payload:g} kg (the best, "
            f"motor {best['motor']}{gear}, carries {max(best['limit_kg'], 0.0):.6g} kg on the path)"
        )
    return choice, rows, missing
