"""Problem set-up shared by the transcriptions: settings, cube axes, scales, first guesses."""

from __future__ import annotations

import casadi as ca
import numpy as np

from dlcc.labels import violation_entry
from dlcc.model.drives import rating_limits, sample_weights
from dlcc.model.envelope import worst_violation
from dlcc.model.flat import actuator_coefficients, is_flat, motor_motion
from dlcc.problem import ProblemError

PAYLOAD_UPPER_BOUND = 1e6  # kg; a payload at this bound is reported as unbounded


TOO_FAST = (
    "even without payload, following the path exactly leaves the torque-speed envelope: "
    "the motion is probably too fast for the drives"
)
TOO_FAST_RATED = (
    "even without payload, following the path exactly leaves the torque-speed envelope or "
    "breaks a drive rating: the motion is probably too fast (or the cycle too demanding) for the drives"
)


def settings_of(problem):
    """The solver settings, re-checked for problems built without the loader."""
    s = problem.solver
    where = f"{problem.source or problem.name}: "
    if problem.constraints.deflection < 0:
        raise ProblemError(f"{where}constraints.deflection: must be >= 0 m (got {problem.constraints.deflection!r})")
    if s.mode not in ("tracking", "point-to-point"):
        raise ProblemError(f"{where}solver.mode: must be 'tracking' or 'point-to-point' (got {s.mode!r})")
    if s.nodes < 2:
        raise ProblemError(f"{where}solver.nodes: must be >= 2 (got {s.nodes!r})")
    return s


def cube_axes_of(model, path, problem):
    """Tool axes the arm can move along; the others must match the path already."""
    q = ca.SX.sym("q", model.n)
    p = model.tool_position(q)
    axes = []
    t = np.linspace(0, problem.trajectory.duration, 51)
    desired = path.tool_desired(t)
    for axis in range(3):
        if ca.depends_on(p[axis], q):
            axes.append(axis)
            continue
        constant = float(ca.Function("c", [q], [p[axis]])(np.zeros(model.n)))
        worst = float(np.max(np.abs(desired[:, axis] - constant)))
        allowed = problem.constraints.deflection
        if problem.solver.mode == "tracking" and worst > allowed:
            raise ProblemError(
                f"{problem.source or problem.name}: trajectory: the tool cannot move along axis "
                f"{'xyz'[axis]}, but the path leaves the plane by {worst:.4g} m"
            )
    return tuple(axes)


def scales_of(model, problem, path, guess):
    """Nominal magnitudes (powers of two) of the variables, from the problem data."""
    z, m = guess

    def pow2(values, floor):
        values = np.maximum(np.asarray(values, dtype=float), floor)
        return 2.0 ** np.ceil(np.log2(values))

    n, ne, nx = model.n, model.ne, model.nx
    x = np.abs(z[:nx]).max(axis=1)
    pos = pow2(np.maximum(x[: n + ne], 0.5), 0.5)
    vel = pow2(x[n + ne :], 1.0)
    acc = pow2(np.abs(z[nx + n :]).max(axis=1), 1.0)
    ts = np.where(np.isnan(model.stall_torque), model.torque_limit, model.stall_torque)
    ts = np.where(np.isnan(ts), np.abs(z[nx : nx + n]).max(axis=1), ts)
    u = pow2(ts, 1e-3)
    return {"x": np.concatenate([pos, vel]), "u": u, "a": acc, "m": float(pow2([max(m, 1e-3)], 1e-3)[0])}


def line_joints(model):
    return tuple(
        int(j) for j in range(model.n) if np.isfinite(model.stall_torque[j]) and np.isfinite(model.no_load_speed[j])
    )


