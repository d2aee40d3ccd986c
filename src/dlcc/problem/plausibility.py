"""Unit slips: accepted values that are probably in the wrong unit (one warning each).

Every check here is a :class:`~dlcc.problem.ProblemWarning` of one line naming
the key path and the value, never an error: the value may be meant.

* **Angles beyond 2 pi** (degrees suspected): ``alpha``, the constant
  ``theta`` of a prismatic joint, the ``offset`` and the ``limits`` of a
  revolute joint (not the limits a URDF file gives, often +-2 pi written to
  11 digits), ``robot.base.rpy``, and the revolute entries of a
  joint-space ``trajectory.start`` / ``goal`` and of ``trajectory.ik_seed``.
* **R_p comparable to the arm's reach**: ``constraints.deflection`` larger
  than ``RP_REACH_FRACTION`` (a quarter) of :func:`arm_reach` (millimetres
  suspected).
* **A length in the tip frame longer than the arm**: ``payload.tool`` (and any
  other tip-frame point or dimension handed to :func:`check_tip_lengths`) whose
  norm exceeds ``TIP_REACH_FRACTION`` (once) the arm's reach without the tool,
  :func:`arm_reach` with no payload (millimetres suspected: 150 mm written as
  150 is a 150 m tool on a 1 m arm). A real tool, gripper or part is shorter
  than the arm that carries it; the bound is the arm's own reach, not the reach
  with the tool, which the slipped length itself would inflate. Skipped, as the
  R_p rule, when a prismatic stroke is unknown.
* **A link's mass or inertia far outside what its size suggests.** The size
  of link ``i`` is ``L_i = max(|a_i| + |d_i| + s_i, |com_i|, reach / 10)``
  (``s_i`` the stroke of a prismatic joint, see :func:`arm_reach`; the floor
  of a tenth of the reach covers wrist links whose frames coincide). Two
  bounds follow from "the link's material lies within ``2 L_i`` of its
  centre of mass" (twice its size, a factor 2 of margin): every principal
  moment about the centre of mass is at most
  ``mass (2 L_i)^2`` (a moment is a mass-weighted squared distance from an
  axis through the centre of mass), and the mass is at most that of a solid
  steel cube of edge ``2 L_i``, ``STEEL_DENSITY (2 L_i)^3``. An inertia
  above the first bound suggests kg mm^2 or g m^2 for kg m^2; a mass above
  the second, grams for kilograms. A massless link with an inertia is
  accepted silently (tables such as Corke's PUMA 560 lump the rotating
  parts' inertia into a massless first link).
* **Tip lengths beyond the arm's reach** (millimetres suspected): the tool
  point, the tool's and the payload's centres of mass and the payload's
  shape dimensions longer than the arm's reach without the tool
  (:func:`check_tip_lengths`).
* **A tool or payload inertia too large for its size** (g cm^2 or kgf cm s^2
  suspected; :func:`check_load_inertias`).
"""

from __future__ import annotations

import math

import numpy as np

from dlcc.model.load import payload_inertia_per_kg
from dlcc.problem.schema import Constraints, Payload, Robot, Tool, Trajectory

TWO_PI = 2.0 * math.pi
RP_REACH_FRACTION = 0.25
"""R_p above this fraction of the arm's reach is reported, -."""
TIP_REACH_FRACTION = 1.0
"""A tip-frame length above this fraction of the arm's reach without the tool is reported, -."""
STEEL_DENSITY = 8000.0
"""Density of the densest common structural material, kg/m^3."""
LINK_SIZE_FLOOR = 0.1
"""Smallest link size, as a fraction of the arm's reach, -."""
TOOL_SIZE_FLOOR = 0.05
"""Smallest size of a tool, m (an adapter plate at the flange)."""


