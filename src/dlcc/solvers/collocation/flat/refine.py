"""The flat solve: first spline, dense check, knot refinement, verification, result.

:func:`solve_flat` solves the NLP of :mod:`dlcc.solvers.collocation.flat` on
graded knots (:func:`initial_breakpoints`), checks the exact motion densely
between the check points and re-solves with the worst samples added
(:mod:`dlcc.solvers.collocation.flat.verify`), halves the knot intervals
whose check points are active until two successive payloads agree to
:data:`AGREEMENT`, and re-integrates the last spline under its own ``u(t)``.
A warm start from a flat neighbour starts on the neighbour's coarser knot
set from its spline, then refines. The neighbour's multipliers are used
only where the NLP has the neighbour's structure (``solver.refine = false``):
re-solving both knot sets from their own multipliers saved no IPOPT
iterations over a sweep.
"""

from __future__ import annotations

import math
import time

import numpy as np

from dlcc.budget import UNLIMITED, TimeLimit, raise_if_interrupted
from dlcc.model.flat import require_flat
from dlcc.model.orientation import angle_entry
from dlcc.problem import ProblemError
from dlcc.result import DLCCResult
from dlcc.sensitivity import complete, result_fields, undefined
from dlcc.solvers.collocation.flat import bspline
from dlcc.solvers.collocation.flat.bspline import DEGREE, Spline
from dlcc.solvers.collocation.flat.transcription import (
    CHECKS,
    NAME,
    FlatTranscription,
    flat_binding,
    flat_transcription,
    uniform_checks,
)
from dlcc.solvers.collocation.flat.verify import (
    DENSE,
    added_checks,
    dense_excess,
    joints_past,
    limits_left,
    sample_times,
    verify_flat,
)
from dlcc.solvers.collocation.guards import require_nlp_fits, stop_message, time_limit_result
from dlcc.solvers.collocation.nlp import keep_native_output, sensitivities
from dlcc.solvers.collocation.setup import (
    PAYLOAD_UPPER_BOUND,
    TOO_FAST,
    TOO_FAST_RATED,
    cube_axes_of,
    exact_tracking_guess,
    scales_of,
    unloaded_violation,
)

MAX_DENSE_ROUNDS = 8
AGREEMENT = 1e-3  # successive knot refinements agree to this, relative


def first_spline(model, problem, path, breakpoints, duration):
    """The path fitted by a spline at rest at its start (and end when required)."""
    knots = bspline.clamped_knots(breakpoints, DEGREE)
    s = bspline.interval_samples(breakpoints, DEGREE + 3)
    q = path.evaluate(s * duration)[0]
    control = bspline.fit(knots, DEGREE, s, q)
    control[:5] = path.start_pose()
    if problem.constraints.settle or problem.solver.mode == "point-to-point":
        control[-5:] = path.evaluate(duration)[0]
    return Spline(breakpoints, control, duration)


GRADING = 4  # the first knot interval (and the last, at rest) split geometrically this often
ACTIVE = 1e-3  # a check point is active when its multiplier exceeds this fraction of the largest


def initial_breakpoints(nodes: int, end_at_rest: bool) -> np.ndarray:
    """``nodes`` uniform knot intervals with the first one graded towards ``s = 0``.

    The start is at rest with ``q''''(0) = 0``, so ``u(0)`` is the holding
    torque, and the optimal torque leaves it at once (it swings to the
    torque-speed line within a spring period). On a uniform spline that step
    is spread over the first interval, which cost 1.2 % of the two-link
    payload at 40 intervals (0.4226 kg against 0.4278 kg graded). The first
    interval is therefore split at ``h/2, h/4, .., h/2^GRADING``; with
    ``end_at_rest`` (``settle`` or point-to-point) the last one likewise.
    """
    b = np.linspace(0.0, 1.0, int(nodes) + 1)
    fractions = 0.5 ** np.arange(1, GRADING + 1) / nodes
    extra = [fractions] + ([1.0 - fractions] if end_at_rest else [])
    return np.unique(np.concatenate([b, *extra]))


LIMIT_MARGIN = 0.1  # a joint's limit rows are left out while its path keeps this fraction of its range from them


