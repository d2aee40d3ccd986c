"""The :class:`Problem` object and the two ways in: a TOML file or nested dicts."""

from __future__ import annotations

import copy
import dataclasses
import functools
import os
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dlcc.problem.keypaths import _format_path, _name_hint, _parse_path, _plain, _set_path, _show
from dlcc.problem.keys import _PROBLEM_KEYS, _TOP_KEYS
from dlcc.problem.plausibility import check_units
from dlcc.problem.read_robot import _read_robot, require_motors
from dlcc.problem.reader import (
    _read_constraints,
    _read_controller,
    _read_payload,
    _read_scenarios,
    _read_solver,
    _read_tool,
    _read_trajectory,
    check_orientation,
)
from dlcc.problem.schema import (
    Constraints,
    Controller,
    Payload,
    ProblemError,
    ProblemWarning,
    Robot,
    Solver,
    Tool,
    Trajectory,
    plain,
    trusted_sections,
)
from dlcc.problem.section import _TRUSTED
from dlcc.problem.tables import _Reader


@dataclass(frozen=True, kw_only=True)
class Problem:
    """A complete, validated DLCC problem: the one truth about it.

    Build one from a file (:func:`load_problem`), from nested dicts
    (:func:`problem_from_dict`) or from its sections in Python::

        problem = dlcc.Problem(robot=dlcc.Robot(joints=(...)),
                               trajectory=dlcc.Trajectory(duration=1.0, start=..., goal=...))

    Construction validates the whole problem as the file reader does (one-line
    :class:`~dlcc.errors.ProblemError`), and so do ``dataclasses.replace``,
    :meth:`replace` and :meth:`with_values`. :meth:`to_dict` gives the TOML-shaped dict
    and :func:`save_problem` the file; both are derived from the sections.

    Attributes
    ----------
    name : str
    gravity : tuple of 3 float
        Gravity in the base frame, m/s^2.
    robot : Robot
    tool : Tool
        The fixed tool at the tip and its tool point (``[tool]``).
    payload : Payload
    trajectory : Trajectory
    constraints : Constraints
    solver : Solver
    controller : Controller or None
    source : str or None
        File the problem was loaded from: it names errors and anchors a relative URDF
        path; not compared (a problem equals its copy from :meth:`to_dict`).
    scenarios : tuple of Scenario
        The ``[[scenarios]]`` tables (robust capacity): each is this problem with some
        values changed; empty for an ordinary problem.
    """

    name: str = "problem"
    gravity: tuple = (0.0, 0.0, -9.81)
    robot: Robot
    tool: Tool = field(default_factory=Tool)
    payload: Payload = field(default_factory=Payload)
    trajectory: Trajectory
    constraints: Constraints = field(default_factory=Constraints)
    solver: Solver = field(default_factory=Solver)
    controller: Controller | None = None
    source: str | None = field(default=None, compare=False)
    scenarios: tuple = ()
    variants: tuple = field(default=(), compare=False, repr=False)

    def __post_init__(self) -> None:
        if _TRUSTED.get():
            return
        label = self.source or (self.name if isinstance(self.name, str) else None)
        checked = problem_from_dict(self.to_dict(), source=self.source, label=label)
        for item in dataclasses.fields(self):
            object.__setattr__(self, item.name, getattr(checked, item.name))

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n

    @property
    def data(self) -> dict:
        """The TOML-shaped dict of the problem: the same as :meth:`to_dict` (kept for
        code written when the problem kept its raw TOML data)."""
        return self.to_dict()

    def to_dict(self) -> dict:
        """The problem as the nested dicts of a TOML file (:func:`problem_from_dict` reads
        them back into an equal problem).

        Every section writes its required keys and the values that differ from their
        defaults; ``problem.name`` and ``problem.gravity`` are always written. A URDF
        file given relative to the problem file is written as its absolute path.

        Returns
        -------
        dict
            A new dict on every call (changing it does not change the problem).
        """
        return copy.deepcopy(self._tables)

    @functools.cached_property
    def _tables(self) -> dict:
        tables: dict = {"problem": {"name": self.name, "gravity": plain(self.gravity)}, "robot": plain(self.robot)}
        tool, payload = _load_tables(self.tool, self.payload, self.source or self.name)
        if tool:
            tables["tool"] = tool
        if payload:
            tables["payload"] = payload
        tables["trajectory"] = plain(self.trajectory)
        for key in ("constraints", "controller", "solver"):
            table = plain(getattr(self, key))
            if table:
                tables[key] = table
        if self.scenarios:
            tables["scenarios"] = [_scenario_table(scenario, i) for i, scenario in enumerate(self.scenarios)]
        return tables

    def replace(self, **changes: Any) -> "Problem":
        """A copy with some sections replaced, validated like a new problem.

        Parameters
        ----------
        **changes
            Fields of :class:`Problem` (``constraints=``, ``robot=``, ``name=``, ...).
            To change one value, :meth:`with_values` is shorter:
            ``p.with_values({"constraints.deflection": 0.02})`` is
            ``p.replace(constraints=dataclasses.replace(p.constraints, deflection=0.02))``.

        Returns
        -------
        Problem

        Raises
        ------
        ProblemError
            A value that fails validation.
        """
        return dataclasses.replace(self, **changes)

    def with_values(self, values: Mapping[str, Any]) -> "Problem":
        """Return a new, validated problem with some values changed.

        Parameters
        ----------
        values : mapping of str to value
            Key path to new value, for example
            ``{"constraints.deflection": 0.02,
            "robot.joints[1].drive.stiffness": 5e3, "trajectory.start[0]": 0.1}``.
            Key paths follow the TOML file (``trajectory.from``; the field
            name ``trajectory.from_`` is accepted too), list indices are
            zero-based. An entry of a tool or payload vector the file does
            not set (``payload.cog[2]``, ``tool.cog[0]``) starts from the
            value in force (``payload.cog`` defaults to the tool point);
            ``payload.tool`` and ``tool.tcp`` name the same point and set
            whichever the file uses. ``None`` removes the key (for example, a stiffness of
            ``None`` makes the joint rigid). NumPy scalars and arrays are
            converted to Python numbers and lists.

        Returns
        -------
        Problem
            A new problem; ``self`` is unchanged.

        Raises
        ------
        ProblemError
            Malformed or unknown key path, index out of range, or a value
            that fails validation.
        """
        label = self.source or _name_hint({"problem": {"name": self.name}}) or "<dict>"
        data = self.to_dict()
        for key_path, value in values.items():
            if self.robot.urdf is not None and isinstance(key_path, str) and key_path.startswith("robot.joints"):
                raise ProblemError(
                    f"{label}: {key_path}: a URDF robot has no robot.joints table; its drives "
                    f"are robot.drives.NAME (chain joints: {', '.join(self.robot.names)}) "
                    f"(got {_show(_plain(value))})"
                )
            self._set_value(data, key_path, value, label)
        return problem_from_dict(data, source=self.source, label=label)

    def _set_value(self, data: dict, key_path: str, value: Any, label: str) -> None:
        """Set a key path of this problem's tables ``data`` (:meth:`to_dict`): ``payload.tool``
        and ``tool.tcp`` as the tables name the point, a vector left out at its default
        filled in first."""
        key_path = _tool_point_alias(data, key_path, label)
        self._fill_load_vector(data, key_path, label)
        _set_path(data, key_path, _plain(value), label)

    def _fill_load_vector(self, data: dict, key_path: str, label: str) -> None:
        """Write the value in force of a list the data lack (a vector at its default, which
        :meth:`to_dict` leaves out), so that one entry of it (``payload.cog[2]``,
        ``robot.base.xyz[0]``) can be set."""
        tokens = _parse_path(key_path, label)
        for position, token in enumerate(tokens):
            if not isinstance(token, int) or position == 0:
                continue
            value = self._value_in_force(tokens[:position])
            if not isinstance(value, (tuple, list)):
                continue
            node: Any = data
            for key in tokens[: position - 1]:
                if isinstance(key, int):
                    node = node[key] if isinstance(node, list) and key < len(node) else None
                elif isinstance(node, dict):
                    node = node.setdefault(key, {})
                else:
                    node = None
                if node is None:
                    return
            name = tokens[position - 1]
            if isinstance(node, dict) and node.get(name) is None:
                node[name] = plain(value)

    def _value_in_force(self, tokens: list) -> Any:
        """The typed value at a key path's tokens (``None`` where no field holds it)."""
        head, rest = tokens[0], tokens[1:]
        if head == "robot" and rest[:1] == ["base"] and len(rest) == 2:
            return getattr(self.robot, f"base_{rest[1]}", None)
        if head == "robot" and rest[:1] == ["drives"] and len(rest) >= 3:
            joint = next((j for j in self.robot.joints if j.name == rest[1]), None)
            node: Any = None if joint is None else joint.drive
            rest = rest[2:]
        else:
            node = getattr(self, head, None)
        for token in rest:
            if isinstance(token, int):
                node = node[token] if isinstance(node, (tuple, list)) and token < len(node) else None
            else:
                renamed = {value: key for key, value in getattr(node, "_RENAMED", {}).items()}
                node = getattr(node, renamed.get(token, token), None)
            if node is None:
                return None
        return node

    def scenario_problems(self) -> tuple:
        """The problem of each scenario (validated, without scenarios of its own).

        Returns
        -------
        tuple of Problem
            One per ``[[scenarios]]`` table, in file order; empty when the problem has
            no scenarios. The nominal problem is not among them unless a scenario
            repeats it (an empty table does).
        """
        return self.variants

    def get_value(self, key_path: str) -> Any:
        """Return the value at a key path of :meth:`with_values`, as :meth:`to_dict` has it.

        Parameters
        ----------
        key_path : str
            For example ``"robot.joints[0].drive.stiffness"``.

        Returns
        -------
        value
            The value in TOML form (numbers, lists, tables), or ``None`` when the key is
            absent from :meth:`to_dict`: the field is at its default (a rigid joint's
            stiffness, a URDF joint's torque cap from ``<limit effort>``, ...).

        Raises
        ------
        ProblemError
            Malformed key path or index out of range.
        """
        label = self.source or self.name
        node: Any = self._tables
        for token in _parse_path(key_path, label):
            if isinstance(token, int):
                if not isinstance(node, list) or token >= len(node):
                    raise ProblemError(f"{label}: {key_path}: index out of range (got {token})")
                node = node[token]
            else:
                if not isinstance(node, dict):
                    raise ProblemError(f"{label}: {key_path}: {token} is not inside a table")
                node = node.get(token)
                if node is None:
                    return None
        return copy.deepcopy(node)


