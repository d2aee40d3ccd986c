"""Before an NLP is built: its size, and the degenerate problems that need none.

* :func:`nlp_size` / :func:`require_nlp_fits`: variables, constraints and
  derivative non-zeros of a state transcription from its per-point and
  per-interval block sizes times the mesh, and its memory estimate;
* :func:`cube_never_binds` and :func:`static_hold`: when ``R_p`` exceeds every
  deviation the arm can reach, the tracking DLCC is the static holding
  capacity at the start pose (closed form, possibly unbounded).
"""

from __future__ import annotations

import math

import numpy as np

from dlcc.budget import MAX_SPRING_PERIODS, memory_limit, require_fits
from dlcc.model.flat import CONSTRAINT_KINDS, actuator_coefficients, is_flat, motor_motion
from dlcc.model.orientation import orientation_tolerance, tool_angles
from dlcc.result import DLCCResult

BYTES_PER_VARIABLE = 10000
"""Peak memory per NLP variable, bytes: the CasADi graph of the assembled
derivatives plus IPOPT and MUMPS, measured (growth of ``ru_maxrss``) on the
two-link (Hermite-Simpson 100-3200 intervals: 7.0-7.3 kB, Radau: 5.4 kB) and
PUMA problems (Hermite-Simpson 50-400 intervals: 6.6 kB), with a margin."""


def nlp_size(model, points_per_interval: int, intervals: int) -> dict:
    """Size of the state transcription on ``intervals`` intervals (upper bounds).

    Every point carries ``nv = 1 + nx + n + (n + ne)`` variables and up to
    ``n + ne`` dynamics rows, 3 cube rows and ``n`` envelope rows (dense
    per-point Jacobian and Hessian blocks); every interval ``d nx`` defects,
    ``d`` payload ties and ``2 d n`` envelope rows between the points on its
    ``d + 1`` points.

    Returns
    -------
    dict
        ``variables``, ``constraints``, ``jacobian_nonzeros``,
        ``hessian_nonzeros``, ``bytes`` (estimated peak memory).
    """
    n, ne, nx = model.n, model.ne, model.nx
    d = points_per_interval
    points = intervals * d + 1
    nv = 1 + nx + n + n + ne
    point_rows = n + ne + 3 + n
    interval_rows = d * nx + d + 2 * d * n
    variables = nv * points
    return {
        "variables": variables,
        "constraints": point_rows * points + interval_rows * intervals + 2 * nx,
        "jacobian_nonzeros": point_rows * nv * points + interval_rows * nv * (d + 1) * intervals,
        "hessian_nonzeros": nv * (nv + 1) // 2 * points,
        "bytes": BYTES_PER_VARIABLE * variables,
    }


def require_nlp_fits(problem, model, points_per_interval: int, intervals: int, key: str) -> None:
    """Refuse (one-line ProblemError) an NLP whose memory estimate does not fit.

    ``key`` names what set the size (``solver.nodes``, or the refined mesh).
    """
    size = nlp_size(model, points_per_interval, intervals)
    where = f"{problem.source or problem.name}: {key}"
    detail = (
        f"{size['variables']:.3g} variables, "
        f"{size['jacobian_nonzeros'] + size['hessian_nonzeros']:.3g} derivative non-zeros"
    )
    require_fits(
        lambda count: nlp_size(model, points_per_interval, count)["bytes"],
        intervals,
        memory_limit(problem),
        where,
        "collocation intervals",
        detail,
    )


def reach(model, problem) -> float:
    """Upper bound of the tool's distance from the world origin, m (``inf`` for an
    unlimited prismatic joint): the fixed translations, the prismatic ranges and
    the tool offset added up."""
    total = float(np.linalg.norm(model.chain.tip[:3, 3])) + float(np.linalg.norm(problem.payload.tool))
    for joint, spec in zip(model.chain.joints, problem.robot.joints):
        total += float(np.linalg.norm(joint.fixed[:3, 3]))
        if joint.kind == "prismatic":
            if spec.limits is None:
                return math.inf
            total += max(abs(spec.limits[0]), abs(spec.limits[1])) + abs(joint.offset)
    return total


def path_distance(path, problem) -> float:
    """Largest distance of the desired tool point from the world origin, m (201 samples)."""
    t = np.linspace(0.0, float(problem.trajectory.duration), 201)
    return float(np.max(np.linalg.norm(path.tool_desired(t), axis=1)))


def cube_never_binds(model, path, problem) -> bool:
    """True when ``R_p`` exceeds every tool deviation the arm can reach.

    ``|p(q) - p_d(t)| <= |p(q)| + |p_d(t)|``: the cube rows cannot be active,
    so any motion from the start equilibrium is admissible.
    """
    return problem.constraints.deflection >= reach(model, problem) + path_distance(path, problem)


