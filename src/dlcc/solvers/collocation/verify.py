"""Verification: the optimal control re-integrated with CVODES, worst violations measured.

The control is the piecewise Lagrange polynomial through each interval's
points (linear for Hermite-Simpson, degree ``d`` for Radau), which is what
``result.control(t)`` returns and what :func:`verify` re-integrates, interval
by interval, from the start state.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from dlcc.budget import UNLIMITED, describe_native, native
from dlcc.model.orientation import orientation_report
from dlcc.model.drives import CYCLE_KINDS, RATING_KINDS, gear_torque, sample_weights, values_of
from dlcc.solvers.collocation.mesh import Mesh, lagrange_basis

CHUNK = 64  # intervals per CVODES call between Ctrl-C / deadline checks


def control_function(mesh: Mesh, t_points: np.ndarray, u_points: np.ndarray, duration: float):
    """Piecewise Lagrange interpolant of the controls, vectorised over t (s)."""
    idx = mesh.interval_indices()
    edges = mesh.fractions * duration

    def control(t):
        t = np.clip(np.asarray(t, dtype=float), 0.0, duration)
        k = np.clip(np.searchsorted(edges, t, side="right") - 1, 0, mesh.N - 1)
        sigma = (t - edges[k]) / (edges[k + 1] - edges[k])
        basis = lagrange_basis(mesh.local, sigma)
        values = u_points[idx[k]]
        return np.einsum("kj,kjn->kn", basis, values)

    return control, edges


class _Verifier:
    """CVODES re-integration of the piecewise-polynomial control, interval by interval."""

    def __init__(self, model, local: np.ndarray, samples: int = 8):
        self.model = model
        n, nx = model.n, model.nx
        d1 = local.size
        x = ca.SX.sym("x", nx)
        coeff = ca.SX.sym("c", n, d1)
        h = ca.SX.sym("h")
        m = ca.SX.sym("m")
        sigma = ca.SX.sym("sigma")
        basis = []
        for j, pj in enumerate(local):
            b = 1
            for r, pr in enumerate(local):
                if r != j:
                    b = b * (sigma - pr) / (pj - pr)
            basis.append(b)
        u = coeff @ ca.vertcat(*basis)
        ode = h * model.f(x, u, m)
        dae = {"x": x, "t": sigma, "p": ca.vertcat(ca.vec(coeff), h, m), "ode": ode}
        grid = list(np.linspace(0.0, 1.0, samples + 1)[1:])
        opts = {"abstol": 1e-10, "reltol": 1e-10, "max_num_steps": 100000, "show_eval_warnings": False}
        integ = ca.integrator("verify", "cvodes", dae, 0.0, grid, opts)
        xs = ca.MX.sym("x0", nx)
        ps = ca.MX.sym("p", n * d1 + 2)
        out = integ(x0=xs, p=ps)["xf"]
        step = ca.Function("step", [xs, ps], [out[:, -1], out])
        self.samples = samples
        self.grid = np.array(grid)
        self.step = step
        self._accum = {}
        self._map = {}

    def run(self, x0, params, budget=UNLIMITED):
        """Chain the intervals from ``x0``: returns states (nx, N * samples).

        :data:`CHUNK` intervals per call; ``budget.check()`` between calls.
        """
        pieces = []
        x_start = x0
        for first in range(0, params.shape[1], CHUNK):
            chunk = params[:, first : first + CHUNK]
            count = chunk.shape[1]
            if count not in self._accum:
                self._accum[count] = self.step.mapaccum("chain", count)
            ends, xs = self._call(self._accum[count], x_start, chunk, budget)
            x_start = np.asarray(ends)[:, -1]
            pieces.append(np.asarray(xs))
        return np.concatenate(pieces, axis=1)

    def local(self, x_starts, params, budget=UNLIMITED):
        """Integrate each interval from its own start state: ends (nx, N)."""
        pieces = []
        for first in range(0, params.shape[1], CHUNK):
            chunk = params[:, first : first + CHUNK]
            count = chunk.shape[1]
            if count not in self._map:
                self._map[count] = self.step.map(count, "serial")
            x_end, _ = self._call(self._map[count], x_starts[:, first : first + CHUNK], chunk, budget)
            pieces.append(np.asarray(x_end))
        return np.concatenate(pieces, axis=1)

    @staticmethod
    def _call(function, x, params, budget):
        budget.check()
        out = quiet_call(function, x, params)
        budget.check()
        return out


def quiet_call(function, *args):
    """``function(*args)`` inside :func:`dlcc.budget.native`: what CVODES printed or raised
    becomes one ``RuntimeError`` in dlcc's words."""
    with native() as captured:
        try:
            return function(*args)
        except RuntimeError as err:
            raise RuntimeError(describe_native(captured.text + str(err))) from None