def _load_tables(tool: Tool, payload: Payload, label: str) -> tuple:
    """The ``[tool]`` and ``[payload]`` tables, the tool point written once.

    ``payload.tool`` is the old name of ``tool.tcp`` and mirrors it; a problem built in
    Python may set either (the other left at 0). A tool that is only a point is written
    the old way (``payload.tool``), so an old file's tables stay as they were.
    """
    tool_table, payload_table = plain(tool), plain(payload)
    point, tcp = tuple(payload.tool), tuple(tool.tcp)
    if tcp != point and point != (0.0, 0.0, 0.0):
        if tcp != (0.0, 0.0, 0.0):
            raise ProblemError(
                f"{label}: payload.tool: the old name of tool.tcp, and the two differ (tool.tcp = "
                f"{_show(list(tcp))}): change the tool point with "
                f"with_values({{'tool.tcp': [...]}}), or give both the same point "
                f"(got {_show(list(point))})"
            )
        tcp = point
    payload_table.pop("tool", None)
    if payload.cog is not None and tuple(payload.cog) == tcp:
        payload_table.pop("cog", None)
    tool_table.pop("tcp", None)
    if tcp != (0.0, 0.0, 0.0):
        if tool_table:
            tool_table = {"tcp": list(tcp), **tool_table}
        else:
            payload_table = {"tool": list(tcp), **payload_table}
    return tool_table, payload_table


