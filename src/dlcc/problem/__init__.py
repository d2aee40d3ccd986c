"""Problem description: validated, immutable objects loaded from TOML files.

``schema`` holds the sections (robot, payload, trajectory, ...), ``reader``
validates them one table at a time, ``keypaths`` names values
(``robot.joints[1].drive.stiffness``) and ``core`` holds :class:`Problem` with
its two entry points, :func:`load_problem` and :func:`problem_from_dict`.
"""

from dlcc.problem.core import Problem, load_problem, problem_from_dict
from dlcc.problem.schema import (
    Constraints, Controller, Drive, Joint, Link, Payload, ProblemError, ProblemWarning, Robot,
    Scenario, Solver, Trajectory,
)

__all__ = [
    "Constraints", "Controller", "Drive", "Joint", "Link", "Payload", "Problem", "ProblemError",
    "ProblemWarning", "Robot", "Scenario", "Solver", "Trajectory", "load_problem", "problem_from_dict",
]
