"""Shared fixtures: test robots and an independent numeric Pinocchio oracle.

The robot factories are exposed as fixtures that return the factory function,
so a test asks for ``planar_robot`` and calls ``planar_robot(3, elastic=True)``.

``pinocchio_model`` builds a numeric Pinocchio model **directly from the DH
table** (it does not use :mod:`dlcc.model.chain`): joint ``i`` is a
``JointModelRZ`` / ``JointModelPZ`` placed at DH frame ``i-1``, link ``i`` is
attached at DH frame ``i`` (the constant part of ``A_i``), and the payload is
an extra body at the tool point.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import pytest

from dlcc.problem import Drive, Joint, Link, Payload, Robot

MARKERS = (
    "slow: long-running test (deselect with -m 'not slow')",
    "pinocchio: needs the numeric Pinocchio package (pin)",
    "dask: needs dask.distributed",
)


def pytest_configure(config):
    """Register the markers declared in pyproject.toml (harmless if repeated)."""
    for line in MARKERS:
        config.addinivalue_line("markers", line)


# --------------------------------------------------------------------- helpers
def _per_joint(value, n, name):
    """Broadcast a scalar (or None) to ``n`` joints, or check a sequence's length."""
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
        return [value] * n
    if len(value) != n:
        raise ValueError(f"{name}: expected {n} values, got {len(value)}")
    return list(value)


def _stiffnesses(elastic, stiffness, n):
    """Per-joint stiffness (``None`` = rigid) from the ``elastic`` argument.

    ``elastic`` is a bool (all joints), a sequence of bools (per joint) or a
    sequence of stiffness values / ``None`` (per joint).
    """
    flags = _per_joint(elastic, n, "elastic")
    ks = _per_joint(stiffness, n, "stiffness")
    out = []
    for flag, k in zip(flags, ks):
        if flag is None or flag is False:
            out.append(None)
        elif flag is True:
            out.append(float(k))
        else:
            out.append(float(flag))
    return out


def _drives(stiffness, rotor_inertia, friction, damping, default_rotor, extra=None):
    """Drives for every joint; elastic joints get ``default_rotor`` if none is given."""
    n = len(stiffness)
    jr = _per_joint(rotor_inertia, n, "rotor_inertia")
    b = _per_joint(friction, n, "friction")
    d = _per_joint(damping, n, "damping")
    defaults = _per_joint(default_rotor, n, "default_rotor")
    extra = extra or {}
    drives = []
    for i in range(n):
        rotor = jr[i]
        if rotor is None:
            rotor = defaults[i] if stiffness[i] is not None else 0.0
        drives.append(
            Drive(
                stiffness=stiffness[i],
                rotor_inertia=float(rotor),
                friction=float(b[i]),
                damping=float(d[i]) if stiffness[i] else 0.0,
                **extra,
            )
        )
    return drives


def rod_link(mass: float, length: float) -> Link:
    """Uniform slender rod along the DH ``x`` axis, COM half a length behind frame ``i``.

    Parameters
    ----------
    mass : float
        kg.
    length : float
        m.
    """
    i_rod = mass * length**2 / 12.0
    return Link(mass=float(mass), com=(-length / 2.0, 0.0, 0.0), inertia=(0.0, i_rod, i_rod, 0.0, 0.0, 0.0))


