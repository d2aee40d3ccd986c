"""Kinematic chain: (fixed transform, joint axis, type) per joint.

Standard DH (``A_i = Rz(theta_i) Tz(d_i) Tx(a_i) Rx(alpha_i)``) is one front end.
Joint ``i`` moves about (or along) the z axis of frame ``i-1``, so the *body
frame* ``B_i`` of link ``i`` is placed right after the joint motion:

    B_i = B_{i-1} F_i J_i(q_i),     frame_i = B_i G_i,

with ``F_1`` the base transform, ``F_i = G_{i-1}`` and ``G_i`` the constant part
of ``A_i`` (``Tz(d) Tx(a) Rx(alpha)`` for a revolute joint, ``Rz(theta) Tx(a)
Rx(alpha)`` for a prismatic one; ``Rz`` and ``Tz`` commute). A URDF file maps
onto the same structure (``F_i`` = joint origin, axis = joint axis).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


def rot_x(angle: float) -> np.ndarray:
    """Rotation about x by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


def rot_y(angle: float) -> np.ndarray:
    """Rotation about y by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, 0.0, s], [0.0, 1.0, 0.0], [-s, 0.0, c]])


def rot_z(angle: float) -> np.ndarray:
    """Rotation about z by ``angle`` rad."""
    c, s = np.cos(angle), np.sin(angle)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def homogeneous(rotation: np.ndarray, translation) -> np.ndarray:
    """4x4 homogeneous transform from a rotation and a translation (m)."""
    out = np.eye(4)
    out[:3, :3] = rotation
    out[:3, 3] = np.asarray(translation, dtype=float)
    return out


def rpy_rotation(rpy) -> np.ndarray:
    """``Rz(yaw) Ry(pitch) Rx(roll)`` for ``rpy = (roll, pitch, yaw)`` in rad."""
    roll, pitch, yaw = rpy
    return rot_z(yaw) @ rot_y(pitch) @ rot_x(roll)


@dataclass(frozen=True)
class Body:
    """Inertia of one body about its body-frame origin (linear in the mass).

    Attributes
    ----------
    mass : float
        kg.
    first_moment : numpy.ndarray (3,)
        ``mass * com`` in the body frame, kg m.
    inertia_origin : numpy.ndarray (3, 3)
        Rotational inertia about the body-frame origin, kg m^2.
    """

    mass: float
    first_moment: np.ndarray
    inertia_origin: np.ndarray

    @classmethod
    def from_com(cls, mass: float, com, inertia_com: np.ndarray) -> "Body":
        """Body from mass (kg), centre of mass (m) and inertia about it (kg m^2)."""
        c = np.asarray(com, dtype=float)
        i_o = np.asarray(inertia_com, dtype=float) + mass * (c @ c * np.eye(3) - np.outer(c, c))
        return cls(float(mass), mass * c, i_o)


@dataclass(frozen=True)
class ChainJoint:
    """One joint of the chain.

    Attributes
    ----------
    fixed : numpy.ndarray (4, 4)
        Transform from the parent body frame to the joint frame.
    axis : numpy.ndarray (3,)
        Unit joint axis in the joint (= body) frame.
    kind : str
        ``"revolute"`` or ``"prismatic"``.
    offset : float
        Added to the joint variable, rad or m.
    body : Body
        Link inertia in the body frame.
    """

    fixed: np.ndarray
    axis: np.ndarray
    kind: str
    offset: float
    body: Body


@dataclass(frozen=True)
class Chain:
    """Serial chain plus the transform from the last body frame to frame n.

    Attributes
    ----------
    joints : tuple of ChainJoint
    tip : numpy.ndarray (4, 4)
        From the body frame of the last link to the last DH frame ``n``.
    frame_offsets : tuple of numpy.ndarray (4, 4)
        ``G_i``: from body frame ``B_i`` to DH frame ``i``.
    """

    joints: tuple
    tip: np.ndarray
    frame_offsets: tuple

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)


def inertia_matrix(inertia) -> np.ndarray:
    """3x3 inertia from ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)``, kg m^2."""
    ixx, iyy, izz, ixy, ixz, iyz = (float(v) for v in inertia)
    return np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])


def chain_from_dh(robot) -> Chain:
    """Build the chain of a :class:`dlcc.problem.Robot` given in standard DH.

    Link inertial data given in DH frame ``i`` are moved to body frame ``B_i``
    through ``G_i``.
    """
    base = homogeneous(rpy_rotation(robot.base_rpy), robot.base_xyz)
    joints = []
    offsets = []
    previous = base
    z_axis = np.array([0.0, 0.0, 1.0])
    for joint in robot.joints:
        if joint.type == "revolute":
            g = homogeneous(np.eye(3), [0.0, 0.0, joint.d]) @ homogeneous(np.eye(3), [joint.a, 0.0, 0.0])
        else:
            g = homogeneous(rot_z(joint.theta), [0.0, 0.0, joint.d]) @ homogeneous(np.eye(3), [joint.a, 0.0, 0.0])
        g = g @ homogeneous(rot_x(joint.alpha), [0.0, 0.0, 0.0])
        rot, trans = g[:3, :3], g[:3, 3]
        com_body = rot @ np.asarray(joint.link.com, dtype=float) + trans
        inertia_body = rot @ inertia_matrix(joint.link.inertia) @ rot.T
        body = Body.from_com(joint.link.mass, com_body, inertia_body)
        joints.append(ChainJoint(previous, z_axis, joint.type, float(joint.offset), body))
        offsets.append(g)
        previous = g
    return Chain(tuple(joints), offsets[-1], tuple(offsets))
