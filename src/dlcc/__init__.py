"""dlcc: dynamic load carrying capacity of robot arms with elastic joints."""

from dlcc.errors import ProblemError, ProblemWarning
from dlcc.problem import (
    Constraints,
    Controller,
    Drive,
    Gear,
    Joint,
    Link,
    Motor,
    Payload,
    Problem,
    Robot,
    Scenario,
    Solver,
    Tool,
    Trajectory,
    load_problem,
    problem_from_dict,
    save_problem,
)
from dlcc.load_diagram import LoadDiagram, load_diagram
from dlcc.result import DLCCResult
from dlcc.simulate import SimulationResult, simulate
from dlcc.solvers import solve
from dlcc.studies import StudyResult, fastest, size_motors
from dlcc.sweep import sweep
from dlcc.utilization import Utilization, utilization

__version__ = "0.1.0"

__all__ = [
    "Constraints",
    "Controller",
    "DLCCResult",
    "Drive",
    "Gear",
    "Joint",
    "Link",
    "LoadDiagram",
    "Motor",
    "Payload",
    "Problem",
    "ProblemError",
    "ProblemWarning",
    "Robot",
    "Scenario",
    "SimulationResult",
    "Solver",
    "StudyResult",
    "Tool",
    "Trajectory",
    "Utilization",
    "__version__",
    "fastest",
    "load_diagram",
    "load_problem",
    "problem_from_dict",
    "save_problem",
    "simulate",
    "size_motors",
    "solve",
    "sweep",
    "utilization",
]