_VERIFIERS: dict = {}


def _verifier(model, local) -> _Verifier:
    key = (id(model), tuple(np.round(local, 12)))
    found = _VERIFIERS.get(key)
    if found is None or found.model is not model:
        if len(_VERIFIERS) > 16:
            _VERIFIERS.clear()
        found = _VERIFIERS[key] = _Verifier(model, local)
    return found


def verify(model, path, problem, mesh, z, m, duration, cube_axes, budget=UNLIMITED):
    """Re-integrate the optimal control and measure the worst violations.

    Returns the verification dict and the per-interval local error (scaled).
    The dict has the worst cube and envelope violations, the joint limits, and
    the tool's worst angle to its desired frame
    (:func:`dlcc.model.orientation.orientation_report`: within
    ``(1 + cube_tolerance) theta_p`` with ``constraints.orientation``).
    Raises :class:`dlcc.budget.TimeLimit` past ``budget``'s deadline and
    ``KeyboardInterrupt`` on Ctrl-C (checked between CVODES calls).
    """
    n, nx = model.n, model.nx
    ver = _verifier(model, mesh.local)
    idx = mesh.interval_indices()
    u = z[nx : nx + n]
    params = np.vstack(
        [np.concatenate([u[:, idx[k]].ravel(order="F"), [duration * mesh.widths[k], m]]) for k in range(mesh.N)]
    ).T
    start = time.perf_counter()
    try:
        xs = ver.run(z[:nx, 0], params, budget)
        ends = ver.local(z[:nx, idx[:, 0]], params, budget)
    except RuntimeError as err:
        return (
            {
                "max_cube_violation_m": math.inf,
                "max_envelope_violation_nm": math.inf,
                "max_violation_ratio": math.inf,
                "integrator": f"failed: {err}",
            },
            np.full(mesh.N, np.inf),
            np.full(mesh.N, np.inf),
        )
    edges = mesh.fractions * duration
    t = (edges[:-1, None] + np.diff(edges)[:, None] * ver.grid[None, :]).ravel()
    t = np.concatenate([[0.0], t])
    xs = np.concatenate([z[:nx, :1], xs], axis=1).T
    q = xs[:, :n]
    tool = model.map(model.tool_position, q)
    desired = path.tool_desired(t)
    control, _ = control_function(mesh, mesh.points * duration, z[nx : nx + n].T, duration)
    u_t = control(t)
    w = model.map(model.motor_speed, xs)
    lower, upper = model.envelope(w)
    env_tj = np.maximum(0.0, np.maximum(u_t - upper, lower - u_t))
    env = float(env_tj.max())
    rp = problem.constraints.deflection
    dev = np.abs(tool - desired)[:, list(cube_axes)] if cube_axes else np.zeros((t.size, 1))
    cube_tol, env_tol = tolerances(problem, model)
    limit, limit_ratio = limit_excess(q, problem)
    turned, _, turned_ratio = orientation_report(
        model, path, t, q, problem.constraints.orientation, problem.solver.cube_tolerance
    )
    ratio_t = np.maximum(np.max(env_tj / env_tol, axis=1), np.maximum(limit_ratio, turned_ratio))
    if problem.solver.mode == "tracking":
        ratio_t = np.maximum(ratio_t, np.maximum(dev.max(axis=1) - rp, 0.0) / cube_tol)
    violation_ratio = ratio_t[1:].reshape(mesh.N, ver.samples).max(axis=1)
    deviation = float(dev.max())
    if problem.solver.mode == "point-to-point":
        cube = 0.0
        goal = float(np.abs(xs[-1, :n] - path.evaluate(duration)[0]).max())
        violation_ratio[-1] = max(violation_ratio[-1], goal / problem.solver.goal_tolerance)
        ratio_t[-1] = max(ratio_t[-1], goal / problem.solver.goal_tolerance)
    else:
        cube = max(0.0, deviation - rp)
        goal = None
    ratings = {}
    if model.ratings.any:
        ratings = rating_verification(model, problem, path, t, xs, u_t, m)
        ratio_t = np.maximum(ratio_t, ratings.pop("ratio_t"))
        violation_ratio = np.maximum(violation_ratio, ratio_t[1:].reshape(mesh.N, ver.samples).max(axis=1))
    x_sc = np.maximum(np.abs(z[:nx]).max(axis=1), 1e-3)
    local_error = np.max(np.abs(ends - z[:nx, idx[:, -1]]) / x_sc[:, None], axis=0)
    out = {
        "max_cube_violation_m": cube,
        "max_envelope_violation_nm": env,
        "max_envelope_violation_joint": int(np.argmax(env_tj.max(axis=0))) if env > 0 else None,
        "max_deviation_m": deviation,
        "deviation_ratio": deviation / rp if rp > 0 else None,
        **limit_fields(limit),
        **turned,
        "max_local_error": float(local_error.max()),
        "max_violation_ratio": float(max(ratio_t.max(), ratings.pop("cycle_ratio", 0.0))),
        **ratings,
        "integrator": "cvodes (abstol = reltol = 1e-10)",
        "verify_time_s": time.perf_counter() - start,
    }
    if goal is not None:
        out["goal_error"] = float(goal)
    return out, local_error, violation_ratio


