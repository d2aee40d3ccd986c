"""DLCC solvers: direct collocation (main) and the pointwise load-coefficient algorithm."""

from __future__ import annotations

import warnings

from dlcc.budget import catch_interrupt
from dlcc.labels import joint_labels
from dlcc.problem import ProblemError, ProblemWarning
from dlcc.solvers.collocation import solve_collocation
from dlcc.solvers.pointwise import solve_pointwise

METHODS = ("collocation", "pointwise")


def solve(problem, method: str | None = None, **options):
    """Dynamic load carrying capacity of ``problem``.

    Parameters
    ----------
    problem : dlcc.Problem
    method : {"collocation", "pointwise"}, optional
        Default: the problem's ``solver.method``.
    **options
        Any ``[solver]`` key (``nodes``, ``mode``, ``inverse_model``, ``scheme``,
        ``max_time``, ...), overriding the problem file; ``initial_guess`` (a
        previous result) for collocation warm starts; ``sensitivities=False``
        skips the sensitivity report (:mod:`dlcc.sensitivity`; each parameter
        builds a model variant), keeping only what the multipliers give for
        free (collocation: R_p, tau_s, w_0, k, T); ``progress`` (a callable
        taking one dict per solver event, see
        :func:`dlcc.solvers.collocation.solve_collocation`).

    Returns
    -------
    dlcc.result.DLCCResult
        With ``joint_labels`` and ``joint_types`` of the problem (for the
        summary's names and units).

    Raises
    ------
    KeyboardInterrupt
        Ctrl-C (IPOPT and CVODES stop at their next iteration or interval).
    """
    initial_guess = options.pop("initial_guess", None)
    progress = options.pop("progress", None)
    report = bool(options.pop("sensitivities", True))
    if method is not None:
        options["method"] = method
    if options:
        # solver settings cannot raise a unit-slip warning the loaded problem did not already raise
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ProblemWarning)
            problem = problem.with_values({f"solver.{key}": value for key, value in options.items()})
    method = problem.solver.method
    with catch_interrupt():
        if method == "pointwise":
            result = solve_pointwise(problem, sensitivities=report, progress=progress)
        elif method == "collocation":
            result = solve_collocation(problem, initial_guess=initial_guess, sensitivities=report,
                                       progress=progress)
        else:
            raise ProblemError(f"solver.method: must be one of {', '.join(METHODS)} (got {method!r})")
    result["joint_labels"] = joint_labels(problem)
    result["joint_types"] = [joint.type for joint in problem.robot.joints]
    return result
