"""Robust capacity by collocation: ONE motor command that carries the payload in every scenario.

A problem with ``[[scenarios]]`` (DESIGN section 9) has ``S`` variants of the
arm (stiffness, masses, motors, R_p, ... as each table sets them). The NLP is
the state transcription of :mod:`.transcription` with the controls and the
payload shared and one block of states per scenario. Every point carries::

    v_p = (m, u, x_1, a_1, ..., x_S, a_S) / v_scale

and imposes, for each scenario ``s`` with its own model: the implicit dynamics
``M_s(q_s; m) q_s'' + ... = u`` (Spong's model, its own stiffness ``k_s`` as a
parameter), its own cube ``|p_s(q_s) - p_d(t)| <= R_p,s``, its own tool orientation
bound (with ``constraints.orientation``:
:func:`dlcc.model.orientation.orientation_point_rows`) and its own envelope
``|u / tau_s,s + w_s / w_0,s| <= 1`` on its own motor speeds ``w_s``. The
interval conditions of the scheme hold per scenario, the control interpolant
once. Each scenario starts from its own static equilibrium at the path's start
(at rest, ``theta_e = q_e + g_e,s(q; m) / k_s``); when every scenario needs the
same holding torque there, the command starts holding it (``u(0) = g``, as a
single solve does), otherwise ``u(0)`` is free and a warning says so. ``settle``
and point-to-point put every scenario at rest at ``T`` (at the goal): the first
state group exactly, the others to ``END_TOLERANCE`` (1e-3) of their velocity and
acceleration scales. Exact end conditions for several alike groups nearly follow
from each other (one command that stops one arm nearly stops a similar one), which
makes the NLP degenerate: measured on the two-link problem with +-20 % stiffness,
exact or 1e-4 bands took 3-10 times longer than 1e-3 and moved m* by 4e-5
relative. The objective is
``-m / m_ref`` plus the control-rate and mean path-spread terms of the single
transcription.

Scenarios with the same dynamics (they differ only in their motors, torque caps,
R_p or tool point's cube, checked numerically on the implicit dynamics, the start
and the goal) share one block of states: one motion, several envelopes and cubes.
This keeps the NLP regular: two identical state blocks driven by one command would
make every end condition appear twice.

The control is the scheme's piecewise polynomial (as in a single solve); the
verification re-integrates it in every scenario with that scenario's model
(:func:`dlcc.solvers.collocation.verify.verify`), and the mesh is refined where
any scenario needs it. The parameters are those of
:class:`~dlcc.solvers.collocation.layout.ParameterLayout`, once per scenario,
so ``lam_p`` gives each scenario's ``dm*/dp``; the sensitivity to a nominal
value is the sum over the scenarios that do not set that key themselves.
"""

from __future__ import annotations

import math
import time

import casadi as ca
import numpy as np
from scipy.integrate import solve_ivp

from dlcc.budget import UNLIMITED, Budget, TimeLimit, raise_if_interrupted
from dlcc.model import build_model
from dlcc.model.envelope import torque_speed_line
from dlcc.model.orientation import ORIENTATION_WEIGHT, angle_entry, orientation_point_rows
from dlcc.problem import ProblemError
from dlcc.result import DLCCResult
from dlcc.sensitivity import complete, result_fields
from dlcc.solvers.collocation.driver import AUTO, GRACE_FRACTION, GRACE_MIN_S, make_scheme
from dlcc.solvers.collocation.flat.transcription import NAME as FLAT
from dlcc.solvers.collocation.hermite_simpson import NAME as HERMITE_SIMPSON
from dlcc.solvers.collocation.layout import ParameterLayout, orientation_kind, orientation_parameters
from dlcc.solvers.collocation.mesh import Mesh, lagrange_basis, refine_fractions
from dlcc.solvers.collocation.nlp import NlpSolver, ipopt_options
from dlcc.solvers.collocation.setup import (
    PAYLOAD_UPPER_BOUND,
    cube_axes_of,
    exact_tracking_guess,
    interpolate_guess,
    line_joints,
    scales_of,
    settings_of,
)
from dlcc.solvers.collocation.transcription import PATH_WEIGHT, assembled_derivatives
from dlcc.solvers.collocation.guards import stop_message
from dlcc.solvers.collocation.verify import control_function, not_verified, verification_ok, verify
from dlcc.trajectory import build_path

HOLD_TOLERANCE = 1e-9  # relative: scenarios' holding torques this close are the same
SAME_DYNAMICS = 1e-12  # relative: scenarios whose dynamics agree this well share their states
GUESS_TOLERANCE = 1e-8  # rtol = atol of the integration that starts the other scenarios
END_TOLERANCE = 1e-3  # rest (and goal) at T of the groups after the first, of their scales
_CACHE: dict = {}


class _Scenario:
    """One scenario's problem, model, path, cube axes and scales."""

    def __init__(self, problem, name: str, keys: tuple):
        self.problem = problem
        self.name = name
        self.keys = keys
        self.model = build_model(problem)
        self.path = build_path(problem, self.model)
        self.cube_axes = cube_axes_of(self.model, self.path, problem) if problem.solver.mode == "tracking" else ()
        self.line_joints = line_joints(self.model)
        self.orientation = orientation_kind(problem)
        self.group = 0


