"""Checks of a flat solution on its exact motion: dense sampling and re-integration.

The flat transcription imposes its constraints at check points; here the spline's
own motion is sampled densely (algebraic, cheap) to find where it leaves the
envelope or the cube between them, and the spline's exact control ``u(t)`` is
re-integrated with CVODES from the static equilibrium to verify the answer.
"""

from __future__ import annotations

import math
import subprocess
import time

import casadi as ca
import numpy as np

from dlcc.budget import UNLIMITED, TimeLimit
from dlcc.model.drives import INSTANT_KINDS
from dlcc.model.orientation import orientation_report, orientation_tolerance
from dlcc.solvers.collocation.flat import points
from dlcc.solvers.collocation.flat.bspline import DEGREE, Spline, interval_samples
from dlcc.solvers.collocation.flat.compiled import compiled
from dlcc.solvers.collocation.verify import (
    limit_excess,
    limit_fields,
    limit_tolerances,
    quiet_call,
    rating_verification,
    tolerances,
)

DENSE = 24  # dense-check samples per knot interval
VERIFY_SAMPLES = 8  # re-integration output samples per knot interval


def dense_excess(tr, params, problem, path, spline, m, desired=None):
    """The NLP's rows on the exact motion between the check points: ratios to the tolerances.

    Every row of the transcription ``tr`` (cube, tool orientation, torque-speed
    lines, torque caps, gear peak and input speed, joint limits) at ``DENSE`` samples per knot interval, evaluated by
    the same compiled function as at the check points
    (:meth:`~dlcc.solvers.collocation.flat.transcription.FlatTranscription.dense_rows`) with
    the NLP parameters ``params``. Tolerances: ``solver.cube_tolerance``,
    ``solver.envelope_tolerance`` and ``solver.limit_tolerance``
    (:func:`~dlcc.solvers.collocation.verify.tolerances`), and for the tool's
    angle ``solver.cube_tolerance`` of ``theta_p``
    (:func:`dlcc.model.orientation.orientation_tolerance`). ``desired`` (a
    dict, optional) keeps the desired tool points and frames of each knot
    vector for the next call on the same path.

    Returns
    -------
    s : numpy.ndarray (K,)
        Fractions of T sampled (``DENSE`` per knot interval).
    ratio : numpy.ndarray (K,)
        Worst excess over the constraint divided by its tolerance (``<= 1``: within).
    worst : dict
        ``envelope_nm`` (N m or N), ``cube_m`` (m), ``joint_limit`` (rad or
        m) and ``orientation_rad`` (rad): the largest excesses.
    """
    duration = spline.duration
    s = interval_samples(tr.breakpoints, DENSE + 1)
    kinds = [kind for kind, _ in tr.row_layout]
    key = tr.breakpoints.tobytes()
    if desired is not None and key in desired:
        tool, frames = desired[key]
    else:
        tool = path.tool_desired(s * duration) if "cube" in kinds else np.zeros((s.size, 3))
        frames = path.rotation_desired(s * duration) if "orientation" in kinds else None
        if desired is not None:
            desired[key] = (tool, frames)
    rows = tr.dense_rows(params, spline, m, DENSE, tool, frames)
    excess = np.maximum(np.abs(rows) - 1.0, 0.0) * tr.row_units(params)
    turned = [r for r, kind in enumerate(kinds) if kind == "orientation"]
    theta = problem.constraints.orientation
    if turned:
        bound = float(tr.layout.split(np.asarray(params, dtype=float))["orientation"])
        excess[:, turned] = orientation_excess(rows[:, turned], bound, theta)
    cube_tol, env_tol = tolerances(problem, tr.model)
    limit_tol = limit_tolerances(problem)
    turn_tol = orientation_tolerance(theta, problem.solver.cube_tolerance) if theta is not None else np.inf
    units = tr.row_units(params)
    tol = np.array(
        [
            cube_tol
            if kind == "cube"
            else limit_tol[j]
            if kind == "joint-limit"
            else turn_tol
            if kind == "orientation"
            else problem.solver.envelope_tolerance * units[r]
            if kind in INSTANT_KINDS
            else env_tol[j]
            for r, (kind, j) in enumerate(tr.row_layout)
        ]
    )
    ratio = (excess / tol).max(axis=1) if kinds else np.zeros(s.size)

    def worst(*names):
        columns = [r for r, kind in enumerate(kinds) if kind in names]
        return float(excess[:, columns].max()) if columns else 0.0

    return (
        s,
        ratio,
        {
            "envelope_nm": worst("torque-speed", "torque-limit"),
            "cube_m": worst("cube"),
            "joint_limit": worst("joint-limit"),
            "orientation_rad": worst("orientation"),
        },
    )