def rating_verification(model, problem, path, t, xs, u, m) -> dict:
    """The drive ratings (DESIGN section 12) of a re-integrated motion.

    The gear output torque ``tau_out = u - J_r w' - B w`` takes the motor accelerations
    from the state equation at the re-integrated states ``xs`` (K, nx) under the controls
    ``u`` (K, n) at ``t`` (K,) s with payload ``m`` kg; the cycle means integrate the
    samples (:func:`dlcc.model.drives.sample_weights`) and hold the goal pose from ``T``
    to ``T_c``. Tolerance: ``solver.envelope_tolerance`` of each rating.

    Returns
    -------
    dict
        ``ratings``: rule -> value per joint (RMS, peak and cube-mean torques, N m; peak
        motor speed, rad/s joint side; None where the joint lacks the rule);
        ``max_rating_excess``: the largest ``value / limit - 1`` (0 within every
        rating), -; ``ratio_t`` (K,): per sample the largest excess of an instant rule
        over its tolerance; ``cycle_ratio``: the same for the cycle rules.
    """
    n, ne = model.n, model.ne
    ratings = model.ratings
    xdot = model.map(model.f, xs, u, float(m))
    acceleration = xdot[:, n + ne :]
    speed = model.map(model.motor_speed, xs)
    wd = acceleration[:, :n].copy()
    wd[:, model.elastic_index] = acceleration[:, n:]
    tau = gear_torque(u, speed, wd, model.rotor_inertia, model.friction)
    duration = float(t[-1] - t[0])
    hold = np.asarray(model.gravity_torque(path.evaluate(float(path.duration))[0], float(m))).ravel()
    cycle = problem.trajectory.cycle
    values = values_of(ratings, sample_weights(t), u, tau, speed, hold, cycle - duration, cycle)
    tol = problem.solver.envelope_tolerance
    ratio_t = np.zeros(t.size)
    excess = 0.0
    with np.errstate(invalid="ignore"):
        for kind, series in (("gear-peak", tau), ("gear-input-speed", speed)):
            limit = ratings.limits(kind)
            if np.isfinite(limit).any():
                share = np.nan_to_num(np.abs(series) / limit, nan=0.0)
                ratio_t = np.maximum(ratio_t, np.max(np.maximum(share - 1.0, 0.0), axis=1) / tol)
        cycle_ratio = 0.0
        for kind in RATING_KINDS:
            share = np.nan_to_num(values[kind] / ratings.limits(kind), nan=0.0)
            excess = max(excess, float(np.max(share, initial=0.0)) - 1.0)
            if kind in CYCLE_KINDS:
                cycle_ratio = max(cycle_ratio, float(np.max(share - 1.0, initial=0.0)) / tol)
    return {
        "ratings": {
            kind: [None if np.isnan(v) else float(v) for v in values[kind]]
            for kind in RATING_KINDS
            if np.isfinite(ratings.limits(kind)).any()
        },
        "max_rating_excess": max(excess, 0.0),
        "ratio_t": ratio_t,
        "cycle_ratio": cycle_ratio,
    }


