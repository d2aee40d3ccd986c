"""URDF front end: the chain from a URDF file's root link to a tip link.

The file is parsed with `yourdfpy <https://github.com/clemense/yourdfpy>`_,
a small pure-Python reader (lxml and NumPy) that accepts the files older
parsers (urdfpy, urdf_parser_py) reject and reads the kinematic and inertial
elements without touching meshes (``load_meshes=False``, no scene graph).
Pinocchio's own parser would do the same job, but it is a large compiled
dependency and it is the independent oracle of the tests, so the model must
not be built from it. XML well-formedness and the few attributes yourdfpy
fills in silently (a missing ``<inertia ixx>`` becomes 1 kg m^2) are checked
here on the raw XML first.

Mapping onto :class:`dlcc.model.Chain` (DESIGN.md section 8):

- the joints from the root link to ``tip`` that are ``revolute``,
  ``continuous`` (a revolute joint without limits) or ``prismatic`` are the
  chain joints, base to tip; the body frame of chain link ``i`` is the URDF
  frame of the child link of chain joint ``i``;
- ``fixed`` joints on that path fold into the transform of the next chain
  joint (or into ``Chain.tip`` after the last one);
- every other link (fingers, sensors, flanges) is held rigidly at its pose
  for the joint positions ``hold`` (joint name -> rad or m, default 0; a
  ``<mimic>`` joint follows its leader's held position) and its inertia is
  lumped into the chain body it hangs from; links that hang from the root
  before the first chain joint do not move and carry no dynamics;
- ``floating`` and ``planar`` joints on the path are refused.
"""

from __future__ import annotations

import difflib
import hashlib
import importlib.metadata
import io
import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from dlcc.model.chain import Body, Chain, ChainJoint
from dlcc.errors import ProblemError

ROBOT_DATA_PREFIX = "example-robot-data:"
"""Prefix of a ``robot.urdf`` value that names a file of the installed robot data."""

MOVING_TYPES = ("revolute", "continuous", "prismatic")
_ALL_TYPES = (*MOVING_TYPES, "fixed", "floating", "planar")
_INSTALL_HINT = "install the robots extra: pip install 'dlcc[robots]'"


@dataclass(frozen=True)
class UrdfJoint:
    """One chain joint as the URDF describes it.

    Attributes
    ----------
    name : str
        The URDF joint name.
    urdf_type : str
        ``"revolute"``, ``"continuous"`` or ``"prismatic"``.
    kind : str
        ``"revolute"`` (for revolute and continuous joints) or ``"prismatic"``.
    limits : tuple of 2 float or None
        ``<limit lower upper>``, rad or m; ``None`` for continuous joints.
    effort : float or None
        ``<limit effort>``, N m (N for prismatic joints).
    velocity : float or None
        ``<limit velocity>``, rad/s (m/s).
    """

    name: str
    urdf_type: str
    kind: str
    limits: tuple | None
    effort: float | None
    velocity: float | None


@dataclass(frozen=True)
class UrdfRobot:
    """A chain read from a URDF file.

    Attributes
    ----------
    path : str
        The URDF file that was read.
    sha256 : str
        Digest of its bytes (names the file's content in caches).
    robot_name : str
        The ``<robot name>``.
    root, tip : str
        Root link and tip link of the chain.
    chain : dlcc.model.Chain
        Joints base to tip with the held links lumped in; ``tip`` is the
        transform from the last body frame to the tip link's frame.
    joints : tuple of UrdfJoint
        The chain joints, base to tip.
    hold : tuple of (str, float)
        Positions used for every joint off the chain that can move (given or
        default), rad or m.
    mimics : tuple of (str, str, float, float)
        Off-chain ``<mimic>`` joints: name, leader, multiplier (-) and offset (rad or
        m); one held at no position of its own stands at
        ``multiplier * hold[leader] + offset``.
    joint_types : tuple of (str, str)
        Every joint of the file and its URDF type (for messages).
    moving_mass : float
        Mass carried by the chain bodies (held links included), kg.
    total_mass : float
        Mass of every link of the file, kg.
    """

    path: str
    sha256: str
    robot_name: str
    root: str
    tip: str
    chain: Chain
    joints: tuple
    hold: tuple
    mimics: tuple
    joint_types: tuple
    moving_mass: float
    total_mass: float

    def given_hold(self, hold) -> dict:
        """The entries of ``hold`` a ``robot.hold`` table must state: those that differ
        from their default (0, or a mimic joint's position from its leader's), rad or m."""
        held = dict(hold)
        mimics = {name: (leader, multiplier, offset) for name, leader, multiplier, offset in self.mimics}
        given = {}
        for name, value in held.items():
            if name in mimics:
                leader, multiplier, offset = mimics[name]
                default = multiplier * float(held.get(leader, 0.0)) + offset
            else:
                default = 0.0
            if value != default:
                given[name] = value
        return given

    @property
    def names(self) -> tuple:
        """Chain joint names, base to tip."""
        return tuple(j.name for j in self.joints)