def _assign_groups(scenarios) -> list:
    """Give each scenario the index of its state group; returns the group representatives.

    Two scenarios share a group when their implicit dynamics agree at random states,
    rates, torques and payloads (to 1e-12 relative) and they start (and, point-to-point,
    end) at the same pose.
    """
    rng = np.random.default_rng(20261215)
    first = scenarios[0].model
    probes = [
        (rng.normal(size=first.nx), rng.normal(size=first.nx), rng.normal(size=first.n), abs(rng.normal()))
        for _ in range(3)
    ]

    def signature(sc):
        values = [np.asarray(sc.model.residual(*probe)).ravel() for probe in probes]
        ends = [sc.path.start_pose(), sc.path.evaluate(sc.path.duration)[0]]
        return np.concatenate(values + ends)

    representatives, signatures = [], []
    for sc in scenarios:
        mine = signature(sc)
        for g, other in enumerate(signatures):
            if np.all(np.abs(mine - other) <= SAME_DYNAMICS * np.maximum(1.0, np.abs(other))):
                sc.group = g
                break
        else:
            sc.group = len(representatives)
            representatives.append(sc)
            signatures.append(mine)
    return representatives


class RobustTranscription:
    """The robust collocation NLP of ``S`` scenarios in ``G`` state groups on one mesh.

    Parameters
    ----------
    scenarios : list of _Scenario
        Every scenario has the same joints, elastic joints and horizon; ``group``
        set by :func:`_assign_groups`.
    groups : list of _Scenario
        The representative (first) scenario of each state group.
    mesh : Mesh
    scheme : HermiteSimpson or Radau
    mode : {"tracking", "point-to-point"}
    settle : bool
    scales : dict
        ``m`` (kg), ``u`` (N m, shared) and per group ``x`` and ``a`` lists.
    hold_start : bool
        Impose ``u(0) = g(q_start; m)`` (every group's holding torque is the same).
    regularization : float
    ipopt : dict
    """

    def __init__(
        self,
        scenarios,
        groups,
        mesh: Mesh,
        scheme,
        mode: str,
        settle: bool,
        scales: dict,
        hold_start: bool,
        regularization: float,
        ipopt: dict,
    ):
        first = scenarios[0].model
        n, ne, nx = first.n, first.ne, first.nx
        na = n + ne
        S, G = len(scenarios), len(groups)
        P, N, d = mesh.P, mesh.N, mesh.d
        self.scenarios, self.groups, self.mesh, self.scheme, self.mode = scenarios, groups, mesh, scheme, mode
        self.n, self.ne, self.nx, self.na, self.S, self.G = n, ne, nx, na, S, G
        self.block = nx + na
        self.nv = nv = 1 + n + G * self.block
        self.m_ref = scales["m"]
        self.u_scale = scales["u"]
        v_scale = [np.array([self.m_ref]), self.u_scale]
        for g in range(G):
            v_scale += [scales["x"][g], scales["a"][g]]
        self.v_scale = v_scale = np.concatenate(v_scale)
        self.layout = ParameterLayout(n, ne, P)
        size = self.layout.size
        p = ca.MX.sym("p", S * size)
        parts = [self.layout.split(p[s * size : (s + 1) * size]) for s in range(S)]
        rep = [scenarios.index(group) for group in groups]  # scenario index of each group
        duration = parts[0]["duration"]
        w = ca.MX.sym("w", nv * P)
        vs = ca.reshape(w, nv, P)

        # ---- one point: each group's dynamics, each scenario's cube and envelope, shared u
        v = ca.SX.sym("v", nv)
        ks = ca.SX.sym("k", G * ne)
        ts = ca.SX.sym("ts", S * n)
        w0 = ca.SX.sym("w0", S * n)
        pd = ca.SX.sym("pd", 3 * S)
        rps = ca.SX.sym("rp", S)
        rd = ca.SX.sym("rd", 9 * S)
        thp = ca.SX.sym("thp", S)
        v_phys = v * ca.DM(v_scale)
        m_sx, us = v_phys[0], v_phys[1 : 1 + n]
        rows, self.row_kinds = [], []
        row_scale = np.concatenate([self.u_scale, self.u_scale[first.elastic_index]])
        for g, group in enumerate(groups):
            xs, as_ = self._state(v_phys, g)
            xdot = ca.vertcat(xs[n + ne :], as_)
            residual = group.model.residual_stiffness(xs, xdot, us, m_sx, ks[g * ne : (g + 1) * ne])
            rows.append(residual / ca.DM(row_scale))
            self.row_kinds += [(rep[g], "dynamics", None)] * na
        for s, sc in enumerate(scenarios):
            xs, _ = self._state(v_phys, sc.group)
            tool = sc.model.tool_position(xs[:n])
            for axis in sc.cube_axes:
                rows.append((tool[axis] - pd[3 * s + axis]) / rps[s])
                self.row_kinds.append((s, "cube", None))
            if sc.orientation is not None:
                rows.append(orientation_point_rows(sc.model, xs[:n], rd[9 * s : 9 * (s + 1)], thp[s]))
                self.row_kinds.append((s, "orientation", None))
            motor = sc.model.motor_speed(xs)
            for j in sc.line_joints:
                rows.append(torque_speed_line(us[j], motor[j], ts[s * n + j], w0[s * n + j]))
                self.row_kinds.append((s, "torque-speed", j))
        rows = ca.vertcat(*rows)
        point_args = [v, ks, ts, w0, pd, rps, rd, thp]
        lam = ca.SX.sym("lam", rows.numel())
        point_fn = ca.Function("robust_point", point_args, [rows])
        point_jac = ca.Function("robust_point_jac", point_args, [ca.jacobian(rows, v)])
        point_hess = ca.Function(
            "robust_point_hess", point_args + [lam], [ca.triu(ca.hessian(ca.dot(lam, rows), v)[0])]
        )
        self.n_point_rows = nr = rows.numel()
        equal = np.array([kind == "dynamics" for _, kind, _ in self.row_kinds])
        point_lb = np.where(equal, 0.0, -1.0)
        point_ub = np.where(equal, 0.0, 1.0)
        stack = lambda name, which=range(S): ca.vertcat(*[parts[i][name] for i in which])  # noqa: E731
        p_des = ca.vertcat(*[ca.reshape(part["tool_desired"], 3, P) for part in parts])
        r_des = ca.vertcat(*[ca.reshape(part["orientation_desired"], 9, P) for part in parts])
        point_in = [
            vs,
            stack("stiffness", rep),
            stack("stall_torque"),
            stack("no_load_speed"),
            p_des,
            stack("deflection"),
            r_des,
            stack("orientation"),
        ]
        g_point = point_fn.map(P, "serial")(*point_in)

        # ---- one interval: each group's defects, the control interpolant once
        vk = ca.SX.sym("vk", nv, d + 1)
        hk = ca.SX.sym("h")
        zk = ca.diag(ca.DM(v_scale)) @ vk
        uk = zk[1 : 1 + n, :]
        defects, between = [], []
        self.between_layout = []
        caps = np.array([sc.model.torque_limit for sc in scenarios])
        self.cap = cap = np.where(
            np.all(np.isnan(caps), axis=0), np.nan, np.min(np.where(np.isnan(caps), np.inf, caps), axis=0)
        )
        for g in range(G):
            off = 1 + n + g * self.block
            xk, ak = zk[off : off + nx, :], zk[off + nx : off + self.block, :]
            big_f = ca.vertcat(xk[n + ne :, :], ak)
            rows_g = scheme.defects(xk, big_f, uk, hk, scales["x"][g], self.u_scale)
            if g > 0:
                # the control conditions (rows in u alone) are already there once
                keep = [i for i in range(rows_g.numel()) if ca.depends_on(rows_g[i], vk[off : off + self.block, :])]
                rows_g = rows_g[keep]
            defects.append(rows_g)
        for s_local in 0.5 * (scheme.local[:-1] + scheme.local[1:]):
            u_s = uk @ ca.DM(lagrange_basis(scheme.local, s_local)[0])
            for s, sc in enumerate(scenarios):
                off = 1 + n + sc.group * self.block
                xk, ak = zk[off : off + nx, :], zk[off + nx : off + self.block, :]
                v_s = scheme.velocity(xk[n + ne :, :], ak, hk, s_local)
                w_s = sc.model.motor_speed(ca.vertcat(ca.SX.zeros(nx - v_s.numel()), v_s))
                for j in sc.line_joints:
                    between.append(torque_speed_line(u_s[j], w_s[j], ts[s * n + j], w0[s * n + j]))
                    self.between_layout.append((s_local, s, "torque-speed", j))
            for j in range(n):
                if np.isfinite(cap[j]):
                    between.append(u_s[j] / cap[j])
                    self.between_layout.append((s_local, None, "torque-limit", j))
        defects = ca.vertcat(*defects)
        payload_tie = vk[0, 1:] - vk[0, :-1]
        between = ca.vertcat(*between) if between else ca.SX(0, 1)
        interval_rows = ca.vertcat(defects, payload_tie.T, between)
        interval_args = [ca.vec(vk), hk, ts, w0]
        interval_fn = ca.Function("robust_interval", interval_args, [interval_rows])
        interval_jac = ca.Function("robust_interval_jac", interval_args, [ca.jacobian(interval_rows, ca.vec(vk))])
        idx = mesh.interval_indices()
        columns = [int(i) for i in idx.ravel()]
        v_blocks = ca.reshape(vs[:, columns], nv * (d + 1), N)
        h_all = duration * ca.DM(mesh.widths).T
        interval_in = [v_blocks, h_all, stack("stall_torque"), stack("no_load_speed")]
        g_interval = interval_fn.map(N, "serial")(*interval_in)
        self.interval_rows = ni = interval_rows.numel()
        self.interval_equalities = n_eq = defects.numel() + d
        interval_lb = np.concatenate([np.zeros(n_eq), -np.ones(between.numel())])
        interval_ub = np.concatenate([np.zeros(n_eq), np.ones(between.numel())])

        # ---- boundary conditions: each group from its own static equilibrium
        first_v = vs[:, 0] * ca.DM(v_scale)
        last_v = vs[:, P - 1] * ca.DM(v_scale)
        bounds, bands = [], []
        for g, group in enumerate(groups):
            model, part = group.model, parts[rep[g]]
            x_sc, a_sc = ca.DM(scales["x"][g]), scales["a"][g]
            x0, a0 = self._state(first_v, g)
            g0 = model.gravity_torque(part["q_start"], first_v[0])
            e_idx = [int(i) for i in model.elastic_index]
            theta_eq = part["q_start"][e_idx] + g0[e_idx] / part["stiffness"] if ne else ca.MX(0, 1)
            rows = [ca.vertcat(x0[:n] - part["q_start"], x0[n : n + ne] - theta_eq, x0[n + ne :]) / x_sc]
            if hold_start and g == 0:
                held = [int(j) for j in model.rigid_index] + [n + e for e in range(ne)]
                rows.append(a0[held] / ca.DM(a_sc[held]))
            bounds += rows
            bands += [0.0] * sum(r.numel() for r in rows)
            x_end, a_end = self._state(last_v, g)
            rows = []
            if settle or mode == "point-to-point":
                rows.append(x_end[n + ne :] / ca.DM(scales["x"][g][n + ne :]))
                rows.append(a_end / ca.DM(a_sc))
            if mode == "point-to-point":
                rows.append((x_end[:n] - part["q_goal"]) / ca.DM(scales["x"][g][:n]))
            # the first group ends exactly at rest (at the goal); alike groups nearly follow
            # from it, so exact equalities would make the NLP degenerate
            bounds += rows
            bands += [0.0 if g == 0 else END_TOLERANCE] * sum(r.numel() for r in rows)
        g_bound = ca.vertcat(*bounds)
        bands = np.array(bands)
        self.end_bands = bands

        constraints = ca.vertcat(ca.vec(g_point), ca.vec(g_interval), g_bound)
        self.lbg = np.concatenate([np.tile(point_lb, P), np.tile(interval_lb, N), -bands])
        self.ubg = np.concatenate([np.tile(point_ub, P), np.tile(interval_ub, N), bands])

        # ---- objective: payload, control rate, mean path spread of the groups
        dt = np.diff(mesh.points)
        weights = np.zeros(P)
        weights[:-1] += 0.5 * dt
        weights[1:] += 0.5 * dt
        vq = ca.SX.sym("vq", nv, P)
        qr = ca.SX.sym("qr", n * G, P)
        du = ca.diff(vq[1 : 1 + n, :], 1, 1)
        rate = ca.sum2(ca.sum1(du**2) / ca.DM(dt).T)
        spread = 0
        for g in range(G):
            off = 1 + n + g * self.block
            q_g = vq[off : off + n, :] * ca.DM(v_scale[off : off + n])
            spread += (
                ca.sum2(
                    ca.sum1(((q_g - qr[g * n : (g + 1) * n, :]) / ca.DM(scales["x"][g][:n])) ** 2) * ca.DM(weights).T
                )
                / G
            )
        penalty = -vq[0, 0] + regularization * (rate + PATH_WEIGHT * spread)
        objective_fn = ca.Function("robust_objective", [ca.vec(vq), ca.vec(qr)], [penalty])
        hess_objective = ca.evalf(ca.substitute(ca.hessian(penalty, ca.vec(vq))[0], ca.vec(qr), ca.DM.zeros(n * G * P)))
        q_refs = ca.vertcat(*[ca.reshape(parts[i]["q_reference"], n, P) for i in rep])
        objective = objective_fn(w, ca.vec(q_refs))

        nlp = {"x": w, "p": p, "f": objective, "g": constraints}
        cache = assembled_derivatives(
            w,
            p,
            constraints,
            g_bound,
            point_jac,
            point_hess,
            point_in,
            interval_jac,
            interval_in,
            hess_objective,
            (nv, d, P, N, nr, ni),
        )
        self.nlp = nlp
        self.derivatives = cache
        self.nlp_solver = NlpSolver(nlp, cache, ipopt)

        # ---- variable bounds: payload, every scenario's joint limits, the tightest cap on u
        lbv = np.full((nv, P), -np.inf)
        ubv = np.full((nv, P), np.inf)
        lbv[0, :] = 0.0
        ubv[0, :] = PAYLOAD_UPPER_BOUND / self.m_ref
        for j in range(n):
            if np.isfinite(cap[j]):
                lbv[1 + j, :] = -cap[j] / v_scale[1 + j]
                ubv[1 + j, :] = cap[j] / v_scale[1 + j]
        for sc in scenarios:
            off = 1 + n + sc.group * self.block
            for i, joint in enumerate(sc.problem.robot.joints):
                if joint.limits is not None:
                    lbv[off + i, :] = np.maximum(lbv[off + i, :], joint.limits[0] / v_scale[off + i])
                    ubv[off + i, :] = np.minimum(ubv[off + i, :], joint.limits[1] / v_scale[off + i])
        self.lbx = lbv.ravel(order="F")
        self.ubx = ubv.ravel(order="F")

    def _state(self, values, g: int):
        """``(x_g, a_g)`` of state group ``g`` from one point's (physical) variables."""
        off = 1 + self.n + g * self.block
        return values[off : off + self.nx], values[off + self.nx : off + self.block]

    def pack(self, u: np.ndarray, states: list, m: float) -> np.ndarray:
        """Decision vector from ``u`` (n, P), per group ``(x, a)`` (nx + na, P) and ``m`` (kg)."""
        values = np.vstack([np.full((1, u.shape[1]), m), u] + list(states))
        return (values / self.v_scale[:, None]).ravel(order="F")

    def unpack(self, w: np.ndarray):
        """``u`` (n, P), the per-group ``(x, a)`` blocks and ``m`` (kg)."""
        values = np.asarray(w, dtype=float).reshape(self.nv, self.mesh.P, order="F") * self.v_scale[:, None]
        n = self.n
        states = [values[1 + n + g * self.block : 1 + n + (g + 1) * self.block] for g in range(self.G)]
        return values[1 : 1 + n], states, float(values[0, 0])

    def parameters(self, duration: float, t_points: np.ndarray) -> np.ndarray:
        """The parameter vector: one :class:`ParameterLayout` block per scenario."""
        blocks = []
        for sc in self.scenarios:
            model, path = sc.model, sc.path
            blocks.append(
                self.layout.pack(
                    deflection=sc.problem.constraints.deflection if self.mode == "tracking" else 1.0,
                    stall_torque=np.where(np.isnan(model.stall_torque), 1.0, model.stall_torque),
                    no_load_speed=np.where(np.isnan(model.no_load_speed), 1.0, model.no_load_speed),
                    stiffness=model.stiffness,
                    duration=duration,
                    q_start=path.start_pose(),
                    q_goal=path.evaluate(duration)[0],
                    tool_desired=path.tool_desired(t_points).T,
                    q_reference=path.evaluate(t_points)[0].T,
                    **orientation_parameters(sc.problem, path, t_points),
                )
            )
        return np.concatenate(blocks)

    def solve(self, params, w0, lam_x0=None, lam_g0=None, budget=UNLIMITED):
        """Run IPOPT from ``w0`` until it converges or ``budget`` is spent; returns
        (solution dict, stats dict, as :meth:`NlpSolver.solve`)."""
        args = dict(x0=w0, p=params, lbx=self.lbx, ubx=self.ubx, lbg=self.lbg, ubg=self.ubg)
        return self.nlp_solver.solve(args, lam_x0, lam_g0, budget=budget)

    def binding(self, sol, t_points) -> dict:
        """The row with the largest multiplier (normalised rows): kind, joint, time, scenario."""
        P, N = self.mesh.P, self.mesh.N
        lam = np.abs(sol["lam_g"][: P * self.n_point_rows].reshape(P, self.n_point_rows))
        active = np.array([kind != "dynamics" for _, kind, _ in self.row_kinds])
        best = (0.0, None, None, None, None)
        if active.any():
            weights = np.array([ORIENTATION_WEIGHT if kind == "orientation" else 1.0 for _, kind, _ in self.row_kinds])
            masked = np.where(active[None, :], lam * weights[None, :], -1.0)
            k, r = np.unravel_index(np.argmax(masked), masked.shape)
            s, kind, joint = self.row_kinds[r]
            best = max(best, (masked[k, r], kind, joint, t_points[k], s), key=lambda c: c[0])
        if self.between_layout:
            start = P * self.n_point_rows
            lam_i = np.abs(sol["lam_g"][start : start + N * self.interval_rows].reshape(N, self.interval_rows))
            between = lam_i[:, self.interval_equalities :]
            k, r = np.unravel_index(np.argmax(between), between.shape)
            s_local, s, kind, joint = self.between_layout[r]
            edges = self.mesh.fractions * t_points[-1]
            best = max(
                best,
                (between[k, r], kind, joint, edges[k] + s_local * (edges[k + 1] - edges[k]), s),
                key=lambda c: c[0],
            )
        capped = np.flatnonzero(np.isfinite(self.cap))
        if capped.size:
            lam_x = np.abs(sol["lam_x"].reshape(self.nv, P, order="F")[1 + capped])
            lam_x = lam_x * (self.cap[capped] / self.v_scale[1 + capped])[:, None]
            j, k = np.unravel_index(np.argmax(lam_x), lam_x.shape)
            best = max(best, (lam_x[j, k], "torque-limit", int(capped[j]), t_points[k], None), key=lambda c: c[0])
        _, kind, joint, time_s, s = best
        return {
            "kind": kind,
            "joint": None if joint is None else int(joint),
            "time_s": None if time_s is None else float(time_s),
            "scenario": None if s is None else int(s),
        }

    def sensitivities(self, sol, duration: float, t_points: np.ndarray):
        """Per scenario ``dm*/dp`` (kg per unit) and the nominal ones (summed where inherited)."""
        size = self.layout.size
        per_scenario = []
        d_t = 0.0
        for s, sc in enumerate(self.scenarios):
            part = self.layout.split(sol["lam_p"][s * size : (s + 1) * size] * self.m_ref)
            model = sc.model
            out = {}
            if self.mode == "tracking":
                out["constraints.deflection"] = part["deflection"]
            if sc.orientation == "bound":
                out["constraints.orientation"] = part["orientation"]
            for j in sc.line_joints:
                out[f"{model.drive_keys[j]}.stall_torque"] = part["stall_torque"][j]
                out[f"{model.drive_keys[j]}.no_load_speed"] = part["no_load_speed"][j]
            for e, j in enumerate(model.elastic_index):
                out[f"{model.drive_keys[int(j)]}.stiffness"] = part["stiffness"][e]
            d_t += part["duration"]
            if self.mode == "tracking" and not sc.path.normalized_time:
                derivs = sc.path.tool_derivatives(t_points)
                dpd = (t_points / duration)[:, None] * derivs[1]
                d_t += float(np.dot(part["tool_desired"], dpd.T.ravel(order="F")))
            per_scenario.append({k: float(v) for k, v in out.items()})
        nominal = {}
        for s, sc in enumerate(self.scenarios):
            for key, value in per_scenario[s].items():
                if key not in sc.keys:
                    nominal[key] = nominal.get(key, 0.0) + value
        nominal["trajectory.duration"] = float(d_t)
        return nominal, per_scenario


