"""The NLP solver (IPOPT with MUMPS), warm starts and fallback; binding and sensitivities.

:class:`NlpSolver` wraps the IPOPT instances of one NLP: the cold start, the
warm start from a neighbour's multipliers and the adaptive-barrier fallback.
Its options are :func:`ipopt_options` (the tuned defaults, overridden by the
problem's ``[solver.ipopt]`` table). :func:`binding` and :func:`sensitivities`
read the multipliers of a solution through the transcription's row layout.
"""

from __future__ import annotations

import time

import casadi as ca
import numpy as np

from dlcc.budget import UNLIMITED, native
from dlcc.model.orientation import EXACT_ANGLE, ORIENTATION_WEIGHT
from dlcc.solvers.collocation.sensitivity import model_sensitivities


def ipopt_options(mode: str, max_iter: int, tolerance: float, overrides=None, scheme=None) -> dict:
    """IPOPT options of a collocation NLP.

    Tracking starts from a feasible exact-tracking guess, so a small fixed
    barrier; point-to-point starts far from its optimum, so an adaptive one.
    Complementarity stops at ``tolerance`` too: at ``1e-2 * tolerance`` the
    last barrier stage cost a third of the iterations and moved m* by at
    most 5e-4 relative on the two-link arm.
    ``scheme`` (a dict) holds a transcription's own defaults
    (:data:`dlcc.solvers.collocation.flat.transcription.IPOPT_DEFAULTS`), applied before
    the problem's ``[solver.ipopt]`` table (``overrides``), which comes last
    (warm-started runs then set their own ``mu_init``: :class:`NlpSolver`).
    """
    options = {
        "print_level": 0,
        "sb": "yes",
        "max_iter": int(max_iter),
        "tol": tolerance,
        "compl_inf_tol": tolerance,
        "acceptable_tol": 1e-6,
        "acceptable_iter": 10,
        **({"mu_strategy": "monotone", "mu_init": 1e-3} if mode == "tracking" else {"mu_strategy": "adaptive"}),
        "nlp_scaling_method": "none",
        "mumps_pivot_order": 2,
        "mumps_permuting_scaling": 0,
        "mumps_scaling": 0,
        "linear_solver": "mumps",
    }
    options.update(dict(scheme or {}))
    options.update(dict(overrides or {}))
    return options


