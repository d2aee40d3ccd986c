"""The collocation driver: set up, solve, verify, refine the mesh, package the result."""

from __future__ import annotations

import math
import time

import numpy as np

from dlcc.budget import MAX_SPRING_PERIODS, Budget, TimeLimit, raise_if_interrupted, spring_periods
from dlcc.labels import joint_label
from dlcc.model import build_model
from dlcc.model.drives import gear_torque
from dlcc.model.flat import flat_inverse, is_flat
from dlcc.model.orientation import angle_entry
from dlcc.problem import ProblemError
from dlcc.result import DLCCResult
from dlcc.sensitivity import complete, result_fields, undefined
from dlcc.solvers.collocation.exact import solve_exact_tracking
from dlcc.solvers.collocation.guards import (
    carries_any_payload,
    cube_never_binds,
    require_nlp_fits,
    static_hold_result,
    stop_message,
    time_limit_result,
    unbounded_result,
    unverifiable_result,
)
from dlcc.solvers.collocation.flat.transcription import NAME as FLAT, Flat
from dlcc.solvers.collocation.flat.refine import solve_flat
from dlcc.solvers.collocation.hermite_simpson import NAME as HERMITE_SIMPSON, HermiteSimpson
from dlcc.solvers.collocation.layout import TranscriptionKey, orientation_kind
from dlcc.solvers.collocation.mesh import Mesh, refine_fractions
from dlcc.solvers.collocation.nlp import WarmStartAbandoned, binding, ipopt_options, keep_native_output
from dlcc.solvers.collocation.nlp import sensitivities as nlp_sensitivities
from dlcc.solvers.collocation.radau import NAME as RADAU, Radau
from dlcc.solvers.collocation.setup import (
    PAYLOAD_UPPER_BOUND,
    TOO_FAST,
    TOO_FAST_RATED,
    cube_axes_of,
    exact_tracking_guess,
    interpolate_guess,
    line_joints,
    retimed_guess,
    scales_of,
    settings_of,
    unloaded_violation,
)
from dlcc.solvers.collocation.transcription import Transcription
from dlcc.solvers.collocation.verify import control_function, not_verified, verification_ok, verify
from dlcc.trajectory import build_path


_SCHEMES = {FLAT: Flat, HERMITE_SIMPSON: HermiteSimpson, RADAU: Radau}
AUTO = "auto"
AUTO_FLAT_INSTRUCTIONS = 2500  # SX instructions of the flatness inverse up to which "auto" picks flat
_SOLVER_CACHE: dict = {}
GRACE_FRACTION = 0.1  # of solver.max_time: re-integration of the iterate IPOPT stopped at
GRACE_MIN_S = 0.5


def resolved_scheme(problem, model) -> str:
    """The scheme that ``problem``'s ``solver.scheme`` stands for on ``model`` (its built model).

    ``"auto"`` (the default) is ``"flat"`` where it applies and is the fast
    choice: no spring damping (the arm is flat in ``q``) and a flatness
    inverse ``u(q, .., q''''; m)`` of at most :data:`AUTO_FLAT_INSTRUCTIONS`
    CasADi instructions, so that one check point's exact Hessian stays small
    enough to compile and evaluate (the two-link and Korayem's arms, where flat is
    several times faster than Hermite-Simpson). Larger arms get
    ``"hermite-simpson"``: their check-point Hessian runs to 80 000-180 000
    instructions (the UR5, the PUMA 560, the Panda), and the faster verified
    solve of the two schemes varies with the arm and the run there
    (``benchmarks/bench_flat.py`` measures both on the shipped problems). Tracking
    with ``R_p = 0`` is exact tracking in closed form on the points of
    ``"hermite-simpson"``. Any other name is returned as given.
    """
    name = problem.solver.scheme
    if name != AUTO:
        return name
    exact = problem.solver.mode == "tracking" and problem.constraints.deflection == 0
    if not exact and is_flat(model) and flat_inverse(model).n_instructions() <= AUTO_FLAT_INSTRUCTIONS:
        return FLAT
    return HERMITE_SIMPSON


def with_resolved_scheme(problem, model):
    """``problem`` with ``solver.scheme`` replaced by :func:`resolved_scheme`."""
    name = resolved_scheme(problem, model)
    if name == problem.solver.scheme:
        return problem
    return problem.with_values({"solver.scheme": name})


