"""Exact tracking: the DLCC with ``R_p = 0`` in closed form (no NLP)."""

from __future__ import annotations

import math
import time

import numpy as np

from dlcc.budget import UNLIMITED, TimeLimit
from dlcc.labels import violation_entry
from dlcc.model.drives import mesh_weights, rating_limits
from dlcc.model.envelope import worst_violation
from dlcc.model.flat import CONSTRAINT_KINDS, actuator_coefficients, motor_motion, require_flat
from dlcc.model.orientation import angle_entry, orientation_report
from dlcc.result import DLCCResult
from dlcc.sensitivity import affine_binding, affine_sensitivities, complete, result_fields
from dlcc.simulate import simulate
from dlcc.solvers.collocation.guards import time_limit_result
from dlcc.solvers.collocation.mesh import Mesh
from dlcc.solvers.collocation.verify import limit_excess, limit_fields, tolerances
from dlcc.solvers.messages import violated_ratings


def solve_exact_tracking(problem, model, path, mesh, sensitivities: bool = True, budget=UNLIMITED) -> DLCCResult:
    """DLCC with ``R_p = 0``: the tool follows the path exactly.

    The path then fixes the whole motion: the links follow ``q(t)`` and the
    motors the flat output ``theta_e = q_e + tau_e / k`` with its derivatives
    (DESIGN section 3), all affine in the payload. So there is nothing left to
    optimise and the NLP would only differentiate the path numerically (its
    defects amplify the errors of a pinned trajectory); the payload is the
    largest one whose torques stay in the envelope at the mesh's points,
    found in closed form. The motion starts on the path's own state, which is
    moving when the path's jerk is not zero at ``t = 0``, and ``settle`` is
    implied by a rest-to-rest path. The torques are re-integrated from that
    state to verify them. With ``constraints.orientation`` the path's own
    tool frames must keep the bound (they are the desired ones on a
    joint-space path, and on a task-space path whose IK holds the frame):
    else ``"orientation_infeasible"``. With ``sensitivities`` the report is computed from
    the binding point (:func:`dlcc.sensitivity.affine_sensitivities`).
    Within ``budget`` (status ``"time_limit"`` past it).
    """
    start = time.perf_counter()
    require_flat(model, "exact tracking (constraints.deflection = 0)", problem.source)

    duration = float(problem.trajectory.duration)
    _, env_tol = tolerances(problem, model)
    refinements = []
    while True:
        t = mesh.points * duration
        samples = path.evaluate(t)
        motion = motor_motion(model, samples, (0.0, 1.0), "elastic" if model.ne else "rigid")
        c_a, kind, joint, violated = actuator_coefficients(
            model, motion["u"][0], motion["u"][1], motion["w"][0], motion["w"][1]
        )
        kinds = [CONSTRAINT_KINDS[int(i)] for i in kind]
        cycle = []
        if model.ratings.any:
            (c_i, kinds_i, joint_i, violated_i), cycle = rating_limits(
                model,
                samples,
                mesh_weights(mesh.fractions, mesh.local, duration),
                motion,
                (0.0, 1.0),
                path.evaluate(duration)[0],
                duration,
                problem.trajectory.cycle,
            )
            tighter = c_i < c_a
            c_a, joint = np.where(tighter, c_i, c_a), np.where(tighter, joint_i, joint)
            kinds = [ki if tight else ka for ka, ki, tight in zip(kinds, kinds_i, tighter)]
            violated = violated | violated_i
        k = int(np.argmin(c_a))
        m = float(c_a[k])
        worst = min(cycle, key=lambda e: (not e["violated"], e["c"]), default=None)
        by_cycle = worst is not None and (worst["c"] < m or (worst["violated"] and not violated.any()))
        if by_cycle:
            m = float(worst["c"])
        if violated.any() or (by_cycle and worst["violated"]):
            status, success = "infeasible_without_payload", False
            k = int(np.argmax(violated))
        elif not np.isfinite(m):
            status, success = "unbounded", False
        else:
            status, success = "exact_tracking", True
        load = m if success else 0.0

        def torque(times, load=load):
            derivatives = path.evaluate(np.atleast_1d(times))
            if model.ne:
                return model.map(model.elastic_inverse, *derivatives, load)[2]
            return model.map(model.rigid_inverse, *derivatives[:3], load)

        q, q1 = samples[0], samples[1]
        if model.ne:
            theta_e, thetad_e, _ = model.map(model.elastic_inverse, *samples, load)
        else:
            theta_e, thetad_e = q[:, :0], q1[:, :0]
        theta, thetad = model.full_motor(q, theta_e), model.full_motor(q1, thetad_e)
        x0 = {"q": q[0], "theta": theta[0], "qd": q1[0], "thetad": thetad[0]}
        try:
            sim = simulate(problem, payload=load, control=lambda time_s: torque(time_s)[0], x0=x0, budget=budget)
        except TimeLimit:
            return time_limit_result(problem, model, budget, refinements)
        sim_lower, sim_upper = model.envelope(sim.thetad)
        excess = np.maximum(0.0, np.maximum(sim.u - sim_upper, sim_lower - sim.u))
        limit, limit_ratio = limit_excess(sim.q, problem)
        ratio = float(max(np.max(excess / env_tol), limit_ratio.max(initial=0.0)))
        refinements.append(
            {
                "intervals": mesh.N,
                "payload_kg": m,
                "status": status,
                "max_envelope_violation_nm": float(excess.max()),
                "max_joint_limit_violation": limit_fields(limit)["max_joint_limit_violation"],
            }
        )
        # between the points the flat torque may leave the envelope: a finer grid catches it
        if (
            ratio <= 1.0
            or not success
            or not problem.solver.refine
            or len(refinements) > problem.solver.max_refinements
        ):
            break
        mesh = Mesh(np.linspace(0.0, 1.0, 2 * mesh.N + 1), mesh.local)
    if success and ratio > 1.0:
        status, success = "verification_failed", False
    theta_p = problem.constraints.orientation
    turned, _, _ = orientation_report(model, path, sim.t, sim.q, theta_p, problem.solver.cube_tolerance)
    planned, _, planned_ratio = orientation_report(model, path, t, q, theta_p, problem.solver.cube_tolerance)
    if success and planned_ratio.max() > 1.0:
        status, success = "orientation_infeasible", False
    binding = (
        {"kind": worst["kind"], "joint": int(worst["joint"]), "time_s": None}
        if by_cycle
        else {"kind": kinds[k], "joint": int(joint[k]), "time_s": float(t[k])}
    )
    unloaded = {}
    entry = (
        violation_entry(
            worst_violation(
                model.stall_torque, model.no_load_speed, model.torque_limit, motion["u"][0], motion["w"][0], t
            ),
            problem,
        )
        if status == "infeasible_without_payload"
        else None
    )
    if entry is not None:
        binding = {key: entry[key] for key in ("kind", "joint", "time_s")}
        unloaded = {"violation_without_payload": entry}

    report = None
    if success and sensitivities:
        inverse_model = "elastic" if model.ne else "rigid"
        m_piece, pieces = affine_binding(
            model,
            path,
            t,
            inverse_model,
            cycle_time=problem.trajectory.cycle,
            weights=mesh_weights(mesh.fractions, mesh.local, duration),
        )
        values, notes = affine_sensitivities(
            problem,
            model,
            path,
            t,
            inverse_model,
            pieces,
            m_piece,
            skip=("constraints.deflection", "constraints.orientation"),
        )
        values["constraints.deflection"] = None
        notes["constraints.deflection"] = (
            "R_p = 0 (exact tracking): R_p >= 0, so only the one-sided "
            "derivative exists; a solve with R_p > 0 gives dm*/dR_p"
        )
        if theta_p is not None:
            # the path fixes the motion: a looser bound changes nothing, a tighter one nothing until
            # it reaches the path's own angle (0 on a joint-space path)
            values["constraints.orientation"] = 0.0 if theta_p > planned["max_orientation_angle_rad"] else None
            if values["constraints.orientation"] is None:
                notes["constraints.orientation"] = (
                    "the path's own tool angle reaches constraints.orientation: only one-sided derivatives exist"
                )
        report = complete(problem, model, m, values, notes)
    sens, elasticities, sens_extra = result_fields(report)
    messages = [
        "constraints.deflection = 0: exact tracking; the path fixes the motion, so the payload "
        "is the envelope limit of the flat motion at the mesh points (no NLP; sensitivities "
        "from the binding point)"
    ]
    if unloaded:
        messages.append(
            "with no payload the path already leaves a limit: " + unloaded["violation_without_payload"]["text"]
        )
    if status == "infeasible_without_payload":
        messages.extend(violated_ratings(problem, kinds, joint, violated, t, cycle))
    if status == "orientation_infeasible":
        messages.append(
            f"following the path exactly turns the tool {planned['max_orientation_angle_rad']:.4g} rad "
            f"from its desired frame at t = {planned['max_orientation_angle_time_s']:.4g} s, beyond "
            f"constraints.orientation = {theta_p:g} rad (the inverse kinematics cannot hold the "
            "frame on this arm)"
        )
    moving = [
        label
        for label, row in (("start", 0), ("end", -1))
        if (label == "start" or problem.constraints.settle) and np.max(np.abs(thetad[row])) > 1e-9
    ]
    if moving:
        messages.append(
            f"the path's jerk is not zero at its {' and '.join(moving)}: no motion from rest follows it "
            f"exactly, so this is the limit R_p -> 0 of the tracking DLCC, on the path's own state "
            f"(motor speeds {np.array2string(thetad[0], precision=4)} rad/s at t = 0)"
        )
    deviation = float(np.max(np.abs(sim.tool - sim.tool_desired))) if sim.tool_desired is not None else math.nan
    lower, upper = model.envelope(thetad)
    return DLCCResult(
        payload=m if success else math.nan,
        success=success,
        status=status,
        method="collocation",
        mode="tracking",
        problem=problem.name,
        binding=binding,
        sensitivities=sens,
        elasticities=elasticities,
        trajectory={
            "t": t,
            "q": q,
            "theta": theta,
            "qd": q1,
            "thetad": thetad,
            "u": torque(t),
            "upper": upper,
            "lower": lower,
            "tool": path.tool_desired(t),
            "tool_desired": path.tool_desired(t),
            **angle_entry(problem, model, path, t, q),
        },
        verification={
            "max_cube_violation_m": deviation,
            "max_envelope_violation_nm": float(excess.max()),
            "max_envelope_violation_joint": int(np.argmax(excess.max(axis=0))) if excess.max() > 0 else None,
            "max_deviation_m": deviation,
            "max_violation_ratio": ratio,
            **limit_fields(limit),
            **turned,
            "integrator": "DOP853 (rtol = atol = 1e-10)",
            "start": "the path's own state (exact tracking)",
        },
        iterations=0,
        solve_time_s=time.perf_counter() - start,
        nodes=mesh.N,
        warnings=messages,
        extra={
            "scheme": problem.solver.scheme,
            "requested_nodes": problem.solver.nodes,
            "refinements": refinements,
            "candidate_payload_kg": m,
            "exact_tracking_payload_kg": m,
            **sens_extra,
            **unloaded,
        },
        _control=torque,
        _breakpoints=np.array([]),
    )