def solve_robust(problem, initial_guess=None, progress=None) -> DLCCResult:
    """Robust capacity (kg): the payload one motor command carries in every scenario.

    Parameters
    ----------
    problem : dlcc.Problem
        A problem with ``[[scenarios]]`` (each a variant of it,
        :meth:`dlcc.Problem.scenario_problems`); ``R_p > 0`` in every scenario.
    initial_guess : DLCCResult, optional
        A previous robust result of the same scenarios to warm-start from.
    progress : callable, optional
        Called with one dict per event, as :func:`dlcc.solvers.collocation.solve_collocation`'s.

    Returns
    -------
    DLCCResult
        ``payload`` (kg), ``success`` (the NLP converged and the command,
        re-integrated in every scenario with its own model, keeps every cube and
        envelope within the verification tolerances), ``binding`` (with the
        ``scenario`` index), ``verification`` (the worst over the scenarios),
        ``trajectory`` (the NLP motion of the binding scenario), ``sensitivities``
        (nominal key paths; summed over the scenarios that inherit the value) and
        ``extra["scenarios"]``: per scenario ``name``, ``values``,
        ``verification`` (its worst violations after re-integration),
        ``end_speed`` (largest joint or motor speed of its NLP motion at ``T``, rad/s
        or m/s) and ``sensitivities``.

    Raises
    ------
    ProblemError
        ``R_p = 0`` in some scenario (exact tracking needs each scenario's own torques),
        or a problem without scenarios.
    """
    settings = settings_of(problem)
    variants = problem.scenario_problems()
    if not variants:
        raise ProblemError(
            f"{problem.source or problem.name}: scenarios: the robust solver needs [[scenarios]] (got nothing)"
        )
    scenarios = [
        _Scenario(v, sc.name, tuple(key for key, _ in sc.values)) for v, sc in zip(variants, problem.scenarios)
    ]
    if settings.mode == "tracking":
        for i, sc in enumerate(scenarios):
            if sc.problem.constraints.deflection <= 0:
                raise ProblemError(
                    f"{problem.source or problem.name}: scenarios[{i}]: constraints.deflection: one "
                    f"command tracks every scenario only inside a cube, R_p > 0 (with R_p = 0 each "
                    f"scenario needs its own torques; method = 'pointwise' gives the minimum over "
                    f"them) (got {sc.problem.constraints.deflection!r})"
                )
    start = time.perf_counter()
    budget = Budget(settings.max_time, progress)
    duration = float(problem.trajectory.duration)
    messages = [
        f"robust capacity over {len(scenarios)} scenarios: one motor command, each scenario "
        f"with its own dynamics, cube and envelope"
    ]
    name = HERMITE_SIMPSON if settings.scheme == AUTO else settings.scheme
    if name == FLAT:
        # the flat output q(t) of one scenario is not that of another under the same command
        name = HERMITE_SIMPSON
        messages.append(
            "solver.scheme = flat: the robust transcription has a state block per scenario, so it uses hermite-simpson"
        )
    scheme = make_scheme(name, settings.degree)
    local = scheme.local
    mesh = Mesh(np.linspace(0.0, 1.0, settings.nodes + 1), local)
    groups = _assign_groups(scenarios)
    if len(groups) < len(scenarios):
        messages.append(
            f"{len(scenarios)} scenarios, {len(groups)} distinct dynamics: scenarios that "
            f"differ only in motors, caps or cubes share one motion"
        )
    hold = _same_holding_torque(groups)
    if not hold:
        messages.append(
            "the scenarios need different holding torques at the start: each starts from "
            "its own static equilibrium and the command is free at t = 0"
        )

    warm = initial_guess.get("_robust") if initial_guess is not None else None
    if warm is not None and (
        warm.get("count") != len(scenarios) or warm.get("groups") != len(groups) or warm.get("scheme") != name
    ):
        warm = None
    if warm is not None and warm.get("nodes") == settings.nodes:
        mesh = Mesh(warm["fractions"], local)
    guesses = [exact_tracking_guess(sc.model, sc.path, mesh.points * duration) for sc in scenarios]
    if warm is not None:
        scales = warm["scales"]
        u_guess, states, m_guess = _resample(warm, mesh.points * duration)
    else:
        scales = _scales(scenarios, groups, guesses)
        u_guess, states, m_guess = _first_guess(groups, guesses, mesh.points * duration)

    iterations = 0
    refinements = []
    stopped = None
    while True:
        tr = _transcription(scenarios, groups, mesh, scheme, settings, problem.constraints.settle, scales, hold)
        t_points = mesh.points * duration
        params = tr.parameters(duration, t_points)
        w0 = tr.pack(u_guess, states, m_guess)
        lam = (warm.get("lam_x"), warm.get("lam_g")) if warm is not None else (None, None)
        sol, stats = tr.solve(params, w0, *lam, budget=budget)
        raise_if_interrupted()
        iterations += stats["iter_count"]
        status, converged = stats["return_status"], stats["converged"]
        if stats["stopped"]:
            stopped = "time_limit"
        u, states, m = tr.unpack(sol["x"])
        grace = Budget(max(GRACE_MIN_S, GRACE_FRACTION * settings.max_time)) if stopped else budget
        try:
            checks = [
                verify(
                    sc.model, sc.path, sc.problem, mesh, _z(tr, u, states[sc.group]), m, duration, sc.cube_axes, grace
                )
                for sc in scenarios
            ]
        except TimeLimit:
            stopped = "time_limit"
            checks = [(not_verified("stopped by the time limit"), None, None) for _ in scenarios]
        ok = all(verification_ok(ver) for ver, _, _ in checks)
        refinements.append(
            {
                "intervals": mesh.N,
                "payload_kg": m,
                "status": status,
                "iterations": stats["iter_count"],
                "nlp_time_s": stats["solve_time_s"],
                **{
                    key: _worst(checks, key)
                    for key in ("max_cube_violation_m", "max_envelope_violation_nm", "max_joint_limit_violation")
                },
            }
        )
        budget.report(
            stage="refinement",
            intervals=mesh.N,
            payload_kg=m,
            status=status,
            max_violation_ratio=max(c[0]["max_violation_ratio"] for c in checks),
            verified=ok,
        )
        if stopped or ok or not converged or not settings.refine or len(refinements) > settings.max_refinements:
            break
        if budget.expired():
            stopped = "time_limit"
            break
        local_error = np.max([c[1] for c in checks], axis=0)
        violation = np.max([c[2] for c in checks], axis=0)
        coarse = {"t": t_points, "u": u, "states": states, "m": m}
        mesh = Mesh(refine_fractions(mesh, local_error, violation), local)
        u_guess, states, m_guess = _resample(coarse, mesh.points * duration)
        warm = None

    at_bound = m >= 0.999 * PAYLOAD_UPPER_BOUND
    success = converged and ok and not at_bound and stopped is None
    if stopped is not None:
        status = stopped
        messages.append(stop_message(stopped, settings.max_time, time.perf_counter() - start))
    elif at_bound:
        status = "unbounded"
    elif converged and not ok:
        status = "verification_failed"
        messages.append(
            "the command re-integrated in some scenario violates the constraints beyond "
            f"tolerance after {len(refinements) - 1} refinements"
        )
    t_points = mesh.points * duration
    bind = tr.binding(sol, t_points) if converged else {"kind": None, "joint": None, "time_s": None, "scenario": None}
    nominal, per_scenario = tr.sensitivities(sol, duration, t_points) if converged else ({}, [{}] * tr.S)
    report = complete(problem, build_model(problem), m, nominal, {}) if converged else None
    sens, elasticities, sens_extra = result_fields(report)
    shown = (
        bind.get("scenario")
        if bind.get("scenario") is not None
        else int(np.argmax([c[0]["max_violation_ratio"] for c in checks]))
    )
    sc = scenarios[shown]
    model = sc.model
    nx = model.nx
    xq, theta_e, qd, thetad_e = model.split(states[sc.group][:nx].T)
    w = model.map(model.motor_speed, states[sc.group][:nx].T)
    lower, upper = model.envelope(w)
    control, edges = control_function(mesh, t_points, u.T, duration)
    worst = {
        key: max(float(c[0].get(key) or 0.0) for c in checks)
        for key in (
            "max_cube_violation_m",
            "max_envelope_violation_nm",
            "max_deviation_m",
            "max_joint_limit_violation",
            "max_violation_ratio",
        )
    }
    for key in ("max_orientation_angle_rad", "max_orientation_violation_rad"):
        if any(key in c[0] for c in checks):
            worst[key] = max(float(c[0].get(key) or 0.0) for c in checks)
    worst["scenario"] = int(np.argmax([c[0]["max_violation_ratio"] for c in checks]))
    worst["integrator"] = checks[0][0].get("integrator")
    table = []
    for s, (scenario, (ver, _, _)) in enumerate(zip(scenarios, checks)):
        velocities = states[scenario.group][model.n + model.ne : model.nx, -1]
        entry = {
            "name": scenario.name,
            "values": dict(problem.scenarios[s].values),
            "verification": {k: v for k, v in ver.items() if k != "verify_time_s"},
            "end_speed": float(np.max(np.abs(velocities))),
            "sensitivities": per_scenario[s] if converged else {},
        }
        table.append(entry)
    return DLCCResult(
        payload=m if success else math.nan,
        success=success,
        status=status,
        method="collocation",
        mode=settings.mode,
        problem=problem.name,
        binding=bind,
        sensitivities=sens,
        elasticities=elasticities,
        trajectory={
            "t": t_points,
            "q": xq,
            "theta": model.full_motor(xq, theta_e),
            "qd": qd,
            "thetad": model.full_motor(qd, thetad_e),
            "u": u.T,
            "upper": upper,
            "lower": lower,
            "tool": model.map(model.tool_position, xq),
            "tool_desired": sc.path.tool_desired(t_points),
            **angle_entry(sc.problem, model, sc.path, t_points, xq),
        },
        verification=worst,
        iterations=iterations,
        solve_time_s=time.perf_counter() - start,
        nodes=mesh.N,
        warnings=messages,
        extra={
            "scheme": name,
            "requested_nodes": settings.nodes,
            "refinements": refinements,
            "candidate_payload_kg": m,
            "robust": "one command, every scenario",
            "trajectory_scenario": shown,
            "scenarios": table,
            **sens_extra,
        },
        _control=control,
        _breakpoints=edges,
        _robust={
            "t": t_points,
            "u": u,
            "states": states,
            "m": m,
            "lam_x": sol["lam_x"],
            "lam_g": sol["lam_g"],
            "fractions": mesh.fractions,
            "nodes": settings.nodes,
            "scheme": name,
            "scales": scales,
            "count": len(scenarios),
            "groups": len(groups),
        },
    )


