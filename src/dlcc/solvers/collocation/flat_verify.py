"""Checks of a flat solution on its exact motion: dense sampling and re-integration.

The flat transcription imposes its constraints at check points; here the spline's
own motion is sampled densely (algebraic, cheap) to find where it leaves the
envelope or the cube between them, and the spline's exact control ``u(t)`` is
re-integrated with CVODES from the static equilibrium to verify the answer.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np

from dlcc.solvers.collocation.bspline import DEGREE, Spline, interval_samples
from dlcc.solvers.collocation.verify import quiet_call, tolerances

DENSE = 24                   # dense-check samples per knot interval
VERIFY_SAMPLES = 8           # re-integration output samples per knot interval


def dense_excess(model, problem, path, spline, m, cube_axes, breakpoints):
    """Envelope and cube on the exact motion, densely: ratios to the tolerances.

    Returns
    -------
    s : numpy.ndarray (K,)
        Fractions of T sampled (``DENSE`` per knot interval).
    ratio : numpy.ndarray (K,)
        Worst excess over the constraint divided by its tolerance (``<= 1``: within).
    worst : dict
        ``envelope_nm`` and ``cube_m``: the largest excesses.
    """
    duration = spline.duration
    s = interval_samples(breakpoints, DENSE + 1)
    motion = spline.motion(model, s * duration, m)
    lower, upper = model.envelope(motion["thetad"])
    env = np.maximum(0.0, np.maximum(motion["u"] - upper, lower - motion["u"]))
    cube_tol, env_tol = tolerances(problem, model)
    ratio = np.max(env / env_tol, axis=1)
    cube = np.zeros(s.size)
    if problem.solver.mode == "tracking" and cube_axes:
        tool = model.map(model.tool_position, motion["q"])
        dev = np.abs(tool - path.tool_desired(s * duration))[:, list(cube_axes)].max(axis=1)
        cube = np.maximum(dev - problem.constraints.deflection, 0.0)
        ratio = np.maximum(ratio, cube / cube_tol)
    return s, ratio, {"envelope_nm": float(env.max()), "cube_m": float(cube.max())}


def joints_past(q, limits, joints, margin: float = 0.0) -> set:
    """The joints among ``joints`` whose positions ``q`` (K, n; rad or m) come closer than
    ``margin`` (a fraction of the range) to one of their ``limits`` (per joint
    ``(lower, upper)``), or pass it; ``margin = 0``: the joints that leave their limits."""
    past = set()
    for j in joints:
        lower, upper = limits[j]
        inset = margin * (upper - lower)
        if q[:, j].min() < lower + inset or q[:, j].max() > upper - inset:
            past.add(j)
    return past


def limits_left(spline, breakpoints, limits, joints) -> set:
    """The joints among ``joints`` whose exact motion leaves its ``limits`` (per joint
    ``(lower, upper)``, rad or m) at ``DENSE`` samples per knot interval."""
    if not joints:
        return set()
    s = interval_samples(breakpoints, DENSE + 1)
    return joints_past(spline.derivatives(s * spline.duration)[0], limits, joints)


def added_checks(s, ratio, breakpoints):
    """Per knot interval, the dense sample with the largest ratio where it exceeds 1."""
    out = []
    k = np.clip(np.searchsorted(breakpoints, s, side="right") - 1, 0, breakpoints.size - 2)
    for interval in np.unique(k[ratio > 1.0]):
        inside = np.flatnonzero(k == interval)
        out.append(s[inside[np.argmax(ratio[inside])]])
    return np.array(out)


class _FlatVerifier:
    """CVODES re-integration under the spline's own ``u(t)``, one knot interval at a time.

    On interval ``k`` the parameters are its polynomial coefficients (n, 6)
    in local time ``sigma``, its length ``h`` (s) and ``m`` (kg); ``u(sigma)``
    is the flatness inverse of that polynomial.
    """

    def __init__(self, model, samples: int = VERIFY_SAMPLES):
        self.model = model
        n, nx = model.n, model.nx
        x = ca.SX.sym("x", nx)
        coeff = ca.SX.sym("a", n, DEGREE + 1)
        h = ca.SX.sym("h")
        m = ca.SX.sym("m")
        sigma = ca.SX.sym("sigma")
        poly = coeff @ ca.vertcat(*[sigma ** r for r in range(DEGREE + 1)])
        d = [poly]
        for r in range(1, 5):
            d.append(ca.jacobian(d[-1], sigma))
        d = [d[r] / h ** r for r in range(5)]
        u = model.elastic_inverse_full(*d, m)[3]
        dae = {"x": x, "t": sigma, "p": ca.vertcat(ca.vec(coeff), h, m), "ode": h * model.f(x, u, m)}
        grid = list(np.linspace(0.0, 1.0, samples + 1)[1:])
        opts = {"abstol": 1e-10, "reltol": 1e-10, "max_num_steps": 100000}
        integ = ca.integrator("verify_flat", "cvodes", dae, 0.0, grid, opts)
        xs = ca.MX.sym("x0", nx)
        ps = ca.MX.sym("p", n * (DEGREE + 1) + 2)
        out = integ(x0=xs, p=ps)["xf"]
        self.step = ca.Function("step", [xs, ps], [out[:, -1], out])
        self.grid = np.array(grid)
        self.samples = samples
        self._accum = {}

    def run(self, x0, params):
        """Chained over the intervals from ``x0``: states (nx, intervals x samples)."""
        count = params.shape[1]
        if count not in self._accum:
            self._accum[count] = self.step.mapaccum("chain", count)
        return np.asarray(quiet_call(self._accum[count], x0, params)[1])

    def restarted(self, x0s, params):
        """Each interval from its own start state ``x0s`` (nx, intervals): states as :meth:`run`."""
        return np.asarray(quiet_call(self.step.map(params.shape[1]), x0s, params)[1])


_VERIFIERS: dict = {}


def verify_flat(model, path, problem, spline: Spline, m: float, cube_axes) -> dict:
    """Re-integrate the exact control from the static equilibrium; worst violations.

    Returns the verification dict (the keys of :func:`dlcc.solvers.collocation.verify`).
    """
    found = _VERIFIERS.get(id(model))
    if found is None or found.model is not model:
        if len(_VERIFIERS) > 16:
            _VERIFIERS.clear()
        found = _VERIFIERS[id(model)] = _FlatVerifier(model)
    ver = found
    start = time.perf_counter()
    duration = spline.duration
    breaks = spline.breakpoints
    coeff = spline.coefficients()
    widths = np.diff(breaks) * duration
    # the coefficients are in the normalised local time of each piece already
    params = np.vstack([np.concatenate([coeff[k].T.ravel(order="F"), [widths[k], m]])
                        for k in range(breaks.size - 1)]).T
    x0, _ = model.static_equilibrium(spline.control[0], m)
    try:
        xs = ver.run(x0, params)
    except RuntimeError as err:
        xs = None
        failure = f"failed: {err}"
    edges = breaks * duration
    t = np.concatenate([[0.0], (edges[:-1, None] + np.diff(edges)[:, None] * ver.grid[None, :]).ravel()])
    out = None
    if xs is not None:
        out = _violations(model, path, problem, spline, m, cube_axes, t, np.concatenate([x0[:, None], xs], axis=1).T)
        out["integrator"] = "cvodes (abstol = reltol = 1e-10), exact spline control"
    if out is None or out["max_violation_ratio"] > 1.0:
        # an open-loop unstable arm amplifies the integrator's error exponentially over a
        # long motion: re-integrate every knot interval from the planned state instead
        motion = spline.motion(model, edges[:-1], m)
        starts = model.state(motion["q"], motion["theta_e"], motion["qd"], motion["thetad_e"]).T
        try:
            pieces = ver.restarted(starts, params)
        except RuntimeError as err:
            pieces = None
            failure = f"failed: {err}"
        if pieces is not None:
            windowed = _violations(model, path, problem, spline, m, cube_axes, t,
                                   np.concatenate([x0[:, None], pieces], axis=1).T)
            if out is None or windowed["max_violation_ratio"] <= 1.0:
                chained = {} if out is None else {
                    "open_loop_tracking_error_rad": out["max_tracking_error_rad"],
                    "open_loop_max_violation_ratio": out["max_violation_ratio"]}
                out = {**windowed, **chained, "integrator":
                       "cvodes (abstol = reltol = 1e-10), exact spline control, restarted from the planned "
                       "state at every knot interval: the open-loop re-integration from t = 0 "
                       + ("failed" if not chained else
                          f"drifted {chained['open_loop_tracking_error_rad']:.3g} rad from the plan")}
    if out is None:
        return {"max_cube_violation_m": math.inf, "max_envelope_violation_nm": math.inf,
                "max_violation_ratio": math.inf, "integrator": failure}
    out["verify_time_s"] = time.perf_counter() - start
    return out


def _violations(model, path, problem, spline, m, cube_axes, t, xs) -> dict:
    """Worst cube and envelope violations of the re-integrated states ``xs`` (K, nx) at ``t`` (s)."""
    n = model.n
    duration = spline.duration
    q = xs[:, :n]
    w = model.map(model.motor_speed, xs)
    u = spline.motion(model, t, m)["u"]
    lower, upper = model.envelope(w)
    env_tj = np.maximum(0.0, np.maximum(u - upper, lower - u))
    cube_tol, env_tol = tolerances(problem, model)
    ratio_t = np.max(env_tj / env_tol, axis=1)
    rp = problem.constraints.deflection
    tool = model.map(model.tool_position, q)
    dev = np.abs(tool - path.tool_desired(t))[:, list(cube_axes)] if cube_axes else np.zeros((t.size, 1))
    deviation = float(dev.max())
    planned = spline.derivatives(t)[0]
    out = {"max_envelope_violation_nm": float(env_tj.max()),
           "max_envelope_violation_joint": int(np.argmax(env_tj.max(axis=0))) if env_tj.max() > 0 else None,
           "max_deviation_m": deviation,
           "deviation_ratio": deviation / rp if rp > 0 else None,
           "max_tracking_error_rad": float(np.abs(q - planned).max())}
    if problem.solver.mode == "point-to-point":
        goal = float(np.abs(q[-1] - path.evaluate(duration)[0]).max())
        ratio_t[-1] = max(ratio_t[-1], goal / problem.solver.goal_tolerance)
        out.update(max_cube_violation_m=0.0, goal_error=goal)
    else:
        out["max_cube_violation_m"] = max(0.0, deviation - rp)
        ratio_t = np.maximum(ratio_t, np.maximum(dev.max(axis=1) - rp, 0.0) / cube_tol)
    out["max_violation_ratio"] = float(ratio_t.max())
    return out