def limit_joints_near(problem, q_path, cube_axes) -> set:
    """The joints whose limits get rows at the check points from the first NLP on.

    Point-to-point: every joint with limits (the motion is free). Tracking
    with fewer cube axes (``cube_axes``, the indices of the tool coordinates
    the cube bounds) than joints: likewise, since the cube
    leaves the motion free in joint space and the path's distance from a
    limit says nothing about the optimum's (the PUMA 560's free optimum swings
    the wrist pitch to 3.3 rad, past its 1.745 rad limit, though the path
    stays at 0.96 rad from it). Otherwise the joints whose path (positions
    ``q_path`` (K, n), rad or m, sampled along the motion) comes within
    :data:`LIMIT_MARGIN` of their range of a limit. The others are only
    checked on the exact motion after every NLP (:func:`limits_left`); a
    joint that leaves its limits gets its rows and the NLP is solved again
    (:func:`solve_flat`). Leaving out the rows of distant limits shrinks the
    NLP (on the two-link arm, whose path stays far inside its limits, by a
    third of its inequality rows). The rows from the start of a free arm cost
    its NLPs more per iteration and spare the NLP that used to find the
    limits: on the PUMA 560 fewer IPOPT iterations and a faster solve.
    """
    limits = [j.limits for j in problem.robot.joints]
    limited = {i for i, lim in enumerate(limits) if lim is not None}
    free = len(cube_axes) < len(limits)
    if problem.solver.mode != "tracking" or free:
        return limited
    return joints_past(q_path, limits, limited, LIMIT_MARGIN)


def halved(breakpoints, marked=None) -> np.ndarray:
    """Knot intervals halved: all of them, or those where ``marked`` (bool per interval) is set."""
    b = np.asarray(breakpoints, dtype=float)
    mid = 0.5 * (b[:-1] + b[1:])
    if marked is not None:
        mid = mid[np.asarray(marked, dtype=bool)]
    return np.unique(np.concatenate([b, mid]))


def active_intervals(tr: "FlatTranscription", sol, narrowest: float) -> np.ndarray:
    """Knot intervals with an active check point (at either end), and their neighbours,
    unless already as narrow as ``narrowest`` (a fraction of T).

    Where no check-point row carries a multiplier (nothing binds but the
    payload bound) every interval is marked.
    """
    nr, N = tr.n_point_rows, tr.N
    if nr == 0:
        return np.ones(N, dtype=bool)
    lam = np.abs(np.asarray(sol["lam_g"]).ravel()[: tr.P * nr]).reshape(tr.P, nr).max(axis=1)
    if not np.any(lam > 0.0):
        return np.ones(N, dtype=bool)
    hot = lam > ACTIVE * lam.max()
    marked = np.zeros(N, dtype=bool)
    right = tr.interval_of[hot]
    marked[right] = True
    at_knot = np.isclose(tr.checks[hot], tr.breakpoints[right]) & (right > 0)
    marked[right[at_knot] - 1] = True
    grown = marked.copy()
    grown[1:] |= marked[:-1]
    grown[:-1] |= marked[1:]
    return grown & (np.diff(tr.breakpoints) > 1.5 * narrowest)


def _fits(problem, model, breakpoints, messages) -> bool:
    """Whether the NLP on ``breakpoints`` fits in memory (else its one-line reason goes to ``messages``)."""
    try:
        require_nlp_fits(problem, model, CHECKS.size, breakpoints.size - 1, "the refined spline")
    except ProblemError as exc:
        messages.append(str(exc))
        return False
    return True


def _dense_round(tr: "FlatTranscription", sol, s_dense, ratio, breakpoints, extra):
    """The next dense-check round on these knots: the added check points with the worst
    dense samples (:func:`added_checks`), and the multipliers of ``sol`` to start it from."""
    extra = np.concatenate([extra, added_checks(s_dense, ratio, breakpoints)])
    lam_g = _expanded_row_multipliers(
        tr, np.asarray(sol["lam_g"]).ravel(), _merge_checks(uniform_checks(breakpoints), extra)
    )
    return extra, (sol["lam_x"], lam_g)