def _scenario_table(scenario, index: int) -> dict:
    """A scenario's table; the reader's default name (``scenarios[i]``) is not written."""
    table = plain(scenario)
    if table.get("name") == f"scenarios[{index}]":
        del table["name"]
    return table


def load_problem(path: str | os.PathLike) -> Problem:
    """Read, validate and return a problem file.

    Parameters
    ----------
    path : str or path-like
        TOML problem file (format: docs/problem-format.md).

    Returns
    -------
    Problem
        Frozen, validated problem; ``source`` is ``str(path)``, ``name``
        defaults to the file stem, ``data`` holds the raw TOML tables.

    Raises
    ------
    ProblemError
        One line ``"<file>: <key.path>: <what is wrong> (got <value>)"``;
        file-level problems (missing, unreadable, empty, not TOML) name the
        file only.

    Warns
    -----
    ProblemWarning
        Accepted but suspicious values, one line each: an inertia that is
        positive semidefinite but violates the triangle inequality, and the
        unit slips of :mod:`dlcc.problem.plausibility` (angles beyond 2 pi,
        R_p comparable to the arm's reach, a link mass or inertia far
        outside what the link's size suggests).
    """
    if not isinstance(path, (str, os.PathLike)):
        raise ProblemError(f"{path!r}: expected a file path")
    label = os.fspath(path)
    try:
        raw = Path(path).read_bytes()
    except FileNotFoundError:
        raise ProblemError(f"{label}: file not found") from None
    except IsADirectoryError:
        raise ProblemError(f"{label}: is a folder, not a problem file") from None
    except OSError as exc:
        raise ProblemError(f"{label}: cannot read the file: {exc.strerror or exc}") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        raise ProblemError(f"{label}: not a UTF-8 text file") from None
    if not text.strip():
        raise ProblemError(f"{label}: the file is empty")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as exc:
        message = " ".join(str(exc).split())
        raise ProblemError(f"{label}: not a valid TOML file: {message}") from None
    if not data:
        raise ProblemError(f"{label}: the file holds no tables or keys (only comments?)")
    return problem_from_dict(data, source=label)


