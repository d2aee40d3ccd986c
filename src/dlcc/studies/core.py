"""The studies themselves (DESIGN section 9): the fastest motion and the smallest motors for a payload.

Both studies look for the smallest value of one variable ``x`` at which the capacity
``m*(x)`` reaches the payload ``m`` (kg), and return the verified solve at that value:

* :func:`fastest`: ``x`` is the duration ``T`` (s). Tracking times the given path
  uniformly by ``T`` (``q(t) = Q(t / T)``, see :func:`retimed`); point-to-point
  optimises the free motion at every ``T`` (time-optimal motion with the payload).
* :func:`size_motors`: ``x`` is a common factor ``s`` (-) on some drive fields (stall
  torques, no-load speeds, torque limits, see :func:`scaled_motors`); ``s < 1`` means the
  motors are oversized for the payload.

Pointwise: an exact set, no monotonicity assumed
    Timed by ``T``, the path's derivatives at a sample are ``q^(k) = Q^(k) r^k`` with
    ``r = T_0 / T``. The motor torque is quadratic in the joint rates and the flatness
    inverse adds ``theta''`` (rates up to ``q''''``), so every envelope row
    ``a_u u + a_w w - b`` of the pointwise algorithm, at no load and at ``m``, is a
    polynomial of degree <= 4 in ``r``. With the drive fields scaled by ``s``, ``b`` and
    ``a_w = tau_s / w_0`` scale by ``s``, ``1 / s`` or not at all, so ``s`` times each row
    is a polynomial of degree <= 2 in ``s``. The polynomials are interpolated exactly
    from a few evaluations (and checked at one more); their positive roots split
    ``(0, inf)`` into intervals on which no row changes sign, and the set of values that
    carry ``m`` (every row <= 0 at no load and at ``m``: the pointwise algorithm's own
    condition) is a union of such intervals. The answer is its end: the largest ``r``,
    the smallest ``s``. When the set has several windows, ``m*(x)`` is not monotone; the
    windows are reported (``extra["windows"]``, a warning) and the fastest (smallest)
    one is taken. The accuracy coefficient (``R_p > 0``) comes from simulations: it does
    not depend on the motors, so ``size_motors`` checks it once at the answer; for
    ``fastest`` it may bind above the actuator limit, and then a bracketed search on
    full pointwise solves continues upwards from the actuator limit (it assumes
    ``m*(T)`` increases there, and warns when the evaluated points say otherwise).

Collocation: a bracketed search on verified solves
    Every evaluation is a full, verified :func:`dlcc.solve`, warm-started from the
    nearest evaluated point (for ``fastest`` re-timed to the new duration). The bracket
    ``[lo, hi]`` (``lo`` does not carry, ``hi`` carries) is found by safeguarded Newton
    steps on ``m*(x) - m`` using the NLP's own sensitivity (``trajectory.duration``, or
    the sum of ``value * dm*/dp`` over the scaled fields), else by secant or halving
    steps, and shrunk until ``hi / lo - 1 <= tolerance``; ``hi`` is returned. The search
    assumes ``m*(x)`` increases; the evaluated points are checked and a decrease is a
    warning. For point-to-point it is a theorem: a longer motion can wait at the start
    (held in static equilibrium, which every motion needs anyway) and then run the
    faster one, so ``m*(T)`` is non-decreasing. A solve that fails counts as not
    carrying (its durations are listed in a warning: the answer is then still a
    verified upper bound).

No value carries the payload: ``success = False`` with status
``"no_duration_carries_payload"`` or ``"no_scale_carries_payload"``, and no duration or
scale is reported.
"""

from __future__ import annotations

import math
import os
import time

from dlcc.budget import TimeLimit
from dlcc.catalogue import Catalogue, catalogue_from_dict, choose, load_catalogue, with_drives
from dlcc.labels import joint_label
from dlcc.model import build_model
from dlcc.problem import ProblemError
from dlcc.solvers import solve
from dlcc.studies.search import (
    CARRY_TOLERANCE,
    COLLOCATION_TOLERANCE,
    MAX_DURATION_FACTOR,
    MAX_SCALE_FACTOR,
    MOTOR_FIELDS,
    POINTWISE_TOLERANCE,
    Outcome,
    Study,
    StudyResult,
    bracket_search,
    check_motor_keys,
    check_payload,
    configured,
    holding_limit,
    motor_fields,
    retimed,
    scaled_motors,
    search_note,
    solve_at_duration,
    solve_at_scale,
    with_rated,
)
from dlcc.studies.sets import accuracy_applies, fastest_pointwise, size_pointwise

__all__ = [
    "MOTOR_FIELDS",
    "StudyResult",
    "check_motor_keys",
    "fastest",
    "motor_fields",
    "retimed",
    "scaled_motors",
    "size_motors",
]


