"""Pointwise load-coefficient algorithm (Korayem & Heidari 2009, sections 10-11).

The prescribed path is sampled at ``j = 1..K`` uniform instants ``t_j`` (both
ends included). At every sample two load coefficients are computed from a
no-load evaluation and one with the experimental mass ``m_e``:

* actuator coefficient ``(c_a)_j``: motor torque and motor speed are affine in
  the load coefficient ``c`` (payload ``c m_e``),
  ``u(c) = u_n + c (u_e - u_n)``, ``w(c) = w_n + c (w_e - w_n)``, so every
  envelope constraint ``a_u u + a_w w <= b`` is affine in ``c`` and
  ``(c_a)_j`` is the largest ``c >= 0`` that satisfies all of them (seed
  eqs. 21-26);
* accuracy coefficient ``(c_p)_j = (R_p - delta_n,j) / (delta_e,j - delta_n,j)``
  from the tool deviations ``delta`` of the elastic arm driven by the
  rigid-model torques (seed eq. 27); with ``constraints.orientation`` the
  smaller of that and the same affine extrapolation of the tool's angle to
  its desired frame, ``(theta_p - phi_n,j) / (phi_e,j - phi_n,j)``, from the
  same simulations (DESIGN section 13).

The capacity is ``m_load = c m_e`` with ``c = min_j min((c_a)_j, (c_p)_j)``
(seed eqs. 28-29).
"""

from __future__ import annotations

import time

import numpy as np

from dlcc.budget import (
    MAX_SPRING_PERIODS,
    Budget,
    TimeLimit,
    memory_limit,
    require_fits,
    spring_periods,
)
from dlcc.labels import violation_entry
from dlcc.model import build_model
from dlcc.model.drives import rating_limits, sample_weights
from dlcc.model.envelope import worst_violation
from dlcc.model.flat import CONSTRAINT_KINDS, actuator_coefficients, motor_motion, require_flat
from dlcc.model.orientation import angle_entry, orientation_report, tool_angles
from dlcc.problem import ProblemError
from dlcc.result import DLCCResult
from dlcc.sensitivity import (
    KINEMATIC_PREFIXES,
    affine_binding,
    affine_sensitivities,
    complete,
    describe,
    parameters,
    result_fields,
    undefined,
)
from dlcc.simulate import sample_bytes, simulate
from dlcc.solvers.messages import violated_ratings
from dlcc.trajectory import build_path

INVERSE_MODELS = ("rigid", "elastic")
_SPENT = "stopped: solver.max_time = {:g} s spent in the accuracy simulations"
FIXED_POINT_TOLERANCE = 1e-6
MAX_ITERATIONS = 20
SIMULATION_RTOL = 1e-9
SIMULATION_ATOL = 1e-9


def pointwise_bytes(model, samples: int) -> int:
    """Estimated peak memory of ``samples`` pointwise samples, bytes.

    The path's five derivative arrays, the motor motion for two payloads,
    the coefficient tables and three accuracy simulations of ``samples``
    output points (:func:`dlcc.simulate.sample_bytes`).
    """
    n = model.n
    per_sample = 8 * 2 * (5 * n + 2 * (5 * n + 3 * n + 1) + 6 * 3 * n) + 3 * sample_bytes(model)
    return per_sample * samples


