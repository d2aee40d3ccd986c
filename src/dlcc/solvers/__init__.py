"""DLCC solvers: direct collocation (main) and the pointwise load-coefficient algorithm.

A problem with ``[[scenarios]]`` has a robust capacity: by collocation the
payload that ONE motor command carries in every scenario
(:func:`dlcc.solvers.collocation.scenarios.solve_robust`); by the pointwise
algorithm, which has no command to share (each scenario tracks the path with its
own feed-forward torques), the minimum of the scenarios' own capacities, and the
result says so.
"""

from __future__ import annotations

import math
import warnings

from dlcc.budget import catch_interrupt
from dlcc.labels import joint_labels
from dlcc.problem import ProblemError, ProblemWarning
from dlcc.result import DLCCResult
from dlcc.solvers.collocation import solve_collocation
from dlcc.solvers.collocation.scenarios import solve_robust
from dlcc.solvers.collocation.warm_start import retimed_warm_start as retimed_warm_start
from dlcc.solvers.pointwise import solve_pointwise
from dlcc.utilization import attach as attach_utilization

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
        summary's names and units) and, when solved, ``utilization``: the
        per-axis utilization of the solution's motion at m*
        (:class:`dlcc.utilization.Utilization`; the binding limit at 100 %). For a problem with ``[[scenarios]]``: the
        robust result (collocation: one command for every scenario; pointwise:
        the minimum over the scenarios), with ``extra["scenarios"]`` listing each
        scenario's payload or worst violations.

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
    if method not in METHODS:
        raise ProblemError(f"solver.method: must be one of {', '.join(METHODS)} (got {method!r})")
    if (
        problem.scenarios
        and method == "collocation"
        and any(
            _rated(joint.drive) for variant in (problem, *problem.scenario_problems()) for joint in variant.robot.joints
        )
    ):
        where = f"{problem.source or problem.name}: "
        raise ProblemError(
            f"{where}scenarios: the robust collocation does not carry drive ratings (rated_torque, "
            "gear tables) yet: solve the scenarios one by one, or with method = 'pointwise' "
            "(got a problem with both)"
        )
    with catch_interrupt():
        if problem.scenarios:
            result = (
                _pointwise_minimum(problem, report, progress)
                if method == "pointwise"
                else solve_robust(problem, initial_guess=initial_guess, progress=progress)
            )
        elif method == "pointwise":
            result = solve_pointwise(problem, sensitivities=report, progress=progress)
        else:
            result = solve_collocation(problem, initial_guess=initial_guess, sensitivities=report, progress=progress)
    result["joint_labels"] = joint_labels(problem)
    result["joint_types"] = [joint.type for joint in problem.robot.joints]
    result["binding"] = with_cap_source(problem, result.get("binding"))
    if not problem.scenarios:
        attach_utilization(problem, result)
    return result


def with_cap_source(problem, binding):
    """``binding`` with ``source`` added when a torque cap binds: where the cap came from.

    The cap's key path (``robot.drives.NAME.torque_limit``), or the default it took
    when the drive table did not set it (``Drive.torque_limit_source``, e.g.
    ``"URDF <limit effort>"``). Other bindings are returned as they are.
    """
    if not binding or binding.get("kind") != "torque-limit" or binding.get("joint") is None:
        return binding
    j = int(binding["joint"])
    if not 0 <= j < problem.n:
        return binding
    source = problem.robot.joints[j].drive.torque_limit_source or f"{problem.robot.drive_key(j)}.torque_limit"
    return {**binding, "source": source}


def _rated(drive) -> bool:
    """Whether a drive has a rating of DESIGN section 12 (thermal, or a gear's)."""
    gear = drive.gear
    return drive.rated_torque is not None or (
        gear is not None
        and any(value is not None for value in (gear.rated_torque, gear.peak_torque, gear.max_input_speed))
    )


def _pointwise_minimum(problem, sensitivities: bool, progress) -> DLCCResult:
    """The smallest pointwise capacity over the scenarios (each with its own torques)."""
    results = [
        solve_pointwise(variant, sensitivities=sensitivities, progress=progress)
        for variant in problem.scenario_problems()
    ]
    table = []
    for scenario, result in zip(problem.scenarios, results):
        verification = result.get("verification") or {}
        table.append(
            {
                "name": scenario.name,
                "values": dict(scenario.values),
                "payload_kg": result["payload"] if result["success"] else None,
                "success": bool(result["success"]),
                "status": result["status"],
                "binding": result["binding"],
                "verification": {k: verification.get(k) for k in ("max_cube_violation_m", "max_envelope_violation_nm")},
            }
        )
    failed = [i for i, r in enumerate(results) if not r["success"]]
    pick = failed[0] if failed else min(range(len(results)), key=lambda i: results[i]["payload"])
    chosen = results[pick]
    names = [s.name for s in problem.scenarios]
    note = (
        f"pointwise with [[scenarios]]: the payload is the MINIMUM of the {len(results)} scenarios' "
        f"own pointwise capacities (each tracks the path with its own feed-forward torques, not "
        f"one shared command; collocation gives the one-command capacity); "
        + (f"scenario {names[pick]} failed ({chosen['status']})" if failed else f"scenario {names[pick]} limits it")
    )
    out = DLCCResult(chosen)
    out["payload"] = chosen["payload"] if not failed else math.nan
    out["success"] = not failed
    out["binding"] = {**(chosen.get("binding") or {}), "scenario": pick}
    out["warnings"] = [note] + list(chosen.get("warnings") or [])
    out["extra"] = {**(chosen.get("extra") or {}), "robust": "minimum over scenarios (pointwise)", "scenarios": table}
    out["solve_time_s"] = sum(float(r.get("solve_time_s") or 0.0) for r in results)
    return out