# --------------------------------------------------------------------------- public studies
def fastest(
    problem,
    payload: float,
    method: str | None = None,
    *,
    tolerance: float | None = None,
    initial_guess=None,
    progress=None,
    **solver_options,
) -> StudyResult:
    """The shortest duration T (s) whose motion still carries ``payload`` kg.

    Parameters
    ----------
    problem : dlcc.Problem
        Tracking: the given path, timed uniformly by ``T``; point-to-point
        (``mode="point-to-point"``): the time-optimal free motion with the payload.
        A problem with ``[[scenarios]]`` is solved robustly at every ``T``.
    payload : float
        Payload, kg (>= 0).
    method : {"collocation", "pointwise"}, optional
        Default: the problem's ``solver.method``.
    tolerance : float, optional
        Relative width of the final bracket on ``T`` for searches on solves (default
        1e-3 for collocation, 1e-4 for pointwise solves); the exact pointwise set needs
        none.
    initial_guess : DLCCResult, optional
        Collocation: a previous result to warm-start the first solve from.
    progress : callable, optional
        Called with one dict per event: ``stage = "evaluation"`` after each
        evaluated duration (``value`` and ``duration_s``, s; ``payload_kg``, m*
        there or ``None``; ``carries``, ``status``, ``time_s`` of the evaluation
        and ``elapsed_s`` of the study, s; ``label`` ``"T"``, ``unit``), and the
        solves' ``stage = "iteration"`` events (:func:`dlcc.solve`).
    **solver_options
        Any ``[solver]`` key (``nodes``, ``mode``, ``scheme``, ``inverse_model``, ...).

    Returns
    -------
    StudyResult
        The verified solve at ``T`` with ``duration`` (s), ``capacity`` (kg, m* at
        ``T``, >= ``payload``), ``evaluations`` and, in ``extra``, ``windows`` (the
        exact pointwise sets of durations that carry the payload, s) and
        ``duration_sensitivities`` (collocation: ``dT/dp = -(dm*/dp) / (dm*/dT)``, s
        per unit, by the implicit function theorem). ``success = False`` and status
        ``"no_duration_carries_payload"`` when no duration does, ``"search_failed"``
        when the search did not close its bracket.

    Raises
    ------
    ProblemError
        A negative payload, bad solver options, or a method that does not apply.
    """
    start = time.perf_counter()
    problem, method = configured(problem, method, solver_options)
    payload = check_payload(problem, payload)
    study = Study("fastest", problem, payload, method, deadline=_deadline(problem, start), progress=progress)
    try:
        outcome = _fastest(study, tolerance, initial_guess)
    except TimeLimit:
        outcome = Outcome("time_limit")
    return study.finish(outcome, start)


def _fastest(study, tolerance, initial_guess) -> "Outcome":
    problem, payload, method = study.problem, study.payload, study.method
    mode = problem.solver.mode
    t0 = float(problem.trajectory.duration)
    cycle = problem.trajectory.cycle_time
    longest = MAX_DURATION_FACTOR * t0 if cycle is None else min(MAX_DURATION_FACTOR * t0, float(cycle))
    if method == "pointwise" and build_model(problem).ratings.any:
        if mode != "tracking":
            raise ProblemError(
                f"{problem.source or problem.name}: solver.mode: pointwise needs a prescribed path (got {mode!r})"
            )
        # the cycle means are not polynomials in 1 / T: a bracketed search on pointwise solves
        study.extra["search"] = (
            "bracketed search on pointwise solves (the drive ratings' cycle means are not polynomials in 1 / T)"
        )

        def evaluate(x, guess):
            begun = time.perf_counter()
            return study.record(x, solve(study.variant(x), sensitivities=False), begun)

        return bracket_search(
            study,
            evaluate,
            t0,
            tolerance or POINTWISE_TOLERANCE,
            upper=longest,
            lower=t0 / 4096,
            none_status="no_duration_carries_payload",
        )
    if method == "pointwise":
        if mode != "tracking":
            raise ProblemError(
                f"{problem.source or problem.name}: solver.mode: pointwise needs a prescribed path (got {mode!r})"
            )
        study.extra["search"] = "exact set of the pointwise envelope rows, polynomials in 1 / T" + (
            "; then a bracketed search on pointwise solves if the accuracy coefficient binds"
            if accuracy_applies(problem)
            else ""
        )
        outcome = fastest_pointwise(study, tolerance or POINTWISE_TOLERANCE)
    else:
        bound = holding_limit(problem, goal=mode == "point-to-point")
        if payload > bound * (1 + CARRY_TOLERANCE):
            study.warnings.append(
                f"the payload exceeds the {bound:.6g} kg the motors can hold at rest at the "
                f"{'start or goal' if mode == 'point-to-point' else 'start'} pose, which every "
                f"motion must do: no duration carries it"
            )
            outcome = Outcome("no_duration_carries_payload")
        else:
            study.extra["search"] = search_note(tolerance or COLLOCATION_TOLERANCE, "trajectory.duration")
            if mode == "point-to-point":
                study.extra["search"] += (
                    "; point-to-point: m*(T) is non-decreasing in T (a longer "
                    "motion may wait at the start), so the bracket is exact"
                )
            outcome = bracket_search(
                study,
                lambda x, guess: solve_at_duration(study, x, guess),
                t0,
                tolerance or COLLOCATION_TOLERANCE,
                upper=longest,
                lower=t0 / 4096,
                initial_guess=initial_guess,
                none_status="no_duration_carries_payload",
            )
    return outcome