def solve_pointwise(problem, *, path=None, sensitivities: bool = True, progress=None) -> DLCCResult:
    """Dynamic load carrying capacity by the pointwise load-coefficient algorithm.

    Parameters
    ----------
    problem : dlcc.Problem
        Uses ``solver.nodes`` (K samples), ``solver.inverse_model``
        (``"rigid"``: ``u = tau + J_r q'' + B q'``, ``w = q'``; ``"elastic"``:
        flatness ``theta = q + K^-1 tau``, ``w = theta'``), ``solver.iterate``,
        ``payload.experimental_mass`` (m_e, kg), ``constraints.deflection``
        (R_p, m) and the optional motor-side PD ``controller``.
    path : object, optional
        The prescribed path (``evaluate(t) -> (q, q1, q2, q3, q4)``,
        ``tool_desired(t)``, ``duration``, ``start_pose()``); default
        ``dlcc.trajectory.build_path(problem, model)``.
    sensitivities : bool
        Compute the sensitivity report (dm*/dp from the binding sample).
    progress : callable, optional
        Called with one dict per accuracy simulation (``stage = "simulation"``).

    Returns
    -------
    dlcc.result.DLCCResult
        ``payload = c m_e`` (kg, ``nan`` unless ``success``); ``status`` is
        ``"solved"``, ``"infeasible_without_payload"`` (a constraint is
        violated with no load, c = 0), ``"unbounded"`` (no constraint
        tightens with the load, c = inf), ``"simulation_failed"``,
        ``"time_limit"`` (``solver.max_time`` spent in the accuracy
        simulations) or ``"unverifiable"`` (more than
        :data:`dlcc.budget.MAX_SPRING_PERIODS` spring periods to simulate);
        ``coefficients`` holds ``actuator`` and ``accuracy`` (K,);
        ``deviations`` holds the tool deviations ``no_load`` and
        ``experimental`` (K,) in m; ``trajectory`` is the motion at the found
        load (at no load when infeasible, at m_e when unbounded) with
        ``tool`` simulated under the rigid-model torques when the accuracy
        coefficient is computed, else the path's tool; ``verification``
        holds ``max_cube_violation_m`` (from that simulation; 0 for a rigid
        arm; ``None`` when an elastic arm was not simulated),
        ``max_envelope_violation_nm`` (of the reported torques) and ``tool``
        (``"simulated"`` or ``"path"``); ``extra`` holds
        ``inverse_model``, ``actuator_time_s``, ``accuracy_time_s`` and
        ``verification_time_s``.

    Raises
    ------
    ProblemError
        ``solver.mode = "point-to-point"`` (pointwise needs a prescribed
        path), an unknown ``solver.inverse_model``, the elastic inverse
        model with spring damping on an elastic joint, or more samples than
        fit in memory (:func:`pointwise_bytes`).
    """
    start_time = time.perf_counter()
    budget = Budget(problem.solver.max_time, progress)
    model = build_model(problem)
    inverse_model = problem.solver.inverse_model
    _check_problem(problem, model, inverse_model)
    require_fits(
        lambda k: pointwise_bytes(model, k),
        int(problem.solver.nodes),
        memory_limit(problem),
        f"{problem.source or problem.name}: solver.nodes",
        "pointwise samples",
    )
    own_path = path is not None
    if path is None:
        path = build_path(problem, model)
    duration = float(path.duration)
    t = np.linspace(0.0, duration, int(problem.solver.nodes))
    r_p = float(problem.constraints.deflection)
    theta = problem.constraints.orientation
    warnings = []
    # a rigid arm deviates too when the path does not start from rest
    orientation_applies = theta is not None and theta > 0
    accuracy_applies = r_p > 0 or orientation_applies
    if r_p <= 0 and orientation_applies:
        warnings.append("constraints.deflection = 0: the accuracy cube is not applied (the orientation bound is)")
    elif r_p <= 0:
        warnings.append(
            "constraints.deflection = 0: the accuracy constraint is not applied "
            "(c_p = inf), the payload is limited by the actuators only"
        )
    if theta == 0:
        warnings.append(
            "constraints.orientation = 0: the orientation extrapolation needs a positive bound; not applied"
        )
    if problem.constraints.settle:
        warnings.append(
            "constraints.settle: not applied by the pointwise algorithm (it has no end-of-motion condition)"
        )

    periods = spring_periods(model, duration)
    if accuracy_applies and periods > MAX_SPRING_PERIODS:
        return _stopped(
            problem,
            budget,
            inverse_model,
            "unverifiable",
            f"trajectory.duration = {duration:g} s spans {periods:.3g} periods of the "
            f"fastest spring mode; the accuracy simulation follows at most "
            f"{MAX_SPRING_PERIODS:.0e}, so the accuracy coefficient cannot be computed",
        )
    tick = time.perf_counter()
    samples = path.evaluate(t)
    actuator_time = time.perf_counter() - tick
    accuracy_time = 0.0
    deviations = {}

    def deviation(mass):
        nonlocal accuracy_time
        if mass not in deviations:
            tick = time.perf_counter()
            budget.report(stage="simulation", payload_kg=mass)
            deviations[mass] = tool_deviation(problem, model, path, t, mass, budget)
            accuracy_time += time.perf_counter() - tick
        return deviations[mass]

    frames = path.rotation_desired(t) if orientation_applies else None

    def angle(sim):
        return tool_angles(model, sim.q, frames) if sim.success else np.full(t.size, np.nan)

    m_e = float(problem.payload.experimental_mass)
    rated = model.ratings.any
    weights = sample_weights(t) if rated else None
    iterations = 0
    while True:
        iterations += 1
        tick = time.perf_counter()
        motion = motor_motion(model, samples, (0.0, m_e), inverse_model)
        c_a, kind_a, joint_a, violated_a = actuator_coefficients(
            model, motion["u"][0], motion["u"][1], motion["w"][0], motion["w"][1]
        )
        kinds_a = [CONSTRAINT_KINDS[k] for k in kind_a]
        cycle = []
        if rated:
            (c_i, kinds_i, joint_i, violated_i), cycle = rating_limits(
                model,
                samples,
                weights,
                motion,
                (0.0, m_e),
                path.evaluate(duration)[0],
                duration,
                problem.trajectory.cycle,
            )
            tighter = c_i < c_a
            c_a = np.where(tighter, c_i, c_a)
            joint_a = np.where(tighter, joint_i, joint_a)
            kinds_a = [ki if tight else ka for ka, ki, tight in zip(kinds_a, kinds_i, tighter)]
            violated_a = violated_a | violated_i
        c_cycle = min((entry["c"] for entry in cycle), default=np.inf)
        actuator_time += time.perf_counter() - tick

        failure = None
        c_p = c_o = np.full(t.shape, np.inf)
        violated_cube = violated_o = np.zeros(t.shape, dtype=bool)
        delta_n = delta_e = phi_n = phi_e = np.zeros(t.shape)
        if accuracy_applies:
            try:
                (delta_n, sim_n), (delta_e, sim_e) = deviation(0.0), deviation(m_e)
            except TimeLimit:
                return _stopped(problem, budget, inverse_model, "time_limit", _SPENT.format(budget.max_time))
            failure = next((s.message for s in (sim_n, sim_e) if not s.success), None)
            if failure is None:
                if r_p > 0:
                    c_p, violated_cube = accuracy_coefficients(r_p, delta_n, delta_e)
                if orientation_applies:
                    phi_n, phi_e = angle(sim_n), angle(sim_e)
                    c_o, violated_o = accuracy_coefficients(theta, phi_n, phi_e)
            else:
                c_p = c_o = np.full(t.shape, np.nan)
        turned = c_o < c_p
        c_p = np.minimum(c_p, c_o)
        violated_p = violated_cube | violated_o
        c = min(float(np.min(np.minimum(c_a, c_p))), c_cycle) if failure is None else np.nan
        m_load = c * m_e
        if not (problem.solver.iterate and failure is None and np.isfinite(m_load) and m_load > 0):
            break
        if abs(m_load - m_e) <= FIXED_POINT_TOLERANCE * m_load:
            break
        if iterations >= MAX_ITERATIONS:
            warnings.append(
                f"solver.iterate: no fixed point after {MAX_ITERATIONS} iterations "
                f"(last m_e {m_e:.9g} kg, m_load {m_load:.9g} kg)"
            )
            break
        m_e = m_load

    binding = {"kind": None, "joint": None, "time_s": None}
    infeasible = bool(np.any(violated_a) or np.any(violated_p) or any(e["violated"] for e in cycle))
    if failure is not None:
        status, shown = "simulation_failed", 0.0
        warnings.append(f"the accuracy simulation failed: {failure}")
    elif infeasible:
        status, shown = "infeasible_without_payload", 0.0
    elif np.isinf(c):
        status, shown = "unbounded", m_e
    else:
        status, shown = "solved", m_load
    if failure is None and np.isfinite(c):
        j = int(np.argmin(np.minimum(c_a, c_p)))
        if c_cycle < min(c_a[j], c_p[j]):
            worst = min(cycle, key=lambda e: e["c"])
            binding = {"kind": worst["kind"], "joint": int(worst["joint"]), "time_s": None}
        elif c_a[j] <= c_p[j]:
            binding = {"kind": kinds_a[j], "joint": int(joint_a[j]), "time_s": float(t[j])}
        else:
            binding = {"kind": "orientation" if turned[j] else "cube", "joint": None, "time_s": float(t[j])}
    if infeasible:
        warnings.extend(violated_ratings(problem, kinds_a, joint_a, violated_a, t, cycle))
    success = status == "solved"

    motion = motor_motion(model, samples, (shown,), inverse_model)
    u = motion["u"][0]
    lower, upper = model.envelope(motion["w"][0])
    unloaded = {}
    if status == "infeasible_without_payload":
        # shown = 0: the motion above is the unloaded one
        violation = worst_violation(model.stall_torque, model.no_load_speed, model.torque_limit, u, motion["w"][0], t)
        for kind, violated, spread, allowed in (
            ("cube", violated_cube, delta_n, r_p),
            ("orientation", violated_o, phi_n, theta),
        ):
            if np.any(violated):
                k = int(np.argmax(spread))
                row = {
                    "kind": kind,
                    "joint": None,
                    "time_s": float(t[k]),
                    "deviation": float(spread[k]),
                    "allowed": allowed,
                    "excess": float(spread[k] / allowed - 1.0),
                }
                if violation is None or row["excess"] > violation["excess"]:
                    violation = row
        if violation is not None:
            entry = violation_entry(violation, problem)
            binding = {key: entry[key] for key in ("kind", "joint", "time_s")}
            warnings.append(f"with no payload the path already leaves a limit: {entry['text']}")
            unloaded = {"violation_without_payload": entry}
    tool_desired = np.asarray(path.tool_desired(t), dtype=float).reshape(t.size, 3)
    tick = time.perf_counter()
    if accuracy_applies and failure is None:
        cached = deviations.get(shown)
        try:
            delta, sim = cached if cached is not None else tool_deviation(problem, model, path, t, shown, budget)
        except TimeLimit:
            return _stopped(problem, budget, inverse_model, "time_limit", _SPENT.format(budget.max_time))
        tool = sim.tool
        max_cube = (max(float(np.max(delta)) - r_p, 0.0) if r_p > 0 else 0.0) if sim.success else None
        moved = sim.q if sim.success else samples[0]
    else:
        tool = model.map(model.tool_position, samples[0])
        max_cube = 0.0 if model.ne == 0 else None
        moved = samples[0]
    turned_fields = {}
    if theta is not None:
        turned_fields = orientation_report(model, path, t, moved, theta, problem.solver.cube_tolerance)[0]
    verification_time = time.perf_counter() - tick
    envelope_violation = np.maximum(u - upper, lower - u)
    worst = max(float(np.max(envelope_violation)), 0.0)
    verification = {
        "max_cube_violation_m": max_cube,
        "max_envelope_violation_nm": worst,
        "max_envelope_violation_joint": int(np.argmax(envelope_violation.max(axis=0))) if worst > 0 else None,
        "tool": "simulated" if accuracy_applies and failure is None else "path",
        **turned_fields,
    }

    def control(times):
        times = np.clip(np.asarray(times, dtype=float).ravel(), 0.0, duration)
        return motor_motion(model, path.evaluate(times), (shown,), inverse_model)["u"][0]

    report = None
    if success and sensitivities:
        report = complete(
            problem,
            model,
            m_load,
            *_sensitivities(
                problem,
                model,
                path,
                t,
                inverse_model,
                c_p * m_e if accuracy_applies else None,
                np.where(turned, phi_e - phi_n, delta_e - delta_n),
                m_e,
                own_path,
                turned,
            ),
        )
    sens, elasticities, sens_extra = result_fields(report)

    return DLCCResult(
        payload=float(m_load) if success else np.nan,
        success=success,
        status=status,
        method="pointwise",
        mode="tracking",
        problem=problem.name,
        binding=binding,
        sensitivities=sens,
        elasticities=elasticities,
        trajectory={
            "t": t,
            "q": samples[0],
            "theta": motion["theta"][0],
            "qd": samples[1],
            "thetad": motion["thetad"][0],
            "u": u,
            "upper": upper,
            "lower": lower,
            "tool": tool,
            "tool_desired": tool_desired,
            **angle_entry(problem, model, path, t, moved),
            **({"tau_out": model.map(model.inverse_dynamics, *samples[:3], shown)} if rated else {}),
        },
        verification=verification,
        iterations=iterations,
        solve_time_s=time.perf_counter() - start_time,
        nodes=int(t.size),
        coefficients={"actuator": c_a, "accuracy": c_p, **({"cycle": cycle_table(model, cycle)} if cycle else {})},
        deviations={
            "no_load": delta_n,
            "experimental": delta_e,
            **({"angle_no_load": phi_n, "angle_experimental": phi_e} if orientation_applies else {}),
        },
        load_coefficient=c,
        experimental_mass_kg=m_e,
        warnings=warnings,
        extra={
            "inverse_model": inverse_model,
            "actuator_time_s": actuator_time,
            "accuracy_time_s": accuracy_time,
            "verification_time_s": verification_time,
            **sens_extra,
            **unloaded,
        },
        _control=control,
        _breakpoints=[],
    )