# ------------------------------------------------------------------ paths
def robot_data_dir(label: str, key: str = "robot.urdf") -> Path:
    """The ``robots`` folder of the installed example-robot-data package.

    The cmeel wheels (example-robot-data >= 4 on PyPI) install it as
    ``share/example-robot-data/robots`` inside their prefix; older wheels
    and conda builds expose the same folder as
    ``example_robot_data.robots_loader.EXAMPLE_ROBOT_DATA_MODEL_DIR``.

    Raises
    ------
    ProblemError
        The package is not installed (the message names the ``robots`` extra).
    """
    found = _DATA_DIR.get("robots")
    if found is not None and found.is_dir():
        return found
    folder = _find_robot_data()
    if folder is None:
        raise ProblemError(f"{label}: {key}: the robot data example-robot-data are not installed; {_INSTALL_HINT}")
    _DATA_DIR["robots"] = folder
    return folder


_DATA_DIR: dict = {}


def _find_robot_data() -> Path | None:
    try:
        distribution = importlib.metadata.distribution("example-robot-data")
    except importlib.metadata.PackageNotFoundError:
        distribution = None
    if distribution is not None:
        for file in distribution.files or ():
            parts = file.parts
            for k in range(len(parts) - 2):
                if parts[k : k + 3] == ("share", "example-robot-data", "robots"):
                    folder = Path(distribution.locate_file(Path(*parts[: k + 3])))
                    if folder.is_dir():
                        return folder
    try:
        from example_robot_data import robots_loader  # noqa: PLC0415 - optional dependency
    except ImportError:
        robots_loader = None
    folder = getattr(robots_loader, "EXAMPLE_ROBOT_DATA_MODEL_DIR", None)
    if folder is not None and Path(folder).is_dir():
        return Path(folder)
    return None


def resolve_urdf_path(value: str, folder: Path | None, label: str, key: str = "robot.urdf") -> Path:
    """The file a ``robot.urdf`` value names.

    Parameters
    ----------
    value : str
        A path relative to ``folder`` (or absolute), or
        ``"example-robot-data:<path inside the package's robots folder>"``.
    folder : pathlib.Path or None
        Folder of the problem file (``None``: the working directory).
    label, key : str
        File name and key path that start error messages.

    Raises
    ------
    ProblemError
        The file does not exist, or the robot data are not installed.
    """
    if value.startswith(ROBOT_DATA_PREFIX):
        inner = value[len(ROBOT_DATA_PREFIX) :].lstrip("/")
        root = robot_data_dir(label, key)
        path = root / inner
        if not inner or not path.is_file():
            hint = ""
            if inner:
                stem = Path(inner).name
                found = sorted(str(p.relative_to(root)) for p in root.glob(f"*/*/{stem}"))
                hint = f", did you mean '{ROBOT_DATA_PREFIX}{found[0]}'?" if found else ""
            raise ProblemError(f"{label}: {key}: no such file in example-robot-data ({root}){hint} (got {value!r})")
        return path
    path = Path(value)
    if not path.is_absolute():
        path = (folder if folder is not None else Path.cwd()) / path
    if not path.is_file():
        raise ProblemError(f"{label}: {key}: URDF file not found: {path} (got {value!r})")
    return path


# ----------------------------------------------------------------- reading
_CACHE: dict = {}