def _expanded_row_multipliers(tr: "FlatTranscription", lam_g, checks) -> np.ndarray:
    """``lam_g`` of ``tr`` on the (super)set of check points ``checks``: zero on the new ones."""
    nr = tr.n_point_rows
    rows = np.zeros((checks.size, nr))
    rows[np.searchsorted(checks, tr.checks)] = lam_g[: tr.P * nr].reshape(tr.P, nr)
    return np.concatenate([rows.ravel(), lam_g[tr.P * nr :]])


def _path_fit_in_cube(model, problem, path, breakpoints, cube_axes) -> bool:
    """Whether the path's own spline on ``breakpoints`` (:func:`first_spline`, at rest at the
    start) keeps the tool in the cube at ``DENSE`` samples per knot interval.

    If it does, a spline on these knots can reach the cube, and an infeasible NLP is
    not a matter of resolution: halving the knots is not tried.
    """
    duration = float(problem.trajectory.duration)
    spline = first_spline(model, problem, path, breakpoints, duration)
    s = bspline.interval_samples(breakpoints, DENSE + 1)
    tool = model.map(model.tool_position, spline.positions(s * duration))
    deviation = np.abs(tool - path.tool_desired(s * duration))[:, list(cube_axes)]
    return bool(deviation.max() <= problem.constraints.deflection)


def _merge_checks(regular, extra):
    return np.unique(np.concatenate([regular, extra]))


