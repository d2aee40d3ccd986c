"""The :class:`Problem` object and the two ways in: a TOML file or nested dicts."""

from __future__ import annotations

import copy
import dataclasses
import os
import tomllib
import warnings
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from dlcc.problem.keypaths import _clean, _format_path, _name_hint, _parse_path, _plain, _set_path, _show
from dlcc.problem.plausibility import check_units
from dlcc.problem.reader import (
    _Reader, _read_constraints, _read_controller, _read_payload, _read_robot, _read_scenarios,
    _read_solver, _read_trajectory, check_orientation,
)
from dlcc.problem.schema import (
    _PROBLEM_KEYS, _TOP_KEYS, Constraints, Controller, Payload, ProblemError, ProblemWarning, Robot,
    Solver, Trajectory,
)


@dataclass(frozen=True)
class Problem:
    """A complete, validated DLCC problem.

    Attributes
    ----------
    name : str
    gravity : tuple of 3 float
        Gravity in the base frame, m/s^2.
    robot : Robot
    payload : Payload
    trajectory : Trajectory
    constraints : Constraints
    solver : Solver
    controller : Controller or None
    source : str or None
        File the problem was loaded from.
    data : dict
        The raw TOML data (used by ``with_values``).
    scenarios : tuple of Scenario
        The ``[[scenarios]]`` tables (robust capacity): each is this problem with some
        values changed; empty for an ordinary problem.
    """

    name: str = "problem"
    gravity: tuple = (0.0, 0.0, -9.81)
    robot: Robot = field(default_factory=Robot)
    payload: Payload = field(default_factory=Payload)
    trajectory: Trajectory = field(default_factory=Trajectory)
    constraints: Constraints = field(default_factory=Constraints)
    solver: Solver = field(default_factory=Solver)
    controller: Controller | None = None
    source: str | None = None
    data: dict = field(default_factory=dict, compare=False, repr=False)
    scenarios: tuple = ()
    variants: tuple = field(default=(), compare=False, repr=False)

    @property
    def n(self) -> int:
        """Number of joints."""
        return self.robot.n

    def replace(self, **changes: Any) -> "Problem":
        """Return a copy with some top-level fields replaced (no re-validation)."""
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
            zero-based. ``None`` removes the key (for example, a stiffness of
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
        data = copy.deepcopy(self.data)
        for key_path, value in values.items():
            if self.robot.urdf is not None and isinstance(key_path, str) \
                    and key_path.startswith("robot.joints"):
                raise ProblemError(
                    f"{label}: {key_path}: a URDF robot has no robot.joints table; its drives "
                    f"are robot.drives.NAME (chain joints: {', '.join(self.robot.names)}) "
                    f"(got {_show(_plain(value))})")
            _set_path(data, key_path, _plain(value), label)
        return problem_from_dict(data, source=self.source, label=label)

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
        """Return the raw value at a key path of :meth:`with_values`.

        Parameters
        ----------
        key_path : str
            For example ``"robot.joints[0].drive.stiffness"``.

        Returns
        -------
        value
            The value as written in the problem data, or ``None`` when the
            key is absent (a default applies).

        Raises
        ------
        ProblemError
            Malformed key path or index out of range.
        """
        label = self.source or self.name
        node: Any = self.data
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


def problem_from_dict(data: Mapping[str, Any], source: str | None = None,
                      label: str | None = None) -> Problem:
    """Validate a problem given as nested dicts (the TOML structure).

    Parameters
    ----------
    data : mapping
        The problem tables, as ``tomllib`` returns them. In a dict, a value of
        ``None`` means the key is absent.
    source : str, optional
        File the data came from; it names errors and gives the default name.
    label : str, optional
        Name used in error messages; default ``source``, else the problem
        name, else ``"<dict>"``.

    Returns
    -------
    Problem

    Raises
    ------
    ProblemError
        Invalid data (see :func:`load_problem`).
    """
    if label is None:
        label = source or _name_hint(data) or "<dict>"
    reader = _Reader(label)
    top = reader.table(data, "", _TOP_KEYS, required=("problem", "robot", "trajectory"))

    meta = reader.table(top["problem"], "problem", _PROBLEM_KEYS)
    default_name = Path(source).stem if source else "problem"
    name = reader.string(meta, "problem", "name", default_name)
    gravity = reader.vector(meta, "problem", "gravity", 3, (0.0, 0.0, -9.81))

    robot = _read_robot(reader, top["robot"], Path(source).parent if source else None)
    n = robot.n
    payload = _read_payload(reader, top.get("payload"))
    solver = _read_solver(reader, top.get("solver"))
    trajectory = _read_trajectory(reader, top["trajectory"], robot, solver)
    constraints = _read_constraints(reader, top.get("constraints"))
    controller = _read_controller(reader, top.get("controller"), n)
    check_units(reader, robot, payload, trajectory, constraints)
    check_orientation(reader, robot, payload, constraints)
    scenarios = _read_scenarios(reader, top.get("scenarios"))
    variants = tuple(_scenario_problem(data, i, scenario, robot, source, label)
                     for i, scenario in enumerate(scenarios))

    return Problem(
        name=name,
        gravity=gravity,
        robot=robot,
        payload=payload,
        trajectory=trajectory,
        constraints=constraints,
        solver=solver,
        controller=controller,
        source=source,
        data=_clean(data),
        scenarios=scenarios,
        variants=variants,
    )


def _scenario_problem(data: Mapping[str, Any], index: int, scenario, robot: Robot,
                      source: str | None, label: str) -> Problem:
    """The validated problem of one scenario: the nominal data with its values set."""
    where = f"{label}: scenarios[{index}]"
    variant = {key: copy.deepcopy(value) for key, value in data.items() if key != "scenarios"}
    variant = _clean(variant)
    for key_path, value in scenario.values:
        _set_path(variant, key_path, _plain(value), where)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        problem = problem_from_dict(variant, source=source, label=where)
    # the nominal problem has warned about its own values already: repeat only what a
    # scenario's own values raise
    changed = [_format_path(_parse_path(key, where)) for key, _ in scenario.values]
    for item in caught:
        text = str(item.message)
        path = text[len(where) + 2:].split(":", 1)[0] if text.startswith(where + ": ") else ""
        if not issubclass(item.category, ProblemWarning) or \
                any(key.startswith(path) or path.startswith(key) for key in changed):
            warnings.warn(text, item.category, stacklevel=4)
    for i, (nominal, joint) in enumerate(zip(robot.joints, problem.robot.joints)):
        if nominal.drive.elastic != joint.drive.elastic:
            raise ProblemError(
                f"{where}: robot.joints[{i}].drive.stiffness: a scenario keeps each joint elastic "
                f"or rigid as in the nominal problem (got {_show(joint.drive.stiffness)})")
    return problem