def read_urdf(
    path: str | os.PathLike, tip: str, hold=None, base=None, label: str | None = None, key: str = "robot.urdf"
) -> UrdfRobot:
    """Read the chain from a URDF file's root link to ``tip``.

    Parameters
    ----------
    path : str or path-like
        The URDF file.
    tip : str
        Link where the chain ends (its frame is the tool frame).
    hold : mapping of str to float, optional
        Positions of joints off the chain, rad or m (default 0 each).
    base : numpy.ndarray (4, 4), optional
        Pose of the root link in the world frame (default identity).
    label : str, optional
        Problem file name that starts error messages (default the URDF path).
    key : str
        Key path of the URDF in the problem file, for messages.

    Returns
    -------
    UrdfRobot

    Raises
    ------
    ProblemError
        One line naming the file, the key path or URDF element and the value:
        an unreadable or malformed file, an unknown ``tip``, no movable joint
        between the root and ``tip``, a ``floating`` or ``planar`` joint on
        the chain, a bad ``hold`` entry, or non-physical inertial data.
    """
    path = Path(path)
    label = label or str(path)
    try:
        raw = path.read_bytes()
    except OSError as exc:
        raise ProblemError(f"{label}: {key}: cannot read the URDF file {path}: {exc.strerror or exc}") from None
    hold = dict(hold or {})
    base = np.eye(4) if base is None else np.asarray(base, dtype=float)
    digest = hashlib.sha256(raw).hexdigest()
    cache_key = (str(path), digest, tip, tuple(sorted(hold.items())), base.tobytes(), label, key)
    robot = _CACHE.get(cache_key)
    if robot is None:
        robot = _Reader(path, raw, digest, label, key).chain(tip, hold, base)
        if len(_CACHE) > 32:
            _CACHE.clear()
        _CACHE[cache_key] = robot
    return robot


def _motion(joint, position: float) -> np.ndarray:
    """Transform of a one-dof joint at ``position`` (rad or m) about / along its axis."""
    out = np.eye(4)
    axis = _snap(_unit(joint.axis))
    if joint.type in ("revolute", "continuous"):
        kx = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
        out[:3, :3] = np.eye(3) + np.sin(position) * kx + (1 - np.cos(position)) * (kx @ kx)
    elif joint.type == "prismatic":
        out[:3, 3] = axis * position
    return out


def _unit(axis) -> np.ndarray:
    axis = np.asarray(axis, dtype=float)
    return axis / np.linalg.norm(axis)


SNAP_TOLERANCE = 1e-10
"""Rotation entries (and axis components) this close to 0 or +-1 are taken as exact."""


def _snap(array: np.ndarray) -> np.ndarray:
    """Exact 0 and +-1 for entries within :data:`SNAP_TOLERANCE` of them.

    URDF files write right angles as ``1.5707963267948966`` or ``1.57079632679``, so
    their rotations hold ``cos = 6e-17`` or ``4.9e-12`` where 0 is meant; as exact
    zeros they drop out of the symbolic model (a smaller expression graph, 20 % on
    the Panda), and the frames turn by less than 1e-10 rad.
    """
    out = np.array(array, dtype=float)
    for value in (0.0, 1.0, -1.0):
        out[np.abs(out - value) < SNAP_TOLERANCE] = value
    return out


def _snap_rotation(transform: np.ndarray) -> np.ndarray:
    """A 4x4 transform with its rotation block snapped (the translation as given)."""
    out = np.array(transform, dtype=float)
    out[:3, :3] = _snap(out[:3, :3])
    return out


def _origin(element) -> np.ndarray:
    """The ``<origin>`` of a joint or inertial element (identity when absent), snapped."""
    return np.eye(4) if element.origin is None else _snap_rotation(element.origin)