def _worst(checks, key: str):
    """The largest of the scenarios' verification entries ``key`` (``None`` when none has one)."""
    values = [c[0].get(key) for c in checks if c[0].get(key) is not None]
    return max(values) if values else None


def _z(tr: RobustTranscription, u, state):
    """One scenario's ``z = (x, u, a)`` in the layout :func:`verify` reads."""
    return np.vstack([state[: tr.nx], u, state[tr.nx :]])


def _same_holding_torque(scenarios) -> bool:
    """Do all scenarios need the same holding torque ``g(q_start; m)`` at the start (m = 0 and 1)?"""
    reference = None
    for sc in scenarios:
        q = sc.path.start_pose()
        g = np.concatenate([np.asarray(sc.model.gravity_torque(q, m)).ravel() for m in (0.0, 1.0)])
        if reference is None:
            reference = g
        elif np.any(np.abs(g - reference) > HOLD_TOLERANCE * max(1.0, float(np.abs(reference).max()))):
            return False
    return True


def _scales(scenarios, groups, guesses) -> dict:
    """Per group state and acceleration scales, the shared control scale (largest) and ``m``."""
    each = [scales_of(sc.model, sc.problem, sc.path, (z, m)) for sc, (z, m, _) in zip(scenarios, guesses)]
    rep = [scenarios.index(group) for group in groups]
    return {
        "m": min(e["m"] for e in each),
        "u": np.max([e["u"] for e in each], axis=0),
        "x": [each[i]["x"] for i in rep],
        "a": [each[i]["a"] for i in rep],
    }


