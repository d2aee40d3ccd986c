"""dlcc: dynamic load carrying capacity of robot arms with elastic joints."""

from dlcc.problem import Problem, ProblemError, ProblemWarning, load_problem, problem_from_dict
from dlcc.load_diagram import LoadDiagram, load_diagram
from dlcc.result import DLCCResult
from dlcc.simulate import SimulationResult, simulate
from dlcc.solvers import solve
from dlcc.studies import StudyResult, fastest, size_motors
from dlcc.sweep import sweep
from dlcc.utilization import Utilization, utilization

__version__ = "0.1.0"

__all__ = [
    "DLCCResult",
    "LoadDiagram",
    "Problem",
    "ProblemError",
    "ProblemWarning",
    "SimulationResult",
    "StudyResult",
    "Utilization",
    "__version__",
    "fastest",
    "load_diagram",
    "load_problem",
    "problem_from_dict",
    "simulate",
    "size_motors",
    "solve",
    "sweep",
    "utilization",
]