def make_scheme(name: str, degree: int):
    """The scheme object of ``solver.scheme`` (and ``solver.degree`` for Radau)."""
    if name not in _SCHEMES:
        raise ProblemError(f"solver.scheme: must be one of {', '.join((AUTO, *_SCHEMES))} (got {name!r})")
    return _SCHEMES[name](degree)


def transcription(model, problem, mesh, scheme, cube_axes, scales) -> Transcription:
    """The cached NLP of this structure (:class:`TranscriptionKey`), built on first use."""
    s = problem.solver
    limits = tuple(j.limits for j in problem.robot.joints)
    line = line_joints(model)
    ipopt = ipopt_options(s.mode, s.max_iter, s.tolerance, s.ipopt)
    key = TranscriptionKey(
        model_id=id(model),
        fractions=tuple(np.round(mesh.fractions, 14)),
        scheme=scheme.name,
        degree=scheme.degree,
        mode=s.mode,
        settle=problem.constraints.settle,
        cube_axes=cube_axes,
        line_joints=line,
        scales=tuple(np.concatenate([scales["x"], scales["u"], scales["a"]])),
        payload_scale=scales["m"],
        limits=limits,
        torque_limit=tuple(np.nan_to_num(model.torque_limit, nan=-1.0)),
        regularization=s.regularization,
        ipopt=tuple(sorted(ipopt.items())),
        orientation=orientation_kind(problem),
        ratings=(model.ratings.key(), problem.trajectory.cycle_time) if model.ratings.any else (),
    )
    tr = _SOLVER_CACHE.get(key)
    if tr is None or tr.model is not model:
        tr = Transcription(
            model,
            mesh,
            scheme,
            s.mode,
            problem.constraints.settle,
            cube_axes,
            line,
            scales,
            limits,
            model.torque_limit,
            s.regularization,
            ipopt,
            orientation_kind(problem),
            problem.trajectory.cycle_time,
        )
        if len(_SOLVER_CACHE) > 32:
            _SOLVER_CACHE.clear()
        _SOLVER_CACHE[key] = tr
    return tr


def resolution_note(
    joint: str, frequency: float, needed: int, meshes: list, converged: bool, verified: bool, refine: bool
) -> str | None:
    """The warning that a mesh does not resolve a spring mode, or None when it did not matter.

    Parameters
    ----------
    joint : str
        Label of the joint with the fastest mode (``joints[i]``).
    frequency : float
        Its natural frequency sqrt(k / J_r), rad/s.
    needed : int
        Intervals that resolve it (6 points per period).
    meshes : list of int
        Intervals of each mesh solved, first to last.
    converged, verified, refine : bool
        Whether the last NLP converged, whether its re-integration met the
        targets, and ``solver.refine``.

    Returns
    -------
    str or None
        None when the first mesh resolves the mode or verified anyway;
        otherwise the warning, ending with what came of it.
    """
    if meshes[0] >= needed or (verified and len(meshes) == 1):
        return None
    if verified:
        outcome = f"the refined mesh of {meshes[-1]} intervals verified"
    elif not converged:
        outcome = f"the NLP did not converge at {meshes[-1]} intervals"
    else:
        outcome = f"the result did not verify at {meshes[-1]} intervals"
    if not verified and not refine:
        outcome += " (refine = false)"
    return (
        f"{joint}: natural frequency sqrt(k/J_r) = {frequency:.4g} rad/s is not resolved by "
        f"{meshes[0]} intervals (about {needed} would resolve it); {outcome}"
    )