def _first_guess(groups, guesses, t_points):
    """A start that satisfies every group's dynamics: the first group's exact-tracking
    command (at the smallest exact-tracking payload) and each other group's motion under it.

    The other groups are integrated (DOP853) from their own static equilibria; they
    then leave the path a little, which the NLP corrects.
    """
    model = groups[0].model
    nx, n = model.nx, model.n
    m = max(0.0, min(m for _, m, _ in guesses))
    path = groups[0].path
    z0, _, _ = exact_tracking_guess(model, path, t_points, mass=m)
    u = z0[nx : nx + n]
    states = [np.vstack([z0[:nx], z0[nx + n :]])]

    def command(t):
        return np.array([np.interp(t, t_points, row) for row in u])

    for group in groups[1:]:
        states.append(_motion_under(group, command, m, t_points))
    return u, states, m


def _motion_under(sc, command, m: float, t_points: np.ndarray) -> np.ndarray:
    """States and accelerations (nx + na, K) of a scenario driven by ``command(t)`` (N m)."""
    model = sc.model
    x0, _ = model.static_equilibrium(sc.path.start_pose(), m)
    f = model.f
    sol = solve_ivp(
        lambda t, x: np.asarray(f(x, command(t), m)).ravel(),
        (0.0, float(t_points[-1])),
        x0,
        method="DOP853",
        t_eval=t_points,
        rtol=GUESS_TOLERANCE,
        atol=GUESS_TOLERANCE,
    )
    if sol.status != 0 or sol.y.shape[1] != t_points.size:
        return np.vstack([np.repeat(x0[:, None], t_points.size, axis=1), np.zeros((model.n + model.ne, t_points.size))])
    xs = sol.y
    us = np.array([command(t) for t in t_points]).T
    xdot = model.map(f, xs.T, us.T, m).T
    return np.vstack([xs, xdot[model.n + model.ne :]])