def orientation_excess(rows, bound: float, theta_p: float) -> np.ndarray:
    """How far the tool's angle passes ``theta_p`` (rad) at the orientation rows' values ``rows``.

    The row ``(1 - cos a) / (1 - cos bound)`` (``bound`` the NLP's, rad:
    :func:`dlcc.model.orientation.nlp_bound`) gives the angle
    ``a = arccos(1 - row (1 - cos bound))``; the excess is ``a - theta_p``.
    """
    angle = np.arccos(np.clip(1.0 - rows * (1.0 - np.cos(bound)), -1.0, 1.0))
    return np.maximum(angle - theta_p, 0.0)


def sample_times(breakpoints, duration: float, samples: int = VERIFY_SAMPLES) -> np.ndarray:
    """The re-integration's output times (s): 0, then ``samples`` evenly spaced times of every
    knot interval ending at its right knot (``breakpoints`` in fractions of T)."""
    edges = np.asarray(breakpoints, dtype=float) * duration
    grid = np.linspace(0.0, 1.0, samples + 1)[1:]
    t = edges[:-1, None] + np.diff(edges)[:, None] * grid[None, :]
    t[:, -1] = edges[1:]  # the knots themselves, not their sums' roundings
    return np.concatenate([[0.0], t.ravel()])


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
    return joints_past(spline.positions(s * spline.duration), limits, joints)


def added_checks(s, ratio, breakpoints):
    """Per knot interval, the dense sample with the largest ratio where it exceeds 1."""
    out = []
    k = np.clip(np.searchsorted(breakpoints, s, side="right") - 1, 0, breakpoints.size - 2)
    for interval in np.unique(k[ratio > 1.0]):
        inside = np.flatnonzero(k == interval)
        out.append(s[inside[np.argmax(ratio[inside])]])
    return np.array(out)


# CVODES settings of the re-integration, in the order tried
INTEGRATORS = {
    "Adams": {"linear_multistep_method": "adams", "nonlinear_solver_iteration": "functional"},
    "BDF": {"linear_multistep_method": "bdf", "nonlinear_solver_iteration": "newton"},
}