def solve_collocation(problem, initial_guess=None, sensitivities: bool = True, progress=None) -> DLCCResult:
    """Maximum payload (kg) by direct collocation, verified by re-integration.

    Parameters
    ----------
    problem : dlcc.Problem
    initial_guess : DLCCResult, optional
        A previous collocation result (e.g. a neighbouring sweep point) to
        warm-start from, timed uniformly to this problem's duration when its
        own differs (rates scaled by ``T_old / T``). A warm start begins on its
        neighbour's last mesh (Hermite-Simpson, Radau) or last two knot sets
        (flat), where a cold solve gets only after its refinements; so its first
        NLP may take as many IPOPT iterations as the whole cold solve at the
        start of its chain of warm starts took (``_collocation["cold_iterations"]``;
        without that record, ``solver.max_iter``). When it needs more, or fails,
        the problem is solved from the cold start, and the result's ``warnings``
        and ``extra["warm_start"]`` (``abandoned``: why, ``iterations``,
        ``time_s`` spent on it, ``allowance``) say so; the result's
        ``iterations`` and ``solve_time_s`` include that attempt. A warm start
        thus costs at most about twice a cold one, and no more than the cold
        solve when it is kept.
    sensitivities : bool
        The full sensitivity report; False keeps the NLP parameters' (R_p,
        tau_s, w_0, k, T), which the multipliers give for free.
    progress : callable, optional
        Called with one dict per event: ``stage = "iteration"`` (IPOPT
        iteration, iterate payload in kg) and ``stage = "refinement"``
        (``intervals``, ``payload_kg``, ``max_violation_ratio``, ``status``).

    Returns
    -------
    DLCCResult
        ``success`` is true only if the NLP solver converged and the
        re-integrated solution meets the verification targets (tool within
        ``1.02 R_p``, envelope kept to ``1e-3`` of the stall torque) after at
        most ``solver.max_refinements`` mesh refinements. Past
        ``solver.max_time`` the status is ``"time_limit"``; the iterate IPOPT
        stopped at is re-integrated within a grace of :data:`GRACE_FRACTION`
        of the budget (at least :data:`GRACE_MIN_S`). Whenever the result
        does not succeed but an iterate's re-integrated control kept every
        constraint, ``extra`` has ``best_verified_payload_kg`` (a lower
        bound, never ``payload``) and ``best_verified_note``; a refined mesh
        that does not fit in memory stops with ``"memory_limit"``; a horizon
        of more than :data:`MAX_SPRING_PERIODS` spring periods is
        ``"unverifiable"``; a cube larger than any reachable deviation gives
        the static holding capacity at the start (``"static_hold"``, or
        ``"unbounded"``).

    Raises
    ------
    ProblemError
        Bad settings, or ``solver.nodes`` intervals whose NLP does not fit in
        memory (``solver.max_memory`` or what the machine has).
    """
    budget = Budget(problem.solver.max_time, progress)
    try:
        return _solve_collocation(problem, initial_guess, sensitivities, budget)
    except WarmStartAbandoned as exc:
        abandoned = exc
    result = _solve_collocation(problem, None, sensitivities, budget)
    allowance = warm_allowance(initial_guess, problem)
    note = (
        f"initial_guess: the warm start was abandoned after {abandoned.iterations} IPOPT "
        f"iterations ({abandoned.reason}); solved from the cold start"
    )
    result["warnings"] = [note] + list(result.get("warnings") or [])
    result["iterations"] = int(result.get("iterations") or 0) + abandoned.iterations
    result["solve_time_s"] = float(result.get("solve_time_s") or 0.0) + abandoned.time_s
    result["extra"] = {
        **(result.get("extra") or {}),
        "warm_start": {
            "abandoned": abandoned.reason,
            "iterations": abandoned.iterations,
            "time_s": abandoned.time_s,
            "allowance": allowance,
        },
    }
    return result


def warm_allowance(initial_guess, problem) -> int | None:
    """IPOPT iterations a warm start from ``initial_guess`` may take (None: no warm start).

    Those of the cold solve its chain of warm starts began with, every mesh included
    (``_collocation["cold_iterations"]``), else ``solver.max_iter``.
    """
    warm = initial_guess.get("_collocation") if initial_guess is not None else None
    if warm is None:
        return None
    cold = warm.get("cold_iterations")
    return int(cold) if cold else int(problem.solver.max_iter)