def _sensitivities(problem, model, path, t, inverse_model, accuracy_limit, spread, m_e, own_path, turned):
    """``(values, notes)``: dm*/dp from the binding sample (kg per unit).

    The actuator limit is affine in the payload at every sample, so on its
    binding row ``m* = N / D`` and the derivative follows from the inverse
    dynamics at that sample (:func:`dlcc.sensitivity.affine_sensitivities`).
    When the accuracy coefficient binds, only ``dm*/dR_p = m_e / (delta_e -
    delta_n)`` at the binding sample is given (without ``solver.iterate``), or
    ``dm*/dtheta_p = m_e / (phi_e - phi_n)`` where the orientation's
    extrapolation is the smaller (``turned``, per sample; ``spread`` holds the
    binding one's difference, m or rad); the deviations come from
    simulations, whose derivatives are not computed. A path handed to the
    solver (``own_path``) is not rebuilt, so the tool and the duration then
    have no sensitivity.
    """
    m, pieces = affine_binding(model, path, t, inverse_model, accuracy_limit, problem.trajectory.cycle)
    cube = [p for p in pieces if p["row"] is None]
    r_p = float(problem.constraints.deflection)
    theta = problem.constraints.orientation
    if cube and len(pieces) > 1:
        where = " and ".join(describe(p) for p in pieces)
        return undefined(problem, model, f"kink: {where} bind together")
    if cube:
        values, notes = undefined(
            problem,
            model,
            "the accuracy coefficient c_p binds: it comes from "
            "simulations of the elastic arm, whose derivatives are not computed",
        )
        if not problem.solver.iterate:
            sample = cube[0]["sample"]
            key = "constraints.orientation" if turned[sample] else "constraints.deflection"
            values[key] = m_e / float(spread[sample])
            notes.pop(key)
            other = "constraints.deflection" if turned[sample] else "constraints.orientation"
            if other in values and (problem.constraints.orientation or 0) > 0 and r_p > 0:
                values[other] = 0.0  # the other accuracy limit is not the binding one
                notes.pop(other, None)
        return values, notes
    kinematic = [k for k in parameters(problem, model) if k.startswith(KINEMATIC_PREFIXES)] if own_path else []
    values, notes = affine_sensitivities(
        problem,
        model,
        path,
        t,
        inverse_model,
        pieces,
        m,
        skip=["constraints.deflection", "constraints.orientation"] + kinematic,
    )
    if theta is not None:
        values["constraints.orientation"] = 0.0 if theta > 0 else None
        if theta == 0:
            notes["constraints.orientation"] = (
                "constraints.orientation = 0: the orientation bound is not applied, and any theta_p > 0 applies it"
            )
    for key in kinematic:
        values[key] = None
        notes[key] = "the path was handed to the solver, not built from the problem"
    if r_p > 0:
        values["constraints.deflection"] = 0.0
    else:
        values["constraints.deflection"] = None
        notes["constraints.deflection"] = (
            "R_p = 0: the accuracy constraint is not applied, and any R_p > 0 applies it, so m*(R_p) jumps at 0"
        )
    return values, notes