class _IterationHook(ca.Callback):
    """IPOPT's intermediate callback: stops the solve on Ctrl-C or past the deadline
    of the current :class:`dlcc.budget.Budget` and reports each iteration."""

    def __init__(self, payload_scale: float):
        ca.Callback.__init__(self)
        self.payload_scale = payload_scale
        self.budget = UNLIMITED
        self.iteration = 0
        self.stopped = False
        self.allowance = None  # iterations a warm start may take (None: no limit)
        self.gave_up = False
        self.construct("dlcc_iteration", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "stop"

    def get_sparsity_in(self, i):
        return ca.Sparsity.scalar() if ca.nlpsol_out(i) == "f" else ca.Sparsity(0, 0)

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        # CasADi hands the arguments over as memory: about 20 us per iteration against 66 us for eval
        self.iteration += 1
        stop = self.budget.stop_requested()
        if stop:
            self.stopped = True
        elif self.allowance is not None and self.iteration > self.allowance + 1:
            # the first call is IPOPT's iteration 0 (the starting point)
            stop = self.gave_up = True
        elif self.budget.progress is not None:
            objective = float(np.frombuffer(arg[_OBJECTIVE], dtype=float)[0])
            self.budget.report(stage="iteration", iteration=self.iteration, payload_kg=-objective * self.payload_scale)
        np.frombuffer(res[0], dtype=float)[0] = 1.0 if stop else 0.0
        return 0


_OBJECTIVE = ca.nlpsol_out().index("f")


# IPOPT's starts from given multipliers: from a neighbour's solution (another problem of a
# sweep, or another mesh's interpolated solution), and the re-solve of an NLP from its own
# solution after check points were added (the flat dense check). The closer start takes a
# smaller barrier: two-link arm, R_p = 5, 10, 20 mm, flat at N = 40 and N = 100 refined, the
# dense-check re-solves took 2-7 IPOPT iterations with mu_init = 1e-7 against 17-21 with
# the neighbour's 1e-5 (399 -> 292 iterations in all, payloads equal to 1e-5); on an
# 8-point Hermite-Simpson sweep mu_init = 1e-7 cost 431 iterations against 306 with 1e-5.
NEIGHBOUR_START = {
    "mu_init": 1e-5,
    "warm_start_bound_push": 1e-8,
    "warm_start_mult_bound_push": 1e-8,
    "warm_start_slack_bound_push": 1e-8,
}
RESOLVE_START = {
    "mu_init": 1e-7,
    "warm_start_bound_push": 1e-6,
    "warm_start_mult_bound_push": 1e-6,
    "warm_start_slack_bound_push": 1e-6,
}


class WarmStartAbandoned(Exception):
    """A warm-started NLP went worse than a cold start would: the caller solves cold.

    Attributes
    ----------
    reason : str
        What went badly, e.g. ``"it passed the 32 IPOPT iterations of a cold
        solve"`` or ``"IPOPT stopped with Infeasible_Problem_Detected"``.
    iterations : int
        IPOPT iterations spent on the warm start.
    time_s : float
        Wall-clock time spent on it, s.
    """

    def __init__(self, reason: str, iterations: int, time_s: float):
        super().__init__(reason)
        self.reason = reason
        self.iterations = int(iterations)
        self.time_s = float(time_s)


def _entered_restoration(stats: dict) -> bool:
    """True when the barrier parameter rose between iterations: with IPOPT's monotone
    strategy only its restoration phase does that."""
    mu = np.asarray((stats.get("iterations") or {}).get("mu", []), dtype=float)
    return bool(mu.size > 1 and np.any(np.diff(mu) > 0))


class NlpSolver:
    """IPOPT on one NLP ``{x, p, f, g}`` with assembled derivatives (``cache``).

    Parameters
    ----------
    nlp : dict
        CasADi NLP.
    cache : dict
        ``nlp_*`` functions handed to IPOPT (``nlp_jac_g``, ``nlp_hess_l``, and
        for the flat scheme ``nlp_g``), each in place of the one CasADi would
        derive from ``nlp``; ``nlp["g"]`` may then be a differentiable copy of
        the rows IPOPT evaluates (CasADi differentiates it for ``lam_p``).
    ipopt : dict
        IPOPT options (:func:`ipopt_options`).
    payload_scale : float
        kg per unit of ``-f`` (the objective is ``-m / m_ref``), for progress reports.
    parameter_multipliers : bool
        Whether each solve returns ``lam_p`` (else NaN: the caller computes it
        where it needs it, as the flat scheme does for its last NLP only).
    """

    def __init__(
        self, nlp: dict, cache: dict, ipopt: dict, payload_scale: float = 1.0, parameter_multipliers: bool = True
    ):
        self._nlp = nlp
        self._hook = _IterationHook(payload_scale)
        self._opts = {
            "print_time": False,
            "error_on_fail": False,
            "cache": cache,
            "ipopt": dict(ipopt),
            "iteration_callback": self._hook,
            "calc_lam_p": bool(parameter_multipliers),
        }
        self.solver = ca.nlpsol("dlcc", "ipopt", nlp, self._opts)
        self.warm_solvers = {}
        self.fallback_solver = None

    def solve(
        self,
        args: dict,
        lam_x0=None,
        lam_g0=None,
        budget=UNLIMITED,
        resolve: bool = False,
        allowance: int | None = None,
    ):
        """Run IPOPT with ``args`` (x0, p, bounds); returns (solution dict, stats dict).

        With multipliers of this NLP's sizes a warm-start instance runs
        (multipliers of another size, e.g. a neighbour's on another mesh, are
        ignored): :data:`RESOLVE_START` when ``resolve`` (the multipliers are
        the previous NLP's on the same knots, with zeros at check points added
        since), else :data:`NEIGHBOUR_START`. These set ``mu_init`` and the
        ``warm_start_*`` pushes of the warm runs over ``[solver.ipopt]``. A
        failed run from the small fixed barrier is retried once with the
        adaptive barrier (a refined mesh or a far neighbour is a
        poorer guess). IPOPT stops at its next iteration on Ctrl-C or past
        ``budget``'s deadline (``stats["stopped"]``); what it prints goes to
        ``stats["native_output"]``. The stats always hold ``iter_count`` (int),
        ``return_status`` (str), ``converged`` (succeeded and not stopped) and
        ``solve_time_s`` (wall-clock time of the call, s).

        ``allowance`` guards a warm start (from a neighbour's solution): the
        IPOPT iterations a cold solve took. A run that needs more,
        or fails (the adaptive-barrier retry is not made), raises
        :class:`WarmStartAbandoned` so that the caller starts cold; so does a
        run that went through IPOPT's restoration phase without converging.
        """
        args = dict(args)
        if (
            lam_x0 is None
            or lam_g0 is None
            or np.size(lam_x0) != np.size(args["x0"])
            or np.size(lam_g0) != np.size(args["lbg"])
        ):
            lam_x0 = lam_g0 = None
        start = time.perf_counter()
        self._hook.budget = budget
        self._hook.iteration = 0
        self._hook.stopped = False
        self._hook.allowance = allowance
        self._hook.gave_up = False
        try:
            with native() as captured:
                sol, stats = self._solve(args, lam_x0, lam_g0, resolve, retry=allowance is None)
        finally:
            self._hook.allowance = None
            self._hook.budget = UNLIMITED
        if not 0 <= int(stats.get("iter_count", 0)) <= 2 * int(self._opts["ipopt"]["max_iter"]):
            stats["iter_count"] = 0  # IPOPT refused the problem before iterating
        stats["iter_count"] = int(stats.get("iter_count", 0))
        stats["return_status"] = str(stats.get("return_status", "unknown"))
        stats["stopped"] = self._hook.stopped
        stats["converged"] = bool(stats.get("success", False)) and not self._hook.stopped and not self._hook.gave_up
        stats["native_output"] = captured.summary()
        stats["solve_time_s"] = time.perf_counter() - start
        if allowance is not None and not stats["stopped"] and not stats["converged"]:
            restoration = " (after IPOPT's restoration phase)" if _entered_restoration(stats) else ""
            reason = (
                f"it passed the {allowance} IPOPT iterations of a cold solve{restoration}"
                if self._hook.gave_up
                else f"IPOPT stopped with {stats['return_status']}{restoration}"
            )
            # the hook also counts restoration-phase steps IPOPT leaves out of iter_count
            spent = max(stats["iter_count"], self._hook.iteration - 1)
            raise WarmStartAbandoned(reason, spent, stats["solve_time_s"])
        return sol, stats

    def _solve(self, args, lam_x0, lam_g0, resolve=False, retry=True):
        solver = self.solver
        if lam_x0 is not None and lam_g0 is not None:
            if resolve not in self.warm_solvers:
                start = RESOLVE_START if resolve else NEIGHBOUR_START
                opts = {**self._opts, "ipopt": {**self._opts["ipopt"], "warm_start_init_point": "yes", **start}}
                self.warm_solvers[resolve] = ca.nlpsol("dlcc_warm", "ipopt", self._nlp, opts)
            solver = self.warm_solvers[resolve]
            args.update(lam_x0=lam_x0, lam_g0=lam_g0)
        sol = solver(**args)
        stats = dict(solver.stats())
        if (
            retry
            and not stats.get("success", False)
            and not self._hook.stopped
            and self._opts["ipopt"].get("mu_strategy") == "monotone"
        ):
            if self.fallback_solver is None:
                ipopt = {k: v for k, v in self._opts["ipopt"].items() if k != "mu_init"}
                opts = {**self._opts, "ipopt": {**ipopt, "mu_strategy": "adaptive"}}
                self.fallback_solver = ca.nlpsol("dlcc_adaptive", "ipopt", self._nlp, opts)
            first = int(stats.get("iter_count", 0))
            args.pop("lam_x0", None)
            args.pop("lam_g0", None)
            sol = self.fallback_solver(**args)
            stats = dict(self.fallback_solver.stats())
            stats["iter_count"] = first + int(stats.get("iter_count", 0))
        return {k: np.asarray(v).ravel() for k, v in sol.items()}, stats


def keep_native_output(stats: dict, messages: list) -> None:
    """Append what IPOPT printed during a solve (one line, ``stats["native_output"]``) to
    ``messages``, once."""
    if stats.get("native_output") and stats["native_output"] not in messages:
        messages.append(stats["native_output"])


def binding(tr, sol, t_points):
    """The constraint with the largest multiplier: kind, joint, time.

    Every candidate row is normalised (``u / tau_s + w / w_0``, ``dev / R_p``,
    ``u / u_max``, the orientation row weighted by
    :data:`dlcc.model.orientation.ORIENTATION_WEIGHT`), so the multipliers
    compare as payload per relative tightening: at the points, between them,
    and the torque caps (variable bounds on ``u / u_scale``, converted to rows
    ``u / u_max``).
    """
    P, N = tr.mesh.P, tr.mesh.N
    n_res, n_env, n_cube = tr.point_rows
    n_ori = getattr(tr, "n_orientation_rows", 0)
    rows = tr.n_point_rows
    lam = np.abs(sol["lam_g"][: P * rows].reshape(P, rows))
    candidates = [(0.0, None, None, None)]
    env = n_res + n_cube + n_ori
    if n_env:
        k, j = np.unravel_index(np.argmax(lam[:, env:]), (P, n_env))
        candidates.append((lam[k, env + j], "torque-speed", tr.line_joints[j], t_points[k]))
    if n_cube:
        k = int(np.argmax(lam[:, n_res : n_res + n_cube].max(axis=1)))
        candidates.append((lam[k, n_res : n_res + n_cube].max(), "cube", None, t_points[k]))
    if n_ori:
        ori = lam[:, n_res + n_cube : env].max(axis=1) * ORIENTATION_WEIGHT
        k = int(np.argmax(ori))
        candidates.append((ori[k], "orientation", None, t_points[k]))
    if tr.between_layout:
        start = P * rows
        lam_i = np.abs(sol["lam_g"][start : start + N * tr.interval_rows].reshape(N, tr.interval_rows))
        between = lam_i[:, tr.interval_equalities :]
        k, r = np.unravel_index(np.argmax(between), between.shape)
        s, kind, joint = tr.between_layout[r]
        edges = tr.mesh.fractions * t_points[-1]
        candidates.append((between[k, r], kind, joint, edges[k] + s * (edges[k + 1] - edges[k])))
    nx = tr.sizes[0]
    capped = np.flatnonzero(np.isfinite(tr.cap))
    if capped.size:
        lam_x = np.abs(sol["lam_x"].reshape(tr.nv, P, order="F")[1 + nx + capped])
        lam_x = lam_x * (tr.cap[capped] / tr.v_scale[1 + nx + capped])[:, None]
        j, k = np.unravel_index(np.argmax(lam_x), lam_x.shape)
        candidates.append((lam_x[j, k], "torque-limit", int(capped[j]), t_points[k]))
    candidates += rating_candidates(tr, sol, t_points)
    _, kind, joint, time_s = max(candidates, key=lambda c: c[0])
    return {
        "kind": kind,
        "joint": None if joint is None else int(joint),
        "time_s": None if time_s is None else float(time_s),
    }


def rating_candidates(tr, sol, t_points) -> list:
    """The drive-rating row with the largest multiplier, as a :func:`binding` candidate
    ``(multiplier, kind, joint, time)`` (none without rating rows). A cycle row ``v / L^p``
    counts ``p`` times its multiplier (per relative tightening of ``L``); it has no instant."""
    rows = getattr(tr, "rating_rows", None)
    if rows is None or not rows.size:
        return []
    lam = np.abs(np.asarray(sol["lam_g"])[tr.rating_offset : tr.rating_offset + rows.size])
    weight = np.array([{"thermal": 2.0, "gear-average": 3.0}.get(kind, 1.0) for kind, *_ in rows.layout])
    r = int(np.argmax(lam * weight))
    kind, joint, point, s = rows.layout[r]
    if point is None:
        time_s = None
    elif s is None:
        time_s = t_points[point]
    else:
        edges = tr.mesh.fractions * t_points[-1]
        time_s = edges[point] + s * (edges[point + 1] - edges[point])
    return [(lam[r] * weight[r], kind, joint, time_s)]


def sensitivities(tr, sol, model, path, duration, t_points, problem=None, notes=None, parameters=None):
    """dm*/dp (kg per unit of p) by the envelope theorem on ``f = -m / m_ref``.

    From ``lam_p`` for the NLP parameters (R_p, tau_s, w_0, k, T); with
    ``problem`` also the model's constants (rotor inertia, friction, damping,
    link masses, tool point) and the torque caps
    (:mod:`dlcc.solvers.collocation.sensitivity`; ``parameters``, the NLP's
    parameter vector at the solution, saves computing it again). ``notes``
    (a dict), when given, receives key -> reason for the values that are None.
    """
    lam_p = sol["lam_p"]
    part = tr.layout.split(lam_p * tr.m_ref)
    out = {}
    if tr.mode == "tracking":
        out["constraints.deflection"] = part["deflection"]
    if getattr(tr, "orientation", None) == "bound":
        out["constraints.orientation"] = part["orientation"]  # the NLP's theta_p is the problem's
    for j in tr.line_joints:
        out[f"{model.drive_keys[j]}.stall_torque"] = part["stall_torque"][j]
        out[f"{model.drive_keys[j]}.no_load_speed"] = part["no_load_speed"][j]
    for e, j in enumerate(model.elastic_index):
        out[f"{model.drive_keys[int(j)]}.stiffness"] = part["stiffness"][e]
    d_t = part["duration"]
    if tr.mode == "tracking":
        dpd = _desired_duration_derivative(path, t_points, duration)
        d_t += float(np.dot(part["tool_desired"], dpd.T.ravel(order="F")))
    out["trajectory.duration"] = d_t
    out = {k: float(v) for k, v in out.items()}
    if getattr(tr, "orientation", None) == "exact":
        out["constraints.orientation"] = None
        if notes is not None:
            notes["constraints.orientation"] = EXACT_NOTE
    if problem is not None:
        more, why = model_sensitivities(tr, sol, problem, model, path, duration, t_points, parameters)
        out.update(more)
        if notes is not None:
            notes.update(why)
    return out


EXACT_NOTE = (
    f"constraints.orientation = 0 (exact, bounded by {EXACT_ANGLE:g} rad in the NLP): theta_p >= 0, so "
    "only the one-sided derivative exists; a solve with constraints.orientation > 0 gives "
    "dm*/dtheta_p"
)


def _desired_duration_derivative(path, t_points, duration):
    """d p_d(s T; T) / dT at fixed fractions s: zero for paths in normalised time."""
    if path.normalized_time:
        return np.zeros((t_points.size, 3))
    derivs = path.tool_derivatives(t_points)
    return (t_points / duration)[:, None] * derivs[1]
