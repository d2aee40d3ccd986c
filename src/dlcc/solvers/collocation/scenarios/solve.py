"""The robust capacity over ``[[scenarios]]``: one solve, verified in every scenario.

:func:`solve_robust` builds the scenarios' models and paths, their first guesses and
scales, solves the :class:`~dlcc.solvers.collocation.scenarios.transcription.RobustTranscription`
on a mesh refined until every scenario's re-integration meets its tolerances, and packages
the result with its sensitivity report.
"""

from __future__ import annotations

import math
import time

import numpy as np
from scipy.integrate import solve_ivp

from dlcc.budget import Budget, TimeLimit, raise_if_interrupted
from dlcc.model import build_model
from dlcc.model.orientation import angle_entry
from dlcc.problem import ProblemError
from dlcc.result import DLCCResult
from dlcc.sensitivity import complete, result_fields
from dlcc.solvers.collocation.driver import AUTO, FLAT, GRACE_FRACTION, GRACE_MIN_S, make_scheme
from dlcc.solvers.collocation.guards import stop_message
from dlcc.solvers.collocation.hermite_simpson import NAME as HERMITE_SIMPSON
from dlcc.solvers.collocation.mesh import Mesh, refine_fractions
from dlcc.solvers.collocation.nlp import ipopt_options
from dlcc.solvers.collocation.scenarios.transcription import (
    GUESS_TOLERANCE,
    HOLD_TOLERANCE,
    RobustTranscription,
    ScenarioModel,
    assign_groups,
)
from dlcc.solvers.collocation.setup import (
    PAYLOAD_UPPER_BOUND,
    exact_tracking_guess,
    interpolate_guess,
    scales_of,
    settings_of,
)
from dlcc.solvers.collocation.verify import control_function, not_verified, verification_ok, verify

_CACHE: dict = {}  # robust transcriptions by structure