def joint_strokes(robot: Robot, trajectory: Trajectory | None = None) -> list[float | None]:
    """Largest ``|q_i + offset_i|`` of each prismatic joint, m (0 for revolute joints).

    Parameters
    ----------
    robot : Robot
    trajectory : Trajectory, optional
        A joint-space ``start`` / ``goal`` bounds a stroke that has no limits.

    Returns
    -------
    list of float or None
        Per joint; ``None`` for a prismatic joint whose travel is unknown
        (no limits and no joint-space start and goal).
    """
    strokes: list[float | None] = []
    for i, joint in enumerate(robot.joints):
        if joint.type != "prismatic":
            strokes.append(0.0)
            continue
        values = list(joint.limits) if joint.limits is not None else []
        if trajectory is not None and trajectory.space == "joint":
            values += [pose[i] for pose in (trajectory.start, trajectory.goal) if pose is not None]
        strokes.append(max(abs(v + joint.offset) for v in values) if values else None)
    return strokes


def arm_reach(
    robot: Robot, payload: Payload | None = None, trajectory: Trajectory | None = None
) -> tuple[float, list[int]]:
    """Upper bound on the tool's distance from the base, m.

    ``reach = sum_i (|a_i| + |d_i| + s_i) + |tool|`` with ``s_i`` the stroke
    of a prismatic joint (:func:`joint_strokes`): each DH transform moves the
    next frame by at most that much and rotations keep lengths. For a URDF
    robot the DH lengths are the lengths of the joint placements (from the
    root link, the fixed joints folded in) and of the tip's placement.

    Parameters
    ----------
    robot : Robot
    payload : Payload, optional
        Its ``tool`` point (m, frame n) is added.
    trajectory : Trajectory, optional
        Bounds the stroke of prismatic joints without limits.

    Returns
    -------
    reach : float
        m; a lower bound when ``unknown`` is not empty.
    unknown : list of int
        Prismatic joints whose stroke is unknown (counted as 0).
    """
    strokes = joint_strokes(robot, trajectory)
    if robot.description is not None:
        chain = robot.description.chain
        lengths = [float(np.linalg.norm(j.fixed[:3, 3])) for j in chain.joints]
        lengths[0] = float(np.linalg.norm(chain.joints[0].fixed[:3, 3] - np.asarray(robot.base_xyz)))
        reach = sum(lengths) + sum(s or 0.0 for s in strokes) + float(np.linalg.norm(chain.tip[:3, 3]))
    else:
        reach = sum(abs(j.a) + abs(j.d) + (s or 0.0) for j, s in zip(robot.joints, strokes))
    if payload is not None:
        reach += math.sqrt(sum(v * v for v in payload.tool))
    return reach, [i for i, s in enumerate(strokes) if s is None]


def reach_terms(robot: Robot, tool: bool = True) -> str:
    """What :func:`arm_reach` adds up, for messages (``tool``: with ``|tool|``)."""
    if robot.description is not None:
        terms = "sum of the joint and tip placement lengths, prismatic strokes"
    else:
        terms = "sum of |a|, |d|, prismatic strokes"
    return terms + " and |tool|" if tool else terms


def check_units(
    reader, robot: Robot, payload: Payload, trajectory: Trajectory, constraints: Constraints, tool: Tool | None = None
) -> None:
    """Warn (``reader.warn``, one line each) about values probably in the wrong unit.

    Parameters
    ----------
    reader : dlcc.problem.tables._Reader
        Names the file in each warning.
    robot, payload, trajectory, constraints
        The validated sections.
    tool : Tool, optional
        The validated ``[tool]`` section.
    """
    _check_angles(reader, robot, trajectory)
    if any(abs(v) > TWO_PI * (1.0 + 1e-9) for v in payload.rpy):
        reader.warn("payload.rpy", "beyond 2 pi: angles are in rad (degrees meant?)", list(payload.rpy))
    bare, bare_unknown = arm_reach(robot, None, trajectory)
    if not bare_unknown and bare > 0:
        check_tip_lengths(reader, robot, bare, tip_lengths(tool, payload))
        check_load_inertias(reader, bare, tool, payload)
    reach, unknown = arm_reach(robot, payload, trajectory)
    r_p = constraints.deflection
    if not unknown and reach > 0 and r_p > RP_REACH_FRACTION * reach:
        reader.warn(
            "constraints.deflection",
            f"R_p is {r_p / reach:.3g} of the arm's reach {reach:.4g} m "
            f"({reach_terms(robot)}); R_p is in m (millimetres meant?)",
            r_p,
        )
    _check_links(reader, robot, reach)


