"""Problem schema: the validated, immutable sections of a problem file.

The data classes below are the in-memory form of a problem file (docs/problem-format.md)
and the one truth about a problem: every other form (the TOML-shaped dict of
:meth:`to_dict`, a saved file, a key path's value) is derived from them. All quantities
are SI: metres, radians, kilograms, seconds, newton metres (or newtons for prismatic
joints).

Each section validates itself on construction, with the one-line
:class:`~dlcc.errors.ProblemError` the file reader gives, naming the field
(``dlcc.Link(mass=-1.0)`` -> ``link.mass: must be >= 0 (got -1.0)``), and stores its
values normalised (tuples of floats). ``dataclasses.replace`` on a section validates the
copy the same way.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Any

from dlcc.errors import ProblemError, ProblemWarning
from dlcc.model.urdf import ROBOT_DATA_PREFIX
from dlcc.problem.section import _Section, plain, trusted_sections

__all__ = [
    "Constraints",
    "Controller",
    "Drive",
    "Gear",
    "Joint",
    "Link",
    "Motor",
    "Payload",
    "ProblemError",
    "ProblemWarning",
    "Robot",
    "Scenario",
    "Solver",
    "Tool",
    "Trajectory",
    "plain",
    "trusted_sections",
]


@dataclass(frozen=True)
class Link(_Section):
    """Inertial parameters of one link, expressed in its DH frame ``i``.

    Attributes
    ----------
    mass : float
        Link mass, kg (0 is allowed: a massless link).
    com : tuple of 3 float
        Centre of mass in frame ``i``, m.
    inertia : tuple of 6 float
        ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` about the centre of mass, axes of
        frame ``i``, kg m^2.
    """

    _REQUIRED = ("mass",)

    mass: float = 0.0
    com: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Motor(_Section):
    """A motor's data sheet (the motor side of a :class:`Drive`, DESIGN section 12).

    Attributes
    ----------
    stall_torque : float or None
        Stall torque tau_s,m, N m (required, > 0).
    no_load_speed : float or None
        No-load speed w_0,m, rad/s (required, > 0).
    rotor_inertia : float
        Rotor inertia J_m, kg m^2.
    rated_torque : float or None
        Rated continuous (S1) torque, N m: the thermal (RMS) rating.
    friction : float
        Viscous friction B_m, N m s/rad.
    """

    _REQUIRED = ("stall_torque", "no_load_speed")

    stall_torque: float | None = None
    no_load_speed: float | None = None
    rotor_inertia: float = 0.0
    rated_torque: float | None = None
    friction: float = 0.0


@dataclass(frozen=True)
class Gear(_Section):
    """A gear's data sheet (between the motor and the link of a :class:`Drive`).

    Attributes
    ----------
    ratio : float or None
        Reduction N = motor speed / link speed, - (required, > 0).
    efficiency : float
        eta in (0, 1], -; it multiplies the torque in both directions of power flow.
    rotor_inertia : float
        Inertia on the input side J_g, kg m^2 (the wave generator of a strain-wave gear).
    stiffness : float or None
        Output-side torsional stiffness k, N m/rad (``None``: a rigid joint).
    rated_torque : float or None
        Rated (average) output torque, N m: the cube-mean rating.
    peak_torque : float or None
        Repeated-peak output torque, N m.
    max_input_speed : float or None
        Largest input (motor) speed, rad/s.
    """

    _REQUIRED = ("ratio",)

    ratio: float | None = None
    efficiency: float = 1.0
    rotor_inertia: float = 0.0
    stiffness: float | None = None
    rated_torque: float | None = None
    peak_torque: float | None = None
    max_input_speed: float | None = None


@dataclass(frozen=True)
class Drive(_Section):
    """Motor and transmission of one joint: joint-side equivalent values, or data sheets.

    A joint of a problem needs a motor: ``stall_torque`` and ``no_load_speed``, or
    ``torque_limit``, or all three (a URDF joint's ``<limit effort>`` is its default
    ``torque_limit``). A drive alone may leave them out.

    A drive may instead be given by its ``motor`` (and ``gear``) data sheets; the
    joint-side fields (``stiffness``, ``rotor_inertia``, ``friction``,
    ``stall_torque``, ``no_load_speed``, ``rated_torque``) then hold their equivalents
    (:func:`dlcc.model.drives.joint_side`), filled in on construction and derived:
    change the motor or gear, not them. :meth:`to_dict` writes the data sheets
    (with ``damping`` and ``torque_limit``, which apply to either form).

    Attributes
    ----------
    stiffness : float or None
        Joint stiffness k, N m/rad (N/m for prismatic). ``None``: rigid joint.
    rotor_inertia : float
        Rotor inertia reflected to the joint side J_r, kg m^2 (kg, prismatic).
    damping : float
        Spring damping D, N m s/rad.
    friction : float
        Motor viscous friction B, N m s/rad.
    stall_torque : float or None
        Stall torque tau_s of the torque-speed line, N m (N).
    no_load_speed : float or None
        No-load speed w_0 of the torque-speed line, rad/s (m/s).
    torque_limit : float or None
        Optional symmetric cap ``|u| <= torque_limit``, N m (N).
    rated_torque : float or None
        Rated continuous motor torque on the joint side, N m (N): the thermal
        (RMS) rating over ``trajectory.cycle_time``.
    motor : Motor or None
        The motor's data sheet (``None``: the joint-side fields are the drive).
    gear : Gear or None
        The gear's data sheet (only with ``motor``; ``None``: direct drive).
    torque_limit_source : str or None
        Where ``torque_limit`` came from when the drive table did not set it:
        ``"URDF <limit effort>"`` (a URDF robot's default); ``None`` when the
        problem states it (or there is no cap). Not a problem-file key.
    """

    _OMITTED = ("torque_limit_source",)

    stiffness: float | None = None
    rotor_inertia: float = 0.0
    damping: float = 0.0
    friction: float = 0.0
    stall_torque: float | None = None
    no_load_speed: float | None = None
    torque_limit: float | None = None
    rated_torque: float | None = None
    motor: Motor | None = None
    gear: Gear | None = None
    torque_limit_source: str | None = field(default=None, compare=False)

    @property
    def elastic(self) -> bool:
        """True when the joint has a finite stiffness."""
        return self.stiffness is not None

    def to_dict(self) -> dict:
        """The drive's table: the joint-side fields, or the ``motor`` and ``gear`` tables
        (plus ``damping`` and ``torque_limit``) of a drive from data sheets."""
        if self.motor is None:
            return super().to_dict()
        table = {"motor": self.motor.to_dict()}
        if self.gear is not None:
            table["gear"] = self.gear.to_dict()
        if self.damping != 0.0:
            table["damping"] = self.damping
        if self.torque_limit is not None:
            table["torque_limit"] = self.torque_limit
        return table


@dataclass(frozen=True)
class Joint(_Section):
    """One joint in standard DH form ``A = Rz(theta) Tz(d) Tx(a) Rx(alpha)``.

    A joint of a URDF robot has the same ``type``, ``limits`` and ``drive``
    and its URDF ``name``; its geometry, inertia and limits are in the URDF (the DH
    fields and ``link`` keep their defaults). Build such joints with
    :meth:`Robot.from_urdf`.

    Attributes
    ----------
    type : str
        ``"revolute"`` (theta is the variable) or ``"prismatic"`` (d is).
    a : float
        Link length, m.
    alpha : float
        Link twist, rad.
    d : float
        Link offset, m (constant for revolute joints).
    theta : float
        Joint angle, rad (constant for prismatic joints).
    offset : float
        Added to the joint variable, rad (revolute) or m (prismatic).
    limits : tuple of 2 float or None
        Joint range of the variable q, rad or m.
    link : Link
        The link this joint moves.
    drive : Drive
        Motor and transmission.
    name : str or None
        The URDF joint name (``None`` for DH joints).
    """

    _REQUIRED = ("type", "link", "drive")
    _OMITTED = ("name",)

    type: str = "revolute"
    a: float = 0.0
    alpha: float = 0.0
    d: float = 0.0
    theta: float = 0.0
    offset: float = 0.0
    limits: tuple | None = None
    link: Link = field(default_factory=Link)
    drive: Drive = field(default_factory=Drive)
    name: str | None = None


@dataclass(frozen=True)
class Robot(_Section):
    """Serial chain, base to tip: a DH table (``joints``) or a URDF file
    (:meth:`from_urdf`; docs/problem-format.md, "Robots from URDF").

    Attributes
    ----------
    joints : tuple of Joint
        Base to tip; for a URDF robot, the chain joints with their names,
        types, limits and drives.
    base_xyz : tuple of 3 float
        Base frame (DH frame 0, or the URDF root link) position in the world
        frame, m.
    base_rpy : tuple of 3 float
        Base frame roll, pitch, yaw (``Rz(y) Ry(p) Rx(r)``), rad.
    urdf : str or None
        ``robot.urdf`` as written (a path relative to the problem file, or
        ``"example-robot-data:<path>"``); ``None`` for a DH robot. Not compared:
        two robots read from the same file are equal however the path was written.
    urdf_path : str or None
        The URDF file that was read (absolute).
    urdf_sha256 : str or None
        Digest of that file's bytes.
    tip : str or None
        The URDF link where the chain ends (the tool frame).
    hold : tuple of (str, float)
        Positions of the URDF joints off the chain, rad or m (every movable
        one, defaults included).
    description : dlcc.model.urdf.UrdfRobot or None
        The chain read from the URDF file (not compared, not in ``repr``).
    """

    joints: tuple = ()
    base_xyz: tuple = (0.0, 0.0, 0.0)
    base_rpy: tuple = (0.0, 0.0, 0.0)
    urdf: str | None = field(default=None, compare=False)
    urdf_path: str | None = None
    urdf_sha256: str | None = None
    tip: str | None = None
    hold: tuple = ()
    description: Any = field(default=None, compare=False, repr=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return len(self.joints)

    @property
    def names(self) -> tuple:
        """Joint names, base to tip (``None`` entries for DH joints)."""
        return tuple(j.name for j in self.joints)

    def limits_name(self, i: int) -> str:
        """Where joint ``i``'s limits come from, for messages."""
        if self.urdf is None:
            return f"robot.joints[{i}].limits"
        return f"the URDF <limit> of {self.joints[i].name}"

    def drive_key(self, i: int) -> str:
        """Key path of joint ``i``'s drive table (``robot.drives.NAME`` for URDF robots)."""
        if self.urdf is None:
            return f"robot.joints[{i}].drive"
        return f"robot.drives.{self.joints[i].name}"

    @classmethod
    def from_urdf(
        cls,
        urdf,
        tip: str,
        drives: Mapping | None = None,
        hold: Mapping | None = None,
        base_xyz=(0.0, 0.0, 0.0),
        base_rpy=(0.0, 0.0, 0.0),
    ) -> "Robot":
        """The chain of a URDF file from its root link to ``tip``.

        Parameters
        ----------
        urdf : str or path-like
            A URDF file (relative to the working directory, or absolute), or
            ``"example-robot-data:<path inside the package's robots folder>"``.
        tip : str
            The link where the chain ends: the tool frame.
        drives : mapping of str to Drive or mapping, optional
            Drive by chain joint name (``Drive(stiffness=8000.0, ...)`` or its TOML
            table). A joint without one is rigid with ``torque_limit = <limit effort>``;
            a drive without ``torque_limit`` takes that cap too.
        hold : mapping of str to float, optional
            Positions of joints off the chain, rad or m (default 0).
        base_xyz, base_rpy : sequence of 3 float
            Root link pose in the world frame, m and rad (``Rz(y) Ry(p) Rx(r)``).

        Returns
        -------
        Robot

        Raises
        ------
        ProblemError
            One line naming the key (``robot.tip``, ``robot.drives.NAME.FIELD``, ...).
        """
        from dlcc.problem.read_robot import read_robot_table  # the reader imports this module

        table: dict = {"urdf": str(urdf), "tip": tip}
        if drives:
            table["drives"] = {name: plain(drive) for name, drive in drives.items()}
        if hold:
            table["hold"] = dict(hold)
        base = {"xyz": list(base_xyz), "rpy": list(base_rpy)}
        table["base"] = base
        return read_robot_table(table)

    def to_dict(self) -> dict:
        """The ``[robot]`` table: ``joints`` (DH), or ``urdf``, ``tip``, ``hold`` and the
        ``drives`` that differ from the URDF's defaults (a torque cap taken from
        ``<limit effort>``, ``Drive.torque_limit_source``, is not written). A URDF file given relative to a
        problem file is written as its absolute path, so the table stands on its own."""
        table: dict = {}
        base = {
            key: list(value)
            for key, value in (("xyz", self.base_xyz), ("rpy", self.base_rpy))
            if tuple(value) != (0.0, 0.0, 0.0)
        }
        if base:
            table["base"] = base
        if self.urdf is None:
            table["joints"] = [joint.to_dict() for joint in self.joints]
            return table
        package = self.urdf.startswith(ROBOT_DATA_PREFIX)
        table["urdf"] = self.urdf if package or self.urdf_path is None else self.urdf_path
        table["tip"] = self.tip
        hold = (
            {name: value for name, value in self.hold if value != 0.0}
            if self.description is None
            else self.description.given_hold(self.hold)
        )
        if hold:
            table["hold"] = hold
        drives = {}
        for joint in self.joints:
            drive = joint.drive.to_dict()
            if joint.drive.torque_limit_source is not None:
                del drive["torque_limit"]  # the URDF's <limit effort>, not stated
            if drive:
                drives[joint.name] = drive
        if drives:
            table["drives"] = drives
        return table


@dataclass(frozen=True)
class Tool(_Section):
    """The fixed tool (gripper, adapter): always carried, a constant body of the last link.

    Everything is in the tip frame (DH frame n, or the URDF ``robot.tip`` link).

    Attributes
    ----------
    tcp : tuple of 3 float
        The tool centre point, m: the point the path and the cube refer to.
    mass : float
        kg (>= 0).
    cog : tuple of 3 float
        Centre of mass, m.
    inertia : tuple of 6 float
        ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` about ``cog``, tip axes, kg m^2.
    """

    tcp: tuple = (0.0, 0.0, 0.0)
    mass: float = 0.0
    cog: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0)


@dataclass(frozen=True)
class Payload(_Section):
    """The payload: a rigid body of mass m (the DLCC) held at the tip.

    Its inertia about its centre of mass is ``m R I_1 R^T`` with ``I_1`` the
    inertia per kg of ``shape`` (or ``inertia_per_kg``, or
    ``radius_of_gyration**2 * eye(3)``) and ``R = Rz(y) Ry(p) Rx(r)`` from
    ``rpy`` (:mod:`dlcc.model.load`). Everything is in the tip frame.

    Attributes
    ----------
    tool : tuple of 3 float
        The tool point, m: the old name of ``tool.tcp``, kept equal to it
        (a file with ``payload.tool`` alone means ``tool.tcp = payload.cog =
        payload.tool``).
    experimental_mass : float
        m_e of the pointwise algorithm, kg (> 0).
    radius_of_gyration : float
        Without ``shape`` or ``inertia_per_kg``: the inertia is
        ``m * radius_of_gyration**2 * eye(3)``, m.
    cog : tuple of 3 float or None
        Centre of mass, m (default: the tool point; ``None`` in a payload built in
        Python means the same, and the reader fills it in). A table leaves it out when
        it is at the tool point, so that changing the tool point moves it too.
    shape : tuple or None
        A uniform solid ``(kind, dimensions)``: ``("box", (a, b, c))``,
        ``("cylinder", (radius, length))`` (axis z) or ``("sphere",
        (radius,))``, m, in the axes ``rpy`` gives.
    inertia_per_kg : tuple of 6 float or None
        ``(Ixx, Iyy, Izz, Ixy, Ixz, Iyz)`` per kg about ``cog``, m^2, in the
        axes ``rpy`` gives (the tip axes by default).
    rpy : tuple of 3 float
        The axes of ``shape`` / ``inertia_per_kg`` in the tip frame, rad.
    """

    tool: tuple = (0.0, 0.0, 0.0)
    experimental_mass: float = 1.0
    radius_of_gyration: float = 0.0
    cog: tuple | None = None
    shape: tuple | None = None
    inertia_per_kg: tuple | None = None
    rpy: tuple = (0.0, 0.0, 0.0)

    def to_dict(self) -> dict:
        """The ``[payload]`` table; ``shape`` as ``{ box = [a, b, c] }``, ``{ cylinder =
        [radius, length] }`` or ``{ sphere = radius }``. A :class:`~dlcc.Problem` writes the
        tool point once, as ``payload.tool`` or ``tool.tcp``."""
        table = super().to_dict()
        if self.cog is not None and tuple(self.cog) == tuple(self.tool):
            del table["cog"]
        if self.shape is not None:
            kind, dimensions = self.shape
            dimensions = plain(dimensions)
            if kind == "sphere" and isinstance(dimensions, list) and len(dimensions) == 1:
                dimensions = dimensions[0]
            table["shape"] = {kind: dimensions}
        return table


@dataclass(frozen=True)
class Trajectory(_Section):
    """The desired motion.

    Attributes
    ----------
    duration : float
        Motion time T, s (> 0).
    space : str
        ``"joint"`` (quintic rest-to-rest from ``start`` to ``goal``) or
        ``"task"`` (a tool path given by ``shape``).
    start, goal : tuple of float or None
        Joint-space start and goal, rad or m per joint (``space = "joint"``);
        for ``mode = "point-to-point"`` with ``space = "task"`` they are tool
        points, m.
    shape : str or None
        Task space: ``"polynomial"``, ``"line"`` or ``"circle"``.
    x, y, z : tuple of float or None
        ``shape = "polynomial"``: coefficients of the tool position in the
        base frame, ascending powers of t (m, m/s, m/s^2, ...).
    from_, to : tuple of 3 float or None
        ``shape = "line"``: end points, m (TOML keys ``from`` and ``to``).
    center : tuple of 3 float or None
        ``shape = "circle"``: centre, m.
    radius : float or None
        ``shape = "circle"``: radius, m.
    normal : tuple of 3 float or None
        ``shape = "circle"``: plane normal (unit after normalisation), -.
    turns : float
        ``shape = "circle"``: number of turns, -.
    start_angle : float
        ``shape = "circle"``: angle of the first point in the circle plane, rad.
    timing : str
        Line and circle: ``"quintic"`` (rest-to-rest time law) or ``"linear"``.
    ik_seed : tuple of float or None
        Joint values that pick the inverse-kinematics branch, rad or m.
    orientation : str, tuple of 3 float or None
        Task space: the desired tool frame ``R_d``, ``"start"`` (the start
        pose's tool frame held) or roll, pitch, yaw in the world frame, rad
        (``R_d = Rz(yaw) Ry(pitch) Rx(roll)``, held); None: ``"start"``.
        Joint-space paths take ``R_d(t)`` from the planned joints.
    cycle_time : float or None
        The cycle T_c, s (>= ``duration``): the motion, then the goal pose held
        until ``T_c``; the thermal and gear-average ratings are means over it.
        ``None``: the cycle is the motion (:attr:`cycle`).
    """

    _REQUIRED = ("duration",)
    _RENAMED = {"from_": "from"}

    def to_dict(self) -> dict:
        """The ``[trajectory]`` table (``orientation`` as ``"start"`` or ``{ rpy = [...] }``)."""
        table = super().to_dict()
        if isinstance(self.orientation, (tuple, list)):
            table["orientation"] = {"rpy": plain(self.orientation)}
        return table

    duration: float = 1.0
    space: str = "joint"
    start: tuple | None = None
    goal: tuple | None = None
    shape: str | None = None
    x: tuple | None = None
    y: tuple | None = None
    z: tuple | None = None
    from_: tuple | None = None
    to: tuple | None = None
    center: tuple | None = None
    radius: float | None = None
    normal: tuple | None = None
    turns: float = 1.0
    start_angle: float = 0.0
    timing: str = "quintic"
    ik_seed: tuple | None = None
    orientation: str | tuple | None = None
    cycle_time: float | None = None

    @property
    def cycle(self) -> float:
        """The cycle T_c, s: ``cycle_time``, or ``duration`` when it is not given."""
        return float(self.duration if self.cycle_time is None else self.cycle_time)


@dataclass(frozen=True)
class Constraints(_Section):
    """Accuracy and end conditions.

    Attributes
    ----------
    deflection : float
        R_p, half-edge of the accuracy cube around the desired tool point, m.
        0: the tool follows the path exactly.
    settle : bool
        Require rest (zero velocities, static equilibrium) at the end.
    orientation : float or None
        theta_p, the largest angle between the tool frame and its desired
        frame ``R_d(t)`` at every instant, rad (>= 0; 0: exact). None: the
        tool's orientation is free (the seed's position-only cube).
    """

    deflection: float = 0.0
    settle: bool = False
    orientation: float | None = None


@dataclass(frozen=True)
class Controller(_Section):
    """Optional motor-side PD added to the rigid-model torques.

    ``u = u_ff + kp (theta_d - theta) + kd (thetad_d - thetad)``.

    Attributes
    ----------
    kp : tuple of float
        Proportional gains per joint, N m/rad.
    kd : tuple of float
        Derivative gains per joint, N m s/rad.
    """

    kp: tuple = ()
    kd: tuple = ()


SCHEMES = ("auto", "flat", "hermite-simpson", "radau")  # solver.scheme, also the CLI's --scheme


@dataclass(frozen=True)
class Solver(_Section):
    """Solver settings (any of these may be overridden in ``dlcc.solve``).

    Attributes
    ----------
    method : str
        ``"collocation"`` or ``"pointwise"``.
    mode : str
        ``"tracking"`` or ``"point-to-point"``.
    nodes : int
        Collocation: number of intervals N; pointwise: number of samples.
    inverse_model : str
        Pointwise: ``"rigid"`` or ``"elastic"``.
    scheme : str
        Collocation: ``"auto"`` (the default: ``"flat"`` where it applies
        and is the fast choice, otherwise ``"hermite-simpson"``; see
        :func:`dlcc.solvers.collocation.driver.resolved_scheme`),
        ``"hermite-simpson"``, ``"radau"`` or ``"flat"`` (a quintic spline
        of ``q``, the dynamics exact; needs zero spring damping).
    degree : int
        Legendre-Gauss-Radau degree.
    iterate : bool
        Pointwise: iterate ``m_e <- m_load`` to a fixed point.
    refine : bool
        Collocation: refine the mesh until the re-integrated solution meets
        the verification targets.
    nlp_solver : str
        ``"ipopt"`` (IPOPT with MUMPS, the only NLP solver the transcription
        is written for; FATROP needs a stage-wise NLP form).
    max_iter : int
        Iteration limit of the NLP solver.
    tolerance : float
        NLP tolerance.
    regularization : float
        Weight of the control-smoothness regularisation (relative).
    cube_tolerance : float
        Verification: the re-integrated tool may leave the cube by this
        fraction of R_p, -.
    envelope_tolerance : float
        Verification: the re-integrated torques may leave the envelope by this
        fraction of each stall torque (or torque cap), -.
    goal_tolerance : float
        Point-to-point verification: largest re-integrated end-pose error,
        rad or m.
    limit_tolerance : float
        Verification (and the flat scheme's dense check): the motion may pass
        a joint's limits by this fraction of the joint's range, -.
    max_refinements : int
        Collocation: most mesh refinements after the first solve.
    max_time : float or None
        Wall-clock budget of one solve, s (``None``: no limit). Past it the
        solver stops at its next iteration with status ``"time_limit"``.
    max_memory : int or None
        Most memory a solve may allocate for its NLP, samples or steps,
        bytes (TOML: a number of bytes or a string such as ``"2 GiB"``);
        ``None``: what the machine has available.
    ipopt : tuple of (str, value)
        Options passed to IPOPT as given (TOML table ``[solver.ipopt]``;
        names checked against IPOPT's own), overriding dlcc's defaults.
    """

    method: str = "collocation"
    mode: str = "tracking"
    nodes: int = 100
    inverse_model: str = "rigid"
    scheme: str = "auto"
    degree: int = 3
    iterate: bool = False
    refine: bool = True
    nlp_solver: str = "ipopt"
    max_iter: int = 500
    tolerance: float = 1e-6
    regularization: float = 1e-7
    cube_tolerance: float = 0.02
    envelope_tolerance: float = 1e-3
    goal_tolerance: float = 1e-3
    limit_tolerance: float = 1e-3
    max_refinements: int = 6
    max_time: float | None = None
    max_memory: int | None = None
    ipopt: tuple = ()

    def to_dict(self) -> dict:
        """The ``[solver]`` table (``ipopt`` as its sub-table)."""
        table = super().to_dict()
        if self.ipopt:
            table["ipopt"] = dict(self.ipopt)
        return table


@dataclass(frozen=True)
class Scenario(_Section):
    """One ``[[scenarios]]`` table: the problem with some values changed.

    Attributes
    ----------
    name : str
        The table's ``name`` (default ``"scenarios[i]"``, i from 0).
    values : tuple of (str, value) pairs
        Key path (as in :meth:`dlcc.Problem.with_values`) and the value it takes in
        this scenario, in the units of that field.
    """

    name: str = ""
    values: tuple = ()

    def to_dict(self) -> dict:
        """The ``[[scenarios]]`` table: ``name`` (when given) and key path = value."""
        table = {"name": self.name} if self.name else {}
        values = self.values.items() if isinstance(self.values, Mapping) else self.values
        table.update((key, plain(value)) for key, value in values)
        return table
