"""Forward integration of the elastic-joint arm (adaptive DOP853 or fixed-step RK4)."""

from __future__ import annotations

import inspect

import numpy as np
from scipy.integrate import solve_ivp
from scipy.optimize import OptimizeResult

from dlcc.budget import UNLIMITED, memory_limit, require_fits
from dlcc.model import build_model
from dlcc.problem import ProblemError
from dlcc.trajectory import build_path


class SimulationResult(OptimizeResult):
    """Simulated motion; arrays have time along axis 0.

    Attributes
    ----------
    t : (K,) s
    x : (K, nx) states ``(q, theta_e, qd, thetad_e)``
    q, theta, qd, thetad : (K, n) joint and motor positions (rad or m) and
        velocities; ``theta = q`` on rigid joints
    u : (K, n) applied motor torques, N m
    tool : (K, 3) tool point, m
    tool_desired : (K, 3) desired tool point, m (``None`` without a path)
    energy : (K,) total mechanical energy (links, payload, rotors, springs), J
    payload : float, kg
    method : str
    success : bool, message : str, nfev : int
    """

    def __repr__(self) -> str:
        return (
            f"SimulationResult(method={self.get('method')!r}, payload={self.get('payload')!r}, "
            f"samples={len(self.get('t', []))}, success={self.get('success')!r})"
        )


def _as_control(control, n: int):
    """Normalise ``control`` to ``u(t, x) -> (n,)`` plus the time breakpoints it has."""
    if control is None:
        zeros = np.zeros(n)
        return (lambda t, x: zeros), np.array([])
    if hasattr(control, "control") and callable(control.control):
        breakpoints = np.asarray(getattr(control, "control_breakpoints", []), dtype=float)
        fn = control.control
        return (lambda t, x: np.asarray(fn(t), dtype=float).reshape(n)), breakpoints
    if not callable(control):
        raise TypeError("control must be None, a callable u(t) or u(t, x), or a solve() result")
    try:
        nargs = len(inspect.signature(control).parameters)
    except (TypeError, ValueError):
        nargs = 1
    breakpoints = np.asarray(getattr(control, "breakpoints", []), dtype=float)
    if nargs >= 2:
        return (lambda t, x: np.asarray(control(t, x), dtype=float).reshape(n)), breakpoints
    return (lambda t, x: np.asarray(control(t), dtype=float).reshape(n)), breakpoints


def initial_state(problem, model, payload: float, x0=None) -> np.ndarray:
    """Initial state: a dict of ``q, theta, qd, thetad`` or static equilibrium at the start.

    ``theta``/``thetad`` in the dict are for every joint (n,) or for the
    elastic joints only (ne,). Missing entries: velocities zero, ``theta``
    from static equilibrium with payload ``payload`` kg.
    """
    if x0 is not None and not isinstance(x0, dict):
        x0 = np.asarray(x0, dtype=float)
        if x0.shape != (model.nx,):
            raise ValueError(f"x0 must have shape ({model.nx},), got {x0.shape}")
        return x0
    x0 = dict(x0 or {})
    if "q" in x0:
        q = np.asarray(x0["q"], dtype=float)
    else:
        q = np.asarray(build_path(problem, model).start_pose(), dtype=float)
    x_eq, _ = model.static_equilibrium(q, payload)
    _, theta_e, _, _ = model.split(x_eq)

    def elastic_part(values):
        values = np.asarray(values, dtype=float)
        return values[model.elastic_index] if values.shape == (model.n,) else values

    if "theta" in x0:
        theta_e = elastic_part(x0["theta"])
    qd = np.asarray(x0.get("qd", np.zeros(model.n)), dtype=float)
    thetad_e = elastic_part(x0["thetad"]) if "thetad" in x0 else qd[model.elastic_index]
    return model.state(q, theta_e, qd, thetad_e)


def sample_bytes(model) -> int:
    """Estimated memory per output sample (or RK4 step) of a simulation, bytes.

    Time, state, torques, the four joint/motor arrays, tool, desired tool and
    energy, twice over for the temporaries of the mapped CasADi calls
    (measured: 0.8 kB per RK4 step on the two-link arm).
    """
    return 8 * 4 * (1 + 2 * model.nx + 12 * model.n + 12)