def problem_from_dict(data: Mapping[str, Any], source: str | None = None, label: str | None = None) -> Problem:
    """Validate a problem given as nested dicts: the tables of a problem file.

    ``data`` has the structure ``tomllib`` gives a problem file
    (docs/problem-format.md documents every key and its unit): one dict per
    table, one list of dicts per array of tables. Its top-level keys:

    ``"problem"`` (required)
        ``{"name": str, "gravity": [gx, gy, gz]}``; gravity in m/s^2, base
        frame (default ``[0, 0, -9.81]``).
    ``"robot"`` (required)
        A DH chain, ``{"joints": [joint, ...]}`` base to tip, each joint
        ``{"type": "revolute" | "prismatic", "a": m, "alpha": rad, "d": m,
        "theta": rad, "offset": rad or m, "limits": [lower, upper],
        "link": {"mass": kg, "com": [x, y, z] m, "inertia": [Ixx, Iyy, Izz,
        Ixy, Ixz, Iyz] kg m^2}, "drive": drive}``; or a URDF robot,
        ``{"urdf": path, "tip": link, "hold": {joint: rad or m}, "drives":
        {joint name: drive}}``. A ``drive`` is ``{"stiffness": N m/rad (absent:
        rigid), "rotor_inertia": kg m^2, "damping": N m s/rad, "friction":
        N m s/rad, "stall_torque": N m, "no_load_speed": rad/s,
        "torque_limit": N m}`` (N, N/m, m/s and kg for prismatic joints). Both
        forms take ``"base": {"xyz": [m, m, m], "rpy": [rad, rad, rad]}``.
    ``"trajectory"`` (required)
        ``{"duration": s, "space": "joint", "start": [...], "goal": [...]}``
        (one value per joint, rad or m), or ``"space": "task"`` with a
        ``"shape"`` (``"polynomial"``: ``"x"``, ``"y"``, ``"z"`` coefficient
        lists; ``"line"``: ``"from"``, ``"to"``; ``"circle"``: ``"center"``,
        ``"radius"``, ``"normal"``, ``"turns"``), in m.
    ``"tool"``, ``"payload"``, ``"constraints"``, ``"controller"``, ``"solver"``, ``"scenarios"`` (optional)
        ``{"tcp": [m, m, m], "mass": kg, "cog": [m, m, m], "inertia": [6 x kg
        m^2]}`` (tip frame); ``{"cog": [m, m, m], "shape": {"box": [a, b, c]}
        (or cylinder, sphere; m), "inertia_per_kg": [6 x m^2], "rpy": [rad, rad,
        rad], "experimental_mass": kg, "radius_of_gyration": m}`` (``"tool":
        [m, m, m]`` is the old name of ``tool.tcp``); ``{"deflection": R_p in m,
        "settle": bool}``; ``{"kp": [...], "kd": [...]}``; any ``[solver]`` key
        (``{"method": "collocation", "nodes": 100, ...}``); a list of ``{key
        path: value}`` dicts.

    Parameters
    ----------
    data : mapping
        The problem tables. A value of ``None`` means the key is absent (its
        default applies).
    source : str, optional
        File the data came from: it names errors, gives the default name, and
        a relative ``robot.urdf`` is found next to it (else in the working
        directory).
    label : str, optional
        Name used in error messages; default ``source``, else the problem
        name, else ``"<dict>"``.

    Returns
    -------
    Problem
        Frozen and validated; ``source`` as given.

    Raises
    ------
    ProblemError
        Invalid data, one line naming the label, the key path and the value
        (see :func:`load_problem`).

    Warns
    -----
    ProblemWarning
        Accepted but suspicious values (see :func:`load_problem`).

    Examples
    --------
    A planar arm of two 1 m, 1 kg rods with elastic joints, lifted in 1 s:

    >>> rod = {"mass": 1.0, "com": [-0.5, 0.0, 0.0],
    ...        "inertia": [0.0, 0.0833, 0.0833, 0.0, 0.0, 0.0]}
    >>> problem = problem_from_dict({
    ...     "problem": {"name": "two-link", "gravity": [0.0, -9.81, 0.0]},
    ...     "robot": {"joints": [
    ...         {"type": "revolute", "a": 1.0, "link": rod,
    ...          "drive": {"stiffness": 2000.0, "rotor_inertia": 0.05,
    ...                    "stall_torque": 60.0, "no_load_speed": 8.0}},
    ...         {"type": "revolute", "a": 1.0, "link": rod,
    ...          "drive": {"stiffness": 2000.0, "rotor_inertia": 0.05,
    ...                    "stall_torque": 30.0, "no_load_speed": 10.0}}]},
    ...     "payload": {"experimental_mass": 1.0},
    ...     "trajectory": {"duration": 1.0, "start": [-1.5708, 0.0], "goal": [0.0, 1.5708]},
    ...     "constraints": {"deflection": 0.01, "settle": True},
    ...     "solver": {"method": "pointwise", "nodes": 50},
    ... })
    >>> problem.n, problem.robot.joints[1].drive.stall_torque, problem.constraints.deflection
    (2, 30.0, 0.01)
    >>> problem.name, problem.solver.method, problem.solver.mode
    ('two-link', 'pointwise', 'tracking')

    A key path that is wrong raises ``ProblemError`` with one line such as
    ``"<dict>: robot.joints: at least one joint is required (got [])"``.
    """
    if label is None:
        label = source or _name_hint(data) or "<dict>"
    with trusted_sections():
        return _read_problem(data, source, label)