def _resample(previous: dict, t_new: np.ndarray):
    """A previous robust solution (``t``, ``u``, ``states``, ``m``) at new times."""
    t_old = previous["t"]
    u = interpolate_guess({"t": t_old, "z": previous["u"]}, t_new)
    states = [interpolate_guess({"t": t_old, "z": z}, t_new) for z in previous["states"]]
    return u, states, float(previous["m"])


def _transcription(scenarios, groups, mesh, scheme, settings, settle, scales, hold) -> RobustTranscription:
    key = (
        tuple(id(sc.model) for sc in scenarios),
        tuple(sc.cube_axes for sc in scenarios),
        tuple(sc.orientation for sc in scenarios),
        tuple(sc.group for sc in scenarios),
        tuple(np.round(mesh.fractions, 14)),
        scheme.name,
        scheme.degree,
        settings.mode,
        settle,
        hold,
        scales["m"],
        tuple(scales["u"]),
        tuple(tuple(np.concatenate([x, a])) for x, a in zip(scales["x"], scales["a"])),
        tuple(tuple(j.limits or ()) for sc in scenarios for j in sc.problem.robot.joints),
        settings.regularization,
        tuple(sorted(settings.ipopt)),
        settings.max_iter,
        settings.tolerance,
    )
    tr = _CACHE.get(key)
    if tr is None or any(a.model is not b.model for a, b in zip(tr.scenarios, scenarios)):
        ipopt = ipopt_options(settings.mode, settings.max_iter, settings.tolerance, settings.ipopt)
        tr = RobustTranscription(
            scenarios, groups, mesh, scheme, settings.mode, settle, scales, hold, settings.regularization, ipopt
        )
        if len(_CACHE) > 8:
            _CACHE.clear()
        _CACHE[key] = tr
    tr.scenarios, tr.groups = scenarios, groups
    return tr
