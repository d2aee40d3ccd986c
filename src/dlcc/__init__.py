"""dlcc: dynamic load carrying capacity of robot arms with elastic joints."""

from dlcc.problem import Problem, ProblemError, ProblemWarning, load_problem, problem_from_dict
from dlcc.result import DLCCResult
from dlcc.simulate import SimulationResult, simulate
from dlcc.solvers import solve
from dlcc.studies import StudyResult, fastest, size_motors
from dlcc.sweep import sweep

__version__ = "0.1.0"

__all__ = [
    "DLCCResult",
    "Problem",
    "ProblemError",
    "ProblemWarning",
    "SimulationResult",
    "StudyResult",
    "__version__",
    "fastest",
    "load_problem",
    "problem_from_dict",
    "simulate",
    "size_motors",
    "solve",
    "sweep",
]
