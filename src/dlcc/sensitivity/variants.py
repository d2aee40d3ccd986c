"""Problem variants with one parameter moved, for the sensitivity report's differences.

:func:`variant` is the problem, model and path with one key path moved (models cached
apart from :func:`dlcc.model.build_model`, so a report never evicts the solver's
model), :func:`step_of` the difference step of a parameter and
:func:`invalid_variant` the note of a moved value that is not a valid problem.
"""

from __future__ import annotations

import dataclasses
import warnings
from collections import OrderedDict

from dlcc.model import model_from_robot
from dlcc.model.drives import EQUIVALENT_FIELDS
from dlcc.problem import ProblemWarning
from dlcc.problem.schema import trusted_sections
from dlcc.sensitivity.parameters import field_of
from dlcc.trajectory import build_path

CENTRAL_STEP = 1e-5  # relative step of the central differences (smooth parameters)
AFFINE_STEP = 1e-3  # relative step (floor: 1e-3 units) for the affine parameters
# the dynamics (residual, inverse models, holding torques) are affine in these
AFFINE_FIELDS = ("rotor_inertia", "friction", "damping", "mass")
# these change the path (forward or inverse kinematics, timing), the others only the dynamics
KINEMATIC_PREFIXES = ("payload.tool", "tool.tcp", "trajectory.")

MODEL_CACHE: OrderedDict = OrderedDict()  # also dlcc.sensitivity._MODEL_CACHE, as the benchmark clears it
_VARIANT_CACHE: OrderedDict = OrderedDict()
_MODEL_CACHE_SIZE = 256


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
    model = MODEL_CACHE.get(model_key)
    if model is None:
        model = model_from_robot(other.robot, other.gravity, other.payload, other.source, other.tool)
        MODEL_CACHE[model_key] = model
        while len(MODEL_CACHE) > _MODEL_CACHE_SIZE:
            MODEL_CACHE.popitem(last=False)
    else:
        MODEL_CACHE.move_to_end(model_key)
    path = build_path(other, model) if key.startswith(KINEMATIC_PREFIXES) else None
    return other, model, path


def _inner_drive_field(problem, key: str):
    """``(joint, field)`` when ``key`` is a joint-side field of a drive from data sheets (a
    solver's key, not the problem's: :func:`dlcc.sensitivity.parameters.parameters` with ``report=False``), else None."""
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
    model = MODEL_CACHE.get(model_key)
    if model is None:
        model = MODEL_CACHE[model_key] = model_from_robot(
            robot, problem.gravity, problem.payload, problem.source, problem.tool
        )
        while len(MODEL_CACHE) > _MODEL_CACHE_SIZE:
            MODEL_CACHE.popitem(last=False)
    return model


def invalid_variant(key: str, exc: Exception) -> str:
    """The note of a parameter whose moved value makes the problem invalid (e.g. a tool
    offset that puts a task-space path out of reach)."""
    return f"{key} moved by a step is not a valid problem: {' '.join(str(exc).split())}"