def solve_robust(problem, initial_guess=None, progress=None) -> DLCCResult:
    """Robust capacity (kg): the payload one motor command carries in every scenario.

    Parameters
    ----------
    problem : dlcc.Problem
        A problem with ``[[scenarios]]`` (each a variant of it,
        :meth:`dlcc.Problem.scenario_problems`); ``R_p > 0`` in every scenario.
    initial_guess : DLCCResult, optional
        A previous robust result of the same scenarios to warm-start from.
    progress : callable, optional
        Called with one dict per event, as :func:`dlcc.solvers.collocation.solve_collocation`'s.

    Returns
    -------
    DLCCResult
        ``payload`` (kg), ``success`` (the NLP converged and the command,
        re-integrated in every scenario with its own model, keeps every cube and
        envelope within the verification tolerances), ``binding`` (with the
        ``scenario`` index), ``verification`` (the worst over the scenarios),
        ``trajectory`` (the NLP motion of the binding scenario), ``sensitivities``
        (nominal key paths; summed over the scenarios that inherit the value) and
        ``extra["scenarios"]``: per scenario ``name``, ``values``,
        ``verification`` (its worst violations after re-integration),
        ``end_speed`` (largest joint or motor speed of its NLP motion at ``T``, rad/s
        or m/s) and ``sensitivities``.

    Raises
    ------
    ProblemError
        ``R_p = 0`` in some scenario (exact tracking needs each scenario's own torques),
        or a problem without scenarios.
    """
    settings = settings_of(problem)
    variants = problem.scenario_problems()
    if not variants:
        raise ProblemError(
            f"{problem.source or problem.name}: scenarios: the robust solver needs [[scenarios]] (got nothing)"
        )
    scenarios = [
        ScenarioModel(v, sc.name, tuple(key for key, _ in sc.values)) for v, sc in zip(variants, problem.scenarios)
    ]
    if settings.mode == "tracking":
        for i, sc in enumerate(scenarios):
            if sc.problem.constraints.deflection <= 0:
                raise ProblemError(
                    f"{problem.source or problem.name}: scenarios[{i}]: constraints.deflection: one "
                    f"command tracks every scenario only inside a cube, R_p > 0 (with R_p = 0 each "
                    f"scenario needs its own torques; method = 'pointwise' gives the minimum over "
                    f"them) (got {sc.problem.constraints.deflection!r})"
                )
    start = time.perf_counter()
    budget = Budget(settings.max_time, progress)
    duration = float(problem.trajectory.duration)
    messages = [
        f"robust capacity over {len(scenarios)} scenarios: one motor command, each scenario "
        f"with its own dynamics, cube and envelope"
    ]
    name = HERMITE_SIMPSON if settings.scheme == AUTO else settings.scheme
    if name == FLAT:
        # the flat output q(t) of one scenario is not that of another under the same command
        name = HERMITE_SIMPSON
        messages.append(
            "solver.scheme = flat: the robust transcription has a state block per scenario, so it uses hermite-simpson"
        )
    scheme = make_scheme(name, settings.degree)
    local = scheme.local
    mesh = Mesh(np.linspace(0.0, 1.0, settings.nodes + 1), local)
    groups = assign_groups(scenarios)
    if len(groups) < len(scenarios):
        messages.append(
            f"{len(scenarios)} scenarios, {len(groups)} distinct dynamics: scenarios that "
            f"differ only in motors, caps or cubes share one motion"
        )
    hold = _same_holding_torque(groups)
    if not hold:
        messages.append(
            "the scenarios need different holding torques at the start: each starts from "
            "its own static equilibrium and the command is free at t = 0"
        )

    warm = initial_guess.get("_robust") if initial_guess is not None else None
    if warm is not None and (
        warm.get("count") != len(scenarios) or warm.get("groups") != len(groups) or warm.get("scheme") != name
    ):
        warm = None
    if warm is not None and warm.get("nodes") == settings.nodes:
        mesh = Mesh(warm["fractions"], local)
    guesses = [exact_tracking_guess(sc.model, sc.path, mesh.points * duration) for sc in scenarios]
    if warm is not None:
        scales = warm["scales"]
        u_guess, states, m_guess = _resample(warm, mesh.points * duration)
    else:
        scales = _scales(scenarios, groups, guesses)
        u_guess, states, m_guess = _first_guess(groups, guesses, mesh.points * duration)

    iterations = 0
    refinements = []
    stopped = None
    while True:
        tr = _transcription(scenarios, groups, mesh, scheme, settings, problem.constraints.settle, scales, hold)
        t_points = mesh.points * duration
        params = tr.parameters(duration, t_points)
        w0 = tr.pack(u_guess, states, m_guess)
        lam = (warm.get("lam_x"), warm.get("lam_g")) if warm is not None else (None, None)
        sol, stats = tr.solve(params, w0, *lam, budget=budget)
        raise_if_interrupted()
        iterations += stats["iter_count"]
        status, converged = stats["return_status"], stats["converged"]
        if stats["stopped"]:
            stopped = "time_limit"
        u, states, m = tr.unpack(sol["x"])
        grace = Budget(max(GRACE_MIN_S, GRACE_FRACTION * settings.max_time)) if stopped else budget
        try:
            checks = [
                verify(
                    sc.model, sc.path, sc.problem, mesh, _z(tr, u, states[sc.group]), m, duration, sc.cube_axes, grace
                )
                for sc in scenarios
            ]
        except TimeLimit:
            stopped = "time_limit"
            checks = [(not_verified("stopped by the time limit"), None, None) for _ in scenarios]
        ok = all(verification_ok(ver) for ver, _, _ in checks)
        refinements.append(
            {
                "intervals": mesh.N,
                "payload_kg": m,
                "status": status,
                "iterations": stats["iter_count"],
                "nlp_time_s": stats["solve_time_s"],
                **{
                    key: _worst(checks, key)
                    for key in ("max_cube_violation_m", "max_envelope_violation_nm", "max_joint_limit_violation")
                },
            }
        )
        budget.report(
            stage="refinement",
            intervals=mesh.N,
            payload_kg=m,
            status=status,
            max_violation_ratio=max(c[0]["max_violation_ratio"] for c in checks),
            verified=ok,
        )
        if stopped or ok or not converged or not settings.refine or len(refinements) > settings.max_refinements:
            break
        if budget.expired():
            stopped = "time_limit"
            break
        local_error = np.max([c[1] for c in checks], axis=0)
        violation = np.max([c[2] for c in checks], axis=0)
        coarse = {"t": t_points, "u": u, "states": states, "m": m}
        mesh = Mesh(refine_fractions(mesh, local_error, violation), local)
        u_guess, states, m_guess = _resample(coarse, mesh.points * duration)
        warm = None

    at_bound = m >= 0.999 * PAYLOAD_UPPER_BOUND
    success = converged and ok and not at_bound and stopped is None
    if stopped is not None:
        status = stopped
        messages.append(stop_message(stopped, settings.max_time, time.perf_counter() - start))
    elif at_bound:
        status = "unbounded"
    elif converged and not ok:
        status = "verification_failed"
        messages.append(
            "the command re-integrated in some scenario violates the constraints beyond "
            f"tolerance after {len(refinements) - 1} refinements"
        )
    t_points = mesh.points * duration
    bind = tr.binding(sol, t_points) if converged else {"kind": None, "joint": None, "time_s": None, "scenario": None}
    nominal, per_scenario = tr.sensitivities(sol, duration, t_points) if converged else ({}, [{}] * tr.S)
    report = complete(problem, build_model(problem), m, nominal, {}) if converged else None
    sens, elasticities, sens_extra = result_fields(report)
    shown = (
        bind.get("scenario")
        if bind.get("scenario") is not None
        else int(np.argmax([c[0]["max_violation_ratio"] for c in checks]))
    )
    sc = scenarios[shown]
    model = sc.model
    nx = model.nx
    xq, theta_e, qd, thetad_e = model.split(states[sc.group][:nx].T)
    w = model.map(model.motor_speed, states[sc.group][:nx].T)
    lower, upper = model.envelope(w)
    control, edges = control_function(mesh, t_points, u.T, duration)
    worst = {
        key: max(float(c[0].get(key) or 0.0) for c in checks)
        for key in (
            "max_cube_violation_m",
            "max_envelope_violation_nm",
            "max_deviation_m",
            "max_joint_limit_violation",
            "max_violation_ratio",
        )
    }
    for key in ("max_orientation_angle_rad", "max_orientation_violation_rad"):
        if any(key in c[0] for c in checks):
            worst[key] = max(float(c[0].get(key) or 0.0) for c in checks)
    worst["scenario"] = int(np.argmax([c[0]["max_violation_ratio"] for c in checks]))
    worst["integrator"] = checks[0][0].get("integrator")
    table = []
    for s, (scenario, (ver, _, _)) in enumerate(zip(scenarios, checks)):
        velocities = states[scenario.group][model.n + model.ne : model.nx, -1]
        entry = {
            "name": scenario.name,
            "values": dict(problem.scenarios[s].values),
            "verification": {k: v for k, v in ver.items() if k != "verify_time_s"},
            "end_speed": float(np.max(np.abs(velocities))),
            "sensitivities": per_scenario[s] if converged else {},
        }
        table.append(entry)
    return DLCCResult(
        payload=m if success else math.nan,
        success=success,
        status=status,
        method="collocation",
        mode=settings.mode,
        problem=problem.name,
        binding=bind,
        sensitivities=sens,
        elasticities=elasticities,
        trajectory={
            "t": t_points,
            "q": xq,
            "theta": model.full_motor(xq, theta_e),
            "qd": qd,
            "thetad": model.full_motor(qd, thetad_e),
            "u": u.T,
            "upper": upper,
            "lower": lower,
            "tool": model.map(model.tool_position, xq),
            "tool_desired": sc.path.tool_desired(t_points),
            **angle_entry(sc.problem, model, sc.path, t_points, xq),
        },
        verification=worst,
        iterations=iterations,
        solve_time_s=time.perf_counter() - start,
        nodes=mesh.N,
        warnings=messages,
        extra={
            "scheme": name,
            "requested_nodes": settings.nodes,
            "refinements": refinements,
            "candidate_payload_kg": m,
            "robust": "one command, every scenario",
            "trajectory_scenario": shown,
            "scenarios": table,
            **sens_extra,
        },
        _control=control,
        _breakpoints=edges,
        _robust={
            "t": t_points,
            "u": u,
            "states": states,
            "m": m,
            "lam_x": sol["lam_x"],
            "lam_g": sol["lam_g"],
            "fractions": mesh.fractions,
            "nodes": settings.nodes,
            "scheme": name,
            "scales": scales,
            "count": len(scenarios),
            "groups": len(groups),
        },
    )