def _read_problem(data: Mapping[str, Any], source: str | None, label: str) -> Problem:
    reader = _Reader(label)
    top = reader.table(data, "", _TOP_KEYS, required=("problem", "robot", "trajectory"))

    meta = reader.table(top["problem"], "problem", _PROBLEM_KEYS)
    default_name = Path(source).stem if source else "problem"
    name = reader.string(meta, "problem", "name", default_name)
    gravity = reader.vector(meta, "problem", "gravity", 3, (0.0, 0.0, -9.81))

    robot = _read_robot(reader, top["robot"], Path(source).parent if source else None)
    require_motors(reader, robot, top["robot"])
    n = robot.n
    tool = _read_tool(reader, top.get("tool"), top.get("payload"))
    payload = _read_payload(reader, top.get("payload"), tool)
    solver = _read_solver(reader, top.get("solver"))
    trajectory = _read_trajectory(reader, top["trajectory"], robot, solver)
    constraints = _read_constraints(reader, top.get("constraints"))
    controller = _read_controller(reader, top.get("controller"), n)
    check_units(reader, robot, payload, trajectory, constraints, tool)
    check_orientation(reader, robot, payload, constraints)
    scenarios = _read_scenarios(reader, top.get("scenarios"))
    nominal = Problem(
        name=name,
        gravity=gravity,
        robot=robot,
        tool=tool,
        payload=payload,
        trajectory=trajectory,
        constraints=constraints,
        solver=solver,
        controller=controller,
        source=source,
    )
    if not scenarios:
        return nominal
    variants = tuple(_scenario_problem(nominal, i, scenario, label) for i, scenario in enumerate(scenarios))
    return dataclasses.replace(nominal, scenarios=scenarios, variants=variants)