def exact_tracking_guess(model, path, t, mass=None, cycle_time=None):
    """States, controls and accelerations of exact tracking at its largest payload.

    The payload is the pointwise actuator limit on these points (flatness
    inverse; the rigid inverse where spring damping makes the arm not flat),
    with the drive ratings where the drives have them (over the cycle
    ``cycle_time``, s, default the path's duration), or ``mass`` (kg) when
    given. Returns ``(z (nz, K), m, m_limit)`` with ``m_limit = -inf`` when
    even the unloaded arm leaves the envelope (or breaks a rating).
    """
    samples = path.evaluate(t)
    flat = is_flat(model)
    motion = motor_motion(model, samples, (0.0, 1.0), "elastic" if flat else "rigid")
    c_a, _, _, violated = actuator_coefficients(model, motion["u"][0], motion["u"][1], motion["w"][0], motion["w"][1])
    if model.ratings.any:
        duration = float(path.duration)
        (c_i, _, _, violated_i), cycle = rating_limits(
            model,
            samples,
            sample_weights(t),
            motion,
            (0.0, 1.0),
            path.evaluate(duration)[0],
            duration,
            duration if cycle_time is None else float(cycle_time),
        )
        c_a = np.minimum(c_a, np.minimum(c_i, min((e["c"] for e in cycle), default=np.inf)))
        violated = violated | violated_i | any(e["violated"] for e in cycle)
    m_limit = -np.inf if violated.any() else float(c_a.min())
    m = 1.0 if m_limit == np.inf else float(np.clip(m_limit, 0.0, PAYLOAD_UPPER_BOUND))
    if mass is not None:
        m = float(mass)
    q, q1, q2 = samples[:3]
    if flat:
        theta, thetad, thetadd, u = model.map(model.elastic_inverse_full, *samples, m)
    else:
        e = model.elastic_index
        theta, thetad, thetadd = q[:, e], q1[:, e], q2[:, e]
        u = model.map(model.rigid_inverse, q, q1, q2, m)
    z = np.concatenate([q, theta, q1, thetad, u, q2, thetadd], axis=1).T
    return z, m, m_limit


def unloaded_violation(problem, model, path, t) -> dict:
    """``{"violation_without_payload": ...}`` of exact tracking with no payload at times ``t`` (s).

    The envelope row that the unloaded arm, following the path exactly, leaves
    furthest (:func:`dlcc.model.envelope.worst_violation`, with its ``text``:
    joint, limit, instant and numbers), for the summary's ``exact none`` line
    and the JSON; ``{}`` when the unloaded arm keeps the envelope.
    """
    motion = motor_motion(model, path.evaluate(t), (0.0,), "elastic" if is_flat(model) else "rigid")
    found = worst_violation(
        model.stall_torque, model.no_load_speed, model.torque_limit, motion["u"][0], motion["w"][0], t
    )
    return {} if found is None else {"violation_without_payload": violation_entry(found, problem)}


def retimed_guess(previous: dict, duration: float, n: int) -> dict:
    """A previous solution (dict of ``t``, ``z``, ...) timed uniformly to ``duration`` s.

    ``q(t) = Q(t T_0 / T)``: each state holds its value at the same fraction of
    the motion, rates scale by ``r = T_0 / T`` and accelerations by ``r^2``
    (rows of ``z``: positions and speeds of the ``na`` link and motor
    coordinates, the ``n`` torques, kept, then the ``na`` accelerations). The
    multipliers are kept (on the UR5 they started IPOPT closer than without).
    ``previous`` is returned as it is when its horizon is ``duration`` already.
    """
    old = float(previous["t"][-1])
    if not old > 0 or abs(old / float(duration) - 1.0) < 1e-12:
        return previous
    ratio = old / float(duration)
    z = np.array(previous["z"], dtype=float, copy=True)
    na = (z.shape[0] - n) // 3
    z[na : 2 * na] *= ratio
    z[2 * na + n :] *= ratio**2
    return {**previous, "z": z, "t": np.asarray(previous["t"], dtype=float) / ratio}


def interpolate_guess(previous, t_new):
    """Resample a previous solution (dict of t, z) at new times."""
    t_old, z_old = previous["t"], previous["z"]
    return np.array([np.interp(t_new, t_old, row) for row in z_old])