def make_planar_robot(
    n: int = 3,
    lengths=None,
    masses=None,
    elastic=False,
    *,
    stiffness=1000.0,
    rotor_inertia=None,
    friction=0.0,
    damping=0.0,
    base_xyz=(0.0, 0.0, 0.0),
    base_rpy=(0.0, 0.0, 0.0),
    torque_limit=None,
    stall_torque=None,
    no_load_speed=None,
) -> Robot:
    """Planar nR arm of uniform rods moving in the base ``xy`` plane.

    Parameters
    ----------
    n : int
        Number of revolute joints.
    lengths, masses : sequence of float, optional
        Link lengths (m) and masses (kg); default 1 m and 1 kg each.
    elastic : bool or sequence
        ``True``: every joint elastic with ``stiffness``; a sequence of bools
        (per joint) or of stiffness values / ``None``.
    stiffness : float or sequence of float
        N m/rad for the joints flagged elastic.
    rotor_inertia : float, sequence or None
        J_r, kg m^2. ``None``: 0.05 on elastic joints, 0 on rigid ones.
    friction, damping : float or sequence
        B and D, N m s/rad.
    base_xyz, base_rpy : sequence of 3 float
        Base placement, m and rad.
    torque_limit, stall_torque, no_load_speed : float, optional
        Drive data copied to every joint.
    """
    lengths = [1.0] * n if lengths is None else [float(v) for v in lengths]
    masses = [1.0] * n if masses is None else [float(v) for v in masses]
    ks = _stiffnesses(elastic, stiffness, n)
    extra = dict(torque_limit=torque_limit, stall_torque=stall_torque, no_load_speed=no_load_speed)
    drives = _drives(ks, rotor_inertia, friction, damping, 0.05, extra)
    joints = tuple(
        Joint(type="revolute", a=lengths[i], alpha=0.0, d=0.0, link=rod_link(masses[i], lengths[i]), drive=drives[i])
        for i in range(n)
    )
    return Robot(joints=joints, base_xyz=tuple(base_xyz), base_rpy=tuple(base_rpy))


# Armstrong, Khatib & Burdick (1986) as tabulated in Corke's mdl_puma560
# (standard DH). COM r and inertia I about the COM, in DH frame i.
PUMA560_A = (0.0, 0.4318, 0.0203, 0.0, 0.0, 0.0)
PUMA560_D = (0.0, 0.0, 0.15005, 0.4318, 0.0, 0.0)
PUMA560_ALPHA = (math.pi / 2, 0.0, -math.pi / 2, math.pi / 2, -math.pi / 2, 0.0)
PUMA560_MASS = (0.0, 17.4, 4.8, 0.82, 0.34, 0.09)
PUMA560_COM = (
    (0.0, 0.0, 0.0),
    (-0.3638, 0.006, 0.2275),
    (-0.0203, -0.0141, 0.070),
    (0.0, 0.019, 0.0),
    (0.0, 0.0, 0.0),
    (0.0, 0.0, 0.032),
)
PUMA560_INERTIA = (
    (0.0, 0.35, 0.0),
    (0.13, 0.524, 0.539),
    (0.066, 0.086, 0.0125),
    (1.8e-3, 1.3e-3, 1.8e-3),
    (0.3e-3, 0.4e-3, 0.3e-3),
    (0.15e-3, 0.15e-3, 0.04e-3),
)
# motor inertia Jm and gear ratio G (Corke); reflected J_r = Jm G^2, B_r = B G^2
PUMA560_JM = (200e-6, 200e-6, 200e-6, 33e-6, 33e-6, 33e-6)
PUMA560_G = (-62.6111, 107.815, -53.7063, 76.0364, 71.923, 76.686)
PUMA560_B = (1.48e-3, 0.817e-3, 1.38e-3, 71.2e-6, 82.6e-6, 36.7e-6)
PUMA560_STIFFNESS = (3.0e4, 3.0e4, 2.0e4, 2.0e3, 2.0e3, 1.0e3)