def _worst(checks, key: str):
    """The largest of the scenarios' verification entries ``key`` (``None`` when none has one)."""
    values = [c[0].get(key) for c in checks if c[0].get(key) is not None]
    return max(values) if values else None


def _z(tr: RobustTranscription, u, state):
    """One scenario's ``z = (x, u, a)`` in the layout :func:`verify` reads."""
    return np.vstack([state[: tr.nx], u, state[tr.nx :]])


def _same_holding_torque(scenarios) -> bool:
    """Do all scenarios need the same holding torque ``g(q_start; m)`` at the start (m = 0 and 1)?"""
    reference = None
    for sc in scenarios:
        q = sc.path.start_pose()
        g = np.concatenate([np.asarray(sc.model.gravity_torque(q, m)).ravel() for m in (0.0, 1.0)])
        if reference is None:
            reference = g
        elif np.any(np.abs(g - reference) > HOLD_TOLERANCE * max(1.0, float(np.abs(reference).max()))):
            return False
    return True


def _scales(scenarios, groups, guesses) -> dict:
    """Per group state and acceleration scales, the shared control scale (largest) and ``m``."""
    each = [scales_of(sc.model, sc.problem, sc.path, (z, m)) for sc, (z, m, _) in zip(scenarios, guesses)]
    rep = [scenarios.index(group) for group in groups]
    return {
        "m": min(e["m"] for e in each),
        "u": np.max([e["u"] for e in each], axis=0),
        "x": [each[i]["x"] for i in rep],
        "a": [each[i]["a"] for i in rep],
    }