def cycle_table(model, cycle) -> np.ndarray:
    """Per joint the smallest load coefficient of its thermal and gear-average rules, (n,)
    (``inf`` for a joint with neither)."""
    out = np.full(model.n, np.inf)
    for entry in cycle:
        out[entry["joint"]] = min(out[entry["joint"]], entry["c"])
    return out


def _check_problem(problem, model, inverse_model) -> None:
    """Reject what the pointwise algorithm cannot do (one-line ProblemError)."""
    where = f"{problem.source}: " if problem.source else ""
    if problem.solver.mode != "tracking":
        raise ProblemError(f"{where}solver.mode: pointwise needs a prescribed path (got {problem.solver.mode!r})")
    if inverse_model not in INVERSE_MODELS:
        raise ProblemError(f"{where}solver.inverse_model: must be 'rigid' or 'elastic' (got {inverse_model!r})")
    if inverse_model == "elastic":
        require_flat(model, "the elastic inverse model", problem.source)


def accuracy_coefficients(r_p: float, delta_n, delta_e):
    """Accuracy load coefficients ``(c_p)_j = (R_p - delta_n,j) / (delta_e,j - delta_n,j)``.

    Where ``delta_e <= delta_n`` the load does not worsen the accuracy:
    ``c_p = inf`` if ``delta_n <= R_p``, else 0.

    Parameters
    ----------
    r_p : float
        Half-edge of the accuracy cube, m.
    delta_n, delta_e : numpy.ndarray (K,)
        Tool deviations (infinity norm) with no load and with m_e, m.

    Returns
    -------
    c_p : numpy.ndarray (K,)
    violated : numpy.ndarray of bool (K,)
        ``delta_n > R_p``: the cube is left with no load.
    """
    violated = delta_n > r_p
    grows = delta_e > delta_n
    with np.errstate(divide="ignore", invalid="ignore"):
        c_p = np.where(grows, (r_p - delta_n) / (delta_e - delta_n), np.inf)
    return np.where(violated, 0.0, c_p), violated