def check_tip_lengths(reader, robot: Robot, reach: float | None, lengths) -> None:
    """Warn (``reader.warn``, one line each) about tip-frame lengths longer than the arm.

    A point or dimension in the tip frame (the tool offset, a centre of
    gravity, a tool centre point, a shape's size) belongs to a body the arm
    carries: a norm above ``TIP_REACH_FRACTION * reach`` is reported as
    probably written in millimetres.

    Parameters
    ----------
    reader : dlcc.problem.tables._Reader
        Names the file in each warning.
    robot : Robot
        For the message's account of the reach.
    reach : float or None
        The arm's reach without the tool, m (:func:`arm_reach` without a
        payload); None or 0 skips the check (a prismatic stroke is unknown).
    lengths : mapping of str to sequence of float
        Key path -> 3-vector, m (e.g. ``{"payload.tool": payload.tool}``).
    """
    if not reach or reach <= 0:
        return
    for key, value in lengths.items():
        if value is None:
            continue
        norm = math.sqrt(sum(float(v) ** 2 for v in value))
        if norm > TIP_REACH_FRACTION * reach:
            reader.warn(
                key,
                f"|{key}| = {norm:.4g} m is {norm / reach:.3g} times the arm's reach "
                f"without the tool, {reach:.4g} m ({reach_terms(robot, tool=False)}); "
                "lengths in the tip frame are in m (millimetres meant?)",
                list(value),
            )


def _check_angles(reader, robot: Robot, trajectory: Trajectory) -> None:
    def beyond(value: float) -> bool:
        return abs(value) > TWO_PI * (1.0 + 1e-9)

    hint = "beyond 2 pi: angles are in rad (degrees meant?)"
    for key, value in (("robot.base.rpy", robot.base_rpy),):
        if any(beyond(v) for v in value):
            reader.warn(key, hint, list(value))
    for i, joint in enumerate(robot.joints):
        path = f"robot.joints[{i}]"
        angles = [("alpha", joint.alpha)]
        if joint.type == "prismatic":
            angles.append(("theta", joint.theta))
        else:
            angles.append(("offset", joint.offset))
        for key, value in angles:
            if beyond(value):
                reader.warn(f"{path}.{key}", hint, value)
        if (
            robot.urdf is None
            and joint.type == "revolute"
            and joint.limits is not None
            and any(map(beyond, joint.limits))
        ):
            reader.warn(f"{path}.limits", hint, list(joint.limits))
    revolute = [i for i, joint in enumerate(robot.joints) if joint.type == "revolute"]
    keys = ("start", "goal", "ik_seed") if trajectory.space == "joint" else ("ik_seed",)
    for key in keys:
        pose = getattr(trajectory, key)
        if pose is not None and any(beyond(pose[i]) for i in revolute):
            reader.warn(f"trajectory.{key}", hint + " (revolute entries)", list(pose))


def _check_links(reader, robot: Robot, reach: float) -> None:
    strokes = joint_strokes(robot)
    for i, (joint, stroke) in enumerate(zip(robot.joints, strokes)):
        link = joint.link
        if link.mass <= 0:
            continue
        size = max(
            abs(joint.a) + abs(joint.d) + (stroke or 0.0),
            math.sqrt(sum(v * v for v in link.com)),
            LINK_SIZE_FLOOR * reach,
        )
        size = min(size, 1e100)  # absurd sizes would overflow size ** 3
        if size <= 0:
            continue
        span = 2.0 * size
        ixx, iyy, izz, ixy, ixz, iyz = link.inertia
        moments = np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))
        bound = link.mass * span**2
        if moments[-1] > bound:
            reader.warn(
                f"robot.joints[{i}].link.inertia",
                f"a principal moment of {moments[-1]:.4g} kg m^2 exceeds mass * (2 L)^2 = "
                f"{bound:.4g} kg m^2 for a link of size L = {size:.4g} m (kg mm^2 or "
                "g m^2 meant?)",
                list(link.inertia),
            )
        heaviest = STEEL_DENSITY * span**3
        if link.mass > heaviest:
            reader.warn(
                f"robot.joints[{i}].link.mass",
                f"heavier than a solid steel cube of edge 2 L = {span:.4g} m "
                f"({heaviest:.4g} kg) for a link of size L = {size:.4g} m (grams meant?)",
                link.mass,
            )


