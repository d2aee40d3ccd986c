"""Load data at the tip (DESIGN section 11): the fixed tool and the payload as a rigid body.

Robot vendors state a load as mass, centre of mass and inertia about it, and
keep the fixed tool (gripper, adapter) apart from the part it grips. Both hang
from the tip frame (DH frame ``n``, or the URDF ``robot.tip`` link):

* the **tool** is a constant body: mass ``m_t`` (kg), centre of mass ``c_t``
  (m, tip frame) and inertia ``I_t`` about it (kg m^2, tip axes);
* the **payload** of mass ``m`` (kg, the DLCC) has its centre of mass at
  ``c`` (m, tip frame) and the inertia ``m R I_1 R^T`` about it, with ``I_1``
  the inertia per kg of its shape in the shape's own axes (m^2) and
  ``R = Rz(yaw) Ry(pitch) Rx(roll)`` those axes in the tip frame.

Both enter the last link's body as (mass, first moment, inertia about the body
origin): the tool as a constant, the payload as ``m`` times a body of 1 kg, so
every dynamic quantity stays exactly affine in ``m``.

Inertia per kg of the uniform solids (shape axes, about the centre):

* box of edges ``a, b, c`` along x, y, z:
  ``diag(b^2 + c^2, a^2 + c^2, a^2 + b^2) / 12``;
* cylinder of radius ``r`` and length ``L`` along z:
  ``diag((3 r^2 + L^2) / 12, (3 r^2 + L^2) / 12, r^2 / 2)``;
* sphere of radius ``r``: ``(2 / 5) r^2 I``.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from dlcc.model.chain import Body, inertia_matrix, rpy_rotation

SHAPES = {"box": 3, "cylinder": 2, "sphere": 1}
"""Uniform solids and the number of dimensions (m) each takes."""


def shape_inertia_per_kg(kind: str, dimensions) -> np.ndarray:
    """Inertia per kg of a uniform solid about its centre, in its own axes, m^2 (3, 3).

    Parameters
    ----------
    kind : {"box", "cylinder", "sphere"}
    dimensions : sequence of float
        Box: edges ``(a, b, c)`` along x, y, z; cylinder: ``(radius, length)``,
        axis z; sphere: ``(radius,)``; all in m.
    """
    d = [float(v) for v in dimensions]
    if kind == "box":
        a, b, c = d
        return np.diag([b * b + c * c, a * a + c * c, a * a + b * b]) / 12.0
    if kind == "cylinder":
        r, length = d
        across = (3.0 * r * r + length * length) / 12.0
        return np.diag([across, across, 0.5 * r * r])
    if kind == "sphere":
        (r,) = d
        return 0.4 * r * r * np.eye(3)
    raise ValueError(f"unknown shape {kind!r} (box, cylinder or sphere)")


def is_isotropic(inertia: np.ndarray) -> bool:
    """True when ``inertia`` is a multiple of the identity (the same in every axes)."""
    inertia = np.asarray(inertia, dtype=float)
    return bool(np.all(inertia == inertia[0, 0] * np.eye(3)))


def rotated(inertia: np.ndarray, rotation: np.ndarray) -> np.ndarray:
    """``R I R^T``: an inertia given in axes ``R`` expressed in the frame of ``R``.

    An isotropic inertia is returned unchanged (it is the same in every axes,
    and so stays bit for bit what it was).
    """
    inertia = np.asarray(inertia, dtype=float)
    if is_isotropic(inertia):
        return inertia
    return rotation @ inertia @ rotation.T


def payload_inertia_per_kg(payload) -> np.ndarray:
    """The payload's inertia per kg about its centre of mass, tip axes, m^2 (3, 3).

    Parameters
    ----------
    payload : dlcc.problem.Payload
        ``shape`` (``(kind, dimensions)``), else ``inertia_per_kg``
        (``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` per kg in the axes ``rpy``
        gives, m^2), else ``radius_of_gyration`` (``r^2 I``, m); ``rpy``
        (rad) turns the first two into the tip axes.
    """
    rotation = rpy_rotation(getattr(payload, "rpy", (0.0, 0.0, 0.0)))
    shape = getattr(payload, "shape", None)
    per_kg = getattr(payload, "inertia_per_kg", None)
    if shape is not None:
        return rotated(shape_inertia_per_kg(*shape), rotation)
    if per_kg is not None:
        return rotated(inertia_matrix(per_kg), rotation)
    return float(payload.radius_of_gyration) ** 2 * np.eye(3)


@dataclass(frozen=True)
class TipLoad:
    """What the tip frame carries: the tool point, the tool body, the payload per kg.

    Attributes
    ----------
    tcp : numpy.ndarray (3,)
        The tool centre point, m, tip frame: the point the path and the cube
        refer to.
    tool_mass : float
        kg.
    tool_cog : numpy.ndarray (3,)
        m, tip frame.
    tool_inertia : numpy.ndarray (3, 3)
        About ``tool_cog``, tip axes, kg m^2.
    payload_cog : numpy.ndarray (3,)
        m, tip frame.
    payload_inertia_per_kg : numpy.ndarray (3, 3)
        About ``payload_cog``, tip axes, m^2 (kg m^2 per kg of payload).
    """

    tcp: np.ndarray
    tool_mass: float
    tool_cog: np.ndarray
    tool_inertia: np.ndarray
    payload_cog: np.ndarray
    payload_inertia_per_kg: np.ndarray

    @property
    def has_tool(self) -> bool:
        """True when the tool has a mass or an inertia."""
        return self.tool_mass != 0.0 or bool(np.any(self.tool_inertia != 0.0))

    def tool_body(self, tip: np.ndarray) -> Body:
        """The tool as a constant :class:`~dlcc.model.chain.Body` of the last link.

        ``tip`` (4, 4) maps the tip frame into the last link's body frame
        (``Chain.tip``): the centre of mass becomes ``R c_t + p`` and the
        inertia ``R I_t R^T``.
        """
        rotation = tip[:3, :3]
        com = (tip @ np.append(self.tool_cog, 1.0))[:3]
        return Body.from_com(self.tool_mass, com, rotated(self.tool_inertia, rotation))

    def payload_body(self, tip: np.ndarray) -> Body:
        """One kg of payload as a :class:`~dlcc.model.chain.Body` of the last link.

        First moment ``c`` (the centre of mass in the body frame, m) and
        inertia about the body origin ``|c|^2 I + R I_1 R^T - c c^T`` (m^2;
        parallel axes). Written in this order, a payload with a radius of
        gyration ``r`` gives ``(r^2 + |c|^2) I - c c^T`` bit for bit.
        """
        c = (tip @ np.append(self.payload_cog, 1.0))[:3]
        inertia = rotated(self.payload_inertia_per_kg, tip[:3, :3])
        return Body(1.0, c, (c @ c) * np.eye(3) + inertia - np.outer(c, c))


def tip_load(payload, tool=None) -> TipLoad:
    """The :class:`TipLoad` of a problem's ``[tool]`` and ``[payload]``.

    Parameters
    ----------
    payload : dlcc.problem.Payload
        ``cog`` (m, tip frame; ``None``: at the tool point) and the inertia
        per kg (:func:`payload_inertia_per_kg`).
    tool : dlcc.problem.Tool, optional
        ``tcp``, ``mass``, ``cog`` and ``inertia``; ``None``: no tool, the
        tool point is ``payload.tool`` (the old form of a problem file).
    """
    if tool is None:
        tcp = np.asarray(payload.tool if payload.tool is not None else (0.0, 0.0, 0.0), dtype=float)
        mass, cog, inertia = 0.0, np.zeros(3), np.zeros((3, 3))
    else:
        tcp = np.asarray(tool.tcp, dtype=float)
        mass, cog, inertia = float(tool.mass), np.asarray(tool.cog, dtype=float), inertia_matrix(tool.inertia)
    payload_cog = tcp if getattr(payload, "cog", None) is None else np.asarray(payload.cog, dtype=float)
    return TipLoad(
        tcp=tcp,
        tool_mass=mass,
        tool_cog=cog,
        tool_inertia=inertia,
        payload_cog=payload_cog,
        payload_inertia_per_kg=payload_inertia_per_kg(payload),
    )


def point_load(tool_point, radius_of_gyration: float = 0.0) -> TipLoad:
    """A payload point at ``tool_point`` (m, tip frame) with inertia ``m r^2 I``, no tool."""
    tcp = np.asarray(tool_point, dtype=float)
    return TipLoad(
        tcp=tcp,
        tool_mass=0.0,
        tool_cog=np.zeros(3),
        tool_inertia=np.zeros((3, 3)),
        payload_cog=tcp,
        payload_inertia_per_kg=float(radius_of_gyration) ** 2 * np.eye(3),
    )


def describe_load(tool, payload) -> str:
    """One line on what the tip carries (``dlcc check``): the tool point, the tool, the payload.

    ``tool`` and ``payload`` are the problem's sections (:func:`tip_load`);
    lengths in m, angles in rad, all in the tip frame.
    """

    def vector(values) -> str:
        return "[" + ", ".join(f"{v:g}" for v in values) + "]"

    text = f"tool point {vector(tool.tcp)} m"
    if tool.mass or any(tool.inertia):
        text += f", tool {tool.mass:g} kg at {vector(tool.cog)} m"
    cog = payload.cog if payload.cog is not None else tool.tcp
    text += f"; payload cog {vector(cog)} m"
    if payload.shape is not None:
        kind, dimensions = payload.shape
        text += f", a {kind} {' x '.join(f'{d:g}' for d in dimensions)} m"
    elif payload.inertia_per_kg is not None:
        text += f", inertia per kg {vector(payload.inertia_per_kg)} m^2"
    elif payload.radius_of_gyration:
        text += f", radius of gyration {payload.radius_of_gyration:g} m"
    else:
        text += ", a point mass"
    if (payload.shape is not None or payload.inertia_per_kg is not None) and any(payload.rpy):
        text += f" turned by rpy {vector(payload.rpy)} rad"
    return text + " (tip frame)"
