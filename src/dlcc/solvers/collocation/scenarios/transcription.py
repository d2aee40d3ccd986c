"""Robust capacity by collocation: ONE motor command that carries the payload in every scenario.

A problem with ``[[scenarios]]`` (DESIGN section 9) has ``S`` variants of the
arm (stiffness, masses, motors, R_p, ... as each table sets them). The NLP is
the state transcription of :mod:`dlcc.solvers.collocation.transcription` with the controls and the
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

import casadi as ca
import numpy as np

from dlcc.budget import UNLIMITED
from dlcc.model import build_model
from dlcc.model.envelope import torque_speed_line
from dlcc.model.orientation import ORIENTATION_WEIGHT, orientation_point_rows
from dlcc.solvers.collocation.layout import ParameterLayout, orientation_kind, orientation_parameters
from dlcc.solvers.collocation.mesh import Mesh, lagrange_basis
from dlcc.solvers.collocation.nlp import NlpSolver
from dlcc.solvers.collocation.setup import (
    PAYLOAD_UPPER_BOUND,
    cube_axes_of,
    line_joints,
)
from dlcc.solvers.collocation.transcription import PATH_WEIGHT, assembled_derivatives
from dlcc.trajectory import build_path

HOLD_TOLERANCE = 1e-9  # relative: scenarios' holding torques this close are the same
SAME_DYNAMICS = 1e-12  # relative: scenarios whose dynamics agree this well share their states
GUESS_TOLERANCE = 1e-8  # rtol = atol of the integration that starts the other scenarios
END_TOLERANCE = 1e-3  # rest (and goal) at T of the groups after the first, of their scales


class ScenarioModel:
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


def assign_groups(scenarios) -> list:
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
    scenarios : list of ScenarioModel
        Every scenario has the same joints, elastic joints and horizon; ``group``
        set by :func:`assign_groups`.
    groups : list of ScenarioModel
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