def tracking_control(model, path, mass: float, controller=None):
    """Rigid-model feed-forward plus the optional motor-side PD, ``u(t, x)``.

    ``u = tau(q_d, q_d', q_d''; m) + J_r q_d'' + B q_d'
    + k_p (q_d - theta) + k_d (q_d' - theta')`` with the path evaluated
    exactly at ``t`` (s) and the motor positions ``theta`` taken from the
    state ``x`` (``theta = q`` on rigid joints). Returns N m (n,).
    """
    duration = float(path.duration)
    gains = None
    if controller is not None and (np.any(controller.kp) or np.any(controller.kd)):
        gains = (np.asarray(controller.kp, dtype=float), np.asarray(controller.kd, dtype=float))
    inverse = model.rigid_inverse

    def control(t, x):
        q, q1, q2, _, _ = path.evaluate(np.array([min(max(float(t), 0.0), duration)]))
        u = np.asarray(inverse(q[0], q1[0], q2[0], mass)).ravel()
        if gains is not None:
            q_x, theta_e, qd_x, thetad_e = model.split(x)
            theta = model.full_motor(q_x, theta_e)
            thetad = model.full_motor(qd_x, thetad_e)
            u = u + gains[0] * (q[0] - theta) + gains[1] * (q1[0] - thetad)
        return u

    return control