def solve_flat(
    problem, model, path, initial_guess=None, budget=UNLIMITED, report: bool = True, allowance: int | None = None
) -> DLCCResult:
    """Maximum payload (kg) by the flat transcription, dense-checked, knot-refined and verified.

    The knot intervals are halved where check points are active
    (:func:`active_intervals`) until two successive payloads agree to
    :data:`AGREEMENT` (relative). On the last knots, and on knots whose
    payload rose past the coarser knots' without agreeing, the exact motion
    is checked densely (envelope, cube, joint limits): where it exceeds the
    tolerances the worst samples become check points and the NLP is re-solved
    from its solution (before the payloads are compared again). Then the
    last spline is re-integrated with CVODES under its own ``u(t)`` from the
    static equilibrium. Past ``budget`` (``solver.max_time``) the status is
    ``"time_limit"``; a refined spline whose NLP does not fit in memory stops
    with ``"memory_limit"``; neither reports a payload. The first NLP of a warm
    start (``initial_guess``) may take ``allowance`` IPOPT iterations
    (:class:`dlcc.solvers.collocation.nlp.WarmStartAbandoned` beyond them).
    """
    settings = problem.solver
    require_flat(model, 'solver.scheme = "flat"', problem.source)
    start = time.perf_counter()
    duration = float(problem.trajectory.duration)
    mode = settings.mode
    cube_axes = cube_axes_of(model, path, problem) if mode == "tracking" else ()
    messages = []

    end_at_rest = problem.constraints.settle or mode == "point-to-point"
    breakpoints = initial_breakpoints(settings.nodes, end_at_rest)
    narrowest = float(np.diff(breakpoints).min())
    t_guess = np.linspace(0.0, duration, 4 * settings.nodes + 1)
    z_guess, m_guess, m_exact = exact_tracking_guess(model, path, t_guess, cycle_time=problem.trajectory.cycle)
    joint_limits = [j.limits for j in problem.robot.joints]
    limit_joints = limit_joints_near(problem, z_guess[: model.n].T, cube_axes)
    warm = initial_guess.get("_collocation") if initial_guess is not None else None
    extra = np.array([])
    if warm is not None and warm.get("scheme") == NAME:
        breakpoints = np.asarray(warm["breakpoints"], dtype=float)
        spline = Spline(breakpoints, warm["control"], duration)
        m_guess = warm["m"]
        extra = np.asarray(warm.get("extra_checks", []), dtype=float)
        # the neighbour's limit rows: its multipliers fit only that row structure
        limit_joints = limit_joints | set(warm.get("limit_joints", ()))
        if settings.refine and warm.get("coarse_breakpoints") is not None:
            # the neighbour's last two meshes: solve the coarser, then refine
            breakpoints = np.asarray(warm["coarse_breakpoints"], dtype=float)
            spline = spline.refined(breakpoints)
            extra = np.array([])
    else:
        spline = first_spline(model, problem, path, breakpoints, duration)
        if warm is not None:
            m_guess = warm["m"]
    scales = (
        warm["scales"] if warm is not None and "scales" in warm else scales_of(model, problem, path, (z_guess, m_guess))
    )

    iterations = 0
    refinements = []
    previous_m = None
    converged_mesh = False
    knot_refinements = 0
    coarse = None
    dense_rounds = 0
    final = not settings.refine
    stopped = None
    ratio = np.array([np.inf])
    dense_lam = None
    unrefinable = None
    pending = None
    desired = {}  # the desired tool points at the dense samples, per knot vector
    while True:
        if pending is not None:
            budget.report(stage="refinement", **pending, max_violation_ratio=math.nan, verified=False)
        checks = _merge_checks(uniform_checks(breakpoints), extra)
        try:
            tr = flat_transcription(model, problem, breakpoints, checks, cube_axes, scales, limit_joints, budget)
        except TimeLimit as exc:  # gcc, on the model's first build
            return time_limit_result(problem, model, budget, refinements, str(exc))
        params = tr.parameters(model, problem, path, duration)
        w0 = tr.pack(spline.control, m_guess)
        resolve = dense_lam is not None
        if resolve:
            lam = dense_lam
        elif (
            warm is not None
            and warm.get("scheme") == NAME
            and set(warm.get("limit_joints", ())) == set(tr.limit_joints)
        ):
            lam = (warm.get("lam_x"), warm.get("lam_g"))
        else:
            lam = (None, None)
        guarded = warm is not None and allowance is not None
        warm = None
        dense_lam = None
        sol, stats = tr.solve(
            params, w0, *lam, budget=budget, resolve=resolve, allowance=allowance if guarded else None
        )
        raise_if_interrupted()
        iterations += stats["iter_count"]
        status, converged = stats["return_status"], stats["converged"]
        keep_native_output(stats, messages)
        control, m, pieces = tr.unpack(sol["x"])
        record = {
            "intervals": breakpoints.size - 1,
            "check_points": checks.size,
            "payload_kg": m,
            "status": status,
            "iterations": stats["iter_count"],
            "nlp_time_s": stats["solve_time_s"],
        }
        refinements.append(record)
        # reported when the next NLP starts, or after the loop with the verification
        pending = {"intervals": breakpoints.size - 1, "payload_kg": m, "status": status}
        if stats["stopped"] or budget.expired():
            stopped = "time_limit"
            break
        if not converged:
            if final or knot_refinements >= settings.max_refinements or "Infeasible" not in status:
                break
            if not cube_axes or _path_fit_in_cube(model, problem, path, breakpoints, cube_axes):
                messages.append(
                    "the NLP is infeasible although the path's own spline on these knots "
                    "stays in the cube: finer knots would not make it feasible"
                )
                break
            # a coarse spline may not reach the cube: try again on halved intervals
            knot_refinements += 1
            breakpoints = halved(breakpoints)
            if not _fits(problem, model, breakpoints, messages):
                stopped = "memory_limit"
                break
            spline = spline.refined(breakpoints)
            extra = np.array([])
            continue
        spline = Spline(breakpoints, control, duration, pieces)
        m_guess = m
        unlimited = [j for j, lim in enumerate(joint_limits) if lim is not None and j not in limit_joints]
        left = limits_left(spline, breakpoints, joint_limits, unlimited)
        if left:
            # a joint without limit rows left its limits: the same knots again, with its rows
            limit_joints = limit_joints | left
            record["joint_limit_rows_added"] = sorted(left)
            continue
        if not final:
            agree = previous_m is not None and abs(m - previous_m) <= AGREEMENT * max(abs(m), 1e-12)
            if not agree and previous_m is not None and m > previous_m and dense_rounds < MAX_DENSE_ROUNDS:
                # the payload rose past the coarser one, as it does where a spline exploits the gaps
                # between the check points: compare (and refine from) what holds between them.
                # PUMA 560 from 20 intervals (a976003): 75 intervals, 14.7548 kg, 239 iterations; without this
                # a 14.797 kg optimum on 75 broke the agreement and refinement went on to 245 (326)
                s_dense, ratio, worst = dense_excess(tr, params, problem, path, spline, m, desired)
                if ratio.max() > 1.0:
                    extra, dense_lam = _dense_round(tr, sol, s_dense, ratio, breakpoints, extra)
                    dense_rounds += 1
                    continue
            if agree or knot_refinements >= settings.max_refinements:
                converged_mesh = agree
                final = True
            else:
                finer = halved(breakpoints, active_intervals(tr, sol, narrowest))
                if finer.size == breakpoints.size:
                    unrefinable = f"every active knot interval is at the narrowest width, {narrowest * duration:.3g} s"
                    final = True
                elif not _fits(problem, model, finer, messages):
                    stopped = "memory_limit"
                    break
                else:
                    previous_m = m
                    coarse = breakpoints
                    knot_refinements += 1
                    breakpoints = finer
                    spline = spline.refined(breakpoints)
                    extra = np.array([])
                    dense_rounds = 0
                    continue
        # on the last knots: the constraints between the check points, on the exact motion
        s_dense, ratio, worst = dense_excess(tr, params, problem, path, spline, m, desired)
        record.update(dense_envelope_excess_nm=worst["envelope_nm"], dense_cube_excess_m=worst["cube_m"])
        if tr.orientation is not None:
            record["dense_orientation_excess_rad"] = worst["orientation_rad"]
        if tr.limit_joints:
            record["dense_joint_limit_excess"] = worst["joint_limit"]
        if ratio.max() <= 1.0 or dense_rounds >= MAX_DENSE_ROUNDS:
            break
        extra, dense_lam = _dense_round(tr, sol, s_dense, ratio, breakpoints, extra)
        dense_rounds += 1
    converged = converged and stopped is None
    if converged:
        sol["lam_p"] = tr.parameter_multipliers(sol["x"], params, sol["lam_g"])
    dense_ok = converged and ratio.max() <= 1.0
    ver = (
        verify_flat(model, path, problem, spline, m, cube_axes, budget)
        if converged
        else {"max_cube_violation_m": math.nan, "max_envelope_violation_nm": math.nan, "max_violation_ratio": math.inf}
    )
    ok = dense_ok and ver["max_violation_ratio"] <= 1.0
    if ok and "restarted" in str(ver.get("integrator", "")):
        messages.append(
            f"verified knot interval by knot interval from the planned state: the open-loop "
            f"re-integration from t = 0 drifted {ver['open_loop_tracking_error_rad']:.3g} rad "
            "(the arm is open-loop unstable over this motion; executing u(t) needs feedback)"
        )
    budget.report(
        stage="refinement",
        intervals=breakpoints.size - 1,
        payload_kg=m,
        status=status,
        max_violation_ratio=ver["max_violation_ratio"],
        verified=ok,
    )
    at_bound = m >= 0.999 * PAYLOAD_UPPER_BOUND
    success = ok and not at_bound
    if stopped is not None:
        status, success = stopped, False
        messages.append(stop_message(stopped, settings.max_time, time.perf_counter() - start, "spline"))
    elif at_bound:
        status, success = "unbounded", False
    elif converged and not dense_ok:
        status = "dense_check_failed"
        messages.append(
            f"the exact motion leaves the envelope, the cube or a joint's limits between the "
            f"check points after {MAX_DENSE_ROUNDS} rounds of added check points"
        )
    elif converged and not ok:
        status = "verification_failed"
        messages.append("the re-integrated exact control violates the constraints beyond tolerance")
    if str(ver.get("integrator", "")).startswith("failed"):
        messages.append("the re-integration " + ver["integrator"])
    if not success and m_exact == -np.inf and mode == "tracking":
        messages.append(TOO_FAST_RATED if model.ratings.any else TOO_FAST)
    if success and settings.refine and not converged_mesh:
        messages.append(
            f"knot refinement stopped at {breakpoints.size - 1} intervals before two "
            f"successive payloads agreed to {AGREEMENT:g}" + (f": {unrefinable}" if unrefinable else "")
        )
    solve_time = time.perf_counter() - start
    cold = allowance if initial_guess is not None and allowance is not None else iterations
    return _result(
        problem,
        model,
        path,
        tr,
        sol if converged else None,
        spline,
        m,
        success,
        status,
        ver,
        iterations,
        solve_time,
        messages,
        refinements,
        m_exact,
        scales,
        extra,
        converged,
        coarse,
        report,
        params,
        cold,
        warm_started=initial_guess is not None and allowance is not None,
    )