class _FlatVerifier:
    """CVODES re-integration under the spline's own ``u(t)``, one knot interval at a time.

    On interval ``k`` the parameters are its polynomial coefficients (n, 6)
    in local time ``sigma``, its length ``h`` (s) and ``m`` (kg); ``u(sigma)``
    is the flatness inverse of that polynomial.

    At ``abstol = reltol = 1e-10`` the step is set by accuracy, not by the
    spring modes, so the Adams method with functional iteration (no Jacobian)
    comes first (about half BDF's time on the two-link and Korayem arms). On a
    much stiffer arm Adams is slow rather than failing;
    where it does fail (CVODES' step limit, a convergence failure) BDF with
    Newton iteration integrates again, and is tried first from then on for
    this model (:data:`INTEGRATORS`).

    The ODE goes to CVODES compiled by gcc with its Jacobian (which CVODES
    builds when it is set up, Adams or not): ``-O1`` up to
    :data:`~dlcc.solvers.collocation.flat.points.JIT_INSTRUCTIONS` instructions,
    ``-O0`` above (gcc is several times faster at ``-O0`` on the PUMA 560's
    ODE and Jacobian), once per machine
    (:mod:`~dlcc.solvers.collocation.flat.compiled`); without gcc, past the
    budget's deadline or when the build fails, CasADi's virtual machine
    evaluates it (the same states, more slowly).
    """

    def __init__(self, model, samples: int = VERIFY_SAMPLES):
        self.model = model
        n, nx = model.n, model.nx
        x = ca.SX.sym("x", nx)
        coeff = ca.SX.sym("a", n, DEGREE + 1)
        h = ca.SX.sym("h")
        m = ca.SX.sym("m")
        sigma = ca.SX.sym("sigma")
        poly = coeff @ ca.vertcat(*[sigma**r for r in range(DEGREE + 1)])
        d = [poly]
        for _ in range(1, 5):
            d.append(ca.jacobian(d[-1], sigma))
        d = [d[r] / h**r for r in range(5)]
        u = model.elastic_inverse_full(*d, m)[3]
        self._dae = {"x": x, "t": sigma, "p": ca.vertcat(ca.vec(coeff), h, m), "ode": h * model.f(x, u, m)}
        self._ode = None
        self.grid = np.linspace(0.0, 1.0, samples + 1)[1:]
        self.samples = samples
        self._steps = {}
        self._maps = {}
        self._order = list(INTEGRATORS)
        self.method = None

    def compile(self, budget=UNLIMITED) -> None:
        """Compile the ODE (and its Jacobian) for CVODES, once; see the class notes."""
        if self._ode is not None:
            return
        dae = self._dae
        empty = ca.SX(0, 1)
        plain = ca.Function(
            "verify_ode",
            [dae["t"], dae["x"], ca.SX.sym("z", 0), dae["p"], ca.SX.sym("u", 0)],
            [dae["ode"], empty, empty, empty],
            ca.dyn_in(),
            ca.dyn_out(),
        )
        self._ode = dae
        size = plain.n_instructions() + plain.jacobian().n_instructions()
        if not points.JIT or size > points.JIT_MAX_INSTRUCTIONS:
            return
        flags = ["-O1"] if size <= points.JIT_INSTRUCTIONS else ["-O0"]
        try:
            self._ode = compiled(plain, flags, budget, jacobian=True)
        except (TimeLimit, RuntimeError, OSError, subprocess.CalledProcessError):
            pass  # the virtual machine, for this model in this process

    def _step(self, method):
        """``(x0, p) -> (x at the interval's end, x at its samples)`` by ``method``."""
        if method not in self._steps:
            opts = {"abstol": 1e-10, "reltol": 1e-10, "max_num_steps": 100000, **INTEGRATORS[method]}
            self.compile()
            integ = ca.integrator("verify_flat", "cvodes", self._ode, 0.0, list(self.grid), opts)
            xs = ca.MX.sym("x0", self.model.nx)
            ps = ca.MX.sym("p", self._dae["p"].numel())
            out = integ(x0=xs, p=ps)["xf"]
            self._steps[method] = ca.Function("step", [xs, ps], [out[:, -1], out])
        return self._steps[method]

    def _call(self, kind, count, *args):
        """The chained (``kind = "chain"``) or restarted (``"map"``) integration by the
        preferred method, by the other where it fails; ``RuntimeError`` naming both
        failures when neither integrates."""
        errors = []
        for method in list(self._order):
            key = (kind, count, method)
            if key not in self._maps:
                if len(self._maps) > 16:
                    self._maps.clear()
                step = self._step(method)
                self._maps[key] = step.mapaccum("chain", count) if kind == "chain" else step.map(count)
            try:
                out = np.asarray(quiet_call(self._maps[key], *args)[1])
            except RuntimeError as err:
                errors.append(f"{method}: {err}")
                if self._order[0] == method:
                    self._order = self._order[1:] + [method]
                continue
            self.method = method
            return out
        self.method = None
        raise RuntimeError("; ".join(errors))

    def run(self, x0, params):
        """Chained over the intervals from ``x0``: states (nx, intervals x samples)."""
        return self._call("chain", params.shape[1], x0, params)

    def restarted(self, x0s, params):
        """Each interval from its own start state ``x0s`` (nx, intervals): states as :meth:`run`."""
        return self._call("map", params.shape[1], x0s, params)


_VERIFIERS: dict = {}