def _stopped(problem, budget, inverse_model, status: str, message: str) -> DLCCResult:
    """No payload: stopped by ``solver.max_time`` or an accuracy simulation too long to run."""
    return DLCCResult(
        payload=np.nan,
        success=False,
        status=status,
        method="pointwise",
        mode="tracking",
        problem=problem.name,
        binding={"kind": None, "joint": None, "time_s": None},
        sensitivities={},
        trajectory={},
        verification={"max_cube_violation_m": None, "max_envelope_violation_nm": None},
        iterations=0,
        solve_time_s=budget.elapsed(),
        nodes=int(problem.solver.nodes),
        warnings=[message],
        extra={"inverse_model": inverse_model},
        _control=None,
        _breakpoints=[],
    )


def tool_deviation(problem, model, path, t, mass: float, budget=None):
    """Tool deviation of the elastic arm driven by the rigid-model torques.

    The arm carrying ``mass`` kg starts from static equilibrium at the path's
    start and is integrated adaptively under :func:`tracking_control`.

    Parameters
    ----------
    problem : dlcc.Problem
    model : dlcc.model.Model
    path : the prescribed path
    t : numpy.ndarray (K,)
        Uniform sample times from 0 to the duration, s.
    mass : float
        Payload, kg.
    budget : dlcc.budget.Budget, optional
        Wall-clock budget checked by the integration.

    Returns
    -------
    delta : numpy.ndarray (K,)
        ``max_k |p_k(t_j) - p_d,k(t_j)|``, m (``nan`` if the simulation failed).
    sim : dlcc.simulate.SimulationResult
    """
    x0, _ = model.static_equilibrium(np.asarray(path.start_pose(), dtype=float), mass)
    sim = simulate(
        problem,
        payload=mass,
        control=tracking_control(model, path, mass, problem.controller),
        t_final=float(path.duration),
        x0=x0,
        method="adaptive",
        samples=t.size,
        rtol=SIMULATION_RTOL,
        atol=SIMULATION_ATOL,
        **({} if budget is None else {"budget": budget}),
    )
    desired = np.asarray(path.tool_desired(t), dtype=float).reshape(t.size, 3)
    delta = np.max(np.abs(sim.tool - desired), axis=1) if sim.success else np.full(t.size, np.nan)
    return delta, sim