def _result(
    problem,
    model,
    path,
    tr,
    sol,
    spline,
    m,
    success,
    status,
    ver,
    iterations,
    solve_time,
    messages,
    refinements,
    m_exact,
    scales,
    extra,
    converged,
    coarse,
    report,
    params,
    cold_iterations=None,
    warm_started=False,
):
    duration = spline.duration
    breaks = spline.breakpoints
    t = sample_times(breaks, duration)
    load = m if np.isfinite(m) else 0.0
    motion = spline.motion(model, t, load)
    lower, upper = model.envelope(motion["thetad"])
    z = np.concatenate(
        [
            motion["q"],
            motion["theta_e"],
            motion["qd"],
            motion["thetad_e"],
            motion["u"],
            motion["qdd"],
            motion["thetadd_e"],
        ],
        axis=1,
    ).T

    table = None
    if sol is not None:
        notes = {}
        raw = sensitivities(
            tr, sol, model, path, duration, tr.checks * duration, problem if report else None, notes, params
        )
        if m <= 1e-9 * tr.m_ref:
            raw, notes = undefined(problem, model, "m* = 0 sits on its bound m >= 0: only one-sided derivatives exist")
        table = complete(problem, model, m, raw, notes)
    sens, elasticities, sens_extra = result_fields(table)

    def control(times, spline=spline, load=load):
        return spline.motion(model, times, load)["u"]

    return DLCCResult(
        payload=m if success else math.nan,
        success=success,
        status=status,
        method="collocation",
        mode=problem.solver.mode,
        problem=problem.name,
        binding=flat_binding(tr, sol, duration) if sol is not None else {"kind": None, "joint": None, "time_s": None},
        sensitivities=sens,
        elasticities=elasticities,
        trajectory={
            "t": t,
            "q": motion["q"],
            "theta": motion["theta"],
            "qd": motion["qd"],
            "thetad": motion["thetad"],
            "u": motion["u"],
            "upper": upper,
            "lower": lower,
            "tool": model.map(model.tool_position, motion["q"]),
            "tool_desired": path.tool_desired(t),
            **angle_entry(problem, model, path, t, motion["q"]),
        },
        verification=ver,
        iterations=iterations,
        solve_time_s=solve_time,
        nodes=breaks.size - 1,
        warnings=messages,
        extra={
            "scheme": NAME,
            "degree": DEGREE,
            "requested_nodes": problem.solver.nodes,
            "refinements": refinements,
            "candidate_payload_kg": m,
            "exact_tracking_payload_kg": m_exact,
            "check_points": int(tr.P),
            "joint_limit_rows": sorted(tr.limit_joints),
            **sens_extra,
            **(unloaded_violation(problem, model, path, t) if m_exact == -np.inf else {}),
            **(
                {
                    "warm_start": {
                        "abandoned": None,
                        "iterations": refinements[0]["iterations"],
                        "allowance": cold_iterations,
                    }
                }
                if warm_started
                else {}
            ),
        },
        _control=control,
        _breakpoints=breaks * duration,
        _collocation={
            "t": t,
            "z": z,
            "m": m,
            "scheme": NAME,
            "breakpoints": breaks,
            "control": spline.control,
            "extra_checks": extra,
            "nodes": problem.solver.nodes,
            "coarse_breakpoints": coarse,
            "cold_iterations": cold_iterations,
            "scales": scales,
            "limit_joints": sorted(tr.limit_joints),
            "lam_x": sol["lam_x"] if sol is not None else None,
            "lam_g": sol["lam_g"] if sol is not None else None,
        },
    )