def simulate(
    problem,
    payload: float = 0.0,
    control=None,
    t_final: float | None = None,
    x0=None,
    method: str = "adaptive",
    step: float = 0.01,
    samples: int | None = None,
    rtol: float = 1e-10,
    atol: float = 1e-10,
    budget=UNLIMITED,
) -> SimulationResult:
    """Integrate the arm of ``problem`` carrying ``payload`` kg under ``control``.

    Parameters
    ----------
    problem : dlcc.Problem
    payload : float
        Payload mass, kg.
    control : None, callable or solve() result
        ``None``: zero motor torque; ``u(t)`` or ``u(t, x)`` returning (n,) N m;
        a result of :func:`dlcc.solve` (its ``control(t)``).
    t_final : float, optional
        End time, s (default: the trajectory's duration).
    x0 : dict or array, optional
        Initial state; default: static equilibrium at the path's start.
    method : {"adaptive", "rk4"}
        ``"adaptive"``: DOP853 with ``rtol``/``atol``, restarted at the control's
        breakpoints; ``"rk4"``: classical fixed-step Runge-Kutta with ``step`` s.
    step : float
        RK4 step, s (the second seed uses 0.01 s).
    samples : int, optional
        Output points for the adaptive method (default: one per millisecond,
        at least 201).
    budget : dlcc.budget.Budget, optional
        Checked at every right-hand-side evaluation (RK4: every step):
        ``KeyboardInterrupt`` on Ctrl-C, :class:`dlcc.budget.TimeLimit` past
        its deadline.

    Returns
    -------
    SimulationResult

    Raises
    ------
    ProblemError
        Bad arguments, or more RK4 steps / output samples than fit in memory
        (:func:`sample_bytes` each; ``solver.max_memory`` or what the machine
        has).
    """
    if payload < 0 or not np.isfinite(payload):
        raise ProblemError(f"payload: must be a finite mass >= 0 kg (got {payload!r})")
    model = build_model(problem)
    n = model.n
    t_final = float(problem.trajectory.duration if t_final is None else t_final)
    if not t_final > 0:
        raise ProblemError(f"t_final: must be > 0 s (got {t_final!r})")
    u_of, breakpoints = _as_control(control, n)
    x_start = initial_state(problem, model, payload, x0)
    f = model.f

    check = budget.check

    def rhs(t, x):
        check()
        return np.asarray(f(x, u_of(t, x), payload)).ravel()

    where = f"{problem.source or problem.name}: simulate"
    per_sample = sample_bytes(model)

    nfev = 0
    if method == "rk4":
        if not step > 0:
            raise ProblemError(f"step: must be > 0 s (got {step!r})")
        count = int(round(t_final / step))
        require_fits(
            lambda k: per_sample * (k + 1),
            count,
            memory_limit(problem),
            where,
            f"RK4 steps of {step:g} s over {t_final:g} s",
        )
        t = np.linspace(0.0, count * step, count + 1)
        xs = np.empty((count + 1, model.nx))
        xs[0] = x_start
        for k in range(count):
            tk, xk = t[k], xs[k]
            k1 = rhs(tk, xk)
            k2 = rhs(tk + step / 2, xk + step / 2 * k1)
            k3 = rhs(tk + step / 2, xk + step / 2 * k2)
            k4 = rhs(tk + step, xk + step * k3)
            xs[k + 1] = xk + step / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        nfev = 4 * count
        success, message = bool(np.all(np.isfinite(xs))), "fixed-step RK4"
    elif method == "adaptive":
        samples = samples or max(201, int(min(round(t_final * 1000), 2**62)) + 1)
        require_fits(
            lambda k: per_sample * k, samples, memory_limit(problem), where, f"output samples over {t_final:g} s"
        )
        t = np.linspace(0.0, t_final, samples)
        cuts = np.unique(np.concatenate([[0.0], breakpoints[(breakpoints > 0) & (breakpoints < t_final)], [t_final]]))
        xs = np.full((samples, model.nx), np.nan)
        x_now = x_start
        success, message = True, "ok"
        for a, b in zip(cuts[:-1], cuts[1:]):
            last = b == cuts[-1]
            mask = (t >= a) & ((t <= b) if last else (t < b))
            sol = solve_ivp(
                rhs, (a, b), x_now, method="DOP853", rtol=rtol, atol=atol, t_eval=t[mask], dense_output=True
            )
            nfev += sol.nfev
            if sol.status != 0:
                success, message = False, sol.message
                break
            if mask.any():  # a segment between close breakpoints may hold no sample
                xs[mask] = sol.y.T
            x_now = sol.sol(b)
        else:
            message = "DOP853 converged on every segment"
    else:
        raise ProblemError(f"method: must be 'adaptive' or 'rk4' (got {method!r})")

    u = np.array([u_of(tk, xk) for tk, xk in zip(t, xs)]) if control is not None else np.zeros((len(t), n))
    return _package(problem, model, t, xs, u, payload, method, success, message, nfev)


def _package(problem, model, t, xs, u, payload, method, success, message, nfev):
    q, theta_e, qd, thetad_e = model.split(xs)
    tool = model.map(model.tool_position, q)
    energy = model.map(model.energy, xs, payload).ravel()
    tool_desired = None
    try:
        tool_desired = build_path(problem, model).tool_desired(np.clip(t, 0, problem.trajectory.duration))
    except (ImportError, ProblemError):
        tool_desired = None
    return SimulationResult(
        t=t,
        x=xs,
        q=q,
        theta=model.full_motor(q, theta_e),
        qd=qd,
        thetad=model.full_motor(qd, thetad_e),
        u=u,
        tool=tool,
        tool_desired=tool_desired,
        energy=energy,
        payload=float(payload),
        method=method,
        success=success,
        message=message,
        nfev=nfev,
    )