def make_puma560_robot(
    elastic=False, *, stiffness=PUMA560_STIFFNESS, friction=False, base_xyz=(0.0, 0.0, 0.0), base_rpy=(0.0, 0.0, 0.0)
) -> Robot:
    """PUMA 560, standard DH with Armstrong/Corke inertial parameters.

    Parameters
    ----------
    elastic : bool or sequence
        As in :func:`make_planar_robot`.
    stiffness : float or sequence of float
        N m/rad for the joints flagged elastic (default: a plausible set).
    friction : bool
        Include Corke's reflected viscous friction ``B G^2`` (N m s/rad).
    base_xyz, base_rpy : sequence of 3 float
        Base placement, m and rad.
    """
    n = 6
    ks = _stiffnesses(elastic, stiffness, n)
    rotor = [jm * g**2 for jm, g in zip(PUMA560_JM, PUMA560_G)]
    fric = [b * g**2 for b, g in zip(PUMA560_B, PUMA560_G)] if friction else 0.0
    drives = _drives(ks, rotor, fric, 0.0, 0.0)
    joints = []
    for i in range(n):
        ixx, iyy, izz = PUMA560_INERTIA[i]
        link = Link(mass=PUMA560_MASS[i], com=PUMA560_COM[i], inertia=(ixx, iyy, izz, 0.0, 0.0, 0.0))
        joints.append(
            Joint(type="revolute", a=PUMA560_A[i], alpha=PUMA560_ALPHA[i], d=PUMA560_D[i], link=link, drive=drives[i])
        )
    return Robot(joints=tuple(joints), base_xyz=tuple(base_xyz), base_rpy=tuple(base_rpy))


def make_prismatic_robot(
    elastic=False, *, stiffness=2000.0, rotor_inertia=None, base_xyz=(0.1, -0.2, 0.3), base_rpy=(0.2, -0.3, 0.4)
) -> Robot:
    """Spatial RRPR arm with offsets, a constant ``theta`` on the prismatic joint,
    full (non-diagonal) link inertias and a non-identity base by default.

    Parameters
    ----------
    elastic, stiffness, rotor_inertia
        As in :func:`make_planar_robot` (rotor default 0.05 on elastic joints).
    base_xyz, base_rpy : sequence of 3 float
        Base placement, m and rad.
    """
    ks = _stiffnesses(elastic, stiffness, 4)
    drives = _drives(ks, rotor_inertia, 0.0, 0.0, 0.05)
    links = (
        Link(3.0, (0.0, 0.1, 0.02), (0.05, 0.04, 0.06, 0.003, -0.002, 0.001)),
        Link(2.0, (-0.15, 0.0, 0.01), (0.01, 0.03, 0.03, 0.001, 0.002, -0.001)),
        Link(1.5, (0.0, 0.0, -0.1), (0.02, 0.02, 0.005, 0.0, 0.001, 0.0)),
        Link(0.5, (-0.05, 0.01, 0.02), (0.002, 0.003, 0.002, 0.0002, 0.0001, -0.0003)),
    )
    joints = (
        Joint(type="revolute", a=0.0, alpha=-math.pi / 2, d=0.5, offset=0.1, link=links[0], drive=drives[0]),
        Joint(type="revolute", a=0.3, alpha=math.pi / 2, d=0.12, offset=-0.2, link=links[1], drive=drives[1]),
        Joint(
            type="prismatic", a=0.05, alpha=-math.pi / 2, theta=0.3, d=0.0, offset=0.25, link=links[2], drive=drives[2]
        ),
        Joint(type="revolute", a=0.1, alpha=0.4, d=0.05, link=links[3], drive=drives[3]),
    )
    return Robot(joints=joints, base_xyz=tuple(base_xyz), base_rpy=tuple(base_rpy))


# ------------------------------------------------------------ pinocchio oracle
def dh_matrix(theta: float, d: float, a: float, alpha: float) -> np.ndarray:
    """Standard DH ``Rz(theta) Tz(d) Tx(a) Rx(alpha)`` written out in closed form."""
    ct, st = math.cos(theta), math.sin(theta)
    ca, sa = math.cos(alpha), math.sin(alpha)
    return np.array(
        [[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0.0, sa, ca, d], [0.0, 0.0, 0.0, 1.0]]
    )