def static_hold(model, q_start) -> dict:
    """Largest payload held at rest at ``q_start`` inside the envelope (closed form).

    At rest ``u = g(q; m)`` is affine in ``m`` and every motor speed is zero; the drive
    ratings (DESIGN section 12) bound the held torque too (the arm holds the pose for
    the whole cycle). Returns ``payload_kg`` (``inf`` when the payload adds no load there),
    ``binding`` (kind, joint) and ``violated`` (the unloaded arm already
    leaves the envelope).
    """
    q = np.asarray(q_start, dtype=float)
    u_n = np.asarray(model.gravity_torque(q, 0.0)).reshape(1, -1)
    u_e = np.asarray(model.gravity_torque(q, 1.0)).reshape(1, -1)
    w = np.zeros_like(u_n)
    c_a, kind, joint, violated = actuator_coefficients(model, u_n, u_e, w, w)
    out = {
        "payload_kg": float(c_a[0]),
        "kind": CONSTRAINT_KINDS[int(kind[0])],
        "joint": int(joint[0]),
        "violated": bool(violated[0]),
        "torque_n": u_n[0],
        "torque_per_kg": u_e[0] - u_n[0],
    }
    # held for the whole cycle, the motor and gear torques are the holding torque: every torque
    # rating (thermal, gear average, gear peak) bounds it as the envelope does
    ratings = model.ratings
    for name in ("thermal", "gear-average", "gear-peak"):
        for j in ratings.joints(name):
            limit, g0, g1 = float(ratings.limits(name)[j]), float(u_n[0, j]), float(u_e[0, j] - u_n[0, j])
            bad = abs(g0) > limit * (1 + 1e-12)
            c = 0.0 if bad else ((limit - np.sign(g1) * g0) / abs(g1) if abs(g1) > 1e-12 * limit else np.inf)
            if c < out["payload_kg"] or (bad and not out["violated"]):
                out.update(payload_kg=float(c), kind=name, joint=j, violated=out["violated"] or bad)
    return out


def carries_any_payload(model, path, problem, intervals: int) -> bool:
    """True when exact tracking keeps the envelope with every payload, from rest.

    The payload then changes no torque and no motor speed along the path
    (checked on ``8 intervals + 1`` uniform samples), and the path starts at
    rest with its derivatives up to ``q''''`` zero (and ends so too when
    ``settle`` or point-to-point asks for rest), so the exact-tracking motion
    is admissible for every payload (its tool frame within ``constraints.orientation``
    of the desired one): the DLCC is unbounded.
    """
    t = np.linspace(0.0, float(problem.trajectory.duration), 8 * intervals + 1)
    samples = path.evaluate(t)
    ends = [0, -1] if problem.constraints.settle or problem.solver.mode == "point-to-point" else [0]
    if any(np.any(np.abs(np.asarray(s)[ends]) > 1e-12) for s in samples[1:]):
        return False
    theta = problem.constraints.orientation
    if theta is not None and tool_angles(
        model, samples[0], path.rotation_desired(t)
    ).max() > theta + orientation_tolerance(theta, problem.solver.cube_tolerance):
        return False
    inverse = "elastic" if is_flat(model) else "rigid"
    motion = motor_motion(model, samples, (0.0, 1.0), inverse)
    c_a, _, _, violated = actuator_coefficients(model, motion["u"][0], motion["u"][1], motion["w"][0], motion["w"][1])
    return not violated.any() and bool(np.all(np.isinf(c_a)))


def _quick_result(
    problem, model, budget, *, payload, success, status, binding, trajectory, verification, messages, extra=None
) -> DLCCResult:
    return DLCCResult(
        payload=payload if success else math.nan,
        success=success,
        status=status,
        method="collocation",
        mode=problem.solver.mode,
        problem=problem.name,
        binding=binding,
        sensitivities={},
        trajectory=trajectory,
        verification=verification,
        iterations=0,
        solve_time_s=budget.elapsed(),
        nodes=problem.solver.nodes,
        warnings=messages,
        extra={
            "scheme": problem.solver.scheme,
            "requested_nodes": problem.solver.nodes,
            "refinements": [],
            **(extra or {}),
        },
        _control=None,
        _breakpoints=np.array([]),
    )


def unverifiable_result(problem, model, periods: float, budget) -> DLCCResult:
    """No NLP: the horizon spans too many spring periods to re-integrate."""
    joint = int(model.elastic_index[int(np.argmax(model.natural_frequency()))])
    message = (
        f"trajectory.duration = {problem.trajectory.duration:g} s spans {periods:.3g} periods "
        f"of joint {joint + 1}'s spring mode (sqrt(k/J_r) = {model.natural_frequency().max():.4g} "
        f"rad/s); a re-integration follows at most {MAX_SPRING_PERIODS:.0e}, so no answer "
        "can be verified (shorten the motion or make the joint rigid)"
    )
    return _quick_result(
        problem,
        model,
        budget,
        payload=math.nan,
        success=False,
        status="unverifiable",
        binding={"kind": None, "joint": None, "time_s": None},
        trajectory={},
        verification={
            "max_cube_violation_m": None,
            "max_envelope_violation_nm": None,
            "integrator": "not run: too many spring periods",
        },
        messages=[message],
        extra={"spring_periods": periods},
    )