def tolerances(problem, model):
    """Verification targets: cube violation (m) and per-joint envelope violation (N m, (n,)).

    ``solver.cube_tolerance`` (fraction of R_p) and ``solver.envelope_tolerance``
    (fraction of each stall torque, or of the torque cap where no line is given).
    """
    rp = problem.constraints.deflection
    ts = np.where(np.isnan(model.stall_torque), model.torque_limit, model.stall_torque)
    env_tol = np.where(np.isnan(ts), np.inf, problem.solver.envelope_tolerance * ts)
    cube_tol = problem.solver.cube_tolerance * rp if rp > 0 else 1e-4
    if problem.solver.mode == "point-to-point":
        cube_tol = np.inf
    return cube_tol, env_tol


def limit_tolerances(problem) -> np.ndarray:
    """How far a motion may pass each joint's limits: ``solver.limit_tolerance`` times the
    joint's range, (n,), rad or m (``inf`` for a joint without limits)."""
    return np.array(
        [
            np.inf if joint.limits is None else problem.solver.limit_tolerance * (joint.limits[1] - joint.limits[0])
            for joint in problem.robot.joints
        ]
    )


def limit_excess(q, problem):
    """How far the positions ``q`` (K, n; rad or m) pass the joints' limits.

    Returns ``(excess, ratio)``: the excess beyond each joint's limits,
    (K, n), rad or m (0 inside them and for joints without limits), and per
    sample the largest excess over its tolerance (:func:`limit_tolerances`), (K,).
    """
    q = np.asarray(q, dtype=float)
    excess = np.zeros_like(q)
    for j, joint in enumerate(problem.robot.joints):
        if joint.limits is not None:
            lower, upper = joint.limits
            excess[:, j] = np.maximum(0.0, np.maximum(q[:, j] - upper, lower - q[:, j]))
    return excess, (excess / limit_tolerances(problem)).max(axis=1) if q.shape[1] else np.zeros(q.shape[0])


def limit_fields(excess) -> dict:
    """The verification dict's joint-limit entries from :func:`limit_excess`'s excess."""
    worst = float(excess.max()) if excess.size else 0.0
    return {
        "max_joint_limit_violation": worst,
        "max_joint_limit_violation_joint": int(np.argmax(excess.max(axis=0))) if worst > 0 else None,
    }


def not_verified(reason: str) -> dict:
    """The verification dict of a solution that was not re-integrated (violations unknown)."""
    return {
        "max_cube_violation_m": None,
        "max_envelope_violation_nm": None,
        "max_violation_ratio": math.inf,
        "integrator": f"not run: {reason}",
    }


def verification_ok(ver):
    return ver["max_violation_ratio"] <= 1.0