class _Reader:
    """One URDF file: XML checks, yourdfpy parsing and the chain assembly."""

    def __init__(self, path: Path, raw: bytes, digest: str, label: str, key: str):
        self.path = path
        self.digest = digest
        self.label = label
        self.key = key
        self.where = f"{label}: {key}: {path}"
        self._check_xml(raw)
        try:
            import yourdfpy  # noqa: PLC0415 - optional dependency (the robots extra)
        except ImportError:
            raise ProblemError(f"{label}: {key}: reading URDF files needs yourdfpy; {_INSTALL_HINT}") from None
        try:
            self.urdf = yourdfpy.URDF.load(
                io.BytesIO(raw),
                build_scene_graph=False,
                build_collision_scene_graph=False,
                load_meshes=False,
                load_collision_meshes=False,
            )
        except (ValueError, TypeError, KeyError, AttributeError, IndexError) as exc:
            raise self.error(f"malformed URDF ({type(exc).__name__}: {exc})") from None
        self.links = {link.name: link for link in self.urdf.robot.links}
        self.joints = {joint.name: joint for joint in self.urdf.robot.joints}

    def error(self, what: str, element: str | None = None) -> ProblemError:
        where = f"{self.where}: {element}" if element else self.where
        return ProblemError(" ".join(f"{where}: {what}".split()))

    # ------------------------------------------------------------ raw XML
    def _check_xml(self, raw: bytes) -> None:
        """Well-formed XML and the attributes yourdfpy would default silently."""
        try:
            from lxml import etree  # noqa: PLC0415 - installed with yourdfpy
        except ImportError:
            raise ProblemError(
                f"{self.label}: {self.key}: reading URDF files needs yourdfpy; {_INSTALL_HINT}"
            ) from None
        try:
            root = etree.fromstring(raw, parser=etree.XMLParser(remove_comments=True))
        except etree.XMLSyntaxError as exc:
            raise self.error(f"not a well-formed XML file: {exc}") from None
        if root.tag != "robot":
            raise self.error(f"the root element is <{root.tag}>, expected <robot>")
        if not root.get("name"):
            raise self.error("missing attribute name", "<robot>")
        names = {"link": set(), "joint": set()}
        for tag in ("link", "joint"):
            for element in root.findall(tag):
                name = element.get("name")
                if not name:
                    raise self.error(f"a <{tag}> without a name attribute (line {element.sourceline})")
                if name in names[tag]:
                    raise self.error(f"two <{tag}> elements have this name", f'<{tag} name="{name}">')
                names[tag].add(name)
        for element in root.findall("joint"):
            name = element.get("name")
            where = f'<joint name="{name}">'
            kind = element.get("type")
            if kind not in _ALL_TYPES:
                raise self.error(f"type must be one of {', '.join(_ALL_TYPES)} (got {kind!r})", where)
            for side in ("parent", "child"):
                child = element.find(side)
                link = child.get("link") if child is not None else None
                if not link:
                    raise self.error(f"missing <{side} link=...>", where)
                if link not in names["link"]:
                    raise self.error(f"<{side} link> names no <link> of the file (got {link!r})", where)
        for element in root.findall("link"):
            inertial = element.find("inertial")
            if inertial is None:
                continue
            where = f'<link name="{element.get("name")}"> <inertial>'
            mass = inertial.find("mass")
            if mass is None or mass.get("value") is None:
                raise self.error("missing <mass value=...>", where)
            inertia = inertial.find("inertia")
            if inertia is None:
                raise self.error("missing <inertia>", where)
            for attribute in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"):
                if inertia.get(attribute) is None:
                    raise self.error(f"<inertia> misses attribute {attribute}", where)

    # ------------------------------------------------------------- chain
    def chain(self, tip: str, hold: dict, base: np.ndarray) -> UrdfRobot:
        parent_joint = {}
        for joint in self.joints.values():
            if joint.child in parent_joint:
                raise self.error(
                    f"link {joint.child!r} is the child of two joints "
                    f"({parent_joint[joint.child].name!r}, {joint.name!r})"
                )
            parent_joint[joint.child] = joint
        roots = [name for name in self.links if name not in parent_joint]
        if tip not in self.links:
            close = difflib.get_close_matches(tip, list(self.links), n=1, cutoff=0.6)
            hint = f", did you mean '{close[0]}'?" if close else ""
            raise ProblemError(f"{self.label}: robot.tip: no link of that name in {self.path}{hint} (got {tip!r})")
        path, link, seen = [], tip, {tip}
        while link in parent_joint:
            joint = parent_joint[link]
            path.append(joint)
            link = joint.parent
            if link in seen:
                raise self.error(f"the joints form a loop through link {link!r}; a URDF is a tree")
            seen.add(link)
        path.reverse()
        root = link
        if len(roots) != 1:
            raise ProblemError(
                f"{self.label}: robot.tip: no chain from the root link to {tip!r} in {self.path}: "
                f"the file has {len(roots)} root links ({', '.join(map(repr, roots[:4]))}), "
                f"{tip!r} hangs from {root!r} (got {tip!r})"
            )
        for joint in path:
            if joint.type in ("floating", "planar"):
                raise self.error(
                    f"a {joint.type} joint on the chain from {root!r} to {tip!r} "
                    "(chain joints are revolute, continuous, prismatic or fixed)",
                    f'<joint name="{joint.name}">',
                )
            if joint.type in MOVING_TYPES and joint.mimic is not None:
                raise self.error(
                    f"a mimic joint on the chain from {root!r} to {tip!r} is not supported",
                    f'<joint name="{joint.name}">',
                )
        for joint in self.joints.values():
            if joint.type in MOVING_TYPES:
                self._check_axis(joint)
        chain_joints = [j for j in path if j.type in MOVING_TYPES]
        if not chain_joints:
            raise ProblemError(
                f"{self.label}: robot.tip: no chain from the root link {root!r} to "
                f"{tip!r} in {self.path}: no revolute, continuous or prismatic joint "
                f"between them (got {tip!r})"
            )
        on_chain = {j.name for j in chain_joints}
        held = self._held_positions(hold, on_chain)
        joints = tuple(self._chain_joint(j) for j in chain_joints)
        chain, moving_mass, total_mass = self._assemble(root, tip, on_chain, held, base)
        return UrdfRobot(
            path=str(self.path),
            sha256=self.digest,
            robot_name=self.urdf.robot.name,
            root=root,
            tip=tip,
            chain=chain,
            joints=joints,
            hold=tuple(sorted(held.items())),
            mimics=self._mimics(on_chain),
            joint_types=tuple((j.name, j.type) for j in self.joints.values()),
            moving_mass=moving_mass,
            total_mass=total_mass,
        )

    def _mimics(self, on_chain: set) -> tuple:
        return tuple(
            (
                joint.name,
                joint.mimic.joint,
                1.0 if joint.mimic.multiplier is None else float(joint.mimic.multiplier),
                0.0 if joint.mimic.offset is None else float(joint.mimic.offset),
            )
            for joint in self.joints.values()
            if joint.type in MOVING_TYPES
            and joint.name not in on_chain
            and joint.mimic is not None
            and joint.mimic.joint in self.joints
        )

    def _held_positions(self, hold: dict, on_chain: set) -> dict:
        for name, value in hold.items():
            joint = self.joints.get(name)
            where = f"{self.label}: robot.hold.{name}"
            if joint is None:
                close = difflib.get_close_matches(name, list(self.joints), n=1, cutoff=0.6)
                hint = f", did you mean '{close[0]}'?" if close else ""
                raise ProblemError(f"{where}: no joint of that name in {self.path}{hint} (got {value!r})")
            if name in on_chain:
                raise ProblemError(
                    f"{where}: a joint on the chain moves with the trajectory; "
                    f"hold is for joints off the chain (got {value!r})"
                )
            if joint.type not in MOVING_TYPES:
                raise ProblemError(f"{where}: a {joint.type} joint has no position to hold (got {value!r})")
        held = {}
        mimics = {name: (leader, multiplier, offset) for name, leader, multiplier, offset in self._mimics(on_chain)}
        for joint in self.joints.values():
            if joint.type not in MOVING_TYPES or joint.name in on_chain:
                continue
            if joint.name in hold:
                value = float(hold[joint.name])
            elif joint.name in mimics:
                leader, multiplier, offset = mimics[joint.name]
                if leader in on_chain:
                    raise self.error(
                        f"follows the chain joint {leader!r} (mimic) but hangs off the "
                        "chain, so its link cannot be held rigidly",
                        f'<joint name="{joint.name}">',
                    )
                value = multiplier * float(hold.get(leader, 0.0)) + offset
            else:
                value = 0.0
            limit = joint.limit
            if (
                joint.type != "continuous"
                and limit is not None
                and limit.lower is not None
                and limit.upper is not None
                and not limit.lower <= value <= limit.upper
            ):
                raise ProblemError(
                    f"{self.label}: robot.hold.{joint.name}: outside the joint's "
                    f"<limit> [{limit.lower:g}, {limit.upper:g}] in {self.path} "
                    f"(got {value!r})"
                )
            held[joint.name] = value
        return held

    def _check_axis(self, joint) -> None:
        axis = np.asarray(joint.axis, dtype=float)
        if axis.shape != (3,) or not np.all(np.isfinite(axis)) or np.linalg.norm(axis) == 0:
            raise self.error(
                f"<axis xyz> must be a non-zero vector (got {axis.tolist()})", f'<joint name="{joint.name}">'
            )

    def _chain_joint(self, joint) -> UrdfJoint:
        where = f'<joint name="{joint.name}">'
        limit = joint.limit
        limits = effort = velocity = None
        if limit is not None:
            effort, velocity = limit.effort, limit.velocity
            if joint.type != "continuous" and (limit.lower is not None or limit.upper is not None):
                lower = 0.0 if limit.lower is None else float(limit.lower)
                upper = 0.0 if limit.upper is None else float(limit.upper)
                if not lower < upper:
                    raise self.error(f"<limit> needs lower < upper (got lower {lower:g}, upper {upper:g})", where)
                limits = (lower, upper)
            if effort is not None and not (np.isfinite(effort) and effort >= 0):
                raise self.error(f"<limit effort> must be >= 0 (got {effort!r})", where)
        kind = "prismatic" if joint.type == "prismatic" else "revolute"
        return UrdfJoint(
            name=joint.name,
            urdf_type=joint.type,
            kind=kind,
            limits=limits,
            effort=None if effort is None else float(effort),
            velocity=None if velocity is None else float(velocity),
        )

    def _link_body(self, link, placement: np.ndarray) -> Body | None:
        """The link's inertia about the origin of the frame ``placement`` maps it into."""
        inertial = link.inertial
        if inertial is None:
            return None
        where = f'<link name="{link.name}"> <inertial>'
        mass = float(inertial.mass)
        if not (np.isfinite(mass) and mass >= 0):
            raise self.error(f"<mass value> must be >= 0, kg (got {mass!r})", where)
        inertia = np.asarray(inertial.inertia, dtype=float)
        scale = max(float(np.max(np.abs(inertia))), 1e-300)
        if not np.all(np.isfinite(inertia)) or np.linalg.eigvalsh(inertia / scale)[0] < -1e-9:
            raise self.error("<inertia> is not positive semidefinite", where)
        frame = placement @ _origin(inertial)
        rotation = frame[:3, :3]
        return Body.from_com(mass, frame[:3, 3], rotation @ inertia @ rotation.T)

    def _assemble(self, root: str, tip: str, on_chain: set, held: dict, base: np.ndarray):
        children: dict = {}
        for joint in self.joints.values():
            children.setdefault(joint.parent, []).append(joint)
        index = {}
        fixed, bodies = [], []
        owner = {root: (-1, base)}
        stack = [root]
        total_mass = 0.0
        while stack:
            name = stack.pop()
            body_index, placement = owner[name]
            link = self.links[name]
            if link.inertial is not None:
                total_mass += float(link.inertial.mass)
            if body_index >= 0:
                body = self._link_body(link, placement)
                if body is not None:
                    bodies[body_index].append(body)
            for joint in children.get(name, ()):
                origin = _origin(joint)
                if joint.name in on_chain:
                    index[joint.name] = len(fixed)
                    fixed.append((joint, placement @ origin))
                    bodies.append([])
                    owner[joint.child] = (len(fixed) - 1, np.eye(4))
                else:
                    owner[joint.child] = (body_index, placement @ origin @ _motion(joint, held.get(joint.name, 0.0)))
                stack.append(joint.child)
        order = sorted(index, key=index.get)
        joints = []
        moving_mass = 0.0
        for name in order:
            joint, transform = fixed[index[name]]
            parts = bodies[index[name]]
            mass = sum(b.mass for b in parts)
            moving_mass += mass
            body = Body(
                float(mass),
                sum((b.first_moment for b in parts), np.zeros(3)),
                sum((b.inertia_origin for b in parts), np.zeros((3, 3))),
            )
            kind = "prismatic" if joint.type == "prismatic" else "revolute"
            joints.append(ChainJoint(_snap_rotation(transform), _snap(_unit(joint.axis)), kind, 0.0, body))
        tip_frame = _snap_rotation(owner[tip][1])
        offsets = tuple(np.eye(4) for _ in joints[:-1]) + (tip_frame,)
        return Chain(tuple(joints), tip_frame, offsets), float(moving_mass), float(total_mass)