def size_motors(
    problem,
    payload: float,
    scale=None,
    method: str | None = None,
    *,
    tolerance: float | None = None,
    initial_guess=None,
    progress=None,
    catalogue=None,
    **solver_options,
) -> StudyResult:
    """The smallest common factor s on some drive fields whose motors carry ``payload`` kg,
    or with ``catalogue`` the lightest motor and gear per joint that carry it.

    Parameters
    ----------
    problem : dlcc.Problem
    payload : float
        Payload, kg (>= 0).
    scale : sequence of str, optional
        Key paths of the fields to scale together, each a stall torque, no-load speed
        or torque limit the problem sets (``robot.joints[1].drive.stall_torque``,
        ``robot.drives.NAME.no_load_speed``). Default: all of them
        (:func:`motor_fields`). Scaling a stall torque and its no-load speed together
        widens the envelope at every speed; one of them alone moves the DC line's other
        end the opposite way at some speeds, so ``m*(s)`` need not be monotone (the exact
        pointwise set handles that; collocation warns).
    method : {"collocation", "pointwise"}, optional
    tolerance : float, optional
        Relative width of the final bracket on ``s`` for collocation (default 1e-3).
    initial_guess : DLCCResult, optional
        Collocation warm start of the first solve.
    progress : callable, optional
        As in :func:`fastest`, the evaluated factor under ``value`` and ``scale``
        (``label`` ``"s"``).
    catalogue : str, path-like, mapping or dlcc.catalogue.Catalogue, optional
        Candidate motors and gears (a file, or its tables; :mod:`dlcc.catalogue`): instead
        of a scale, every pair is rated on every joint on the prescribed path tracked
        exactly, the lightest carrying pair (by the candidates' ``mass``) taken per joint,
        and the problem with those drives solved (verified, with the chosen ``method``).
        Not with ``scale``.
    **solver_options
        Any ``[solver]`` key.

    Scaling a stall torque scales the same drive's rated (thermal) torque with it (a
    motor of another size has both in proportion); the gear ratings are not scaled.

    Returns
    -------
    StudyResult
        With ``catalogue``: ``study = "size_catalogue"``, ``choice`` (per sized joint
        ``joint``, ``label``, ``motor``, ``gear``, ``mass_kg`` and ``limit_kg``, the
        pair's own limit on the path), ``catalogue_mass_kg`` (their total), ``capacity``
        (kg, m* of the final solve) and ``evaluations`` (every pair on every joint);
        status ``"no_pair_carries_payload"`` when some joint has no pair that carries it.
        Otherwise the verified solve of the scaled problem with ``scale`` (-), ``capacity``
        (kg), ``binding`` (the constraint that binds at ``s``), ``evaluations``,
        ``scaled_keys`` and, in ``extra``, ``windows`` (pointwise: the exact sets of
        factors that carry the payload) and ``scale_sensitivities`` (collocation:
        ``ds/dp``). ``success = False`` and status ``"no_scale_carries_payload"`` when
        no factor does (e.g. the accuracy cube binds, which no motor changes).

    Raises
    ------
    ProblemError
        A key path that does not name a motor field the problem sets, a negative
        payload, bad solver options.
    """
    start = time.perf_counter()
    problem, method = configured(problem, method, solver_options)
    payload = check_payload(problem, payload)
    if catalogue is not None:
        if scale is not None:
            raise ProblemError(
                f"{problem.source or problem.name}: scale: a catalogue sizes the drives by "
                f"picking motors and gears, not by a scale: give one of them (got {scale!r})"
            )
        return _size_catalogue(problem, payload, catalogue, start, progress)
    keys = with_rated(problem, check_motor_keys(problem, motor_fields(problem) if scale is None else scale))
    study = Study("size_motors", problem, payload, method, deadline=_deadline(problem, start), progress=progress)
    study.keys = keys
    try:
        if method == "pointwise":
            study.extra["search"] = "exact set of the pointwise envelope rows, s times each a polynomial in s"
            outcome = size_pointwise(study)
        else:
            study.extra["search"] = search_note(tolerance or COLLOCATION_TOLERANCE, "the scaled fields")
            outcome = bracket_search(
                study,
                lambda x, guess: solve_at_scale(study, x, guess),
                1.0,
                tolerance or COLLOCATION_TOLERANCE,
                upper=MAX_SCALE_FACTOR,
                lower=1.0 / MAX_SCALE_FACTOR,
                initial_guess=initial_guess,
                none_status="no_scale_carries_payload",
            )
    except TimeLimit:
        outcome = Outcome("time_limit")
    return study.finish(outcome, start)