def _first_guess(groups, guesses, t_points):
    """A start that satisfies every group's dynamics: the first group's exact-tracking
    command (at the smallest exact-tracking payload) and each other group's motion under it.

    The other groups are integrated (DOP853) from their own static equilibria; they
    then leave the path a little, which the NLP corrects.
    """
    model = groups[0].model
    nx, n = model.nx, model.n
    m = max(0.0, min(m for _, m, _ in guesses))
    path = groups[0].path
    z0, _, _ = exact_tracking_guess(model, path, t_points, mass=m)
    u = z0[nx : nx + n]
    states = [np.vstack([z0[:nx], z0[nx + n :]])]

    def command(t):
        return np.array([np.interp(t, t_points, row) for row in u])

    for group in groups[1:]:
        states.append(_motion_under(group, command, m, t_points))
    return u, states, m


def _motion_under(sc, command, m: float, t_points: np.ndarray) -> np.ndarray:
    """States and accelerations (nx + na, K) of a scenario driven by ``command(t)`` (N m)."""
    model = sc.model
    x0, _ = model.static_equilibrium(sc.path.start_pose(), m)
    f = model.f
    sol = solve_ivp(
        lambda t, x: np.asarray(f(x, command(t), m)).ravel(),
        (0.0, float(t_points[-1])),
        x0,
        method="DOP853",
        t_eval=t_points,
        rtol=GUESS_TOLERANCE,
        atol=GUESS_TOLERANCE,
    )
    if sol.status != 0 or sol.y.shape[1] != t_points.size:
        return np.vstack([np.repeat(x0[:, None], t_points.size, axis=1), np.zeros((model.n + model.ne, t_points.size))])
    xs = sol.y
    us = np.array([command(t) for t in t_points]).T
    xdot = model.map(f, xs.T, us.T, m).T
    return np.vstack([xs, xdot[model.n + model.ne :]])


def _resample(previous: dict, t_new: np.ndarray):
    """A previous robust solution (``t``, ``u``, ``states``, ``m``) at new times."""
    t_old = previous["t"]
    u = interpolate_guess({"t": t_old, "z": previous["u"]}, t_new)
    states = [interpolate_guess({"t": t_old, "z": z}, t_new) for z in previous["states"]]
    return u, states, float(previous["m"])


def _transcription(scenarios, groups, mesh, scheme, settings, settle, scales, hold) -> RobustTranscription:
    key = (
        tuple(id(sc.model) for sc in scenarios),
        tuple(sc.cube_axes for sc in scenarios),
        tuple(sc.orientation for sc in scenarios),
        tuple(sc.group for sc in scenarios),
        tuple(np.round(mesh.fractions, 14)),
        scheme.name,
        scheme.degree,
        settings.mode,
        settle,
        hold,
        scales["m"],
        tuple(scales["u"]),
        tuple(tuple(np.concatenate([x, a])) for x, a in zip(scales["x"], scales["a"])),
        tuple(tuple(j.limits or ()) for sc in scenarios for j in sc.problem.robot.joints),
        settings.regularization,
        tuple(sorted(settings.ipopt)),
        settings.max_iter,
        settings.tolerance,
    )
    tr = _CACHE.get(key)
    if tr is None or any(a.model is not b.model for a, b in zip(tr.scenarios, scenarios)):
        ipopt = ipopt_options(settings.mode, settings.max_iter, settings.tolerance, settings.ipopt)
        tr = RobustTranscription(
            scenarios, groups, mesh, scheme, settings.mode, settle, scales, hold, settings.regularization, ipopt
        )
        if len(_CACHE) > 8:
            _CACHE.clear()
        _CACHE[key] = tr
    tr.scenarios, tr.groups = scenarios, groups
    return tr