def verify_flat(model, path, problem, spline: Spline, m: float, cube_axes, budget=UNLIMITED) -> dict:
    """Re-integrate the exact control from the static equilibrium; worst violations.

    ``budget``'s deadline stops gcc on the model's first verification (CasADi's
    virtual machine integrates instead). Returns the verification dict (the
    keys of :func:`dlcc.solvers.collocation.verify`).
    """
    found = _VERIFIERS.get(id(model))
    if found is None or found.model is not model:
        if len(_VERIFIERS) > 16:
            _VERIFIERS.clear()
        found = _VERIFIERS[id(model)] = _FlatVerifier(model)
    ver = found
    ver.compile(budget)
    start = time.perf_counter()
    duration = spline.duration
    breaks = spline.breakpoints
    coeff = spline.coefficients()
    widths = np.diff(breaks) * duration
    # the coefficients are in the normalised local time of each piece already
    params = np.vstack(
        [np.concatenate([coeff[k].T.ravel(order="F"), [widths[k], m]]) for k in range(breaks.size - 1)]
    ).T
    x0, _ = model.static_equilibrium(spline.control[0], m)
    try:
        xs = ver.run(x0, params)
    except RuntimeError as err:
        xs = None
        failure = f"failed: {err}"
    edges = breaks * duration
    t = sample_times(breaks, duration, ver.samples)
    out = None
    if xs is not None:
        out = _violations(model, path, problem, spline, m, cube_axes, t, np.concatenate([x0[:, None], xs], axis=1).T)
        out["integrator"] = f"cvodes {ver.method} (abstol = reltol = 1e-10), exact spline control"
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
            windowed = _violations(
                model, path, problem, spline, m, cube_axes, t, np.concatenate([x0[:, None], pieces], axis=1).T
            )
            if out is None or windowed["max_violation_ratio"] <= 1.0:
                chained = (
                    {}
                    if out is None
                    else {
                        "open_loop_tracking_error_rad": out["max_tracking_error_rad"],
                        "open_loop_max_violation_ratio": out["max_violation_ratio"],
                    }
                )
                out = {
                    **windowed,
                    **chained,
                    "integrator": f"cvodes {ver.method} (abstol = reltol = 1e-10), exact spline control, restarted from the planned "
                    "state at every knot interval: the open-loop re-integration from t = 0 "
                    + (
                        "failed"
                        if not chained
                        else f"drifted {chained['open_loop_tracking_error_rad']:.3g} rad from the plan"
                    ),
                }
    if out is None:
        return {
            "max_cube_violation_m": math.inf,
            "max_envelope_violation_nm": math.inf,
            "max_violation_ratio": math.inf,
            "integrator": failure,
        }
    out["verify_time_s"] = time.perf_counter() - start
    return out


def _violations(model, path, problem, spline, m, cube_axes, t, xs) -> dict:
    """Worst cube, envelope, joint-limit and orientation violations of the re-integrated states
    ``xs`` (K, nx) at ``t`` (s)."""
    n = model.n
    duration = spline.duration
    q = xs[:, :n]
    w = model.map(model.motor_speed, xs)
    u = spline.motion(model, t, m)["u"]
    lower, upper = model.envelope(w)
    env_tj = np.maximum(0.0, np.maximum(u - upper, lower - u))
    cube_tol, env_tol = tolerances(problem, model)
    limit, limit_ratio = limit_excess(q, problem)
    turned, _, turned_ratio = orientation_report(
        model, path, t, q, problem.constraints.orientation, problem.solver.cube_tolerance
    )
    ratio_t = np.maximum(np.max(env_tj / env_tol, axis=1), np.maximum(limit_ratio, turned_ratio))
    rp = problem.constraints.deflection
    tool = model.map(model.tool_position, q)
    dev = np.abs(tool - path.tool_desired(t))[:, list(cube_axes)] if cube_axes else np.zeros((t.size, 1))
    deviation = float(dev.max())
    planned = spline.positions(t)
    out = {
        "max_envelope_violation_nm": float(env_tj.max()),
        "max_envelope_violation_joint": int(np.argmax(env_tj.max(axis=0))) if env_tj.max() > 0 else None,
        "max_deviation_m": deviation,
        "deviation_ratio": deviation / rp if rp > 0 else None,
        **limit_fields(limit),
        **turned,
        "max_tracking_error_rad": float(np.abs(q - planned).max()),
    }
    if problem.solver.mode == "point-to-point":
        goal = float(np.abs(q[-1] - path.evaluate(duration)[0]).max())
        ratio_t[-1] = max(ratio_t[-1], goal / problem.solver.goal_tolerance)
        out.update(max_cube_violation_m=0.0, goal_error=goal)
    else:
        out["max_cube_violation_m"] = max(0.0, deviation - rp)
        ratio_t = np.maximum(ratio_t, np.maximum(dev.max(axis=1) - rp, 0.0) / cube_tol)
    cycle_ratio = 0.0
    if model.ratings.any:
        ratings = rating_verification(model, problem, path, t, xs, u, m)
        ratio_t = np.maximum(ratio_t, ratings.pop("ratio_t"))
        cycle_ratio = ratings.pop("cycle_ratio")
        out.update(ratings)
    out["max_violation_ratio"] = float(max(ratio_t.max(), cycle_ratio))
    return out