def _tool_point_alias(data: Mapping[str, Any], key_path: str, label: str) -> str:
    """``payload.tool...`` as ``tool.tcp...`` (or the other way round) when the data set only
    the other name: the two name the same point."""
    tokens = _parse_path(key_path, label)
    names = {("payload", "tool"): ("tool", "tcp"), ("tool", "tcp"): ("payload", "tool")}
    other = names.get(tuple(tokens[:2]))
    if other is None:
        return key_path

    def given(section, key):
        table = data.get(section)
        return isinstance(table, Mapping) and table.get(key) is not None

    if not given(*tokens[:2]) and given(*other):
        return _format_path(list(other) + tokens[2:])
    return key_path


def _scenario_problem(nominal: Problem, index: int, scenario, label: str) -> Problem:
    """The validated problem of one scenario: the nominal problem with its values set."""
    where = f"{label}: scenarios[{index}]"
    variant = nominal.to_dict()
    for key_path, value in scenario.values:
        nominal._set_value(variant, key_path, value, where)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        problem = problem_from_dict(variant, source=nominal.source, label=where)
    # the nominal problem has warned about its own values already: repeat only what a
    # scenario's own values raise
    changed = [_format_path(_parse_path(key, where)) for key, _ in scenario.values]
    for item in caught:
        text = str(item.message)
        path = text[len(where) + 2 :].split(":", 1)[0] if text.startswith(where + ": ") else ""
        if not issubclass(item.category, ProblemWarning) or any(
            key.startswith(path) or path.startswith(key) for key in changed
        ):
            warnings.warn(text, item.category, stacklevel=4)
    for i, (given, joint) in enumerate(zip(nominal.robot.joints, problem.robot.joints)):
        if given.drive.elastic != joint.drive.elastic:
            raise ProblemError(
                f"{where}: robot.joints[{i}].drive.stiffness: a scenario keeps each joint elastic "
                f"or rigid as in the nominal problem (got {_show(joint.drive.stiffness)})"
            )
    return problem