def make_pinocchio_model(robot: Robot, gravity, payload_mass: float = 0.0, payload: Payload | None = None):
    """Independent numeric Pinocchio model of a DH robot.

    Parameters
    ----------
    robot : dlcc.problem.Robot
    gravity : sequence of 3 float
        Gravity in the world frame, m/s^2.
    payload_mass : float
        Payload mass m, kg (a point mass with inertia ``m rg^2 I`` at the tool).
    payload : dlcc.problem.Payload, optional
        Tool point (frame n) and radius of gyration.

    Returns
    -------
    model : pinocchio.Model
        Joint ``i`` has configuration index ``i`` (``q_pin = q``; offsets are
        folded into the joint placements).
    data : pinocchio.Data
    frames : dict
        ``"tool"``: frame id of the tool point; ``"dh"``: list of the frame ids
        of DH frames 1..n.
    """
    pin = pytest.importorskip("pinocchio")
    payload = Payload() if payload is None else payload
    model = pin.Model()
    model.gravity = pin.Motion(np.asarray(gravity, dtype=float), np.zeros(3))
    base = np.eye(4)
    base[:3, :3] = pin.rpy.rpyToMatrix(*[float(v) for v in robot.base_rpy])
    base[:3, 3] = robot.base_xyz
    previous = pin.SE3(base)  # DH frame i-1 in the parent joint frame
    parent = 0
    dh_frames = []
    constant = None
    for i, joint in enumerate(robot.joints):
        if joint.type == "revolute":
            # A_i = Rz(q + offset) [Tz(d) Tx(a) Rx(alpha)]
            placement = previous * pin.SE3(dh_matrix(joint.offset, 0.0, 0.0, 0.0))
            model_joint = pin.JointModelRZ()
            constant = dh_matrix(0.0, joint.d, 0.0, 0.0) @ dh_matrix(0.0, 0.0, joint.a, joint.alpha)
        elif joint.type == "prismatic":
            # A_i = Tz(q + offset) [Rz(theta) Tz(d) Tx(a) Rx(alpha)]
            placement = previous * pin.SE3(dh_matrix(0.0, joint.offset, 0.0, 0.0))
            model_joint = pin.JointModelPZ()
            constant = dh_matrix(joint.theta, joint.d, joint.a, joint.alpha)
        else:
            raise ValueError(joint.type)
        jid = model.addJoint(parent, model_joint, placement, f"joint{i + 1}")
        dh_frame = pin.SE3(constant)  # DH frame i in the joint frame
        link = joint.link
        ixx, iyy, izz, ixy, ixz, iyz = link.inertia
        inertia = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]], dtype=float)
        model.appendBodyToJoint(jid, pin.Inertia(float(link.mass), np.asarray(link.com, float), inertia), dh_frame)
        dh_frames.append(model.addFrame(pin.Frame(f"dh{i + 1}", jid, dh_frame, pin.FrameType.OP_FRAME)))
        previous = dh_frame
        parent = jid
    tool = dh_frame * pin.SE3(np.eye(3), np.asarray(payload.tool, dtype=float))
    if payload_mass:
        rg = float(payload.radius_of_gyration)
        model.appendBodyToJoint(
            parent, pin.Inertia(float(payload_mass), np.zeros(3), payload_mass * rg**2 * np.eye(3)), tool
        )
    tool_id = model.addFrame(pin.Frame("tool", parent, tool, pin.FrameType.OP_FRAME))
    return model, model.createData(), {"tool": tool_id, "dh": dh_frames}


# -------------------------------------------------------------------- fixtures
@pytest.fixture
def planar_robot():
    """Factory ``planar_robot(n=3, lengths=None, masses=None, elastic=False, **kw)``."""
    return make_planar_robot


@pytest.fixture
def puma560_robot():
    """Factory ``puma560_robot(elastic=False, **kw)``."""
    return make_puma560_robot


@pytest.fixture
def prismatic_robot():
    """Factory ``prismatic_robot(elastic=False, **kw)``: spatial RRPR arm."""
    return make_prismatic_robot


@pytest.fixture
def pinocchio_model():
    """Factory ``pinocchio_model(robot, gravity, payload_mass=0.0, payload=None)``
    returning ``(model, data, frames)``; skips the test without ``pin``."""
    pytest.importorskip("pinocchio")
    return make_pinocchio_model