def tip_lengths(tool: Tool | None, payload: Payload) -> dict:
    """The lengths a problem states in the tip frame: key path -> 3-vector, m.

    ``tool.tcp``, ``tool.cog`` (when the tool has a mass) and ``payload.cog``
    (when it is not the tool point, its default); for a file in the old form
    (no ``[tool]``, the payload at its tool point) ``payload.tool`` alone. The
    payload's shape dimensions are padded to 3.
    """
    tcp = tuple(payload.tool)
    cog = tcp if payload.cog is None else tuple(payload.cog)
    old = tool is None or (tool == Tool(tcp=tcp))
    lengths = {"payload.tool" if old else "tool.tcp": tcp}
    if cog != tcp:
        lengths["payload.cog"] = cog
    if tool is not None and tool.mass > 0:
        lengths["tool.cog"] = tuple(tool.cog)
    if payload.shape is not None:
        kind, dimensions = payload.shape
        lengths[f"payload.shape.{kind}"] = tuple(dimensions) + (0.0,) * (3 - len(dimensions))
    return lengths


def check_load_inertias(reader, reach: float, tool: Tool | None, payload: Payload) -> None:
    """Warn about a tool or payload inertia too large for the body's size.

    A body whose material lies within ``L`` of its centre of mass has no
    principal moment above ``mass L^2`` (a moment is a mass-weighted squared
    distance from an axis through the centre of mass). For the tool ``L`` is
    the larger of ``|cog|`` and ``|tcp - cog|`` (it spans the flange to the
    tool point), at least :data:`TOOL_SIZE_FLOOR`; an inertia above ``mass
    L^2`` suggests g cm^2 (1e-7 kg m^2) or kgf cm s^2 (0.0981 kg m^2) for
    kg m^2. The payload's inertia per kg (m^2) is compared with the square
    of the arm's reach ``reach`` (m): a part whose radius of gyration exceeds
    the arm suggests cm^2 or mm^2, or a radius of gyration in mm.
    """
    if tool is not None and tool.mass > 0 and any(tool.inertia):
        cog, tcp = np.asarray(tool.cog, dtype=float), np.asarray(tool.tcp, dtype=float)
        size = max(float(np.linalg.norm(cog)), float(np.linalg.norm(tcp - cog)), TOOL_SIZE_FLOOR)
        ixx, iyy, izz, ixy, ixz, iyz = tool.inertia
        largest = float(np.linalg.eigvalsh(np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]]))[-1])
        bound = tool.mass * size**2
        if largest > bound:
            reader.warn(
                "tool.inertia",
                f"a principal moment of {largest:.4g} kg m^2 exceeds mass * L^2 = {bound:.4g} "
                f"kg m^2 for a tool of size L = {size:.4g} m (the larger of |cog| and "
                "|tcp - cog|); inertia is in kg m^2 (g cm^2 or kgf cm s^2 meant?)",
                list(tool.inertia),
            )
    if payload.shape is not None:
        return  # a shape's dimensions are checked as lengths
    largest = float(np.linalg.eigvalsh(payload_inertia_per_kg(payload))[-1])
    if largest > reach**2:
        if payload.inertia_per_kg is not None:
            key, value = "payload.inertia_per_kg", list(payload.inertia_per_kg)
        else:
            key, value = "payload.radius_of_gyration", payload.radius_of_gyration
        reader.warn(
            key,
            f"a radius of gyration of {math.sqrt(largest):.4g} m, more than the arm's "
            f"reach {reach:.4g} m; the inertia per kg is in m^2 and a radius of gyration "
            "in m (cm^2, mm^2 or mm meant?)",
            value,
        )