def _rest_trajectory(model, path, problem, payload):
    """The arm held at rest at the start pose, sampled at t = 0 and T."""
    q = np.asarray(path.start_pose(), dtype=float)
    x, u = model.static_equilibrium(q, payload)
    t = np.array([0.0, float(problem.trajectory.duration)])
    xq, theta_e, qd, thetad_e = model.split(np.tile(x, (2, 1)))
    lower, upper = model.envelope(np.zeros((2, model.n)))
    return (
        x,
        u,
        {
            "t": t,
            "q": xq,
            "theta": model.full_motor(xq, theta_e),
            "qd": qd,
            "thetad": model.full_motor(qd, thetad_e),
            "u": np.tile(u, (2, 1)),
            "upper": upper,
            "lower": lower,
            "tool": model.map(model.tool_position, xq),
            "tool_desired": path.tool_desired(t),
        },
    )


def static_hold_result(problem, model, path, budget) -> DLCCResult:
    """Tracking with a cube no motion can leave: the DLCC is the holding capacity at the start.

    Every admissible motion starts at rest in static equilibrium, where the
    motors hold ``u = g(q_0; m)``, so that capacity bounds the DLCC; staying
    at rest reaches it and keeps the cube. Verified exactly: the state
    derivative at the held state (``max |f(x_0, u, m)|``).
    """
    hold = static_hold(model, path.start_pose())
    rp = problem.constraints.deflection
    note = (
        f"constraints.deflection = {rp:g} m exceeds every tool deviation the arm can reach "
        f"({reach(model, problem):.4g} m from the origin, the path within "
        f"{path_distance(path, problem):.4g} m): "
        "the cube never binds, the arm may stay at rest at the start, and the DLCC is the "
        "payload the motors hold there"
    )
    if hold["violated"]:
        status, success, payload, shown = "infeasible_without_payload", False, math.nan, 0.0
    elif not np.isfinite(hold["payload_kg"]):
        status, success, payload, shown = "unbounded", False, math.inf, 0.0
        note += " (the payload adds no torque at the start pose: unbounded)"
    else:
        status, success, payload = "static_hold", True, hold["payload_kg"]
        shown = payload
    x, u, trajectory = _rest_trajectory(model, path, problem, shown)
    drift = float(np.max(np.abs(np.asarray(model.f(x, u, shown)).ravel())))
    binding = (
        {"kind": hold["kind"], "joint": hold["joint"], "time_s": 0.0}
        if success
        else {"kind": None, "joint": None, "time_s": None}
    )
    lower, upper = trajectory["lower"][0], trajectory["upper"][0]
    excess = float(np.max(np.maximum(0.0, np.maximum(u - upper, lower - u))))
    return _quick_result(
        problem,
        model,
        budget,
        payload=payload,
        success=success,
        status=status,
        binding=binding,
        trajectory=trajectory,
        verification={
            "max_cube_violation_m": 0.0,
            "max_envelope_violation_nm": excess,
            "max_state_derivative": drift,
            "integrator": "none: the held state is an equilibrium",
        },
        messages=[note],
        extra={"static_hold_payload_kg": hold["payload_kg"]},
    )


def unbounded_result(problem, model, path, budget) -> DLCCResult:
    """Exact tracking carries every payload (:func:`carries_any_payload`)."""
    return _quick_result(
        problem,
        model,
        budget,
        payload=math.inf,
        success=False,
        status="unbounded",
        binding={"kind": None, "joint": None, "time_s": None},
        trajectory={},
        verification={
            "max_cube_violation_m": 0.0,
            "max_envelope_violation_nm": 0.0,
            "integrator": "none: the payload changes no torque along the path",
        },
        messages=[
            "the payload changes no motor torque or speed anywhere along the path (it starts "
            "and ends at rest): every payload can follow it exactly, the DLCC is unbounded"
        ],
    )


def stop_message(kind: str, max_time, elapsed: float, refined: str = "mesh") -> str:
    """The warning of a solve stopped by ``"time_limit"`` (``solver.max_time``, s) or
    ``"memory_limit"`` (the refined ``refined`` does not fit) after ``elapsed`` s."""
    reason = (
        f"solver.max_time = {max_time:g} s spent"
        if kind == "time_limit"
        else f"the refined {refined} does not fit in memory"
    )
    return f"stopped: {reason} after {elapsed:.3g} s"


def time_limit_result(problem, model, budget, refinements, note: str | None = None) -> DLCCResult:
    """Stopped by ``solver.max_time`` before any mesh was verified (no payload); ``note``
    says what was under way, when it was not an NLP."""
    return _quick_result(
        problem,
        model,
        budget,
        payload=math.nan,
        success=False,
        status="time_limit",
        binding={"kind": None, "joint": None, "time_s": None},
        trajectory={},
        verification={
            "max_cube_violation_m": None,
            "max_envelope_violation_nm": None,
            "integrator": "not run: stopped by the time limit",
        },
        messages=[stop_message("time_limit", budget.max_time, budget.elapsed())] + ([note] if note else []),
        extra={"refinements": refinements},
    )