def _size_catalogue(problem, payload: float, catalogue, start: float, progress=None) -> StudyResult:
    """:func:`size_motors` with a catalogue (:mod:`dlcc.catalogue`); ``progress`` gets the
    IPOPT iterations of the verified solve of the chosen drives, as a study's solves do."""
    if isinstance(catalogue, (str, os.PathLike)):
        catalogue = load_catalogue(catalogue)
    elif not isinstance(catalogue, Catalogue):
        catalogue = catalogue_from_dict(catalogue)
    deadline = _deadline(problem, start)
    final, status, success = None, "no_pair_carries_payload", False
    try:
        choice, rows, missing = choose(problem, catalogue, payload, deadline)
    except TimeLimit:
        choice, rows, missing, status = {}, [], [], "time_limit"
    notes = list(missing)
    left = None if deadline is None else deadline - time.perf_counter()
    if status == "time_limit" or (left is not None and left <= 0):
        during = "while rating the catalogue's pairs" if status == "time_limit" else "before the verified solve"
        status = "time_limit"
        notes.append(
            f"solver.max_time = {problem.solver.max_time:g} s spent after {time.perf_counter() - start:.3g} s, "
            f"{during}: no drives verified"
        )
    elif not missing:
        parts = {c.name: c.part for c in catalogue.motors + catalogue.gears}
        sized = with_drives(
            problem,
            {
                i: (parts[row["motor"]], None if row["gear"] is None else parts[row["gear"]])
                for i, row in choice.items()
            },
        )
        shown = (
            {}
            if progress is None
            else {"progress": lambda event: progress(event) if event.get("stage") == "iteration" else None}
        )
        final = solve(sized, **shown, **({} if left is None else {"max_time": left}))
        success = bool(final.get("success")) and final["payload"] >= payload * (1 - CARRY_TOLERANCE)
        if success or final.get("status") == "time_limit":
            status = final["status"]
        else:
            got = f"{final['payload']:.6g} kg" if final.get("success") else f"no payload ({final.get('status')})"
            notes.append(
                f"the verified {final.get('method')} solve with the chosen pairs carries {got}, not "
                f"{payload:g} kg (the pairs were rated on the path tracked exactly)"
            )
    base = (
        dict(final)
        if final is not None
        else {
            "method": problem.solver.method,
            "mode": problem.solver.mode,
            "problem": problem.name,
            "binding": {"kind": None, "joint": None, "time_s": None},
            "trajectory": {},
            "verification": {},
            "sensitivities": {},
            "iterations": 0,
            "nodes": 0,
        }
    )
    result = StudyResult(base)
    chosen = [
        {"joint": i, "label": joint_label(problem, i), **{k: row[k] for k in ("motor", "gear", "mass_kg", "limit_kg")}}
        for i, row in sorted(choice.items())
    ]
    extra = dict(result.get("extra") or {})
    extra["search"] = (
        "every motor and gear pair of the catalogue rated on every joint to size, on the path "
        "tracked exactly (each joint's limit depends on its own drive), the lightest carrying "
        "pair per joint, then one verified solve with them"
    )
    result.update(
        study="size_catalogue",
        success=success,
        status=status,
        payload=payload if success else math.nan,
        requested_payload=payload,
        duration=float(problem.trajectory.duration),
        scale=math.nan,
        capacity=float(final["payload"]) if success else math.nan,
        choice=chosen if not missing else [],
        catalogue_mass_kg=float(sum(row["mass_kg"] for row in chosen)) if chosen and not missing else math.nan,
        evaluations=rows,
        scaled_keys=[],
        study_time_s=time.perf_counter() - start,
        solve_time_s=time.perf_counter() - start,
        warnings=list(result.get("warnings") or []) + notes,
        extra=extra,
    )
    if not success:
        result["binding"] = {"kind": None, "joint": None, "time_s": None}
    return result


def _deadline(problem, start: float) -> float | None:
    """End of the study's wall-clock budget (``solver.max_time`` covers the whole search), s."""
    limit = problem.solver.max_time
    return None if limit is None else start + float(limit)