def _solve_collocation(problem, initial_guess, sensitivities: bool, budget) -> DLCCResult:
    """:func:`solve_collocation` from ``initial_guess`` (or cold) within ``budget``.

    Raises
    ------
    WarmStartAbandoned
        The warm start's first NLP went worse than a cold one would.
    """
    model = build_model(problem)
    problem = with_resolved_scheme(problem, model)
    settings = settings_of(problem)
    path = build_path(problem, model)
    duration = float(problem.trajectory.duration)
    rp = problem.constraints.deflection
    scheme = make_scheme(settings.scheme, settings.degree)
    local = scheme.local
    require_nlp_fits(problem, model, local.size - 1, settings.nodes, "solver.nodes")
    periods = spring_periods(model, duration)
    if periods > MAX_SPRING_PERIODS:
        return unverifiable_result(problem, model, periods, budget)
    if (
        settings.mode == "tracking"
        and rp > 0
        and problem.constraints.orientation is None
        and cube_never_binds(model, path, problem)
    ):
        return static_hold_result(problem, model, path, budget)
    mesh = Mesh(np.linspace(0.0, 1.0, settings.nodes + 1), local)
    if settings.mode == "tracking" and rp == 0:
        return solve_exact_tracking(problem, model, path, mesh, sensitivities, budget)
    if scheme.name == FLAT:
        return solve_flat(
            problem, model, path, initial_guess, budget, sensitivities, allowance=warm_allowance(initial_guess, problem)
        )
    cube_axes = cube_axes_of(model, path, problem) if settings.mode == "tracking" else ()
    messages = []
    t0 = time.perf_counter()

    freq = model.natural_frequency() if model.ne else np.array([])
    needed = int(math.ceil(6.0 * duration * freq.max() / (2 * math.pi) * 2 / mesh.d)) if freq.size else 0

    z_guess, m_guess, m_exact = exact_tracking_guess(
        model, path, mesh.points * duration, cycle_time=problem.trajectory.cycle
    )
    if m_exact == np.inf and carries_any_payload(model, path, problem, mesh.N):
        return unbounded_result(problem, model, path, budget)
    warm = None
    allowance = warm_allowance(initial_guess, problem)
    if allowance is not None:
        warm = retimed_guess(initial_guess["_collocation"], duration, model.n)
        if warm.get("nodes") == settings.nodes and warm.get("scheme") == settings.scheme:
            mesh = Mesh(warm["fractions"], local)
        z_guess = interpolate_guess(warm, mesh.points * duration)
        m_guess = warm["m"]
    # a warm start keeps its neighbour's scaling: its multipliers and its cached NLP fit
    scales = (
        warm["scales"] if warm is not None and "scales" in warm else scales_of(model, problem, path, (z_guess, m_guess))
    )

    if budget.expired():
        return time_limit_result(problem, model, budget, [])
    iterations = 0
    refinements = []
    best_verified = None
    stopped = None
    while True:
        tr = transcription(model, problem, mesh, scheme, cube_axes, scales)
        t_points = mesh.points * duration
        params = tr.parameters(model, problem, path, duration, t_points)
        w0 = tr.pack(z_guess, m_guess)
        lam = (warm.get("lam_x"), warm.get("lam_g")) if warm is not None else (None, None)
        sol, stats = tr.solve(params, w0, *lam, budget=budget, allowance=allowance if warm is not None else None)
        raise_if_interrupted()
        iterations += stats["iter_count"]
        status, converged = stats["return_status"], stats["converged"]
        keep_native_output(stats, messages)
        z, m = tr.unpack(sol["x"])
        if stats["stopped"]:
            stopped = "time_limit"
        try:
            # the iterate IPOPT stopped at is re-integrated within a short grace of its own
            ver, local_error, violation_ratio = verify(
                model,
                path,
                problem,
                mesh,
                z,
                m,
                duration,
                cube_axes,
                Budget(max(GRACE_MIN_S, GRACE_FRACTION * settings.max_time)) if stopped else budget,
            )
        except TimeLimit:
            stopped = "time_limit"
            ver = not_verified("stopped by the time limit")
        ok = verification_ok(ver)
        refinements.append(
            {
                "intervals": mesh.N,
                "payload_kg": m,
                "status": status,
                "iterations": stats["iter_count"],
                "nlp_time_s": stats["solve_time_s"],
                "max_cube_violation_m": ver["max_cube_violation_m"],
                "max_envelope_violation_nm": ver["max_envelope_violation_nm"],
                "max_joint_limit_violation": ver.get("max_joint_limit_violation"),
            }
        )
        budget.report(
            stage="refinement",
            intervals=mesh.N,
            payload_kg=m,
            status=status,
            max_violation_ratio=ver["max_violation_ratio"],
            verified=ok,
        )
        better = best_verified is None or m > best_verified["payload_kg"]
        if ok and better and m < 0.999 * PAYLOAD_UPPER_BOUND:
            best_verified = {"payload_kg": m, "intervals": mesh.N, "nlp_status": status}
        if stopped or ok or not converged or not settings.refine or len(refinements) > settings.max_refinements:
            break
        coarse = {"t": t_points, "z": z}
        fractions = refine_fractions(mesh, local_error, violation_ratio)
        try:
            require_nlp_fits(problem, model, local.size - 1, fractions.size - 1, "the refined mesh")
        except ProblemError as exc:
            stopped = "memory_limit"
            messages.append(str(exc))
            break
        if budget.expired():
            stopped = "time_limit"
            break
        mesh = Mesh(fractions, local)
        z_guess, m_guess = interpolate_guess(coarse, mesh.points * duration), m
        warm = None

    solve_time = time.perf_counter() - t0
    if freq.size and refinements:
        note = resolution_note(
            joint_label(problem, int(model.elastic_index[int(np.argmax(freq))])),
            float(freq.max()),
            needed,
            [r["intervals"] for r in refinements],
            converged,
            ok,
            settings.refine,
        )
        if note:
            messages.insert(0, note)
    at_bound = m >= 0.999 * PAYLOAD_UPPER_BOUND
    success = converged and ok and not at_bound and stopped is None
    extra = {}
    if not success and best_verified is not None:
        extra = {
            "best_verified_payload_kg": best_verified["payload_kg"],
            "best_verified_note": f"not the DLCC: the NLP did not converge, but the control of its "
            f"iterate on {best_verified['intervals']} intervals, re-integrated, kept every "
            "constraint with this payload (a lower bound)",
        }
    if stopped is not None:
        status = stopped
        success = False
        messages.append(stop_message(stopped, settings.max_time, solve_time))
    elif at_bound:
        status = "unbounded"
    elif converged and not ok:
        status = "verification_failed"
        refined = len(refinements) - 1
        messages.append(
            "the re-integrated solution violates the constraints beyond tolerance "
            f"after {refined} refinement{'' if refined == 1 else 's'}"
        )
    if str(ver.get("integrator", "")).startswith("failed"):
        messages.append("the re-integration " + ver["integrator"])
    if not success and m_exact == -np.inf and settings.mode == "tracking":
        messages.append(TOO_FAST_RATED if model.ratings.any else TOO_FAST)
    t_points = mesh.points * duration
    nx, n = model.nx, model.n
    xq, theta_e, qd, thetad_e = model.split(z[:nx].T)
    u = z[nx : nx + n].T
    w = model.map(model.motor_speed, z[:nx].T)
    lower, upper = model.envelope(w)
    control, edges = control_function(mesh, t_points, u, duration)
    rated = {}
    if model.ratings.any:
        accel = z[nx + n :].T
        wd = accel[:, :n].copy()
        wd[:, model.elastic_index] = accel[:, n:]
        rated["tau_out"] = gear_torque(u, w, wd, model.rotor_inertia, model.friction)
    report = None
    if converged:
        notes = {}
        raw = nlp_sensitivities(tr, sol, model, path, duration, t_points, problem if sensitivities else None, notes)
        if m <= 1e-9 * tr.m_ref:
            raw, notes = undefined(problem, model, "m* = 0 sits on its bound m >= 0: only one-sided derivatives exist")
        report = complete(problem, model, m, raw, notes)
    sens, elasticities, sens_extra = result_fields(report)
    result = DLCCResult(
        payload=m if success else math.nan,
        success=success,
        status=status,
        method="collocation",
        mode=settings.mode,
        problem=problem.name,
        binding=binding(tr, sol, t_points) if converged else {"kind": None, "joint": None, "time_s": None},
        sensitivities=sens,
        elasticities=elasticities,
        trajectory={
            "t": t_points,
            "q": xq,
            "theta": model.full_motor(xq, theta_e),
            "qd": qd,
            "thetad": model.full_motor(qd, thetad_e),
            "u": u,
            "upper": upper,
            "lower": lower,
            "tool": model.map(model.tool_position, xq),
            "tool_desired": path.tool_desired(t_points),
            **angle_entry(problem, model, path, t_points, xq),
            **rated,
        },
        verification=ver,
        iterations=iterations,
        solve_time_s=solve_time,
        nodes=mesh.N,
        warnings=messages,
        extra={
            "scheme": settings.scheme,
            "requested_nodes": settings.nodes,
            "refinements": refinements,
            "candidate_payload_kg": m,
            "exact_tracking_payload_kg": m_exact,
            **sens_extra,
            **extra,
            **(unloaded_violation(problem, model, path, t_points) if m_exact == -np.inf else {}),
            **(
                {"warm_start": {"abandoned": None, "iterations": refinements[0]["iterations"], "allowance": allowance}}
                if allowance is not None
                else {}
            ),
        },
        _control=control,
        _breakpoints=edges,
        _collocation={
            "t": t_points,
            "z": z,
            "m": m,
            "lam_x": sol["lam_x"],
            "lam_g": sol["lam_g"],
            "fractions": mesh.fractions,
            "nodes": settings.nodes,
            "scheme": settings.scheme,
            "scales": scales,
            "cold_iterations": allowance if allowance is not None else iterations,
        },
    )
    return result
