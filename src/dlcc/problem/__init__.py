"""Problem description: validated, immutable objects, from TOML files or built in Python.

``schema`` holds the sections (robot, payload, trajectory, ...), each validated on
construction (their base, ``section``; the keys each table accepts, ``keys``); ``reader``
validates them one table at a time (the robot's tables in ``read_robot``, typed table
access in ``tables``); ``keypaths`` names values (``robot.joints[1].drive.stiffness``);
``core`` holds :class:`Problem` with its entry points :func:`load_problem` and
:func:`problem_from_dict`; ``writer`` holds :func:`save_problem`.
"""

from dlcc.errors import ProblemError, ProblemWarning
from dlcc.problem.core import Problem, load_problem, problem_from_dict
from dlcc.problem.schema import (
    Constraints,
    Controller,
    Drive,
    Gear,
    Joint,
    Link,
    Motor,
    Payload,
    Robot,
    Scenario,
    Solver,
    Tool,
    Trajectory,
)
from dlcc.problem.writer import save_problem

__all__ = [
    "Constraints",
    "Controller",
    "Drive",
    "Gear",
    "Joint",
    "Link",
    "Motor",
    "Payload",
    "Problem",
    "ProblemError",
    "ProblemWarning",
    "Robot",
    "Scenario",
    "Solver",
    "Tool",
    "Trajectory",
    "load_problem",
    "problem_from_dict",
    "save_problem",
]
